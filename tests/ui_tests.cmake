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
endif()
