// The animated 3D face (docs/animation.md): mesh I/O, the 3D RBF, marker maps, retargeting on
// the committed simulator take, personalisation onto a synthetic scan made by the simulator,
// headless renders (detail vs plain, region by region), the glTF file (Khronos validator
// through node) and `mirrorcap animate` with its error paths.

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "mirrorcap/animation/animate.h"
#include "mirrorcap/animation/deform.h"
#include "mirrorcap/animation/mesh.h"
#include "mirrorcap/animation/render.h"
#include "mirrorcap/calib/rig.h"
#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/details/normal_map.h"
#include "mirrorcap/sim/simulator.h"
#include "mirrorcap/trajectories/export.h"
#include "test_util.h"

namespace fs = std::filesystem;
using namespace mirrorcap;
using Eigen::Vector3d;

namespace {

const fs::path kFace = fs::path(MIRRORCAP_SOURCE_DIR) / "fixtures" / "data" / "face";

void WriteText(const fs::path& p, const std::string& s) {
  std::ofstream(p, std::ios::binary) << s;
}

// The committed take's truth as trajectories (camera frame, mm), optionally with holes.
Trajectories TruthTrajectories(const nlohmann::json& truth, bool with_holes) {
  Trajectories tr;
  for (const auto& l : truth["labels"]) tr.markers.push_back(l.get<std::string>());
  tr.views = {"front", "left", "right"};
  tr.frame_count = static_cast<int>(truth["frames"].size());
  tr.rate_hz = 30;
  tr.Resize();
  for (int f = 0; f < tr.frame_count; ++f)
    for (const auto& mk : truth["frames"][f]["markers"]) {
      const int m = mk["id"].get<int>();
      if (with_holes && ((tr.markers[m] == "M10" && f >= 3 && f <= 5) || (tr.markers[m] == "M20" && f == 7))) continue;
      Point3D& p = tr.at(f, m);
      const auto& c = mk["center_mm"];
      p.position_mm = Vector3d(c[0].get<double>(), c[1].get<double>(), c[2].get<double>());
      p.status = PointStatus::kMeasured;
      p.why_missing = MissingReason::kNone;
      p.rms_px = 0.1;
      p.views_used = p.views_observed = 3;
    }
  return tr;
}

struct Session {
  fs::path dir, normals;
  nlohmann::json truth;
  Trajectories trajectories;
};

// A session folder from the committed take: trajectories.csv (truth, with holes), rig.json,
// and normal maps of the truth ratios at frames 0, 6, 11 (the take's dense frames).
const Session* FixtureSession() {
  static const Session* s = [] {
    auto* out = new Session;
    if (!fs::exists(kFace / "face_truth.json")) return out;
    out->dir = test_util::ScratchDir("animation_session");
    out->truth = ReadJsonFile(kFace / "face_truth.json");
    out->trajectories = TruthTrajectories(out->truth, true);
    WriteTrajectoriesCsv(out->dir / "trajectories.csv", out->trajectories);
    fs::copy_file(kFace / "rig_truth.json", out->dir / "rig.json");
    // Frames, layout and front-view 2D tracks too, for the ratio job `animate` runs without
    // --normals (tracks2d.csv contract, docs/tracking.md).
    fs::copy_file(kFace / "layout.json", out->dir / "layout.json");
    fs::create_directories(out->dir / "frames");
    std::string csv = "frame,view,marker,u_px,v_px,status\n";
    for (size_t f = 0; f < out->truth["frames"].size(); ++f) {
      const auto& fr = out->truth["frames"][f];
      fs::copy_file(kFace / fr["image"].get<std::string>(), out->dir / "frames" / fr["image"].get<std::string>());
      std::map<std::string, std::string> rows;
      for (const auto& mk : fr["markers"]) {
        const auto& v = mk["views"]["front"];
        if (v["visibility"] != "visible") continue;
        char line[160];
        std::snprintf(line, sizeof line, "%zu,front,%s,%.4f,%.4f,tracked\n", f, mk["label"].get<std::string>().c_str(),
                      v["px"][0].get<double>(), v["px"][1].get<double>());
        rows[mk["label"].get<std::string>()] = line;
      }
      for (const auto& [label, line] : rows) csv += line;
    }
    WriteText(out->dir / "tracks2d.csv", csv);
    out->normals = out->dir / "ratio_out";
    fs::create_directories(out->normals / "normal");
    const cv::Mat mask = cv::imread((kFace / "face_mask.png").string(), cv::IMREAD_GRAYSCALE);
    for (int f : {0, 6, 11}) {
      char name[64];
      std::snprintf(name, sizeof name, "ratio_%04d.exr", f);
      cv::Mat ratio = cv::imread((kFace / name).string(), cv::IMREAD_UNCHANGED);
      cv::Mat luma;
      cv::extractChannel(ratio, luma, 0);
      luma.convertTo(luma, CV_32F);
      std::snprintf(name, sizeof name, "normal_%05d.png", f);
      cv::imwrite((out->normals / "normal" / name).string(), NormalMapImage(luma, mask, NormalMapOptions{}));
    }
    return out;
  }();
  return s;
}

#define NEED_FIXTURE(s) \
  if ((s)->dir.empty()) GTEST_SKIP() << "fixtures/data/face not present"

std::string Obj(bool uvs) {
  std::string s = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\n";
  if (uvs) s += "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvt 0.5 0.5\nvt 0.9 0.1\n";
  s += uvs ? "f 1/1 2/2 3/3\nf 1/1 3/3 4/4\nf 2/6 5/5 3/3\n" : "f 1 2 3\nf 1 3 4\nf 2 5 3\n";
  return s;
}

}  // namespace

