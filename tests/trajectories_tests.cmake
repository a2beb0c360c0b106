# Trajectories: triangulation, post-processing, exports (with test readers), CLI.
find_package(Ceres 2 REQUIRED)
mirrorcap_add_test(trajectories_test
  SOURCES trajectories_triangulation_test.cc trajectories_postprocess_test.cc
          trajectories_export_test.cc frame_review_test.cc
          trajectories_uncertainty_test.cc
  LIBS mirrorcap_trajectories Ceres::ceres nlohmann_json::nlohmann_json)
target_include_directories(trajectories_test PRIVATE ${PROJECT_SOURCE_DIR}/reconstruction/trajectories/src)
mirrorcap_add_test(trajectories_cli_test
  SOURCES trajectories_cli_test.cc
  LIBS mirrorcap_trajectories mirrorcap_tracking opencv_core opencv_imgcodecs nlohmann_json::nlohmann_json)
add_dependencies(trajectories_cli_test mirrorcap)
# Accuracy against the simulated rig's ground truth, with a rig calibrated by the calib module.
if(TARGET mirrorcap_sim AND TARGET mirrorcap_calib AND TARGET mirrorcap_tracking)
  mirrorcap_add_test(trajectories_fixture_test
    SOURCES trajectories_fixture_test.cc
    LIBS mirrorcap_trajectories mirrorcap_sim mirrorcap_calib mirrorcap_tracking mirrorcap_capture)
endif()
