# Expression details: warp + ratio + normal map per frame, vs OpenCV's TPS warp.
if(TARGET mirrorcap_details)
  mirrorcap_add_bench(bench_details SOURCES bench_details.cc
    LIBS mirrorcap_details opencv_core opencv_imgproc opencv_shape)
endif()
