# The simulated mirror-rig fixtures (fixtures/, docs/fixtures.md).
mirrorcap_add_test(sim_test SOURCES sim_test.cc
  LIBS mirrorcap_sim opencv_aruco opencv_calib3d opencv_imgproc opencv_imgcodecs nlohmann_json::nlohmann_json)
