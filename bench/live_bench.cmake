if(TARGET mirrorcap_live)
  mirrorcap_add_bench(bench_live SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/bench_live.cc
    LIBS mirrorcap_live mirrorcap_capture opencv_imgproc opencv_imgcodecs)
endif()
