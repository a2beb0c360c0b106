# libFuzzer targets, one per parser (docs in scripts/fuzz.sh). Only configured with
# -DMIRRORCAP_BUILD_FUZZ=ON and clang (the top-level CMakeLists then builds every library with
# -fsanitize=fuzzer-no-link,address,undefined); not part of the default build or of ctest.
function(mirrorcap_add_fuzzer name)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  add_executable(${name} ${name}.cc)
  target_link_libraries(${name} PRIVATE ${ARG_LIBS})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/fuzz)
endfunction()

mirrorcap_add_fuzzer(fuzz_layout LIBS mirrorcap_capture nlohmann_json::nlohmann_json)
mirrorcap_add_fuzzer(fuzz_rig LIBS mirrorcap_calib nlohmann_json::nlohmann_json)
mirrorcap_add_fuzzer(fuzz_target_spec LIBS mirrorcap_calib)
mirrorcap_add_fuzzer(fuzz_tracks LIBS mirrorcap_tracking)
mirrorcap_add_fuzzer(fuzz_history LIBS mirrorcap_tracking nlohmann_json::nlohmann_json)
mirrorcap_add_fuzzer(fuzz_session LIBS mirrorcap_tracking nlohmann_json::nlohmann_json)
mirrorcap_add_fuzzer(fuzz_take LIBS mirrorcap_common nlohmann_json::nlohmann_json)
mirrorcap_add_fuzzer(fuzz_image_folder LIBS mirrorcap_capture)
