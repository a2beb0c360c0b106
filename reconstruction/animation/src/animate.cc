// RunAnimate: trajectories -> (personalised) model -> retargeted frames -> renders and glTF.

#include "mirrorcap/animation/animate.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "mirrorcap/calib/rig.h"
#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/details/details_job.h"
#include "mirrorcap/details/rbf_warp.h"
#include "mirrorcap/details/session_input.h"
#include "mirrorcap/trajectories/reconstruct.h"
#include "mirrorcap/trajectories/session_input.h"

namespace mirrorcap {

namespace fs = std::filesystem;
using Eigen::Vector3d;

fs::path GenericFaceModelPath() { return fs::path(MIRRORCAP_ANIMATION_DATA_DIR) / "generic_face.obj"; }
fs::path GenericFaceMarkerMapPath() {
  return fs::path(MIRRORCAP_ANIMATION_DATA_DIR) / "generic_face_markers.json";
}

bool AnimateOptions::Check(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (session.empty()) return fail("--session is required");
  if (out.empty()) return fail("--out is required");
  if (every < 1) return fail("--every must be 1 or more");
  if (width < 16 || height < 16 || width > 8192 || height > 8192)
    return fail("--size must be between 16x16 and 8192x8192");
  if (texture_size < 16 || texture_size > 8192) return fail("texture size must be 16..8192");
  if (scan.empty() != scan_features.empty()) return fail("--scan and --scan-features go together");
  if (!(shading.light_dir.norm() > 0)) return fail("the light direction must not be zero");
  if (neutral_frame < 0) return fail("the neutral frame must be 0 or more");
  return true;
}

// --- trajectories.csv ------------------------------------------------------------------------

Trajectories ReadTrajectoriesCsv(const fs::path& path) {
  std::ifstream in(path);
  Require(static_cast<bool>(in), path.string(), "cannot open");
  std::string line;
  Require(static_cast<bool>(std::getline(in, line)), path.string(), "empty file");
  if (!line.empty() && line.back() == '\r') line.pop_back();
  Require(line.rfind("frame,time_s,marker,x_mm,y_mm,z_mm", 0) == 0, path.string(),
          "line 1: expected the header frame,time_s,marker,x_mm,y_mm,z_mm,rms_px,views");
  struct Row {
    int frame;
    double t;
    std::string marker;
    Vector3d p;
    double rms;
    bool interpolated;
  };
  std::vector<Row> rows;
  std::map<std::string, int> labels;
  int line_no = 1, last_frame = -1;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    std::vector<std::string> f;
    std::stringstream ss(line);
    for (std::string field; std::getline(ss, field, ',');) f.push_back(field);
    if (!line.empty() && line.back() == ',') f.push_back("");
    Require(f.size() >= 6, path.string(), "line " + std::to_string(line_no) + ": expected 8 fields");
    Row r;
    try {
      size_t used = 0;
      r.frame = std::stoi(f[0], &used);
      Require(used == f[0].size() && r.frame >= 0, path.string(), "line " + std::to_string(line_no) + ": bad frame");
      r.t = std::stod(f[1]);
      r.p = Vector3d(std::stod(f[3]), std::stod(f[4]), std::stod(f[5]));
      r.rms = f.size() > 6 && !f[6].empty() ? std::stod(f[6]) : 0;
    } catch (const std::logic_error&) {
      throw InputError(path.string() + ": line " + std::to_string(line_no) + ": not a number");
    }
    Require(r.p.allFinite(), path.string(), "line " + std::to_string(line_no) + ": not a finite point");
    r.marker = f[2];
    Require(!r.marker.empty(), path.string(), "line " + std::to_string(line_no) + ": empty marker label");
    r.interpolated = f.size() > 7 && f[7].empty();
    labels.emplace(r.marker, 0);
    last_frame = std::max(last_frame, r.frame);
    rows.push_back(std::move(r));
  }
  Require(!rows.empty(), path.string(), "no trajectory points");
  Trajectories tr;
  for (auto& [label, index] : labels) {
    index = static_cast<int>(tr.markers.size());
    tr.markers.push_back(label);
  }
  tr.frame_count = last_frame + 1;
  tr.Resize();
  double rate = 0;
  for (const Row& r : rows) {
    Point3D& p = tr.at(r.frame, labels[r.marker]);
    p.position_mm = r.p;
    p.status = r.interpolated ? PointStatus::kInterpolated : PointStatus::kMeasured;
    p.why_missing = MissingReason::kNone;
    p.rms_px = r.rms;
    if (r.frame > 0 && r.t > 0 && rate == 0) rate = r.frame / r.t;
  }
  tr.rate_hz = rate > 0 ? std::round(rate * 1000) / 1000 : 30.0;
  return tr;
}

