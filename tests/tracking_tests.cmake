# Tracking tests (owned by the tracking work).
mirrorcap_add_test(tracking_test
  SOURCES
    ${CMAKE_CURRENT_LIST_DIR}/tracking_detect_test.cc
    ${CMAKE_CURRENT_LIST_DIR}/tracking_track_test.cc
    ${CMAKE_CURRENT_LIST_DIR}/tracking_session_test.cc
    ${CMAKE_CURRENT_LIST_DIR}/tracking_stitch_test.cc
  LIBS mirrorcap_tracking opencv_imgproc opencv_imgcodecs nlohmann_json::nlohmann_json)
# The stitch test reaches the tracker's internal label_stitch.h.
target_include_directories(tracking_test PRIVATE ${PROJECT_SOURCE_DIR}/tracking/src)

# `mirrorcap track` end to end and its error paths (runs build/mirrorcap).
if(TARGET mirrorcap)
  mirrorcap_add_test(tracking_cli_test
    SOURCES ${CMAKE_CURRENT_LIST_DIR}/tracking_cli_test.cc
    LIBS mirrorcap_tracking opencv_imgproc opencv_imgcodecs nlohmann_json::nlohmann_json)
  add_dependencies(tracking_cli_test mirrorcap)
endif()

# Accuracy on the project's simulated mirror rig (renders small takes; mirrorcap_sim).
if(TARGET mirrorcap_sim)
  mirrorcap_add_test(tracking_fixture_test
    SOURCES ${CMAKE_CURRENT_LIST_DIR}/tracking_fixture_test.cc
    LIBS mirrorcap_tracking mirrorcap_sim)
endif()

# Issue 15's randomised rig sweep: rigs drawn from a seed, rendered at test time, tracked as
# rendered and as H.264 / MJPEG copies (the ffmpeg program), reconstructed in 3D.
if(TARGET mirrorcap_sim AND TARGET mirrorcap_trajectories)
  mirrorcap_add_test(tracking_sweep_test
    SOURCES ${CMAKE_CURRENT_LIST_DIR}/tracking_sweep_test.cc
    LIBS mirrorcap_tracking mirrorcap_sim mirrorcap_trajectories opencv_videoio)
endif()

# The job layer (jobs/) through its API, and `mirrorcap correct` / `review` end to end.
if(TARGET mirrorcap_jobs)
  mirrorcap_add_test(jobs_test
    SOURCES ${CMAKE_CURRENT_LIST_DIR}/jobs_test.cc
    LIBS mirrorcap_jobs nlohmann_json::nlohmann_json)
endif()
if(TARGET mirrorcap)
  mirrorcap_add_test(correct_cli_test
    SOURCES ${CMAKE_CURRENT_LIST_DIR}/correct_cli_test.cc
    LIBS mirrorcap_tracking opencv_core nlohmann_json::nlohmann_json)
  add_dependencies(correct_cli_test mirrorcap)
endif()
if(TARGET mirrorcap_details)
  mirrorcap_add_test(settings_test
    SOURCES ${CMAKE_CURRENT_LIST_DIR}/settings_test.cc
    LIBS mirrorcap_tracking mirrorcap_details nlohmann_json::nlohmann_json)
endif()
