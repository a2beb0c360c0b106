# Live capture tests. The V4L2 backend runs against an emulated device (fake_v4l2, loaded
# with LD_PRELOAD by the test's own main, see live_test_main.cc); libcamera's hardware tests
# skip where no camera exists.
if(TARGET mirrorcap_live)
  add_library(mirrorcap_fake_v4l2 SHARED ${CMAKE_CURRENT_SOURCE_DIR}/fake_v4l2/fake_v4l2.cc)
  target_link_libraries(mirrorcap_fake_v4l2 PRIVATE opencv_core opencv_imgproc opencv_imgcodecs
    opencv_videoio ${CMAKE_DL_LIBS})
  set_target_properties(mirrorcap_fake_v4l2 PROPERTIES
    LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)

  find_package(PkgConfig REQUIRED)
  pkg_check_modules(LIVE_TEST_DEPS REQUIRED IMPORTED_TARGET libcamera libavformat libavcodec libavutil)
  add_executable(live_test
    ${CMAKE_CURRENT_SOURCE_DIR}/live_test_main.cc
    ${CMAKE_CURRENT_SOURCE_DIR}/live_v4l2_test.cc
    ${CMAKE_CURRENT_SOURCE_DIR}/live_record_test.cc
    ${CMAKE_CURRENT_SOURCE_DIR}/live_libcamera_test.cc
    ${CMAKE_CURRENT_SOURCE_DIR}/live_cli_test.cc
    ${CMAKE_CURRENT_SOURCE_DIR}/live_jobs_test.cc)
  target_include_directories(live_test PRIVATE ${PROJECT_SOURCE_DIR}/capture/live/src)
  target_link_libraries(live_test PRIVATE mirrorcap_jobs mirrorcap_live mirrorcap_capture PkgConfig::LIVE_TEST_DEPS
    opencv_imgproc opencv_imgcodecs opencv_videoio nlohmann_json::nlohmann_json
    GTest::gtest ${CMAKE_DL_LIBS})
  target_compile_definitions(live_test PRIVATE
    MIRRORCAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    MIRRORCAP_BINARY_DIR="${PROJECT_BINARY_DIR}"
    MIRRORCAP_FAKE_V4L2_LIB="$<TARGET_FILE:mirrorcap_fake_v4l2>")
  add_dependencies(live_test mirrorcap_fake_v4l2)
  if(TARGET mirrorcap)
    add_dependencies(live_test mirrorcap)
  endif()
  set_target_properties(live_test PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
  gtest_discover_tests(live_test WORKING_DIRECTORY ${PROJECT_BINARY_DIR} DISCOVERY_TIMEOUT 60)
endif()
