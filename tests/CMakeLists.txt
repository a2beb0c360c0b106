include(GoogleTest)

# mirrorcap_add_test(<name> SOURCES ... LIBS ...): one GoogleTest program per module area.
# Tests run from the build folder; MIRRORCAP_SOURCE_DIR points at committed fixtures.
function(mirrorcap_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    MIRRORCAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    MIRRORCAP_BINARY_DIR="${PROJECT_BINARY_DIR}")
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
  gtest_discover_tests(${name} WORKING_DIRECTORY ${PROJECT_BINARY_DIR} DISCOVERY_TIMEOUT 60)
endfunction()

mirrorcap_add_test(common_test SOURCES common_test.cc LIBS mirrorcap_common)
mirrorcap_add_test(rig_test SOURCES rig_test.cc LIBS mirrorcap_calib opencv_calib3d nlohmann_json::nlohmann_json)
mirrorcap_add_test(capture_test SOURCES capture_test.cc layout_test.cc LIBS mirrorcap_capture opencv_imgproc opencv_imgcodecs opencv_videoio nlohmann_json::nlohmann_json)
find_package(PkgConfig REQUIRED)
pkg_check_modules(REPLAY_TEST_LIBAV REQUIRED IMPORTED_TARGET libavformat libavcodec libavutil libswscale)
mirrorcap_add_test(replay_test SOURCES replay_test.cc LIBS mirrorcap_capture opencv_core PkgConfig::REPLAY_TEST_LIBAV)

# Each module's own tests (one file per area, owned by that module's work).
foreach(area sim calib tracking trajectories details live robustness animation ui)
  include(${CMAKE_CURRENT_SOURCE_DIR}/${area}_tests.cmake OPTIONAL)
endforeach()
