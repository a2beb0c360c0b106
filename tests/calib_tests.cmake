mirrorcap_add_test(calib_test SOURCES calib_test.cc calib_cost_test.cc
  LIBS mirrorcap_calib mirrorcap_sim Ceres::ceres opencv_calib3d opencv_imgcodecs)
target_include_directories(calib_test PRIVATE ${PROJECT_SOURCE_DIR}/calib/src)
# The real-photo check uses OpenCV's sample chessboard photos (Debian package opencv-doc).
target_compile_definitions(calib_test PRIVATE
  OPENCV_SAMPLE_DATA="/usr/share/doc/opencv-doc/examples/data")
mirrorcap_add_test(calib_cli_test SOURCES calib_cli_test.cc LIBS mirrorcap_calib)
add_dependencies(calib_cli_test mirrorcap)
