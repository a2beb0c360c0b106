// Similarity fits, marker maps, the 3D RBF deformation, personalisation and retargeting.

#include "mirrorcap/animation/deform.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <unordered_map>

#include <Eigen/Dense>
#include <nlohmann/json.hpp>

#include "mesh_bvh.h"
#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/common/errors.h"

namespace mirrorcap {

namespace fs = std::filesystem;
using Eigen::Matrix3d;
using Eigen::MatrixXd;
using Eigen::Vector3d;

namespace {

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  const size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + m, v.end());
  return v[m];
}

double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  const size_t m = std::min(v.size() - 1, static_cast<size_t>(q * (v.size() - 1) + 0.5));
  std::nth_element(v.begin(), v.begin() + m, v.end());
  return v[m];
}

Similarity Umeyama(const std::vector<Vector3d>& from, const std::vector<Vector3d>& to, bool with_scale,
                   double fixed_scale) {
  const size_t n = from.size();
  Vector3d mf = Vector3d::Zero(), mt = Vector3d::Zero();
  for (size_t i = 0; i < n; ++i) {
    mf += from[i];
    mt += to[i];
  }
  mf /= n;
  mt /= n;
  Matrix3d cov = Matrix3d::Zero();
  double var = 0;
  for (size_t i = 0; i < n; ++i) {
    cov += (to[i] - mt) * (from[i] - mf).transpose();
    var += (from[i] - mf).squaredNorm();
  }
  cov /= n;
  var /= n;
  Eigen::JacobiSVD<Matrix3d> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Matrix3d S = Matrix3d::Identity();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0) S(2, 2) = -1;
  Similarity sim;
  sim.R = svd.matrixU() * S * svd.matrixV().transpose();
  sim.s = with_scale ? (svd.singularValues().asDiagonal() * S).trace() / var : fixed_scale;
  sim.t = mt - sim.s * sim.R * mf;
  return sim;
}

}  // namespace

Similarity FitSimilarity(const std::vector<Vector3d>& from, const std::vector<Vector3d>& to,
                         const std::string& context, double* rms_out) {
  Require(from.size() == to.size() && from.size() >= 3, context,
          "a similarity fit needs 3 or more corresponding points");
  Vector3d mf = Vector3d::Zero();
  for (const Vector3d& p : from) mf += p;
  mf /= from.size();
  Matrix3d scatter = Matrix3d::Zero();
  for (const Vector3d& p : from) scatter += (p - mf) * (p - mf).transpose();
  Eigen::SelfAdjointEigenSolver<Matrix3d> es(scatter);
  Require(es.eigenvalues()(1) > 1e-12 * std::max(1.0, es.eigenvalues()(2)), context,
          "the points for the similarity fit are collinear");
  const Similarity sim = Umeyama(from, to, true, 1);
  if (rms_out) {
    double ss = 0;
    for (size_t i = 0; i < from.size(); ++i) ss += (sim(from[i]) - to[i]).squaredNorm();
    *rms_out = std::sqrt(ss / from.size());
  }
  return sim;
}

// --- Marker maps ---------------------------------------------------------------------------

MarkerMap LoadMarkerMap(const fs::path& path, const Mesh& model) {
  const nlohmann::json j = ReadJsonFile(path);
  const std::string ctx = path.string();
  Require(j.is_object(), ctx, "expected an object {\"<marker>\": <vertex index>, ...}");
  MarkerMap map;
  std::map<int, std::string> used;
  for (const auto& [label, value] : j.items()) {
    Require(value.is_number_integer() && value.get<long long>() >= 0, ctx,
            label + ": expected a vertex index (a non-negative integer)");
    const long long v = value.get<long long>();
    Require(v < model.source_vertex_count, ctx,
            label + ": names vertex " + std::to_string(v) + ", the model has " +
                std::to_string(model.source_vertex_count) + " vertices");
    const auto [it, fresh] = used.emplace(static_cast<int>(v), label);
    Require(fresh, ctx, label + ": vertex " + std::to_string(v) + " is already " + it->second + "'s");
    map[label] = static_cast<int>(v);
  }
  Require(!map.empty(), ctx, "the marker map is empty");
  return map;
}

