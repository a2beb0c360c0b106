# Trajectories: triangulation, post-processing, exports (with test readers), CLI.
find_package(Ceres 2 REQUIRED)
mirrorcap_add_test(trajectories_test
  SOURCES trajectories_triangulation_test.cc trajectories_postprocess_test.cc
          trajectories_export_test.cc
  LIBS mirrorcap_trajectories Ceres::ceres)
target_include_directories(trajectories_test PRIVATE ${PROJECT_SOURCE_DIR}/reconstruction/trajectories/src)
mirrorcap_add_test(trajectories_cli_test
  SOURCES trajectories_cli_test.cc
  LIBS mirrorcap_trajectories mirrorcap_tracking opencv_core opencv_imgcodecs nlohmann_json::nlohmann_json)
add_dependencies(trajectories_cli_test mirrorcap)
