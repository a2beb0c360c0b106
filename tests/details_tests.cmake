# Expression details: RBF warp, ratio images, normal maps, transfer, jobs (docs/details.md).
if(TARGET mirrorcap_details)
  set(_details_libs mirrorcap_details mirrorcap_capture mirrorcap_common opencv_core opencv_imgproc
      opencv_imgcodecs opencv_videoio nlohmann_json::nlohmann_json Eigen3::Eigen)
  mirrorcap_add_test(details_test
    SOURCES details_rbf_test.cc details_ratio_test.cc details_fixture_test.cc
    LIBS ${_details_libs})
endif()