// --- Meshes -------------------------------------------------------------------------------------

TEST(AnimationMesh, ObjKeepsVertexOrderAndSplitsUvSeams) {
  const fs::path dir = test_util::ScratchDir("animation_mesh");
  WriteText(dir / "m.obj", Obj(true));
  const Mesh m = LoadMesh(dir / "m.obj");
  EXPECT_EQ(m.source_vertex_count, 5);
  ASSERT_EQ(m.vertex_count(), 6);  // vertex 2 carries two UVs: one copy
  EXPECT_EQ(m.source_index[5], 1);
  EXPECT_EQ(m.positions[5], m.positions[1]);
  EXPECT_EQ(m.triangles.size(), 3u);
  EXPECT_NEAR(m.uvs[2].x(), 1, 1e-12);
  EXPECT_NEAR(m.uvs[5].x(), 0.9, 1e-12);
  // Round trip through SaveMeshObj.
  SaveMeshObj(dir / "again.obj", m);
  const Mesh again = LoadMesh(dir / "again.obj");
  ASSERT_EQ(again.vertex_count(), m.vertex_count());
  for (int v = 0; v < m.vertex_count(); ++v) {
    EXPECT_LT((again.positions[v] - m.positions[v]).norm(), 1e-6);
    EXPECT_LT((again.uvs[v] - m.uvs[v]).norm(), 1e-6);
  }
  // Normals are shared across the seam; tangents follow +u.
  const auto n = VertexNormals(m, m.positions);
  EXPECT_LT((n[1] - n[5]).norm(), 1e-12);
  EXPECT_NEAR(n[0].z(), 1, 1e-12);
  const auto t = VertexTangents(m, m.positions, n);
  EXPECT_NEAR(t[0].x(), 1, 1e-9);
  EXPECT_EQ(t[0].w(), 1);
}

TEST(AnimationMesh, PlyThroughAssimpWithUvs) {
  const fs::path dir = test_util::ScratchDir("animation_ply");
  WriteText(dir / "m.ply",
            "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
            "property float s\nproperty float t\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n"
            "0 0 0 0 0\n10 0 0 1 0\n10 10 0 1 1\n0 10 0 0 1\n3 0 1 2\n3 0 2 3\n");
  const Mesh m = LoadMesh(dir / "m.ply");
  EXPECT_EQ(m.triangles.size(), 2u);
  ASSERT_TRUE(m.has_uvs());
  // Each corner's position and UV agree with the file (Assimp may reorder vertices).
  for (const auto& tri : m.triangles)
    for (int c = 0; c < 3; ++c) EXPECT_LT((m.positions[tri[c]].head<2>() / 10 - m.uvs[tri[c]]).norm(), 1e-6);
  WriteText(dir / "nouv.ply",
            "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
            "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  EXPECT_THROW(LoadMesh(dir / "nouv.ply"), InputError);
  EXPECT_NO_THROW(LoadMesh(dir / "nouv.ply", false));
}

TEST(AnimationMesh, RefusesMeshesWithoutUvsNamingTheFile) {
  const fs::path dir = test_util::ScratchDir("animation_nouv");
  WriteText(dir / "m.obj", Obj(false));
  try {
    LoadMesh(dir / "m.obj");
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("m.obj"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("texture coordinates"), std::string::npos) << e.what();
  }
  EXPECT_THROW(LoadMesh(dir / "missing.obj"), InputError);
  EXPECT_THROW(LoadMesh(dir / "m.stl"), InputError);
}

TEST(AnimationMesh, GenericFaceShipsWithUvsAndTheSimulatorsMarkerLayout) {
  const Mesh m = LoadMesh(GenericFaceModelPath());
  EXPECT_GT(m.vertex_count(), 1000);
  EXPECT_TRUE(m.has_uvs());
  const MarkerMap map = LoadMarkerMap(GenericFaceMarkerMapPath(), m);
  EXPECT_EQ(map.size(), 60u);
  // Every mapped vertex is within 3.5 mm (about a grid cell) of the committed take's marker
  // (frame 0: head pose identity, head centre 600 mm ahead).
  if (fs::exists(kFace / "face_truth.json")) {
    const nlohmann::json truth = ReadJsonFile(kFace / "face_truth.json");
    for (const auto& mk : truth["frames"][0]["markers"]) {
      const std::string label = mk["label"].get<std::string>();
      const auto& c = mk["center_mm"];
      const Vector3d p(c[0].get<double>(), c[1].get<double>(), c[2].get<double>() - 600);
      ASSERT_TRUE(map.count(label)) << label;
      EXPECT_LT((m.positions[map.at(label)] - p).norm(), 3.5) << label;
    }
  }
  // Outward normals at the front (towards the camera: -z in head coordinates).
  const auto n = VertexNormals(m, m.positions);
  EXPECT_LT(n[map.at("M30")].z(), -0.3);
}

// --- The 3D RBF ---------------------------------------------------------------------------------

TEST(AnimationRbf, InterpolatesCentresAndReproducesAffineFields) {
  std::vector<Vector3d> c;
  for (int i = 0; i < 30; ++i) c.emplace_back(40 * std::sin(i * 1.3), 50 * std::cos(i * 0.7), 10 * std::sin(i * 2.1));
  Eigen::Matrix3d A;
  A << 0.1, 0.02, -0.03, 0.01, -0.05, 0.02, 0.0, 0.03, 0.08;
  const Vector3d b(1, -2, 3);
  std::vector<Vector3d> d;
  for (const auto& p : c) d.push_back(A * p + b);
  const RbfDeformation3D f = FitRbfDeformation(c, d, 0, "test");
  const Vector3d q(5, -7, 2);
  EXPECT_LT((f.Displacement(q) - (A * q + b)).norm(), 1e-8);  // the affine part carries it
  std::vector<Vector3d> d2 = d;
  d2[4] += Vector3d(3, 0, -1);
  const RbfDeformation3D g = FitRbfDeformation(c, d2, 20, "test");
  for (size_t i = 0; i < c.size(); ++i) EXPECT_LT((g.Displacement(c[i]) - d2[i]).norm(), 1e-9);
  std::vector<Vector3d> flat = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}, {2, 1, 0}};
  EXPECT_THROW(FitRbfDeformation(flat, std::vector<Vector3d>(5, Vector3d::Zero()), 1, "flat"), InputError);
}

