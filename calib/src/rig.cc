#include "mirrorcap/calib/rig.h"

#include <algorithm>
#include <cmath>

#include <nlohmann/json.hpp>

#include "mirrorcap/calib/camera_model.h"
#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/common/input_limits.h"

namespace mirrorcap {
using nlohmann::json;

std::array<double, 9> CameraIntrinsics::Packed() const {
  return {fx, fy, cx, cy, dist[0], dist[1], dist[2], dist[3], dist[4]};
}

CameraIntrinsics CameraIntrinsics::FromPacked(const double* p) {
  CameraIntrinsics c;
  c.fx = p[0];
  c.fy = p[1];
  c.cx = p[2];
  c.cy = p[3];
  for (int i = 0; i < 5; ++i) c.dist[i] = p[4 + i];
  return c;
}

Eigen::Vector3d MirrorPlane::Reflect(const Eigen::Vector3d& point_mm) const {
  return point_mm - 2.0 * (normal.dot(point_mm) - d_mm) * normal;
}

MirrorPlane MirrorPlane::Canonical() const {
  MirrorPlane p{normal.normalized(), d_mm / normal.norm()};
  if (p.d_mm < 0) {
    p.normal = -p.normal;
    p.d_mm = -p.d_mm;
  }
  return p;
}

int Rig::ViewIndex(const std::string& name) const {
  for (size_t i = 0; i < views.size(); ++i)
    if (views[i].name == name) return static_cast<int>(i);
  return -1;
}

std::optional<Eigen::Vector2d> Rig::Project(int view, const Eigen::Vector3d& point_mm) const {
  const RigView& v = views.at(view);
  Eigen::Vector3d p = v.mirror ? v.plane->Reflect(point_mm) : point_mm;
  const auto intr = camera.Packed();
  Eigen::Vector2d uv;
  if (!ProjectCameraPoint(intr.data(), p.data(), uv.data())) return std::nullopt;
  return uv;
}

namespace {

double GetNumber(const json& j, const char* key, const std::string& ctx) {
  Require(j.is_object() && j.contains(key) && j[key].is_number(), ctx,
          std::string("field '") + key + "' must be a number");
  double v = j[key].get<double>();
  Require(std::isfinite(v), ctx, std::string("field '") + key + "' is not finite");
  return v;
}

}  // namespace

Rig RigFromJson(const json& j, const std::string& ctx) {
  Rig rig;
  Require(j.is_object(), ctx, "top level must be an object");
  Require(j.contains("image_size") && j["image_size"].is_array() && j["image_size"].size() == 2 &&
              j["image_size"][0].is_number_integer() && j["image_size"][1].is_number_integer(),
          ctx, "field 'image_size' must be [W, H] integers");
  rig.image_size = {j["image_size"][0].get<int>(), j["image_size"][1].get<int>()};
  Require(rig.image_size.width > 0 && rig.image_size.height > 0, ctx,
          "field 'image_size' must be positive");
  Require(rig.image_size.width <= kMaxImageSide && rig.image_size.height <= kMaxImageSide, ctx,
          "field 'image_size' is larger than " + std::to_string(kMaxImageSide) + " per side");
  Require(j.contains("camera") && j["camera"].is_object(), ctx, "field 'camera' is missing");
  const json& cam = j["camera"];
  const std::string cam_ctx = ctx + ": camera";
  rig.camera.fx = GetNumber(cam, "fx", cam_ctx);
  rig.camera.fy = GetNumber(cam, "fy", cam_ctx);
  rig.camera.cx = GetNumber(cam, "cx", cam_ctx);
  rig.camera.cy = GetNumber(cam, "cy", cam_ctx);
  Require(rig.camera.fx > 0 && rig.camera.fy > 0, cam_ctx, "focal lengths must be positive");
  Require(cam.contains("dist") && cam["dist"].is_array() && cam["dist"].size() == 5, cam_ctx,
          "field 'dist' must be [k1, k2, p1, p2, k3]");
  static const char* kDistNames[5] = {"k1", "k2", "p1", "p2", "k3"};
  for (int i = 0; i < 5; ++i) {
    Require(cam["dist"][i].is_number(), cam_ctx, "field 'dist' must hold numbers");
    rig.camera.dist[i] = cam["dist"][i].get<double>();
    // Radial terms of real lenses stay within a few units (wide angle: tens), tangential ones
    // within a few hundredths; beyond these the model is not a lens.
    const double limit = (i == 2 || i == 3) ? kMaxTangentialDistortion : kMaxRadialDistortion;
    Require(std::isfinite(rig.camera.dist[i]) && std::abs(rig.camera.dist[i]) <= limit, cam_ctx,
            std::string("field 'dist' ") + kDistNames[i] + " = " + std::to_string(rig.camera.dist[i]) +
                " is outside [-" + std::to_string(static_cast<int>(limit)) + ", " +
                std::to_string(static_cast<int>(limit)) + "]");
  }
  // A camera-only file for `calibrate --intrinsics` without an image_size reaches here as 1x1
  // (the CLI's probe); focal lengths and principal point cannot be judged then.
  if (rig.image_size != cv::Size(1, 1)) {
    const double side = std::max(rig.image_size.width, rig.image_size.height);
    Require(rig.camera.fx <= kMaxFocalPerSide * side && rig.camera.fy <= kMaxFocalPerSide * side,
            cam_ctx, "focal lengths 'fx', 'fy' are absurdly large for the image_size (more than " +
                         std::to_string(static_cast<int>(kMaxFocalPerSide)) + "x its longer side)");
    const double w = rig.image_size.width, h = rig.image_size.height;
    Require(rig.camera.cx >= -0.5 * w && rig.camera.cx <= 1.5 * w, cam_ctx,
            "field 'cx' = " + std::to_string(rig.camera.cx) +
                " is far outside the image (allowed -W/2 .. 3W/2 for image_size " +
                std::to_string(rig.image_size.width) + "x" + std::to_string(rig.image_size.height) + ")");
    Require(rig.camera.cy >= -0.5 * h && rig.camera.cy <= 1.5 * h, cam_ctx,
            "field 'cy' = " + std::to_string(rig.camera.cy) +
                " is far outside the image (allowed -H/2 .. 3H/2 for image_size " +
                std::to_string(rig.image_size.width) + "x" + std::to_string(rig.image_size.height) + ")");
  }
  Require(j.contains("views") && j["views"].is_array() && !j["views"].empty(), ctx,
          "field 'views' must be a non-empty array");
  Require(j["views"].size() <= kMaxRigViews, ctx,
          "field 'views' has " + std::to_string(j["views"].size()) + " views, more than " +
              std::to_string(kMaxRigViews));
  for (size_t i = 0; i < j["views"].size(); ++i) {
    const json& v = j["views"][i];
    const std::string vctx = ctx + ": views[" + std::to_string(i) + "]";
    Require(v.is_object() && v.contains("name") && v["name"].is_string(), vctx,
            "field 'name' must be a string");
    Require(v.contains("mirror") && v["mirror"].is_boolean(), vctx,
            "field 'mirror' must be true or false");
    RigView view;
    view.name = v["name"].get<std::string>();
    std::string name_why;
    Require(IsSafeName(view.name, &name_why), vctx,
            "field 'name' " + QuoteInput(view.name) + " " + name_why);
    view.mirror = v["mirror"].get<bool>();
    Require(rig.ViewIndex(view.name) < 0, vctx, "duplicate view name '" + view.name + "'");
    if (view.mirror) {
      Require(v.contains("plane") && v["plane"].is_object(), vctx,
              "mirror view needs field 'plane'");
      const json& p = v["plane"];
      Require(p.contains("normal") && p["normal"].is_array() && p["normal"].size() == 3, vctx,
              "field 'plane.normal' must be [nx, ny, nz]");
      Eigen::Vector3d n;
      for (int k = 0; k < 3; ++k) {
        Require(p["normal"][k].is_number(), vctx, "field 'plane.normal' must hold numbers");
        n[k] = p["normal"][k].get<double>();
      }
      Require(std::abs(n.norm() - 1.0) < 1e-3, vctx, "field 'plane.normal' must be a unit vector");
      const double d = GetNumber(p, "d", vctx + ": plane");
      // d is the distance from the camera centre to the plane along the normal (mm): a mirror
      // through or behind the camera centre reflects nothing the camera sees.
      Require(d > 0, vctx,
              "field 'plane.d' = " + std::to_string(d) +
                  " must be positive (mm from the camera centre to the mirror, along 'normal')");
      Require(d <= kMaxMirrorDistanceMm, vctx,
              "field 'plane.d' = " + std::to_string(d) + " mm is absurdly far (more than " +
                  std::to_string(static_cast<int>(kMaxMirrorDistanceMm)) + " mm)");
      MirrorPlane plane{n, d};
      view.plane = plane.Canonical();
    } else {
      Require(!v.contains("plane"), vctx, "a non-mirror view has no 'plane'");
    }
    rig.views.push_back(view);
  }
  // Informative: entries that are no finite non-negative number are left out, not refused.
  if (j.contains("stddev") && j["stddev"].is_object()) {
    auto keep = [&rig](const std::string& name, const json& v) {
      if (v.is_number() && std::isfinite(v.get<double>()) && v.get<double>() >= 0)
        rig.stddev[name] = v.get<double>();
    };
    for (auto it = j["stddev"].begin(); it != j["stddev"].end(); ++it) {
      if (it.value().is_object())
        for (auto jt = it.value().begin(); jt != it.value().end(); ++jt)
          keep(it.key() + "." + jt.key(), jt.value());
      else
        keep(it.key(), it.value());
    }
  }
  // Informative too: a covariance that is not a finite square matrix over named parameters is
  // left out.
  if (j.contains("covariance") && j["covariance"].is_object() &&
      j["covariance"].contains("parameters") && j["covariance"]["parameters"].is_array() &&
      j["covariance"].contains("matrix") && j["covariance"]["matrix"].is_array()) {
    const json& names = j["covariance"]["parameters"];
    const json& rows = j["covariance"]["matrix"];
    const size_t n = names.size();
    bool ok = n > 0 && n <= 64 && rows.size() == n;
    std::vector<std::string> parameters;
    std::vector<double> matrix;
    for (size_t i = 0; ok && i < n; ++i) {
      ok = names[i].is_string() && rows[i].is_array() && rows[i].size() == n;
      if (ok) parameters.push_back(names[i].get<std::string>());
      for (size_t k = 0; ok && k < n; ++k) {
        ok = rows[i][k].is_number() && std::isfinite(rows[i][k].get<double>());
        if (ok) matrix.push_back(rows[i][k].get<double>());
      }
    }
    if (ok) rig.covariance_parameters = std::move(parameters), rig.covariance = std::move(matrix);
  }
  return rig;
}

Rig LoadRig(const std::filesystem::path& path) {
  return RigFromJson(ReadJsonFile(path), path.string());
}

IntrinsicsFile LoadIntrinsicsFile(const std::filesystem::path& path) {
  const json j = ReadJsonFile(path);
  const std::string ctx = path.string();
  Require(j.is_object() && j.contains("camera") && j["camera"].is_object(), ctx,
          "field 'camera' is missing");
  IntrinsicsFile f;
  json probe = {{"image_size", {1, 1}},
                {"camera", j["camera"]},
                {"views", {{{"name", "front"}, {"mirror", false}}}}};
  if (j.contains("image_size")) probe["image_size"] = j["image_size"];
  const Rig rig = RigFromJson(probe, ctx);
  f.camera = rig.camera;
  if (j.contains("image_size")) f.image_size = rig.image_size;
  return f;
}

json RigToJson(const Rig& rig) {
  json j;
  j["image_size"] = {rig.image_size.width, rig.image_size.height};
  j["camera"] = {{"fx", rig.camera.fx},
                 {"fy", rig.camera.fy},
                 {"cx", rig.camera.cx},
                 {"cy", rig.camera.cy},
                 {"dist", rig.camera.dist}};
  json views = json::array();
  for (const RigView& v : rig.views) {
    json jv = {{"name", v.name}, {"mirror", v.mirror}};
    if (v.mirror && v.plane) {
      MirrorPlane p = v.plane->Canonical();
      jv["plane"] = {{"normal", {p.normal.x(), p.normal.y(), p.normal.z()}}, {"d", p.d_mm}};
    }
    views.push_back(jv);
  }
  j["views"] = views;
  if (!rig.stddev.empty()) {
    json sd = json::object();
    for (const auto& [name, value] : rig.stddev) {
      const auto dot = name.find('.');
      if (dot == std::string::npos) sd[name] = value;
      else sd[name.substr(0, dot)][name.substr(dot + 1)] = value;
    }
    j["stddev"] = sd;
  }
  const size_t n = rig.covariance_parameters.size();
  if (n > 0 && rig.covariance.size() == n * n) {
    json rows = json::array();
    for (size_t i = 0; i < n; ++i)
      rows.push_back(std::vector<double>(rig.covariance.begin() + i * n, rig.covariance.begin() + (i + 1) * n));
    j["covariance"] = {{"parameters", rig.covariance_parameters}, {"matrix", rows}};
  }
  return j;
}

}  // namespace mirrorcap