// --- keyframes -------------------------------------------------------------------------------

std::vector<int> Keyframes(int frame_count, int every) {
  std::vector<int> keys;
  for (int f = 0; f < frame_count; f += std::max(1, every)) keys.push_back(f);
  if (frame_count > 0 && keys.back() != frame_count - 1) keys.push_back(frame_count - 1);
  return keys;
}

void KeyframeBlend(const std::vector<int>& keys, int frame, int* a, int* b, double* w) {
  auto it = std::upper_bound(keys.begin(), keys.end(), frame);
  if (it == keys.begin()) it = keys.begin() + 1;
  if (it == keys.end()) {
    *a = *b = static_cast<int>(keys.size()) - 1;
    *w = 0;
    return;
  }
  *b = static_cast<int>(it - keys.begin());
  *a = *b - 1;
  const double t = double(frame - keys[*a]) / (keys[*b] - keys[*a]);
  *w = (1 - std::cos(M_PI * std::clamp(t, 0.0, 1.0))) / 2;
  if (t <= 0) *w = 0;
}

namespace {

fs::path NormalMapPath(const fs::path& dir, int frame) {
  char name[32];
  std::snprintf(name, sizeof name, "normal_%05d.png", frame);
  if (fs::exists(dir / "normal" / name)) return dir / "normal" / name;
  return dir / name;
}

}  // namespace

UvPlacement PlaceInUv(const Mesh& model, const std::vector<int>& vertices,
                     const std::vector<cv::Point2d>& image_px, int size) {
  std::vector<cv::Point2d> texel;
  for (int v : vertices)
    texel.emplace_back(model.uvs[v].x() * size - 0.5, (1 - model.uvs[v].y()) * size - 0.5);
  std::vector<Vector3d> c3;
  for (const auto& t : texel) c3.emplace_back(t.x, t.y, 0);
  // 2D nearest-neighbour spacing for the kernel scale.
  std::vector<double> nn;
  for (size_t i = 0; i < texel.size(); ++i) {
    double best = 1e300;
    for (size_t j = 0; j < texel.size(); ++j)
      if (j != i) best = std::min(best, cv::norm(texel[i] - texel[j]));
    nn.push_back(best);
  }
  std::nth_element(nn.begin(), nn.begin() + nn.size() / 2, nn.end());
  RbfOptions o;
  o.kernel = RbfKernel::kMatern32;
  o.k_px = std::max(4.0, 2 * nn[nn.size() / 2]);
  o.grid_step_px = 4;
  o.min_separation_px = 1e-3;
  const RbfWarp2D warp = FitRbfWarp(texel, image_px, o, "normal-map placement");
  UvPlacement t;
  t.map = warp.EvalMap(cv::Size(size, size));
  t.rotation.create(size, size, CV_32FC4);
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x) {
      const int x0 = std::max(0, x - 1), x1 = std::min(size - 1, x + 1);
      const int y0 = std::max(0, y - 1), y1 = std::min(size - 1, y + 1);
      const cv::Vec2f dx = (t.map.at<cv::Vec2f>(y, x1) - t.map.at<cv::Vec2f>(y, x0)) / float(x1 - x0);
      const cv::Vec2f dy = (t.map.at<cv::Vec2f>(y1, x) - t.map.at<cv::Vec2f>(y0, x)) / float(y1 - y0);
      // Jacobian in (right, up) axes on both sides: flip the y rows and columns.
      const double a = dx[0], b = -dy[0], c = -dx[1], d = dy[1];
      double r00, r01, r10, r11;
      if (a * d - b * c >= 0) {
        const double th = std::atan2(c - b, a + d);
        r00 = std::cos(th), r01 = -std::sin(th), r10 = std::sin(th), r11 = std::cos(th);
      } else {
        const double th = std::atan2(c + b, a - d);
        r00 = std::cos(th), r01 = std::sin(th), r10 = std::sin(th), r11 = -std::cos(th);
      }
      t.rotation.at<cv::Vec4f>(y, x) = cv::Vec4f(float(r00), float(r01), float(r10), float(r11));
    }
  return t;
}

