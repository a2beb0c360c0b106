# The Qt operator application (ui/), driven through its widgets on the offscreen platform, and
# a SIGKILL of a running build/mirrorcap-gui (owned by the GUI work).
if(TARGET mirrorcap_ui)
  find_package(Qt6 REQUIRED COMPONENTS Test)
  mirrorcap_add_test(ui_test
    SOURCES ${CMAKE_CURRENT_LIST_DIR}/ui_test.cc
    LIBS mirrorcap_ui Qt6::Test)
  add_dependencies(ui_test mirrorcap-gui mirrorcap)
  # The other modes (export, expression details), against build/mirrorcap's output.
  mirrorcap_add_test(ui_modes_test
    SOURCES ${CMAKE_CURRENT_LIST_DIR}/ui_modes_test.cc
    LIBS mirrorcap_ui Qt6::Test opencv_imgcodecs opencv_imgproc)
  add_dependencies(ui_modes_test mirrorcap)
  # Calibration mode, against build/mirrorcap calibrate on the fixture board take.
  mirrorcap_add_test(ui_calibrate_test
    SOURCES ${CMAKE_CURRENT_LIST_DIR}/ui_calibrate_test.cc
    LIBS mirrorcap_ui Qt6::Test nlohmann_json::nlohmann_json)
  add_dependencies(ui_calibrate_test mirrorcap)
  # Capture mode against the emulated V4L2 device (re-executes itself with LD_PRELOAD).
  if(TARGET mirrorcap_live)
    add_executable(ui_capture_test ${CMAKE_CURRENT_LIST_DIR}/ui_capture_test.cc)
    target_link_libraries(ui_capture_test PRIVATE mirrorcap_ui mirrorcap_live mirrorcap_capture
      Qt6::Test GTest::gtest nlohmann_json::nlohmann_json opencv_imgcodecs opencv_imgproc)
    target_compile_definitions(ui_capture_test PRIVATE
      MIRRORCAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
      MIRRORCAP_BINARY_DIR="${PROJECT_BINARY_DIR}"
      MIRRORCAP_FAKE_V4L2_LIB="$<TARGET_FILE:mirrorcap_fake_v4l2>")
    add_dependencies(ui_capture_test mirrorcap_fake_v4l2)
    set_target_properties(ui_capture_test PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
    gtest_discover_tests(ui_capture_test WORKING_DIRECTORY ${PROJECT_BINARY_DIR} DISCOVERY_TIMEOUT 60)
  endif()
endif()
