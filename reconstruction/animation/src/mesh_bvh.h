#pragma once
// A bounding-volume hierarchy over a mesh's triangles: all hits along a ray, closest surface
// point. Internal to mirrorcap_animation.

#include <array>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace mirrorcap::internal {

class TriangleBvh {
 public:
  TriangleBvh(const std::vector<Eigen::Vector3d>& positions,
              const std::vector<std::array<int, 3>>& triangles);
  // Parameters t in [t_min, t_max] of every triangle the ray o + t d crosses.
  std::vector<double> AllHits(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_min,
                              double t_max) const;
  // Distance from p to the closest point of the surface.
  double Distance(const Eigen::Vector3d& p) const;

 private:
  struct Node {
    Eigen::Vector3d lo, hi;
    int left = -1, right = -1;  // children, or -1 for a leaf
    int begin = 0, end = 0;     // leaf: range in order_
  };
  int Build(int begin, int end);
  const std::vector<Eigen::Vector3d>& p_;
  const std::vector<std::array<int, 3>>& t_;
  std::vector<int> order_;
  std::vector<Eigen::Vector3d> centroid_;
  std::vector<Node> nodes_;
};

}  // namespace mirrorcap::internal
