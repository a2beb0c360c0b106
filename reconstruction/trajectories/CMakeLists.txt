# 3D marker trajectories: triangulation with the reflection model, smoothing, gap filling,
# head-fixed frame, and the CSV / C3D / TRC exports (docs/trajectories.md).
find_package(Ceres 2 REQUIRED)

add_library(mirrorcap_trajectories
  src/trajectories.cc
  src/triangulation.cc
  src/postprocess.cc
  src/csv_export.cc
  src/c3d_export.cc
  src/trc_export.cc
  src/reconstruct.cc
  src/session_input.cc
)
target_include_directories(mirrorcap_trajectories
  PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(mirrorcap_trajectories
  PUBLIC mirrorcap_calib mirrorcap_common Eigen3::Eigen
  PRIVATE Ceres::ceres opencv_core opencv_calib3d spdlog::spdlog)
# The core needs only the tracking data types (tracks.h); link the tracking library once it
# exists, else depend on its headers alone.
if(TARGET mirrorcap_tracking)
  target_link_libraries(mirrorcap_trajectories PUBLIC mirrorcap_tracking)
else()
  target_include_directories(mirrorcap_trajectories PUBLIC ${PROJECT_SOURCE_DIR}/tracking/include)
endif()
# The interim session reader (session_input.cc) opens the frames and reads tracks2d.csv.
target_link_libraries(mirrorcap_trajectories PRIVATE mirrorcap_capture)