cv::Mat NormalMapToUv(const cv::Mat& normal_bgr, const UvPlacement& t) {
  cv::Mat uv;
  cv::remap(normal_bgr, uv, t.map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_CONSTANT,
            cv::Scalar(255, 128, 128));
  for (int y = 0; y < uv.rows; ++y)
    for (int x = 0; x < uv.cols; ++x) {
      cv::Vec3b& p = uv.at<cv::Vec3b>(y, x);
      if (p[0] == 255 && p[1] == 128 && p[2] == 128) continue;  // flat
      const double nx = p[2] / 127.5 - 1, ny = p[1] / 127.5 - 1, nz = p[0] / 127.5 - 1;
      const cv::Vec4f& r = t.rotation.at<cv::Vec4f>(y, x);
      // n_uv.xy = R^T n_img.xy
      const double ux = r[0] * nx + r[2] * ny, uy = r[1] * nx + r[3] * ny;
      const double len = std::sqrt(ux * ux + uy * uy + nz * nz);
      auto enc = [&](double v) { return cv::saturate_cast<uchar>((v / len + 1) * 127.5); };
      p = cv::Vec3b(enc(nz), enc(uy), enc(ux));
    }
  return uv;
}

namespace {

double FlatDeviation(const cv::Mat& bgr) {
  cv::Mat diff;
  cv::absdiff(bgr, cv::Scalar(255, 128, 128), diff);
  const cv::Scalar s = cv::sum(diff);
  return s[0] + s[1] + s[2];
}

void WritePng(const fs::path& path, const cv::Mat& img) {
  std::vector<uchar> png;
  Require(cv::imencode(".png", img, png), path.string(), "cannot encode the image");
  WriteFileAtomic(path, std::string(png.begin(), png.end()));
}

}  // namespace

