# mirrorcap_live: live cameras (V4L2, libcamera), the capture pipeline and take recording.
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIVE_DEPS REQUIRED IMPORTED_TARGET
  libcamera libavformat libavcodec libavutil libswscale)

add_library(mirrorcap_live
  src/live_camera.cc
  src/pixel_convert.cc
  src/v4l2_camera.cc
  src/libcamera_camera.cc
  src/capture_pipeline.cc
  src/recorder.cc
)
target_include_directories(mirrorcap_live PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(mirrorcap_live
  PUBLIC mirrorcap_capture mirrorcap_common opencv_core Threads::Threads
  PRIVATE PkgConfig::LIVE_DEPS opencv_imgcodecs opencv_imgproc spdlog::spdlog
          nlohmann_json::nlohmann_json)
