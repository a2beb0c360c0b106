# Tracking: marker detection, identity across views, frame-to-frame tracking, the correction
# model (edits with undo/redo) and the session folder (docs/tracking.md).
add_library(mirrorcap_tracking
  src/tracks.cc
  src/tracks2d.cc
  src/marker_color.cc
  src/detector.cc
  src/assignment.cc
  src/association.cc
  src/surface_prior.cc
  src/take_review.cc
  src/path_review.cc
  src/label_stitch.cc
  src/tracker.cc
  src/tracker_settings.cc
  src/corrections.cc
  src/session.cc
)
target_include_directories(mirrorcap_tracking PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(mirrorcap_tracking
  PUBLIC mirrorcap_capture mirrorcap_calib opencv_core
  PRIVATE Threads::Threads opencv_imgproc opencv_video opencv_calib3d nlohmann_json::nlohmann_json)
