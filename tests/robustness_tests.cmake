# Issue 18: hostile and careless input through the CLI (JSON limits, view names, rig bounds,
# long labels, huge image headers, numbering, leftovers of failing jobs). Each test failed
# before its fix.
if(TARGET mirrorcap_details AND TARGET mirrorcap_tracking)
  mirrorcap_add_test(robustness_cli_test
    SOURCES robustness_cli_test.cc
    LIBS mirrorcap_tracking mirrorcap_capture mirrorcap_calib mirrorcap_common opencv_core
         opencv_imgproc opencv_imgcodecs opencv_videoio nlohmann_json::nlohmann_json)
  add_dependencies(robustness_cli_test mirrorcap)
endif()
