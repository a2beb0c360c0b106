# 3D marker trajectories: triangulation with the reflection model, smoothing, gap filling,
# head-fixed frame, and the CSV / C3D / TRC exports (docs/trajectories.md).

add_library(mirrorcap_trajectories
  src/trajectories.cc
  src/triangulation.cc
  src/postprocess.cc
  src/csv_export.cc
  src/c3d_export.cc
  src/trc_export.cc
  src/reconstruct.cc
  src/session_input.cc
  src/frame_review.cc
  src/calibration_uncertainty.cc
)
target_include_directories(mirrorcap_trajectories
  PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(mirrorcap_trajectories
  PUBLIC mirrorcap_calib mirrorcap_common Eigen3::Eigen
  PRIVATE Ceres::ceres opencv_core opencv_calib3d spdlog::spdlog)
# The session reader (session_input.cc) opens the frames and reads tracking sessions.
target_link_libraries(mirrorcap_trajectories PUBLIC mirrorcap_tracking PRIVATE mirrorcap_capture)
