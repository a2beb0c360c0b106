add_library(mirrorcap_calib
  src/rig.cc
)
target_include_directories(mirrorcap_calib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(mirrorcap_calib
  PUBLIC mirrorcap_common Eigen3::Eigen opencv_core
  PRIVATE nlohmann_json::nlohmann_json)
