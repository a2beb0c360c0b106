# The Qt operator application (docs/gui.md): mirrorcap_ui (presenter, widgets, main window) and
# build/mirrorcap-gui. Built when MIRRORCAP_BUILD_GUI is on (Qt 6 Widgets found).
find_package(Qt6 REQUIRED COMPONENTS Widgets Charts)

add_library(mirrorcap_ui STATIC
  include/mirrorcap/ui/presenter.h
  include/mirrorcap/ui/widgets.h
  include/mirrorcap/ui/main_window.h
  include/mirrorcap/ui/shortcuts.h
  include/mirrorcap/ui/new_session_dialog.h
  include/mirrorcap/ui/job_runner.h
  include/mirrorcap/ui/export_panel.h
  include/mirrorcap/ui/details_panel.h
  include/mirrorcap/ui/image_tile.h
  include/mirrorcap/ui/layout_panel.h
  src/option_form.h
  src/presenter.cc
  src/widgets.cc
  src/main_window.cc
  src/shortcuts.cc
  src/new_session_dialog.cc
  src/job_runner.cc
  src/export_panel.cc
  src/details_panel.cc
  src/image_tile.cc
  src/layout_panel.cc
  include/mirrorcap/ui/calibrate_panel.h
  include/mirrorcap/ui/rig_sketch.h
  src/ui_text.h
  src/calibrate_panel.cc
  src/rig_sketch.cc
  src/orbit_projection.h
  include/mirrorcap/ui/marker_cloud_view.h
  include/mirrorcap/ui/review_panel.h
  src/marker_cloud_view.cc
  src/review_panel.cc
)
set_target_properties(mirrorcap_ui PROPERTIES AUTOMOC ON)
target_include_directories(mirrorcap_ui PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(mirrorcap_ui
  PUBLIC Qt6::Widgets Qt6::Charts mirrorcap_jobs mirrorcap_tracking mirrorcap_capture mirrorcap_calib
  PRIVATE mirrorcap_trajectories opencv_imgproc opencv_imgcodecs)
target_compile_definitions(mirrorcap_ui PRIVATE MIRRORCAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# Capture mode needs the live module (V4L2/libcamera); without it the ui builds without the panel.
if(TARGET mirrorcap_live)
  target_sources(mirrorcap_ui PRIVATE include/mirrorcap/ui/capture_panel.h src/capture_panel.cc)
  target_link_libraries(mirrorcap_ui PRIVATE mirrorcap_live)
  target_compile_definitions(mirrorcap_ui PUBLIC MIRRORCAP_UI_HAS_LIVE=1)
endif()

add_executable(mirrorcap-gui app/main.cc)
target_link_libraries(mirrorcap-gui PRIVATE mirrorcap_ui)
