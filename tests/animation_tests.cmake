# The animated 3D face (docs/animation.md): meshes, marker maps, RBF deformation,
# personalisation, retargeting, headless rendering, glTF export, `mirrorcap animate`.
if(TARGET mirrorcap_animation)
  mirrorcap_add_test(animation_test
    SOURCES animation_test.cc
    LIBS mirrorcap_animation mirrorcap_sim mirrorcap_trajectories mirrorcap_details mirrorcap_calib
         mirrorcap_common opencv_core opencv_imgproc opencv_imgcodecs nlohmann_json::nlohmann_json
         Eigen3::Eigen)
  add_dependencies(animation_test mirrorcap)
endif()