void SaveMarkerMap(const fs::path& path, const MarkerMap& map) {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& [label, v] : map) j[label] = v;
  WriteJsonAtomic(path, j);
}

namespace {

// Brute-force nearest point (index) of q among pts.
int Nearest(const std::vector<Vector3d>& pts, const Vector3d& q, double* d2_out = nullptr) {
  int best = -1;
  double bd = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < pts.size(); ++i) {
    const double d = (pts[i] - q).squaredNorm();
    if (d < bd) {
      bd = d;
      best = static_cast<int>(i);
    }
  }
  if (d2_out) *d2_out = bd;
  return best;
}

// Indices of at most about `target` of the points, one per voxel.
std::vector<int> Subsample(const std::vector<Vector3d>& pts, size_t target) {
  std::vector<int> all(pts.size());
  for (size_t i = 0; i < pts.size(); ++i) all[i] = static_cast<int>(i);
  if (pts.size() <= target) return all;
  Vector3d lo = pts[0], hi = pts[0];
  for (const Vector3d& p : pts) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const Vector3d ext = (hi - lo).cwiseMax(1e-12);
  double cell = std::cbrt(ext.prod() / target);
  for (int iter = 0; iter < 20; ++iter) {
    std::set<std::array<long long, 3>> seen;
    std::vector<int> out;
    for (size_t i = 0; i < pts.size(); ++i) {
      const Vector3d& p = pts[i];
      const std::array<long long, 3> key{static_cast<long long>((p.x() - lo.x()) / cell),
                                         static_cast<long long>((p.y() - lo.y()) / cell),
                                         static_cast<long long>((p.z() - lo.z()) / cell)};
      if (seen.insert(key).second) out.push_back(static_cast<int>(i));
    }
    if (out.size() <= target * 1.3) return out;
    cell *= 1.25;
  }
  return all;
}

}  // namespace

