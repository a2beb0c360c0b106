#include "mesh_bvh.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace mirrorcap::internal {

using Eigen::Vector3d;

TriangleBvh::TriangleBvh(const std::vector<Vector3d>& positions,
                         const std::vector<std::array<int, 3>>& triangles)
    : p_(positions), t_(triangles) {
  order_.resize(t_.size());
  centroid_.resize(t_.size());
  for (size_t i = 0; i < t_.size(); ++i) {
    order_[i] = static_cast<int>(i);
    centroid_[i] = (p_[t_[i][0]] + p_[t_[i][1]] + p_[t_[i][2]]) / 3;
  }
  nodes_.reserve(2 * t_.size() / 2 + 1);
  if (!t_.empty()) Build(0, static_cast<int>(t_.size()));
}

int TriangleBvh::Build(int begin, int end) {
  Node n;
  n.lo = Vector3d::Constant(std::numeric_limits<double>::infinity());
  n.hi = -n.lo;
  for (int i = begin; i < end; ++i)
    for (int c = 0; c < 3; ++c) {
      n.lo = n.lo.cwiseMin(p_[t_[order_[i]][c]]);
      n.hi = n.hi.cwiseMax(p_[t_[order_[i]][c]]);
    }
  const int id = static_cast<int>(nodes_.size());
  nodes_.push_back(n);
  if (end - begin <= 4) {
    nodes_[id].begin = begin;
    nodes_[id].end = end;
    return id;
  }
  int axis;
  (n.hi - n.lo).maxCoeff(&axis);
  const int mid = (begin + end) / 2;
  std::nth_element(order_.begin() + begin, order_.begin() + mid, order_.begin() + end,
                   [&](int a, int b) { return centroid_[a][axis] < centroid_[b][axis]; });
  const int l = Build(begin, mid);
  const int r = Build(mid, end);
  nodes_[id].left = l;
  nodes_[id].right = r;
  return id;
}

std::vector<double> TriangleBvh::AllHits(const Vector3d& o, const Vector3d& d, double t_min,
                                         double t_max) const {
  std::vector<double> hits;
  if (nodes_.empty()) return hits;
  const Vector3d inv(1 / d.x(), 1 / d.y(), 1 / d.z());
  std::vector<int> stack{0};
  while (!stack.empty()) {
    const Node& n = nodes_[stack.back()];
    stack.pop_back();
    double t0 = t_min, t1 = t_max;
    bool miss = false;
    for (int a = 0; a < 3 && !miss; ++a) {
      double ta = (n.lo[a] - o[a]) * inv[a], tb = (n.hi[a] - o[a]) * inv[a];
      if (std::isnan(ta) || std::isnan(tb)) {  // parallel to the slab, origin on its plane
        if (o[a] < n.lo[a] || o[a] > n.hi[a]) miss = true;
        continue;
      }
      if (ta > tb) std::swap(ta, tb);
      t0 = std::max(t0, ta);
      t1 = std::min(t1, tb);
      miss = t0 > t1;
    }
    if (miss) continue;
    if (n.left >= 0) {
      stack.push_back(n.left);
      stack.push_back(n.right);
      continue;
    }
    for (int i = n.begin; i < n.end; ++i) {
      const auto& tri = t_[order_[i]];
      const Vector3d& A = p_[tri[0]];
      const Vector3d e1 = p_[tri[1]] - A, e2 = p_[tri[2]] - A;
      const Vector3d q = d.cross(e2);
      const double det = e1.dot(q);
      if (std::abs(det) < 1e-14) continue;
      const Vector3d s = o - A;
      const double u = s.dot(q) / det;
      if (u < 0 || u > 1) continue;
      const Vector3d r = s.cross(e1);
      const double v = d.dot(r) / det;
      if (v < 0 || u + v > 1) continue;
      const double t = e2.dot(r) / det;
      if (t >= t_min && t <= t_max) hits.push_back(t);
    }
  }
  // A ray through a shared edge or vertex crosses two triangles at one point: count it once.
  std::sort(hits.begin(), hits.end());
  std::vector<double> unique;
  for (double t : hits)
    if (unique.empty() || t - unique.back() > 1e-9 * (1 + std::abs(t))) unique.push_back(t);
  return unique;
}

namespace {

// Closest point on triangle abc to p (Ericson, Real-Time Collision Detection, 5.1.5).
Vector3d ClosestOnTriangle(const Vector3d& p, const Vector3d& a, const Vector3d& b, const Vector3d& c) {
  const Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + d1 / (d1 - d3) * ab;
  const Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + d2 / (d2 - d6) * ac;
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0)
    return b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b);
  const double denom = 1 / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

double BoxDistance2(const Vector3d& p, const Vector3d& lo, const Vector3d& hi) {
  return (lo - p).cwiseMax(p - hi).cwiseMax(0.0).squaredNorm();
}

}  // namespace

double TriangleBvh::Distance(const Vector3d& p) const {
  double best = std::numeric_limits<double>::infinity();
  if (nodes_.empty()) return best;
  std::vector<int> stack{0};
  while (!stack.empty()) {
    const Node& n = nodes_[stack.back()];
    stack.pop_back();
    if (BoxDistance2(p, n.lo, n.hi) >= best) continue;
    if (n.left >= 0) {
      const double dl = BoxDistance2(p, nodes_[n.left].lo, nodes_[n.left].hi);
      const double dr = BoxDistance2(p, nodes_[n.right].lo, nodes_[n.right].hi);
      // Nearer child last, so it is visited first.
      if (dl < dr) {
        stack.push_back(n.right);
        stack.push_back(n.left);
      } else {
        stack.push_back(n.left);
        stack.push_back(n.right);
      }
      continue;
    }
    for (int i = n.begin; i < n.end; ++i) {
      const auto& tri = t_[order_[i]];
      best = std::min(best, (ClosestOnTriangle(p, p_[tri[0]], p_[tri[1]], p_[tri[2]]) - p).squaredNorm());
    }
  }
  return std::sqrt(best);
}

}  // namespace mirrorcap::internal
