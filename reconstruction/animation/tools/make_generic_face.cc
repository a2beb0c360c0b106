// mirrorcap-generic-face: writes the generic face mesh (OBJ with UVs) and its marker map from
// the simulator's face (fixtures/, docs/animation.md) and the marker layout of a simulated
// take's truth (its frame 0, where the head pose is the identity). Deterministic: the committed
// reconstruction/animation/data/ files are this program's output with its defaults and
// --truth fixtures/data/face/face_truth.json.

#include <cmath>
#include <cstdio>
#include <string>

#include <CLI/CLI.hpp>
#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "mirrorcap/animation/deform.h"
#include "mirrorcap/animation/mesh.h"
#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/sim/simulator.h"

using Eigen::Vector2d;
using Eigen::Vector3d;

int main(int argc, char** argv) {
  CLI::App app("Generic face mesh and marker map from the simulator's face");
  std::string mesh_path = "generic_face.obj", map_path = "generic_face_markers.json";
  double step = 2.5, lon = 90, top = -70, bottom = 75;
  std::string truth_path;
  app.add_option("--mesh", mesh_path, "Output OBJ")->capture_default_str();
  app.add_option("--map", map_path, "Output marker map JSON")->capture_default_str();
  app.add_option("--step", step, "Grid step, degrees of longitude and latitude")->capture_default_str();
  app.add_option("--lon", lon, "Longitude range +-, degrees (0 = the face's front)")->capture_default_str();
  app.add_option("--top", top, "Top latitude, degrees (negative = up)")->capture_default_str();
  app.add_option("--bottom", bottom, "Bottom latitude, degrees")->capture_default_str();
  app.add_option("--truth", truth_path, "face_truth.json of a simulated take (its markers make the map)")->required();
  CLI11_PARSE(app, argc, argv);
  try {
    const int nl = static_cast<int>(std::lround(2 * lon / step)), nb = static_cast<int>(std::lround((bottom - top) / step));
    mirrorcap::Require(nl >= 2 && nb >= 2, "generic face", "the grid needs 2 or more cells each way");
    mirrorcap::Mesh mesh;
    const double d2r = M_PI / 180;
    for (int j = 0; j <= nb; ++j)
      for (int i = 0; i <= nl; ++i) {
        const double lambda = (-lon + i * step) * d2r, beta = (top + j * step) * d2r;
        mesh.positions.push_back(mirrorcap::sim::FaceNeutralPoint(lambda, beta));
        mesh.uvs.emplace_back(double(i) / nl, 1.0 - double(j) / nb);
        mesh.source_index.push_back(static_cast<int>(mesh.source_index.size()));
      }
    mesh.source_vertex_count = mesh.vertex_count();
    auto vid = [&](int i, int j) { return j * (nl + 1) + i; };
    // Counter-clockwise seen from outside (the camera side at the front).
    for (int j = 0; j < nb; ++j)
      for (int i = 0; i < nl; ++i) {
        mesh.triangles.push_back({vid(i, j), vid(i + 1, j + 1), vid(i + 1, j)});
        mesh.triangles.push_back({vid(i, j), vid(i, j + 1), vid(i + 1, j + 1)});
      }
    // Marker centres in head coordinates: X_head = R^T (X_cam - t) at frame 0.
    const nlohmann::json truth = mirrorcap::ReadJsonFile(truth_path);
    const auto& f0 = truth.at("frames").at(0);
    Eigen::Matrix3d R;
    Vector3d t;
    for (int r = 0; r < 3; ++r) {
      t[r] = f0.at("t_head_to_cam_mm").at(r).get<double>();
      for (int c = 0; c < 3; ++c) R(r, c) = f0.at("R_head_to_cam").at(r).at(c).get<double>();
    }
    std::vector<Vector3d> pts;
    std::vector<std::string> labels;
    for (const auto& mk : f0.at("markers")) {
      const auto& c = mk.at("center_mm");
      pts.push_back(R.transpose() * (Vector3d(c[0].get<double>(), c[1].get<double>(), c[2].get<double>()) - t));
      labels.push_back(mk.at("label").get<std::string>());
    }
    mirrorcap::MarkerMap map;
    double worst = 0;
    for (size_t k = 0; k < pts.size(); ++k) {
      int best = 0;
      for (int v = 1; v < mesh.vertex_count(); ++v)
        if ((mesh.positions[v] - pts[k]).squaredNorm() < (mesh.positions[best] - pts[k]).squaredNorm()) best = v;
      const std::string& label = labels[k];
      for (const auto& [other, v] : map)
        mirrorcap::Require(v != best, "generic face", label + " and " + other + " share a vertex");
      map[label] = best;
      worst = std::max(worst, (mesh.positions[best] - pts[k]).norm());
    }
    char comment[512];
    std::snprintf(comment, sizeof comment,
                  "MirrorCap generic face (mirrorcap-generic-face --step %g --lon %g --top %g --bottom %g)\n"
                  "The simulator's neutral face (fixtures/src/face_take.cc), head coordinates in mm:\n"
                  "x right, y down, z away from the camera. u = longitude, v = latitude (v up).",
                  step, lon, top, bottom);
    mirrorcap::SaveMeshObj(mesh_path, mesh, comment);
    mirrorcap::SaveMarkerMap(map_path, map);
    std::printf("%s: %d vertices, %zu triangles; %s: %zu markers of %s, farthest marker %.2f mm from its vertex\n",
                mesh_path.c_str(), mesh.vertex_count(), mesh.triangles.size(), map_path.c_str(), map.size(),
                truth_path.c_str(), worst);
  } catch (const mirrorcap::InputError& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 2;
  }
  return 0;
}
