# The animated 3D face (docs/animation.md, the paper's section 5): meshes with UVs, marker
# maps, the 3D RBF deformation for personalisation and retargeting, headless EGL rendering
# with the normal maps as bump maps, and the glTF export.
find_package(tinyobjloader REQUIRED)
find_package(assimp REQUIRED)
find_package(TinyGLTF REQUIRED)
find_package(OpenGL REQUIRED COMPONENTS OpenGL EGL)
add_library(mirrorcap_animation
  src/mesh.cc
  src/mesh_bvh.cc
  src/deform.cc
  src/renderer.cc
  src/gltf_export.cc
  src/animate.cc
)
target_include_directories(mirrorcap_animation
  PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(mirrorcap_animation
  PUBLIC mirrorcap_trajectories mirrorcap_details mirrorcap_common Eigen3::Eigen opencv_core
  PRIVATE mirrorcap_calib tinyobjloader::tinyobjloader_double assimp::assimp TinyGLTF::TinyGLTF
          OpenGL::OpenGL OpenGL::EGL opencv_imgproc opencv_imgcodecs nlohmann_json::nlohmann_json)
# The shipped generic face (data/) is read from the source tree.
target_compile_definitions(mirrorcap_animation PRIVATE
  MIRRORCAP_ANIMATION_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data")

# Makes data/generic_face.obj and its marker map from the simulator's face (fixtures/).
add_executable(mirrorcap-generic-face tools/make_generic_face.cc)
target_link_libraries(mirrorcap-generic-face PRIVATE mirrorcap_animation mirrorcap_sim CLI11::CLI11
  nlohmann_json::nlohmann_json)
