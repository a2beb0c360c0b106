add_library(mirrorcap_calib
  src/rig.cc
  src/rig_layout_check.cc
  src/aruco_dictionary.cc
  src/target.cc
  src/target_detection.cc
  src/mirror_init.cc
  src/bundle_adjustment.cc
  src/calibration.cc
  src/residual_plot.cc
)
target_include_directories(mirrorcap_calib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(mirrorcap_calib
  PUBLIC mirrorcap_common mirrorcap_capture Eigen3::Eigen opencv_core nlohmann_json::nlohmann_json
  PRIVATE Ceres::ceres opencv_imgproc opencv_imgcodecs opencv_calib3d opencv_aruco spdlog::spdlog)
