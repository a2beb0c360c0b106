# Tracking: detection + tracking of 100 markers, 1280x720, three views, vs OpenCV's
# SimpleBlobDetector + calcOpticalFlowPyrLK (owned by the tracking work).
if(TARGET mirrorcap_tracking)
  mirrorcap_add_bench(bench_tracking SOURCES bench_tracking.cc
    LIBS mirrorcap_tracking opencv_core opencv_imgproc opencv_features2d opencv_video)
  target_include_directories(bench_tracking PRIVATE ${PROJECT_SOURCE_DIR}/tests)
endif()