// --- Marker maps ----------------------------------------------------------------------------------

TEST(AnimationMarkerMap, RefusesVerticesTheModelLacks) {
  const fs::path dir = test_util::ScratchDir("animation_map");
  const Mesh m = LoadMesh(GenericFaceModelPath());
  WriteText(dir / "map.json", "{\"M00\": 12, \"M01\": 999999}");
  try {
    LoadMarkerMap(dir / "map.json", m);
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("M01"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("999999"), std::string::npos) << e.what();
  }
  WriteText(dir / "dup.json", "{\"M00\": 12, \"M01\": 12}");
  EXPECT_THROW(LoadMarkerMap(dir / "dup.json", m), InputError);
  WriteText(dir / "neg.json", "{\"M00\": -1}");
  EXPECT_THROW(LoadMarkerMap(dir / "neg.json", m), InputError);
}

TEST(AnimationMarkerMap, FoundAutomaticallyOnTheFixture) {
  const Session* s = FixtureSession();
  NEED_FIXTURE(s);
  const Mesh m = LoadMesh(GenericFaceModelPath());
  const MarkerMap shipped = LoadMarkerMap(GenericFaceMarkerMapPath(), m);
  std::vector<std::string> labels;
  std::vector<Vector3d> pts;
  for (int k = 0; k < s->trajectories.marker_count(); ++k) {
    labels.push_back(s->trajectories.markers[k]);
    pts.push_back(s->trajectories.at(0, k).position_mm);
  }
  const AutoMapResult r = AutoMarkerMap(labels, pts, m);
  int same = 0;
  double worst = 0;
  for (const auto& [label, v] : r.map) {
    same += shipped.at(label) == v;
    worst = std::max(worst, (m.positions[v] - m.positions[shipped.at(label)]).norm());
  }
  // The take's frame 0 has the head at the identity, 600 mm ahead: model = camera - (0, 0, 600).
  const Similarity& f = r.performer_to_model;
  const double angle = Eigen::AngleAxisd(f.R).angle() * 180 / M_PI;
  double placement = 0;  // how far the fit puts the markers from where the truth puts them
  for (const Vector3d& p : pts) placement = std::max(placement, (f(p) - (p - Vector3d(0, 0, 600))).norm());
  std::printf("automatic map: %d of %zu vertices as shipped, farthest %.2f mm from the shipped one, residual RMS %.2f mm; "
              "fit: scale %.4f, rotation %.2f deg, markers at most %.2f mm from the truth's placement\n",
              same, r.map.size(), worst, r.rms, f.s, angle, placement);
  EXPECT_GE(same, 40);
  EXPECT_LT(worst, 7.0);  // the grid's cells are about 4 mm
  EXPECT_LT(r.rms, 2.0);
  EXPECT_NEAR(f.s, 1.0, 0.01);
  EXPECT_LT(angle, 1.5);
  EXPECT_LT(placement, 2.0);
  for (const auto& [label, res] : r.residual) EXPECT_LT(res, 3.5) << label;
}

// --- Retargeting ----------------------------------------------------------------------------------

