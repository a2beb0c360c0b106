add_library(mirrorcap_common
  src/atomic_file.cc
  src/errors.cc
  src/input_limits.cc
)
target_include_directories(mirrorcap_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(mirrorcap_common PUBLIC nlohmann_json::nlohmann_json)
