# The animated face: headless rendering (EGL surfaceless, Mesa llvmpipe here) of a 10k-triangle
# mesh at 720x480 with and without the normal-map detail (docs/animation.md).
if(TARGET mirrorcap_animation)
  mirrorcap_add_bench(bench_animation SOURCES bench_animation.cc
    LIBS mirrorcap_animation opencv_core opencv_imgproc Eigen3::Eigen)
endif()