TEST(AnimationRetarget, MappedVerticesFollowTheTrajectoriesAndMissingMarkersAreLeftOut) {
  const Session* s = FixtureSession();
  NEED_FIXTURE(s);
  const Mesh m = LoadMesh(GenericFaceModelPath());
  const MarkerMap map = LoadMarkerMap(GenericFaceMarkerMapPath(), m);
  const RetargetResult r = Retarget(m, map, s->trajectories, RetargetOptions{});
  ASSERT_EQ(r.mapped.size(), 60u);
  EXPECT_LT(r.fit_rms, 2.0);
  EXPECT_NEAR(r.performer_to_model.s, 1.0, 0.02);
  double worst = 0;
  int checked = 0;
  for (int f = 0; f < s->trajectories.frame_count; ++f)
    for (size_t i = 0; i < r.mapped.size(); ++i) {
      const Vector3d& t = r.targets[f][i];
      if (!t.allFinite()) continue;
      // The target is the neutral vertex plus the performer's displacement, scaled and rotated.
      const int mk = s->trajectories.MarkerIndex(r.mapped[i]);
      const Vector3d expect = m.positions[r.mapped_vertex[i]] +
          r.performer_to_model.s * (r.performer_to_model.R * (s->trajectories.at(f, mk).position_mm -
                                                              s->trajectories.at(0, mk).position_mm));
      ASSERT_LT((t - expect).norm(), 1e-9);
      worst = std::max(worst, (r.vertices[f][r.mapped_vertex[i]] - t).norm());
      ++checked;
    }
  std::printf("mapped vertices: %d checked, max distance to the retargeted trajectory %.3g mm\n", checked, worst);
  EXPECT_LT(worst, 1e-6);
  EXPECT_EQ(checked, 60 * 12 - 4);
  // M10 is missing in frames 3-5, M20 in frame 7: those frames' fits leave them out.
  EXPECT_EQ(r.markers_used[4], 59);
  EXPECT_EQ(r.markers_used[7], 59);
  EXPECT_EQ(r.markers_used[8], 60);
  const int i10 = static_cast<int>(std::find(r.mapped.begin(), r.mapped.end(), "M10") - r.mapped.begin());
  EXPECT_FALSE(r.targets[4][i10].allFinite());
  EXPECT_TRUE(r.vertices[4][r.mapped_vertex[i10]].allFinite());
  EXPECT_TRUE(r.failed_frames.empty());
}

TEST(AnimationRetarget, UnmappedVerticesMoveSmoothly) {
  const Session* s = FixtureSession();
  NEED_FIXTURE(s);
  const Mesh m = LoadMesh(GenericFaceModelPath());
  const MarkerMap map = LoadMarkerMap(GenericFaceMarkerMapPath(), m);
  const Trajectories full = TruthTrajectories(s->truth, false);
  const RetargetResult r = Retarget(m, map, full, RetargetOptions{});
  double marker_dd = 0, vertex_dd = 0;
  std::vector<bool> mapped(m.vertex_count(), false);
  for (int v : r.mapped_vertex) mapped[v] = true;
  for (int f = 1; f + 1 < full.frame_count; ++f) {
    for (size_t i = 0; i < r.mapped.size(); ++i)
      marker_dd = std::max(marker_dd, (r.targets[f + 1][i] - 2 * r.targets[f][i] + r.targets[f - 1][i]).norm());
    for (int v = 0; v < m.vertex_count(); ++v)
      if (!mapped[m.source_index[v]])
        vertex_dd = std::max(vertex_dd, (r.vertices[f + 1][v] - 2 * r.vertices[f][v] + r.vertices[f - 1][v]).norm());
  }
  std::printf("second differences: markers max %.4f mm, unmapped vertices max %.4f mm (ratio %.2f)\n", marker_dd,
              vertex_dd, vertex_dd / marker_dd);
  EXPECT_GT(marker_dd, 0.05);  // the take does move
  EXPECT_LT(vertex_dd, 2 * marker_dd);
}

// --- Personalisation (5.1) ------------------------------------------------------------------------

TEST(AnimationPersonalize, GenericFaceWithinAMillimetreOfASyntheticScan) {
  // The scan: the simulator's face with another person's proportions (x 1.07, y 0.94, z 1.04),
  // a smile (0.7 of the take's expression), rotated 8 degrees and moved, sampled on a finer,
  // shifted grid over a wider region than the generic mesh.
  const Eigen::Matrix3d R = Eigen::AngleAxisd(8 * M_PI / 180, Vector3d(0.2, 1, 0.1).normalized()).toRotationMatrix();
  const Vector3d T(12, -5, 30), S(1.07, 0.94, 1.04);
  auto person = [&](const Vector3d& p0) {
    const Vector3d p = p0 + 0.7 * sim::FaceExpressionDisplacement(p0);
    return Vector3d(R * p.cwiseProduct(S) + T);
  };
  Mesh scan;
  const double step = 0.8 * M_PI / 180;
  const int nl = 260, nb = 200;
  for (int j = 0; j <= nb; ++j)
    for (int i = 0; i <= nl; ++i)
      scan.positions.push_back(person(sim::FaceNeutralPoint(-104 * M_PI / 180 + (i + 0.37) * step,
                                                            -80 * M_PI / 180 + (j + 0.61) * step)));
  for (int j = 0; j < nb; ++j)
    for (int i = 0; i < nl; ++i) {
      const int a = j * (nl + 1) + i;
      scan.triangles.push_back({a, a + nl + 2, a + 1});
      scan.triangles.push_back({a, a + nl + 1, a + nl + 2});
    }
  scan.source_vertex_count = scan.vertex_count();
  for (int v = 0; v < scan.vertex_count(); ++v) scan.source_index.push_back(v);
  // Features: the 60 marker vertices of the generic face and where that skin is on the scan.
  const Mesh generic = LoadMesh(GenericFaceModelPath());
  const MarkerMap map = LoadMarkerMap(GenericFaceMarkerMapPath(), generic);
  std::vector<ScanFeature> features;
  for (const auto& [label, v] : map) features.push_back({label, v, person(generic.positions[v])});
  PersonalizeReport rep;
  const Mesh fitted = Personalize(generic, scan, features, PersonalizeOptions{}, &rep);
  std::printf("personalisation: distance to the scan median %.3f mm (similarity only %.3f, after RBF %.3f, p90 %.3f), "
              "final p90 %.3f, max %.3f; %d of %d vertices projected, %d multi-hit\n",
              rep.final_median, rep.similarity_median, rep.rbf_median, rep.rbf_p90, rep.final_p90, rep.final_max,
              rep.projected, rep.vertices, rep.multi_hit);
  EXPECT_LT(rep.final_median, 1.0);
  EXPECT_LT(rep.final_median, rep.rbf_median);
  EXPECT_LT(rep.rbf_median, rep.similarity_median);
  // Against the truth (the same skin point on the scan person), not only the surface.
  std::vector<double> err;
  for (int v = 0; v < generic.source_vertex_count; ++v)
    if (std::abs(generic.positions[v].x()) < 50 && generic.positions[v].z() < -40)  // the face
      err.push_back((fitted.positions[v] - person(generic.positions[v])).norm());
  std::nth_element(err.begin(), err.begin() + err.size() / 2, err.end());
  std::printf("personalisation: face vertices median %.3f mm from their true scan point\n", err[err.size() / 2]);
  EXPECT_LT(err[err.size() / 2], 1.5);
  const fs::path dir = test_util::ScratchDir("animation_features");
  WriteText(dir / "f.json", "{\"nose\": {\"vertex\": 99999999, \"scan\": [0, 0, 0]}}");
  EXPECT_THROW(LoadScanFeatures(dir / "f.json", generic), InputError);
}

