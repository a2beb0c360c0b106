# Expression details: RBF warp, ratio images, normal maps, transfer, jobs (docs/details.md).
if(TARGET mirrorcap_details)
  set(_details_libs mirrorcap_details mirrorcap_capture mirrorcap_common opencv_core opencv_imgproc
      opencv_imgcodecs opencv_videoio nlohmann_json::nlohmann_json Eigen3::Eigen)
  mirrorcap_add_test(details_test
    SOURCES details_rbf_test.cc details_ratio_test.cc
    LIBS ${_details_libs})
  # Accuracy against the simulator's ground truth (committed take + a 1280x720 render).
  if(TARGET mirrorcap_sim)
    mirrorcap_add_test(details_fixture_test
      SOURCES details_fixture_test.cc
      LIBS ${_details_libs} mirrorcap_sim)
    # A sweep of faces the stage was not tuned on (skins, lights, wrinkle widths, noise, JPEG).
    mirrorcap_add_test(details_sweep_test
      SOURCES details_sweep_test.cc
      LIBS ${_details_libs} mirrorcap_sim)
  endif()
  # `mirrorcap ratio` / `mirrorcap transfer` end to end and their error paths.
  mirrorcap_add_test(details_cli_test
    SOURCES details_cli_test.cc
    LIBS ${_details_libs} mirrorcap_tracking)
  add_dependencies(details_cli_test mirrorcap)
endif()
