# Reconstruction: 3D marker trajectories and their export (trajectories/), and expression
# details -- RBF warp, ratio images, normal maps, detail transfer (details/).
add_subdirectory(trajectories)
add_subdirectory(details)