// --- Keyframes ----------------------------------------------------------------------------------

TEST(AnimationKeyframes, CosineInBetweens) {
  const auto keys = Keyframes(12, 5);
  EXPECT_EQ(keys, (std::vector<int>{0, 5, 10, 11}));
  int a, b;
  double w;
  KeyframeBlend(keys, 0, &a, &b, &w);
  EXPECT_EQ(a, 0);
  EXPECT_EQ(w, 0);
  KeyframeBlend(keys, 5, &a, &b, &w);
  EXPECT_EQ(keys[a] + keys[b] * 0, 5);
  EXPECT_NEAR(w, 0, 1e-12);
  KeyframeBlend(keys, 7, &a, &b, &w);
  EXPECT_EQ(keys[a], 5);
  EXPECT_EQ(keys[b], 10);
  EXPECT_NEAR(w, (1 - std::cos(M_PI * 0.4)) / 2, 1e-12);
  KeyframeBlend(keys, 11, &a, &b, &w);
  EXPECT_EQ(keys[a] == 11 || (keys[b] == 11 && w == 1), true);
}

// --- The job: renders, detail vs plain, glTF ------------------------------------------------------

namespace {

struct GlbInfo {
  bool ok = false;
  nlohmann::json json;
};

GlbInfo ReadGlbJson(const fs::path& path) {
  GlbInfo g;
  const std::string bytes = test_util::ReadFile(path);
  if (bytes.size() < 20 || bytes.compare(0, 4, "glTF") != 0) return g;
  std::uint32_t len = 0, type = 0;
  std::memcpy(&len, bytes.data() + 12, 4);
  std::memcpy(&type, bytes.data() + 16, 4);
  if (type != 0x4E4F534A || 20 + len > bytes.size()) return g;
  g.json = nlohmann::json::parse(bytes.substr(20, len));
  g.ok = true;
  return g;
}

// Runs the Khronos validator on `path`; "" if node is missing (then the caller skips).
std::string Validate(const fs::path& path, int* errors) {
  if (test_util::Shell("command -v node >/dev/null").code != 0) return "";
  const fs::path validator = fs::path(MIRRORCAP_SOURCE_DIR) / ".tools" / "node" / "node_modules" / "gltf-validator";
  const std::string script =
      "const v=require('" + validator.string() + "');const fs=require('fs');"
      "v.validateBytes(new Uint8Array(fs.readFileSync('" + path.string() + "')))"
      ".then(r=>{const i=r.issues;console.log('errors',i.numErrors,'warnings',i.numWarnings,'infos',i.numInfos);"
      "for(const m of i.messages)if(m.severity<=1)console.log(m.severity,m.code,m.pointer||'',m.message);})"
      ".catch(e=>{console.log('errors',1,'failed',e);});";
  const auto r = test_util::Shell("node -e \"" + script + "\"");
  *errors = -1;
  std::sscanf(r.out.c_str(), "errors %d", errors);
  return r.out.empty() ? "(no output)" : r.out;
}

}  // namespace