AutoMapResult AutoMarkerMap(const std::vector<std::string>& labels,
                            const std::vector<Vector3d>& markers, const Mesh& model) {
  Require(labels.size() == markers.size() && markers.size() >= 4, "marker map",
          "finding a marker map needs 4 or more markers valid in the neutral frame");
  std::vector<Vector3d> verts(model.positions.begin(), model.positions.begin() + model.source_vertex_count);
  const std::vector<Vector3d> all_normals = VertexNormals(model, model.positions);
  const std::vector<int> cloud = Subsample(verts, 4000);
  std::vector<Vector3d> cloud_p, cloud_n;
  for (int i : cloud) {
    cloud_p.push_back(verts[i]);
    cloud_n.push_back(all_normals[i]);
  }
  Vector3d mlo = markers[0], mhi = markers[0], vlo = verts[0], vhi = verts[0];
  for (const Vector3d& p : markers) {
    mlo = mlo.cwiseMin(p);
    mhi = mhi.cwiseMax(p);
  }
  for (const Vector3d& p : verts) {
    vlo = vlo.cwiseMin(p);
    vhi = vhi.cwiseMax(p);
  }
  // Units: a face mesh spans about 1.5 times the markers' spread; guess the power of ten.
  const double ratio = (vhi - vlo).norm() / std::max(1e-12, (mhi - mlo).norm());
  const double s0 = std::pow(10.0, std::round(std::log10(ratio / 1.5)));
  Vector3d mc = Vector3d::Zero(), vc = Vector3d::Zero();
  for (const Vector3d& p : markers) mc += p;
  mc /= markers.size();
  for (const Vector3d& p : verts) vc += p;
  vc /= verts.size();

  // The 24 rotations taking the axes onto signed axes.
  std::vector<Matrix3d> rotations;
  const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  for (const auto& pm : perms)
    for (int signs = 0; signs < 8; ++signs) {
      Matrix3d R = Matrix3d::Zero();
      for (int r = 0; r < 3; ++r) R(r, pm[r]) = (signs >> r & 1) ? -1 : 1;
      if (R.determinant() > 0) rotations.push_back(R);
    }

  // ICP, point to plane (each marker onto the tangent plane of its nearest vertex), scored by
  // the plane distance and by the markers that land on surface facing away from the camera
  // (the camera saw them: their skin faces -z of the camera).
  Similarity best;
  double best_score = std::numeric_limits<double>::infinity();
  std::vector<Vector3d> matched(markers.size());
  for (const Matrix3d& R0 : rotations) {
    const Vector3d toward = -(R0 * Vector3d::UnitZ());
    double front = 0;
    for (const Vector3d& p : verts) front = std::max(front, (p - vc).dot(toward));
    Similarity sim;
    sim.s = s0;
    sim.R = R0;
    sim.t = vc + 0.7 * front * toward - s0 * (R0 * mc);
    double score = 0;
    for (int iter = 0; iter < 50; ++iter) {
      double ss = 0;
      int away = 0;
      const Vector3d forward = sim.R * Vector3d::UnitZ();
      for (size_t i = 0; i < markers.size(); ++i) {
        const Vector3d q = sim(markers[i]);
        const int j = Nearest(cloud_p, q);
        const double d = (q - cloud_p[j]).dot(cloud_n[j]);
        matched[i] = q - d * cloud_n[j];
        // Far from the vertex along the surface: the plane is a poor stand-in; pull to it.
        if ((matched[i] - cloud_p[j]).norm() > 2 * (q - cloud_p[j]).norm()) matched[i] = cloud_p[j];
        ss += d * d;
        away += cloud_n[j].dot(forward) > 0;
      }
      score = std::sqrt(ss / markers.size()) * (1 + 20.0 * away / markers.size());
      // Rigid at the guessed scale first, then the scale free.
      sim = Umeyama(markers, matched, iter >= 25, s0);
    }
    if (score < best_score) {
      best_score = score;
      best = sim;
    }
  }

  // Nearest free vertex per marker, the closest markers first.
  AutoMapResult out;
  out.performer_to_model = best;
  std::vector<std::pair<double, size_t>> order;
  for (size_t i = 0; i < markers.size(); ++i) {
    double d2;
    Nearest(verts, best(markers[i]), &d2);
    order.push_back({d2, i});
  }
  std::sort(order.begin(), order.end());
  std::set<int> taken;
  double ss = 0;
  for (const auto& [d2_unused, i] : order) {
    const Vector3d q = best(markers[i]);
    int v = -1;
    double bd = std::numeric_limits<double>::infinity();
    for (size_t j = 0; j < verts.size(); ++j) {
      const double d = (verts[j] - q).squaredNorm();
      if (d < bd && !taken.count(static_cast<int>(j))) {
        bd = d;
        v = static_cast<int>(j);
      }
    }
    taken.insert(v);
    out.map[labels[i]] = v;
    out.residual[labels[i]] = std::sqrt(bd);
    ss += bd;
  }
  out.rms = std::sqrt(ss / markers.size());
  return out;
}

// --- 3D RBF ------------------------------------------------------------------------------

double AutoRbfScale(const std::vector<Vector3d>& centres) {
  std::vector<double> nn;
  for (size_t i = 0; i < centres.size(); ++i) {
    double best = std::numeric_limits<double>::infinity();
    for (size_t j = 0; j < centres.size(); ++j)
      if (j != i) best = std::min(best, (centres[i] - centres[j]).norm());
    if (std::isfinite(best)) nn.push_back(best);
  }
  const double m = Median(nn);
  return m > 0 ? 2 * m : 1.0;
}

