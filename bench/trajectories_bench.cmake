# Triangulating 100 markers x 1000 frames (goal: under 0.5 s on one core).
find_package(Ceres 2 REQUIRED)
mirrorcap_add_bench(bench_trajectories SOURCES bench_trajectories.cc LIBS mirrorcap_trajectories)
target_include_directories(bench_trajectories PRIVATE ${PROJECT_SOURCE_DIR}/tests)