AnimateSummary RunAnimate(const AnimateOptions& o, const AnimateProgress& progress) {
  std::string why;
  Require(o.Check(&why), "animate", why);
  AnimateSummary sum;
  Require(fs::is_directory(o.session), o.session.string(), "no such session folder");

  // 1. Trajectories: trajectories.csv, else reconstructed from the rig and the 2D tracks.
  Trajectories tr;
  const fs::path csv = o.session / "trajectories.csv";
  if (fs::exists(csv)) {
    tr = ReadTrajectoriesCsv(csv);
  } else {
    Require(fs::exists(o.session / "rig.json") &&
                (fs::exists(o.session / "tracks2d.csv") || fs::exists(o.session / "session.json")),
            o.session.string(),
            "no trajectories (trajectories.csv, or rig.json and tracks2d.csv to reconstruct them)");
    const ReconstructInput in = LoadReconstructSession(o.session);
    const ReconstructResult rec = Reconstruct(in, ReconstructOptions{});
    Require(rec.IsUsable(), o.session.string(), "no trajectories: " + rec.message);
    tr = rec.trajectories;
    sum.notes.push_back("trajectories reconstructed from rig.json and the 2D tracks (no trajectories.csv)");
  }
  Require(tr.frame_count > 0 && tr.marker_count() > 0, o.session.string(), "no trajectories");
  Require(o.neutral_frame < tr.frame_count, "animate",
          "neutral frame " + std::to_string(o.neutral_frame) + " is outside the take");
  sum.frames = tr.frame_count;

  // 2. Model and marker map.
  const fs::path model_path = o.model.empty() ? GenericFaceModelPath() : o.model;
  Mesh model = LoadMesh(model_path, true);
  MarkerMap map;
  if (!o.marker_map.empty()) {
    map = LoadMarkerMap(o.marker_map, model);
  } else {
    std::vector<std::string> labels;
    std::vector<Vector3d> pts;
    for (int m = 0; m < tr.marker_count(); ++m)
      if (tr.at(o.neutral_frame, m).valid()) {
        labels.push_back(tr.markers[m]);
        pts.push_back(tr.at(o.neutral_frame, m).position_mm);
      }
    const AutoMapResult am = AutoMarkerMap(labels, pts, model);
    map = am.map;
    sum.map_found_automatically = true;
    sum.map_residual = am.residual;
    sum.map_rms = am.rms;
  }
  {
    int known = 0;
    for (const auto& [label, v] : map) known += tr.MarkerIndex(label) >= 0;
    Require(known > 0, o.marker_map.empty() ? "marker map" : o.marker_map.string(),
            "no label of the map is a marker of the trajectories");
  }

  // 3. Personalisation onto a scan.
  if (!o.scan.empty()) {
    const Mesh scan = LoadMesh(o.scan, false);
    const std::vector<ScanFeature> features = LoadScanFeatures(o.scan_features, model);
    model = Personalize(model, scan, features, PersonalizeOptions{}, &sum.personalize);
    sum.personalized = true;
  }
  sum.model_vertices = model.source_vertex_count;
  sum.model_triangles = static_cast<int>(model.triangles.size());

  // 4. Retargeting.
  RetargetOptions ro;
  ro.neutral_frame = o.neutral_frame;
  ro.k = o.k;
  const RetargetResult rt = Retarget(model, map, tr, ro);
  sum.mapped = rt.mapped;
  sum.fit_rms = rt.fit_rms;
  sum.scale = rt.performer_to_model.s;
  sum.failed_frames = rt.failed_frames;
  if (rt.mapped.size() < map.size())
    sum.notes.push_back(std::to_string(map.size() - rt.mapped.size()) +
                        " markers of the map are not in the trajectories or missing at the neutral frame");

  // 5. Normal maps at the keyframes, placed in the model's UV space.
  const std::vector<int> keys = Keyframes(tr.frame_count, o.every);
  sum.keyframes = static_cast<int>(keys.size());
  std::vector<cv::Mat> front_maps(keys.size());
  fs::path normal_dir = o.normals;
  DetailsSession details_session;
  bool compute_normals = o.normals.empty();
  if (!compute_normals) {
    Require(fs::is_directory(o.normals), o.normals.string(), "no such normal-map folder");
    for (size_t i = 0; i < keys.size(); ++i) {
      const fs::path p = NormalMapPath(o.normals, keys[i]);
      front_maps[i] = cv::imread(p.string(), cv::IMREAD_COLOR);
      Require(!front_maps[i].empty(), p.string(),
              "missing or unreadable normal map for keyframe " + std::to_string(keys[i]));
    }
  } else {
    details_session = LoadDetailsSession(o.session);  // InputError if no frames or tracks
  }
  const fs::path rig_path = o.session / "rig.json";
  Require(fs::exists(rig_path), o.session.string(),
          "no rig.json: it places the normal maps (projection of the neutral markers)");
  const Rig rig = LoadRig(rig_path);
  int front = -1;
  for (size_t v = 0; v < rig.views.size() && front < 0; ++v)
    if (!rig.views[v].mirror) front = static_cast<int>(v);
  Require(front >= 0, rig_path.string(), "the rig has no front (non-mirror) view");
  std::vector<int> uv_vertices;
  std::vector<cv::Point2d> uv_px;
  for (size_t i = 0; i < rt.mapped.size(); ++i) {
    const int m = tr.MarkerIndex(rt.mapped[i]);
    const auto px = rig.Project(front, tr.at(o.neutral_frame, m).position_mm);
    if (!px) continue;
    uv_vertices.push_back(rt.mapped_vertex[i]);
    uv_px.emplace_back((*px).x(), (*px).y());
  }
  Require(uv_vertices.size() >= 4, rig_path.string(),
          "fewer than 4 neutral markers project into the front view (are the trajectories in the camera frame?)");

  // Everything is checked: outputs from here on.
  fs::create_directories(o.out / "render");
  if (compute_normals) {
    RatioJobOptions rj;
    rj.every = o.every;
    rj.normals = true;
    rj.neutral_frame = o.neutral_frame;
    normal_dir = o.out / "details";
    const RatioJobSummary rs = RunRatioJob(details_session.input, rj, normal_dir, [&](int d, int t) {
      return progress ? progress("ratio", d, t) : true;
    });
    Require(rs.IsUsable(), o.session.string(), "the normal maps could not be computed: " + rs.termination);
    for (size_t i = 0; i < keys.size(); ++i) {
      const fs::path p = NormalMapPath(normal_dir, keys[i]);
      front_maps[i] = cv::imread(p.string(), cv::IMREAD_COLOR);
      Require(!front_maps[i].empty(), p.string(), "the ratio job wrote no normal map for this keyframe");
    }
    sum.notes.push_back("normal maps computed by the ratio job into " + normal_dir.string());
  }
  const UvPlacement table = PlaceInUv(model, uv_vertices, uv_px, o.texture_size);
  std::vector<cv::Mat> uv_maps(keys.size());
  int strongest = 0;
  double strongest_dev = -1;
  for (size_t i = 0; i < keys.size(); ++i) {
    uv_maps[i] = NormalMapToUv(front_maps[i], table);
    const double dev = FlatDeviation(uv_maps[i]);
    if (dev > strongest_dev) {
      strongest_dev = dev;
      strongest = static_cast<int>(i);
    }
  }
  WritePng(o.out / "uv_normal_strongest.png", uv_maps[strongest]);

  // 6. Renders.
  const std::vector<Vector3d>& neutral = rt.vertices[o.neutral_frame];
  const std::vector<Vector3d> neutral_normals = VertexNormals(model, neutral);
  const std::vector<Eigen::Vector4d> neutral_tangents = VertexTangents(model, neutral, neutral_normals);
  if (o.renders) {
    FaceRenderer renderer(o.width, o.height);
    sum.renderer = renderer.Description();
    renderer.SetMesh(model);
    const RenderView view = FrameMesh(neutral, rt.performer_to_model.R.transpose(), 30,
                                      double(o.width) / o.height);
    int loaded_a = -1, loaded_b = -1;
    double render_s = 0;
    for (int f = 0; f < tr.frame_count; ++f) {
      int a, b;
      double w;
      KeyframeBlend(keys, f, &a, &b, &w);
      if (a != loaded_a || b != loaded_b) {
        renderer.SetNormalMaps(uv_maps[a], uv_maps[b]);
        loaded_a = a;
        loaded_b = b;
      }
      const auto& pos = rt.vertices[f];
      const auto normals = VertexNormals(model, pos);
      const auto tangents = VertexTangents(model, pos, normals);
      const auto t0 = std::chrono::steady_clock::now();
      const cv::Mat detail = renderer.Render(pos, normals, tangents, view, o.shading, true, w);
      const cv::Mat plain = renderer.Render(pos, normals, tangents, view, o.shading, false, 0);
      render_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      char name[40];
      std::snprintf(name, sizeof name, "detail_%05d.png", f);
      WritePng(o.out / "render" / name, detail);
      std::snprintf(name, sizeof name, "plain_%05d.png", f);
      WritePng(o.out / "render" / name, plain);
      if (progress && !progress("render", f + 1, tr.frame_count)) {
        sum.notes.push_back("cancelled after frame " + std::to_string(f));
        break;
      }
    }
    sum.render_fps = render_s > 0 ? tr.frame_count / render_s : 0;
  }

  // 7. glTF: one morph target per frame (every 1) or per keyframe; weights per frame.
  GlbContent g;
  g.mesh = &model;
  g.neutral = neutral;
  g.normals = neutral_normals;
  g.tangents = neutral_tangents;
  const std::vector<int> target_frames = o.every == 1 ? Keyframes(tr.frame_count, 1) : keys;
  for (int f : target_frames) {
    g.targets.push_back(rt.vertices[f]);
    char name[32];
    std::snprintf(name, sizeof name, "frame_%05d", f);
    g.target_names.push_back(name);
  }
  for (int f = 0; f < tr.frame_count; ++f) {
    int a, b;
    double w;
    KeyframeBlend(target_frames, f, &a, &b, &w);
    std::vector<float> weights(target_frames.size(), 0.f);
    weights[a] += static_cast<float>(1 - w);
    weights[b] += static_cast<float>(w);
    g.times_s.push_back(tr.rate_hz > 0 ? f / tr.rate_hz : f / 30.0);
    g.weights.push_back(weights);
  }
  g.normal_maps = uv_maps;
  g.normal_map_frames = keys;
  g.material_normal_map = strongest;
  WriteFaceGlb(o.out / "face.glb", g);
  sum.morph_targets = static_cast<int>(g.targets.size());
  sum.duration_s = g.times_s.empty() ? 0 : g.times_s.back();

  // 8. The map used, the personalised model, the summary.
  SaveMarkerMap(o.out / "marker_map.json", map);
  if (sum.personalized) SaveMeshObj(o.out / "personalized.obj", model, "MirrorCap: generic model fitted to " + o.scan.string());
  nlohmann::json js;
  js["frames"] = sum.frames;
  js["keyframes"] = keys;
  js["every"] = o.every;
  js["morph_targets"] = sum.morph_targets;
  js["duration_s"] = sum.duration_s;
  js["rate_hz"] = tr.rate_hz;
  js["model"] = model_path.string();
  js["model_vertices"] = sum.model_vertices;
  js["model_triangles"] = sum.model_triangles;
  js["mapped_markers"] = sum.mapped;
  js["map_found_automatically"] = sum.map_found_automatically;
  if (sum.map_found_automatically) {
    js["map_rms"] = sum.map_rms;
    js["map_residual"] = sum.map_residual;
  }
  js["fit_rms"] = sum.fit_rms;
  js["scale"] = sum.scale;
  js["rbf_k"] = rt.k;
  js["failed_frames"] = sum.failed_frames;
  if (sum.personalized) {
    const PersonalizeReport& p = sum.personalize;
    js["personalize"] = {{"features", p.features}, {"vertices", p.vertices}, {"projected", p.projected},
                         {"multi_hit", p.multi_hit}, {"similarity_median", p.similarity_median},
                         {"rbf_median", p.rbf_median}, {"final_median", p.final_median},
                         {"final_p90", p.final_p90}, {"final_max", p.final_max}};
  }
  js["renderer"] = sum.renderer;
  js["render_fps"] = sum.render_fps;
  js["light_dir"] = {o.shading.light_dir.x(), o.shading.light_dir.y(), o.shading.light_dir.z()};
  js["notes"] = sum.notes;
  WriteJsonAtomic(o.out / "animate_summary.json", js);
  return sum;
}

}  // namespace mirrorcap
