mirrorcap_add_bench(bench_calibration SOURCES bench_calibration.cc LIBS mirrorcap_calib Ceres::ceres)
target_include_directories(bench_calibration PRIVATE ${PROJECT_SOURCE_DIR}/calib/src)
