# The operator application's scrubbing benchmark (bench_gui.cc; docs/gui.md). Built by CI with
# the GUI, run by hand.
if(TARGET mirrorcap_ui)
  mirrorcap_add_bench(bench_gui SOURCES ${CMAKE_CURRENT_LIST_DIR}/bench_gui.cc
    LIBS mirrorcap_ui opencv_imgproc opencv_imgcodecs)
endif()