namespace {

// The (n+4) x (n+4) RBF system's inverse restricted to its first n columns (the coefficients
// are a linear map of the n displacements). InputError naming `context` if it cannot be fit.
MatrixXd RbfSolveOperator(const std::vector<Vector3d>& c, double k, const std::string& context) {
  const int n = static_cast<int>(c.size());
  Require(n >= 4, context, "the RBF deformation needs 4 or more points, got " + std::to_string(n));
  Vector3d mean = Vector3d::Zero();
  for (const Vector3d& p : c) mean += p;
  mean /= n;
  Matrix3d scatter = Matrix3d::Zero();
  double extent = 0;
  for (const Vector3d& p : c) {
    scatter += (p - mean) * (p - mean).transpose();
    extent = std::max(extent, (p - mean).norm());
  }
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j)
      Require((c[i] - c[j]).norm() > 1e-9 * std::max(1.0, extent), context,
              "points " + std::to_string(i) + " and " + std::to_string(j) + " coincide");
  Eigen::SelfAdjointEigenSolver<Matrix3d> es(scatter / n);
  Require(es.eigenvalues()(0) > 1e-10 * std::max(1e-300, es.eigenvalues()(2)), context,
          "the points lie in a plane (the affine part needs them spread in 3D)");
  MatrixXd A = MatrixXd::Zero(n + 4, n + 4);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) A(i, j) = std::exp(-(c[i] - c[j]).norm() / k);
    for (int a = 0; a < 3; ++a) A(i, n + a) = A(n + a, i) = c[i][a];
    A(i, n + 3) = A(n + 3, i) = 1;
  }
  MatrixXd rhs = MatrixXd::Zero(n + 4, n);
  rhs.topRows(n).setIdentity();
  const Eigen::FullPivLU<MatrixXd> lu(A);
  Require(lu.isInvertible(), context, "the RBF system is singular");
  return lu.solve(rhs);
}

Eigen::RowVectorXd KernelRow(const std::vector<Vector3d>& c, double k, const Vector3d& p) {
  const int n = static_cast<int>(c.size());
  Eigen::RowVectorXd row(n + 4);
  for (int i = 0; i < n; ++i) row(i) = std::exp(-(p - c[i]).norm() / k);
  row(n) = p.x();
  row(n + 1) = p.y();
  row(n + 2) = p.z();
  row(n + 3) = 1;
  return row;
}

}  // namespace

Vector3d RbfDeformation3D::Displacement(const Vector3d& p) const {
  return (KernelRow(centres, k, p) * coefficients).transpose();
}

RbfDeformation3D FitRbfDeformation(const std::vector<Vector3d>& centres,
                                   const std::vector<Vector3d>& displacements, double k,
                                   const std::string& context) {
  Require(centres.size() == displacements.size(), context, "centres and displacements differ in count");
  RbfDeformation3D f;
  f.centres = centres;
  f.k = k > 0 ? k : AutoRbfScale(centres);
  const MatrixXd op = RbfSolveOperator(centres, f.k, context);
  MatrixXd d(centres.size(), 3);
  for (size_t i = 0; i < centres.size(); ++i) d.row(i) = displacements[i].transpose();
  f.coefficients = op * d;
  return f;
}

// --- Surface distances and personalisation ------------------------------------------------

std::vector<double> DistancesToSurface(const Mesh& surface, const std::vector<Vector3d>& points) {
  const internal::TriangleBvh bvh(surface.positions, surface.triangles);
  std::vector<double> d(points.size());
  for (size_t i = 0; i < points.size(); ++i) d[i] = bvh.Distance(points[i]);
  return d;
}

