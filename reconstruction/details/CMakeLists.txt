# Expression details (docs/details.md): the paper's RBF warp, dense refinement, ratio images,
# normal maps, detail transfer, and the ratio/transfer jobs the CLI runs.
find_package(OpenCV 4.6 REQUIRED COMPONENTS core imgproc imgcodecs video videoio)
add_library(mirrorcap_details
  src/rbf_warp.cc
  src/ratio.cc
  src/normal_map.cc
  src/transfer.cc
  src/details_job.cc
  src/session_input.cc
  src/details_settings.cc
)
target_include_directories(mirrorcap_details PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(mirrorcap_details
  PUBLIC mirrorcap_capture mirrorcap_tracking mirrorcap_common opencv_core
  PRIVATE Eigen3::Eigen opencv_imgproc opencv_imgcodecs opencv_video opencv_videoio
          nlohmann_json::nlohmann_json)
# The dense RBF map's kernel loops and the per-pixel loops of the ratio and the normal map
# vectorise only without errno-setting sqrt.
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  set_source_files_properties(src/rbf_warp.cc src/ratio.cc src/normal_map.cc PROPERTIES COMPILE_OPTIONS "-fno-math-errno")
endif()
