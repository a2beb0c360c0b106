# Benchmarks: built by CI, run by hand (see docs/benchmarks.md).
function(mirrorcap_add_bench name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} benchmark::benchmark)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
endfunction()

mirrorcap_add_bench(bench_replay SOURCES bench_replay.cc LIBS mirrorcap_capture opencv_imgproc opencv_imgcodecs opencv_videoio)

foreach(area calib tracking trajectories details live jobs animation ui)
  include(${CMAKE_CURRENT_SOURCE_DIR}/${area}_bench.cmake OPTIONAL)
endforeach()