TEST(AnimationJob, DetailDiffersFromPlainOnlyWhereTheRatiosHaveWrinkles) {
  const Session* s = FixtureSession();
  NEED_FIXTURE(s);
  AnimateOptions o;
  o.session = s->dir;
  o.out = s->dir / "out_every6";
  o.normals = s->normals;
  o.every = 6;
  const AnimateSummary sum = RunAnimate(o);
  EXPECT_EQ(sum.frames, 12);
  EXPECT_EQ(sum.keyframes, 3);  // 0, 6, 11
  EXPECT_EQ(sum.morph_targets, 3);
  EXPECT_TRUE(sum.map_found_automatically);
  std::printf("job: %s, %.1f frames/s (detail + plain)\n", sum.renderer.c_str(), sum.render_fps);
  for (int f = 0; f < 12; ++f) {
    char name[64];
    std::snprintf(name, sizeof name, "render/detail_%05d.png", f);
    ASSERT_TRUE(fs::exists(o.out / name)) << name;
    std::snprintf(name, sizeof name, "render/plain_%05d.png", f);
    ASSERT_TRUE(fs::exists(o.out / name)) << name;
  }
  const cv::Mat d0 = cv::imread((o.out / "render/detail_00000.png").string());
  const cv::Mat p0 = cv::imread((o.out / "render/plain_00000.png").string());
  ASSERT_EQ(d0.size(), cv::Size(720, 480));
  // The neutral frame's ratio is exactly 1: flat normal map, identical renders up to the 8-bit
  // encoding of (0, 0, 1).
  EXPECT_LE(cv::norm(d0, p0, cv::NORM_INF), 2);

  // Where each render pixel's skin is in the neutral front view: the renderer's UV image and the
  // same UV placement the job used.
  const Mesh model = LoadMesh(GenericFaceModelPath());
  const MarkerMap map = LoadMarkerMap(o.out / "marker_map.json", model);
  const RetargetResult rt = Retarget(model, map, s->trajectories, RetargetOptions{});
  const Rig rig = LoadRig(s->dir / "rig.json");
  std::vector<int> verts;
  std::vector<cv::Point2d> px;
  for (size_t i = 0; i < rt.mapped.size(); ++i) {
    const auto p = rig.Project(0, s->trajectories.at(0, s->trajectories.MarkerIndex(rt.mapped[i])).position_mm);
    verts.push_back(rt.mapped_vertex[i]);
    px.emplace_back(p->x(), p->y());
  }
  const int T = o.texture_size;
  const UvPlacement place = PlaceInUv(model, verts, px, T);
  FaceRenderer renderer(720, 480);
  renderer.SetMesh(model);
  const RenderView view = FrameMesh(rt.vertices[0], rt.performer_to_model.R.transpose(), 30, 1.5);
  const cv::Mat uv = renderer.RenderUv(rt.vertices[11], view);
  // Where the ratio images have wrinkles: the relief of frame 11's normal map (made from the
  // truth ratio), in levels of its x and y components from the flat 128 (8-bit z cannot resolve
  // small tilts; 2.2 levels = 1 degree), max-filtered over 7 x 7 px for the texture filtering
  // and the placement.
  const cv::Mat nmap = cv::imread((s->normals / "normal" / "normal_00011.png").string());
  cv::Mat relief(nmap.size(), CV_8U), strong(nmap.size(), CV_8U);
  for (int y = 0; y < nmap.rows; ++y)
    for (int x = 0; x < nmap.cols; ++x) {
      const cv::Vec3b& n = nmap.at<cv::Vec3b>(y, x);
      const double lv = std::hypot(n[2] - 128, n[1] - 128);
      relief.at<uchar>(y, x) = cv::saturate_cast<uchar>(lv);
      strong.at<uchar>(y, x) = lv / 127.5 > std::sin(5 * M_PI / 180) ? 255 : 0;
    }
  cv::dilate(relief, relief, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(7, 7)));
  const cv::Mat d = cv::imread((o.out / "render/detail_00011.png").string());
  const cv::Mat p = cv::imread((o.out / "render/plain_00011.png").string());
  cv::Mat diff;
  cv::absdiff(d, p, diff);
  cv::cvtColor(diff, diff, cv::COLOR_BGR2GRAY);
  // Region by region (16 x 16 px blocks of the render): the largest relief its pixels see
  // against the largest change between the renders.
  const int B = 16;
  int flat_blocks = 0, flat_changed = 0, strong_blocks = 0, strong_changed = 0;
  std::vector<double> block_relief, block_diff;
  int bucket_n[4] = {0, 0, 0, 0};
  double bucket_diff[4] = {0, 0, 0, 0};
  for (int by = 0; by + B <= 480; by += B)
    for (int bx = 0; bx + B <= 720; bx += B) {
      int seen = 0, st = 0, max_diff = 0, max_relief = 0;
      for (int y = by; y < by + B; ++y)
        for (int x = bx; x < bx + B; ++x) {
          max_diff = std::max<int>(max_diff, diff.at<uchar>(y, x));
          const cv::Vec2f t = uv.at<cv::Vec2f>(y, x);
          if (t[0] < 0) continue;
          ++seen;
          const float tx = t[0] * T - 0.5f, ty = (1 - t[1]) * T - 0.5f;
          if (tx < 0 || ty < 0 || tx > T - 1 || ty > T - 1) continue;
          const cv::Vec2f q = place.map.at<cv::Vec2f>(static_cast<int>(ty + 0.5f), static_cast<int>(tx + 0.5f));
          const int qx = static_cast<int>(std::lround(q[0])), qy = static_cast<int>(std::lround(q[1]));
          if (qx < 0 || qy < 0 || qx >= relief.cols || qy >= relief.rows) continue;
          max_relief = std::max<int>(max_relief, relief.at<uchar>(qy, qx));
          st += strong.at<uchar>(qy, qx) != 0;
        }
      if (seen == 0) {
        EXPECT_EQ(max_diff, 0) << "background block " << bx << "," << by;
        continue;
      }
      const int bucket = max_relief <= 2 ? 0 : max_relief <= 5 ? 1 : max_relief <= 11 ? 2 : 3;
      ++bucket_n[bucket];
      bucket_diff[bucket] += max_diff;
      block_relief.push_back(max_relief);
      block_diff.push_back(max_diff);
      if (max_relief <= 2) {
        ++flat_blocks;
        flat_changed += max_diff > 3;
      }
      if (st > B * B / 4) {
        ++strong_blocks;
        strong_changed += max_diff > 3;
      }
    }
  cv::imwrite((o.out / "diff_x16.png").string(), diff * 16);
  std::printf("region compare (frame 11, 16x16 blocks): relief <= 2 levels: %d blocks, mean max change %.1f levels; "
              "2-5: %d, %.1f; 5-11: %d, %.1f; > 11: %d, %.1f\n",
              bucket_n[0], bucket_n[0] ? bucket_diff[0] / bucket_n[0] : 0.0, bucket_n[1],
              bucket_n[1] ? bucket_diff[1] / bucket_n[1] : 0.0, bucket_n[2], bucket_n[2] ? bucket_diff[2] / bucket_n[2] : 0.0,
              bucket_n[3], bucket_n[3] ? bucket_diff[3] / bucket_n[3] : 0.0);
  std::printf("region compare: %d of %d flat blocks changed by more than 3 levels, %d of %d strongly wrinkled blocks did\n",
              flat_changed, flat_blocks, strong_changed, strong_blocks);
  EXPECT_GE(flat_blocks, 10);
  EXPECT_EQ(flat_changed, 0);
  EXPECT_GT(strong_blocks, 10);
  EXPECT_GE(strong_changed, strong_blocks * 9 / 10);
  // The change follows the relief: rank correlation over the face's blocks.
  auto ranks = [](const std::vector<double>& v) {
    std::vector<int> idx(v.size());
    for (size_t i = 0; i < v.size(); ++i) idx[i] = static_cast<int>(i);
    std::sort(idx.begin(), idx.end(), [&](int a, int b) { return v[a] < v[b]; });
    std::vector<double> r(v.size());
    for (size_t i = 0; i < idx.size();) {
      size_t j = i;
      while (j + 1 < idx.size() && v[idx[j + 1]] == v[idx[i]]) ++j;
      for (size_t k = i; k <= j; ++k) r[idx[k]] = 0.5 * (i + j);
      i = j + 1;
    }
    return r;
  };
  const auto ra = ranks(block_relief), rb = ranks(block_diff);
  double ma = 0, mb = 0, sab = 0, saa = 0, sbb = 0;
  for (size_t i = 0; i < ra.size(); ++i) ma += ra[i], mb += rb[i];
  ma /= ra.size();
  mb /= rb.size();
  for (size_t i = 0; i < ra.size(); ++i) {
    sab += (ra[i] - ma) * (rb[i] - mb);
    saa += (ra[i] - ma) * (ra[i] - ma);
    sbb += (rb[i] - mb) * (rb[i] - mb);
  }
  const double rho = sab / std::sqrt(saa * sbb);
  std::printf("region compare: rank correlation of relief and change over %zu face blocks %.2f\n", ra.size(), rho);
  EXPECT_GT(rho, 0.6);

  // glTF: 3 morph targets (keyframes), an animation as long as the take.
  const GlbInfo g = ReadGlbJson(o.out / "face.glb");
  ASSERT_TRUE(g.ok);
  EXPECT_EQ(g.json["meshes"][0]["primitives"][0]["targets"].size(), 3u);
  const int input = g.json["animations"][0]["samplers"][0]["input"].get<int>();
  EXPECT_NEAR(g.json["accessors"][input]["max"][0].get<double>(), 11 / 30.0, 1e-6);
  EXPECT_EQ(g.json["accessors"][input]["count"].get<int>(), 12);
  EXPECT_EQ(g.json["images"].size(), 3u);
  EXPECT_TRUE(g.json["meshes"][0]["primitives"][0]["attributes"].contains("TANGENT"));
  EXPECT_TRUE(g.json["meshes"][0]["primitives"][0]["attributes"].contains("TEXCOORD_0"));
  int errors = -1;
  const std::string report = Validate(o.out / "face.glb", &errors);
  if (report.empty()) GTEST_SKIP() << "node is not installed: the glTF validator was not run";
  std::printf("gltf-validator: %s", report.c_str());
  EXPECT_EQ(errors, 0) << report;
}

