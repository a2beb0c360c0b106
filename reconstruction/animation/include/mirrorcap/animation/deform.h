#pragma once
// Deforming the face mesh (the paper's section 5.1 and 5.2.1, docs/animation.md): marker maps,
// similarity fits, the 3D RBF deformation, personalisation onto a scan, retargeting.
// Thread-safety: value types, reentrant functions.

#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "mirrorcap/animation/mesh.h"
#include "mirrorcap/trajectories/trajectories.h"

namespace mirrorcap {

// x -> s R x + t.
struct Similarity {
  double s = 1;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  Eigen::Vector3d operator()(const Eigen::Vector3d& x) const { return s * (R * x) + t; }
};

// Least-squares similarity (Umeyama) taking `from` onto `to` (3+ points, not collinear);
// InputError (naming `context`) otherwise. rms_out: RMS residual after the fit.
Similarity FitSimilarity(const std::vector<Eigen::Vector3d>& from,
                         const std::vector<Eigen::Vector3d>& to, const std::string& context,
                         double* rms_out = nullptr);

// --- Marker map: marker label -> model vertex (a file vertex index, 0-based) ------------------

using MarkerMap = std::map<std::string, int>;

// {"M07": 1234, ...}. InputError naming the file and the label: not an object, a value that is
// not a non-negative integer, a vertex the model lacks, two labels on one vertex.
MarkerMap LoadMarkerMap(const std::filesystem::path& path, const Mesh& model);
void SaveMarkerMap(const std::filesystem::path& path, const MarkerMap& map);

struct AutoMapResult {
  MarkerMap map;
  Similarity performer_to_model;        // the fit that placed the markers on the model
  std::map<std::string, double> residual;  // |fit(marker) - its vertex|, model units
  double rms = 0;                       // RMS of the residuals
};

// Finds a marker map without one: the neutral 3D markers (performer's units, e.g. camera mm)
// are aligned to the model's surface by a similarity fit (point-to-plane ICP against the
// model's vertices, started from the 24 axis-aligned orientations at the scale's guessed power
// of ten; scored by the plane distance and by markers landing on surface that faces away from
// the camera, the best kept), then each marker takes its nearest free vertex. InputError if
// fewer than 4 markers.
AutoMapResult AutoMarkerMap(const std::vector<std::string>& labels,
                            const std::vector<Eigen::Vector3d>& neutral_markers,
                            const Mesh& model);

// --- 3D RBF deformation: f(p) = sum_i c_i phi(|p - p_i|) + A p + b ---------------------------
// phi(r) = exp(-r / k) (the paper's kernel, in 3D); sum c_i = 0 and sum c_i p_i^T = 0, so the
// affine part carries what the centres move in common. Interpolates the centres exactly.

struct RbfDeformation3D {
  std::vector<Eigen::Vector3d> centres;
  Eigen::MatrixXd coefficients;  // (n + 4) x 3: c_1..c_n, then A^T rows (3), then b
  double k = 0;
  Eigen::Vector3d Displacement(const Eigen::Vector3d& p) const;
};

// k <= 0: twice the median nearest-neighbour distance of the centres. InputError naming
// `context` for fewer than 4 centres, coincident ones, or all in a plane.
RbfDeformation3D FitRbfDeformation(const std::vector<Eigen::Vector3d>& centres,
                                   const std::vector<Eigen::Vector3d>& displacements, double k,
                                   const std::string& context);
double AutoRbfScale(const std::vector<Eigen::Vector3d>& centres);

// --- Personalisation (5.1): generic model -> scanned face -------------------------------------

struct PersonalizeOptions {
  double k = 0;                  // RBF kernel scale, model units (<= 0: automatic)
  double max_projection = 15;    // ray hits farther than this from the RBF vertex are ignored
};

struct PersonalizeReport {
  int features = 0;
  int vertices = 0;
  int projected = 0;             // vertices moved by the cylindrical projection
  int multi_hit = 0;             // of those, rays that hit the scan more than once (averaged)
  // Distance from the vertices to the scan's surface (model units): median / p90 / max.
  double similarity_median = 0, rbf_median = 0, rbf_p90 = 0;
  double final_median = 0, final_p90 = 0, final_max = 0;
};

// A feature: a model vertex and the scan point it corresponds to.
struct ScanFeature {
  std::string name;
  int vertex = -1;
  Eigen::Vector3d scan = Eigen::Vector3d::Zero();
};

// {"<name>": {"vertex": 1234, "scan": [x, y, z]}, ...}; InputError naming file and field.
std::vector<ScanFeature> LoadScanFeatures(const std::filesystem::path& path, const Mesh& model);

// RBF deformation of every vertex by the features' difference vectors, then cylindrical
// projection onto the scan: the vertical axis is the model's y axis through the deformed
// model's centroid; a ray from that axis, perpendicular to it, through each vertex; the hits
// within max_projection of the vertex are averaged. The scan needs no UVs.
Mesh Personalize(const Mesh& generic, const Mesh& scan, const std::vector<ScanFeature>& features,
                 const PersonalizeOptions& options, PersonalizeReport* report = nullptr);

// Distances from each point to the mesh's surface (closest point on its triangles).
std::vector<double> DistancesToSurface(const Mesh& surface,
                                       const std::vector<Eigen::Vector3d>& points);

// --- Retargeting (5.2.1) ----------------------------------------------------------------------

struct RetargetOptions {
  int neutral_frame = 0;
  double k = 0;                  // RBF kernel scale, model units (<= 0: automatic)
};

struct RetargetResult {
  std::vector<std::string> mapped;          // labels used (in the map and valid at neutral)
  std::vector<int> mapped_vertex;           // their vertices
  Similarity performer_to_model;            // neutral markers -> mapped vertices
  double fit_rms = 0;                       // of that fit, model units
  double k = 0;                             // kernel scale used
  // [frame] -> the model vertex that each mapped marker drives, i.e. its neutral vertex plus
  // s R (X(f) - X(neutral)); NaN where the marker is missing in that frame.
  std::vector<std::vector<Eigen::Vector3d>> targets;
  std::vector<std::vector<Eigen::Vector3d>> vertices;  // [frame][vertex] deformed positions
  std::vector<int> markers_used;            // [frame] markers in that frame's fit
  std::vector<int> failed_frames;           // fewer than 4 usable markers: left neutral
};

// Throws InputError: neutral frame out of range, fewer than 4 mapped markers valid at the
// neutral frame, a label of the map not in the trajectories is ignored (reported by the
// caller through `mapped`).
RetargetResult Retarget(const Mesh& model, const MarkerMap& map, const Trajectories& trajectories,
                        const RetargetOptions& options);

}  // namespace mirrorcap
