# Reconstruction: 3D marker trajectories and their export (trajectories/), and expression
# details -- RBF warp, ratio images, normal maps, detail transfer (details/), and the animated
# 3D face (animation/).
add_subdirectory(trajectories)
add_subdirectory(details)
add_subdirectory(animation)
