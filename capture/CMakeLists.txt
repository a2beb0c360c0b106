find_package(PkgConfig REQUIRED)
pkg_check_modules(CAPTURE_LIBAV REQUIRED IMPORTED_TARGET libavformat libavcodec libavutil libswscale)

add_library(mirrorcap_capture
  src/frame_cache.cc
  src/frame_source.cc
  src/image_sequence_source.cc
  src/libav_video_source.cc
  src/video_file_source.cc
  src/view_layout.cc
)
target_include_directories(mirrorcap_capture PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(mirrorcap_capture
  PUBLIC mirrorcap_common opencv_core Threads::Threads
  PRIVATE PkgConfig::CAPTURE_LIBAV opencv_imgproc opencv_imgcodecs opencv_videoio nlohmann_json::nlohmann_json)
if(MIRRORCAP_BUILD_LIVE)
  add_subdirectory(live)
endif()