std::vector<ScanFeature> LoadScanFeatures(const fs::path& path, const Mesh& model) {
  const nlohmann::json j = ReadJsonFile(path);
  const std::string ctx = path.string();
  Require(j.is_object(), ctx, "expected {\"<name>\": {\"vertex\": <index>, \"scan\": [x, y, z]}, ...}");
  std::vector<ScanFeature> out;
  for (const auto& [name, f] : j.items()) {
    Require(f.is_object() && f.contains("vertex") && f.contains("scan"), ctx,
            name + ": expected {\"vertex\": <index>, \"scan\": [x, y, z]}");
    const auto& v = f["vertex"];
    Require(v.is_number_integer() && v.get<long long>() >= 0 &&
                v.get<long long>() < model.source_vertex_count,
            ctx, name + ".vertex: expected a vertex index below " + std::to_string(model.source_vertex_count));
    const auto& s = f["scan"];
    Require(s.is_array() && s.size() == 3 && s[0].is_number() && s[1].is_number() && s[2].is_number(),
            ctx, name + ".scan: expected [x, y, z]");
    out.push_back({name, v.get<int>(), Vector3d(s[0].get<double>(), s[1].get<double>(), s[2].get<double>())});
  }
  return out;
}

Mesh Personalize(const Mesh& generic, const Mesh& scan, const std::vector<ScanFeature>& features,
                 const PersonalizeOptions& options, PersonalizeReport* report) {
  const std::string ctx = "personalisation";
  Require(features.size() >= 4, ctx, "needs 4 or more scan features, got " + std::to_string(features.size()));
  std::vector<Vector3d> from, to, disp;
  for (const ScanFeature& f : features) {
    from.push_back(generic.positions[f.vertex]);
    to.push_back(f.scan);
    disp.push_back(f.scan - generic.positions[f.vertex]);
  }
  const internal::TriangleBvh bvh(scan.positions, scan.triangles);
  PersonalizeReport r;
  r.features = static_cast<int>(features.size());
  r.vertices = generic.vertex_count();
  auto distances = [&](const std::vector<Vector3d>& pts) {
    std::vector<double> d(pts.size());
    for (size_t i = 0; i < pts.size(); ++i) d[i] = bvh.Distance(pts[i]);
    return d;
  };
  {
    const Similarity sim = FitSimilarity(from, to, ctx);
    std::vector<Vector3d> p(generic.positions.size());
    for (size_t i = 0; i < p.size(); ++i) p[i] = sim(generic.positions[i]);
    r.similarity_median = Median(distances(p));
  }
  const RbfDeformation3D rbf = FitRbfDeformation(from, disp, options.k, ctx);
  Mesh out = generic;
  for (Vector3d& p : out.positions) p += rbf.Displacement(p);
  {
    const auto d = distances(out.positions);
    r.rbf_median = Median(d);
    r.rbf_p90 = Quantile(d, 0.9);
  }
  // Cylindrical projection: the vertical (y) axis through the deformed model's centroid.
  Vector3d centroid = Vector3d::Zero();
  for (int v = 0; v < out.source_vertex_count; ++v) centroid += out.positions[v];
  centroid /= std::max(1, out.source_vertex_count);
  std::vector<Vector3d> projected(out.source_vertex_count);
  for (int v = 0; v < out.source_vertex_count; ++v) {
    const Vector3d p = out.positions[v];
    const Vector3d o(centroid.x(), p.y(), centroid.z());
    Vector3d d = p - o;
    projected[v] = p;
    if (d.norm() < 1e-12) continue;
    d.normalize();
    const double tp = (p - o).norm();
    const auto hits = bvh.AllHits(o, d, 0, std::numeric_limits<double>::infinity());
    Vector3d sum = Vector3d::Zero();
    int n = 0;
    for (double t : hits)
      if (std::abs(t - tp) <= options.max_projection) {
        sum += o + t * d;
        ++n;
      }
    if (n == 0) continue;
    projected[v] = sum / n;
    ++r.projected;
    if (n > 1) ++r.multi_hit;
  }
  for (int v = 0; v < out.vertex_count(); ++v) out.positions[v] = projected[out.source_index[v]];
  const auto d = distances(out.positions);
  r.final_median = Median(d);
  r.final_p90 = Quantile(d, 0.9);
  r.final_max = d.empty() ? 0 : *std::max_element(d.begin(), d.end());
  if (report) *report = r;
  return out;
}