// --- The CLI ------------------------------------------------------------------------------------

TEST(AnimationCli, AnimateWritesRendersAndAValidGlbWithAMorphTargetPerFrame) {
  const Session* s = FixtureSession();
  NEED_FIXTURE(s);
  const fs::path out = s->dir / "cli_out";
  const auto r = test_util::RunMirrorcap("animate --session " + s->dir.string() + " --out " + out.string() +
                                             " --normals " + s->normals.string() + " --every 1 --size 360x240" +
                                             " --marker-map " + GenericFaceMarkerMapPath().string() +
                                             " --light 0.3,-0.5,-1 --texture-size 512",
                                         s->dir);
  // --every 1 needs a normal map per frame: the fixture has 0, 6 and 11 only.
  EXPECT_EQ(r.code, 2) << r.out << r.err;
  EXPECT_NE(r.err.find("normal_00001.png"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  // Every frame's normal map (copies of the nearest dense one) and the run succeeds.
  const fs::path normals = s->dir / "all_normals";
  fs::create_directories(normals);
  for (int f = 0; f < 12; ++f) {
    char src[64], dst[64];
    std::snprintf(src, sizeof src, "normal/normal_%05d.png", f < 3 ? 0 : (f < 9 ? 6 : 11));
    std::snprintf(dst, sizeof dst, "normal_%05d.png", f);
    fs::copy_file(s->normals / src, normals / dst);
  }
  const auto ok = test_util::RunMirrorcap("animate --session " + s->dir.string() + " --out " + out.string() +
                                              " --normals " + normals.string() + " --size 360x240" +
                                              " --marker-map " + GenericFaceMarkerMapPath().string() +
                                              " --light 0.3,-0.5,-1 --texture-size 512",
                                          s->dir);
  ASSERT_EQ(ok.code, 0) << ok.out << ok.err;
  EXPECT_NE(ok.out.find("12 morph targets"), std::string::npos) << ok.out;
  EXPECT_TRUE(fs::exists(out / "render" / "detail_00011.png"));
  EXPECT_EQ(cv::imread((out / "render" / "plain_00003.png").string()).size(), cv::Size(360, 240));
  const GlbInfo g = ReadGlbJson(out / "face.glb");
  ASSERT_TRUE(g.ok);
  EXPECT_EQ(g.json["meshes"][0]["primitives"][0]["targets"].size(), 12u);
  const int input = g.json["animations"][0]["samplers"][0]["input"].get<int>();
  EXPECT_NEAR(g.json["accessors"][input]["max"][0].get<double>(), 11 / 30.0, 1e-6);
  int errors = -1;
  const std::string report = Validate(out / "face.glb", &errors);
  if (report.empty()) GTEST_SKIP() << "node is not installed: the glTF validator was not run";
  EXPECT_EQ(errors, 0) << report;
}

TEST(AnimationCli, ComputesTheNormalMapsWhenNotGiven) {
  const Session* s = FixtureSession();
  NEED_FIXTURE(s);
  const fs::path out = s->dir / "cli_ratio_out";
  const auto r = test_util::RunMirrorcap("animate --session " + s->dir.string() + " --out " + out.string() +
                                             " --every 6 --size 240x160 --texture-size 256",
                                         s->dir);
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("normal maps computed by the ratio job"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("map found automatically"), std::string::npos) << r.out;
  for (const char* f : {"details/normal/normal_00000.png", "details/normal/normal_00006.png",
                        "details/normal/normal_00011.png", "render/detail_00011.png", "face.glb",
                        "marker_map.json", "animate_summary.json"})
    EXPECT_TRUE(fs::exists(out / f)) << f;
  // The computed relief reaches the render: frame 11's renders differ, frame 0's do not.
  const cv::Mat d11 = cv::imread((out / "render/detail_00011.png").string());
  const cv::Mat p11 = cv::imread((out / "render/plain_00011.png").string());
  const cv::Mat d0 = cv::imread((out / "render/detail_00000.png").string());
  const cv::Mat p0 = cv::imread((out / "render/plain_00000.png").string());
  EXPECT_GT(cv::norm(d11, p11, cv::NORM_INF), 20);
  EXPECT_LE(cv::norm(d0, p0, cv::NORM_INF), 2);
}

TEST(AnimationCli, BadInputGetsOneLineExitTwoAndNoOutput) {
  const Session* s = FixtureSession();
  NEED_FIXTURE(s);
  const fs::path dir = test_util::ScratchDir("animation_cli_bad");
  auto expect_refused = [&](const std::string& args, const std::string& needle) {
    const fs::path out = dir / "out";
    const auto r = test_util::RunMirrorcap("animate " + args + " --out " + out.string(), dir);
    EXPECT_EQ(r.code, 2) << args << "\n" << r.out << r.err;
    EXPECT_NE(r.err.find(needle), std::string::npos) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_FALSE(fs::exists(out)) << args;
  };
  // No trajectories.
  fs::create_directories(dir / "empty");
  expect_refused("--session " + (dir / "empty").string(), "no trajectories");
  // A map naming a vertex the model lacks.
  WriteText(dir / "map.json", "{\"M00\": 5, \"M01\": 123456}");
  expect_refused("--session " + s->dir.string() + " --normals " + s->normals.string() + " --every 6 --marker-map " +
                     (dir / "map.json").string(),
                 "M01");
  // A mesh without UVs.
  const Mesh generic = LoadMesh(GenericFaceModelPath());
  Mesh bare = generic;
  bare.uvs.clear();
  SaveMeshObj(dir / "bare.obj", bare);
  expect_refused("--session " + s->dir.string() + " --normals " + s->normals.string() + " --every 6 --model " +
                     (dir / "bare.obj").string(),
                 "texture coordinates");
  expect_refused("--session " + s->dir.string() + " --size 720by480", "--size");
}