// --- Retargeting ---------------------------------------------------------------------------

RetargetResult Retarget(const Mesh& model, const MarkerMap& map, const Trajectories& tr,
                        const RetargetOptions& options) {
  const std::string ctx = "retargeting";
  Require(tr.frame_count > 0, ctx, "the trajectories have no frames");
  Require(options.neutral_frame >= 0 && options.neutral_frame < tr.frame_count, ctx,
          "neutral frame " + std::to_string(options.neutral_frame) + " is outside the take (" +
              std::to_string(tr.frame_count) + " frames)");
  RetargetResult r;
  std::vector<int> marker_index;
  std::vector<Vector3d> neutral_markers, neutral_vertices;
  for (const auto& [label, v] : map) {
    const int m = tr.MarkerIndex(label);
    if (m < 0 || !tr.at(options.neutral_frame, m).valid()) continue;
    r.mapped.push_back(label);
    r.mapped_vertex.push_back(v);
    marker_index.push_back(m);
    neutral_markers.push_back(tr.at(options.neutral_frame, m).position_mm);
    neutral_vertices.push_back(model.positions[v]);
  }
  Require(r.mapped.size() >= 4, ctx,
          "only " + std::to_string(r.mapped.size()) +
              " markers of the map are in the trajectories and valid at the neutral frame (4 needed)");
  r.performer_to_model = FitSimilarity(neutral_markers, neutral_vertices, ctx, &r.fit_rms);
  r.k = options.k > 0 ? options.k : AutoRbfScale(neutral_vertices);
  const double s = r.performer_to_model.s;
  const Matrix3d R = r.performer_to_model.R;
  const int n = static_cast<int>(r.mapped.size());
  const int V = model.vertex_count();

  // Per set of markers present: the linear map from their displacements to every vertex's.
  std::unordered_map<std::string, MatrixXd> operators;
  r.targets.resize(tr.frame_count);
  r.vertices.resize(tr.frame_count);
  r.markers_used.assign(tr.frame_count, 0);
  for (int f = 0; f < tr.frame_count; ++f) {
    std::string key(n, '0');
    std::vector<int> used;
    r.targets[f].assign(n, Vector3d::Constant(std::numeric_limits<double>::quiet_NaN()));
    for (int i = 0; i < n; ++i) {
      const Point3D& p = tr.at(f, marker_index[i]);
      if (!p.valid()) continue;
      r.targets[f][i] = neutral_vertices[i] + s * (R * (p.position_mm - neutral_markers[i]));
      key[i] = '1';
      used.push_back(i);
    }
    r.markers_used[f] = static_cast<int>(used.size());
    r.vertices[f] = model.positions;
    auto it = operators.find(key);
    if (it == operators.end()) {
      std::vector<Vector3d> centres;
      for (int i : used) centres.push_back(neutral_vertices[i]);
      MatrixXd op;
      try {
        const MatrixXd solve = RbfSolveOperator(centres, r.k, ctx);
        op.resize(V, centres.size());
        for (int v = 0; v < V; ++v) op.row(v) = KernelRow(centres, r.k, model.positions[v]) * solve;
      } catch (const InputError&) {
        op.resize(0, 0);  // too few or degenerate markers in this frame
      }
      it = operators.emplace(key, std::move(op)).first;
    }
    const MatrixXd& op = it->second;
    if (op.size() == 0) {
      r.failed_frames.push_back(f);
      continue;
    }
    MatrixXd d(used.size(), 3);
    for (size_t j = 0; j < used.size(); ++j) d.row(j) = (r.targets[f][used[j]] - neutral_vertices[used[j]]).transpose();
    const MatrixXd D = op * d;
    for (int v = 0; v < V; ++v) r.vertices[f][v] += D.row(v).transpose();
  }
  return r;
}

}  // namespace mirrorcap
