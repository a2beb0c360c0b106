#include <Eigen/Geometry>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <opencv2/calib3d.hpp>

#include "mirrorcap/calib/calibration.h"
#include "mirrorcap/calib/camera_model.h"
#include "mirrorcap/calib/rig.h"
#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/common/errors.h"
#include "test_util.h"

using namespace mirrorcap;
using nlohmann::json;
namespace fs = std::filesystem;

namespace {
Rig ExampleRig() {
  Rig rig;
  rig.image_size = {1280, 720};
  rig.camera = {1100, 1102, 641.5, 358.2, {-0.12, 0.05, 0.001, -0.0005, 0.01}};
  rig.views.push_back({"front", false, std::nullopt});
  rig.views.push_back({"left", true, MirrorPlane{Eigen::Vector3d(0.8, 0, -0.6).normalized(), 200}});
  rig.views.push_back({"right", true, MirrorPlane{Eigen::Vector3d(-0.8, 0, -0.6).normalized(), 200}});
  return rig;
}
}  // namespace

TEST(CameraModel, MatchesOpenCvProjectPoints) {
  Rig rig = ExampleRig();
  cv::Matx33d K(rig.camera.fx, 0, rig.camera.cx, 0, rig.camera.fy, rig.camera.cy, 0, 0, 1);
  std::vector<double> dist(rig.camera.dist.begin(), rig.camera.dist.end());
  std::vector<cv::Point3d> pts{{0, 0, 500}, {120, -80, 450}, {-200, 150, 700}, {10, 300, 600}};
  std::vector<cv::Point2d> expected;
  cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, dist, expected);
  for (size_t i = 0; i < pts.size(); ++i) {
    auto uv = rig.Project(0, {pts[i].x, pts[i].y, pts[i].z});
    ASSERT_TRUE(uv);
    EXPECT_NEAR((*uv)[0], expected[i].x, 1e-9);
    EXPECT_NEAR((*uv)[1], expected[i].y, 1e-9);
  }
  EXPECT_FALSE(rig.Project(0, {0, 0, -10}));
}

TEST(MirrorPlane, ReflectionIsAnInvolutionAndKeepsThePlane) {
  MirrorPlane plane{Eigen::Vector3d(0.6, 0.0, -0.8), 150};
  Eigen::Vector3d x(30, -20, 500);
  Eigen::Vector3d r = plane.Reflect(x);
  EXPECT_NEAR((plane.Reflect(r) - x).norm(), 0, 1e-9);
  // The midpoint lies on the plane, and the segment is along the normal.
  EXPECT_NEAR(plane.normal.dot((x + r) / 2) - plane.d_mm, 0, 1e-9);
  EXPECT_NEAR((r - x).normalized().cross(plane.normal).norm(), 0, 1e-9);
  // Template version agrees.
  double out[3];
  ReflectAcrossPlane(plane.normal.data(), plane.d_mm, x.data(), out);
  EXPECT_NEAR(out[0], r[0], 1e-12);
  // Canonical form has d >= 0 and reflects the same.
  MirrorPlane flipped{-plane.normal, -plane.d_mm};
  MirrorPlane canon = flipped.Canonical();
  EXPECT_GE(canon.d_mm, 0);
  EXPECT_NEAR((canon.Reflect(x) - r).norm(), 0, 1e-9);
}

TEST(RigJson, RoundTrips) {
  Rig rig = ExampleRig();
  json j = RigToJson(rig);
  Rig back = RigFromJson(j, "test");
  EXPECT_EQ(back.image_size, rig.image_size);
  EXPECT_DOUBLE_EQ(back.camera.fx, rig.camera.fx);
  EXPECT_DOUBLE_EQ(back.camera.dist[3], rig.camera.dist[3]);
  ASSERT_EQ(back.views.size(), 3u);
  EXPECT_TRUE(back.views[1].mirror);
  EXPECT_NEAR((back.views[1].plane->normal - rig.views[1].plane->normal).norm(), 0, 1e-12);
  EXPECT_GT(back.views[2].plane->d_mm, 0);
  EXPECT_EQ(j["views"][0].count("plane"), 0u);
}

TEST(RigJson, RejectsBadFieldsNamingThem) {
  json j = RigToJson(ExampleRig());
  auto expect_error = [](json bad, const std::string& needle) {
    try {
      RigFromJson(bad, "rig.json");
      ADD_FAILURE() << "expected an error mentioning " << needle;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  json a = j; a["camera"].erase("fx"); expect_error(a, "fx");
  json b = j; b["camera"]["dist"] = {1, 2}; expect_error(b, "dist");
  json c = j; c["views"][1].erase("plane"); expect_error(c, "plane");
  json d = j; d["views"][1]["plane"]["normal"] = {1, 1, 0}; expect_error(d, "unit");
  json e = j; e["image_size"] = {0, 10}; expect_error(e, "image_size");
  json f = j; f["views"][2]["name"] = "left"; expect_error(f, "duplicate");
}

// Issue 18: a rig with d <= 0, a principal point far outside the image, absurd distortion or
// an unsafe view name is refused, naming the field.
TEST(RigJson, RejectsAbsurdValuesNamingTheField) {
  json j = RigToJson(ExampleRig());
  auto expect_error = [](json bad, const std::string& needle) {
    try {
      RigFromJson(bad, "rig.json");
      ADD_FAILURE() << "expected an error mentioning " << needle;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  json a = j; a["views"][1]["plane"]["d"] = 0.0; expect_error(a, "plane.d");
  json b = j; b["views"][1]["plane"]["d"] = -300.0; expect_error(b, "plane.d");
  json c = j; c["camera"]["cx"] = 1e9; expect_error(c, "'cx'");
  json d = j; d["camera"]["cy"] = -2000.0; expect_error(d, "'cy'");
  json e = j; e["camera"]["dist"][0] = 1e6; expect_error(e, "k1");
  json f = j; f["camera"]["dist"][3] = 5.0; expect_error(f, "p2");
  json g = j; g["views"][0]["name"] = "../escaped"; expect_error(g, "'name'");
  json h = j; h["camera"]["fx"] = 1e12; expect_error(h, "fx");
  json k = j; k["image_size"] = {100000, 720}; expect_error(k, "image_size");
  // Unknown image size (the CLI's probe for a camera-only --intrinsics file) keeps cx, fx.
  json probe = j; probe["image_size"] = {1, 1};
  EXPECT_NO_THROW(RigFromJson(probe, "cam.json"));
}

// Issue 18: --intrinsics of another image size are refused (field named) before anything is
// adjusted, fixed or not; the CLI passes IntrinsicsFile::image_size as
// known_intrinsics_image_size.
TEST(RigJson, IntrinsicsOfAnotherImageSizeAreRefused) {
  const fs::path dir = test_util::ScratchDir("rig_intrinsics");
  json j = RigToJson(ExampleRig());
  WriteJsonAtomic(dir / "cam.json", j);
  IntrinsicsFile f = LoadIntrinsicsFile(dir / "cam.json");
  ASSERT_TRUE(f.image_size.has_value());
  EXPECT_EQ(*f.image_size, cv::Size(1280, 720));
  json camera_only = {{"camera", j["camera"]}};
  WriteJsonAtomic(dir / "camera_only.json", camera_only);
  EXPECT_FALSE(LoadIntrinsicsFile(dir / "camera_only.json").image_size.has_value());

  CalibrationOptions options;
  options.known_intrinsics = f.camera;
  options.known_intrinsics_image_size = f.image_size;
  options.fix_intrinsics = true;
  const ViewLayout layout = WholeImageLayout({640, 360});
  try {
    CalibrateRig({}, layout, options);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("'image_size' 1280x720 differs from the frames' 640x360"),
              std::string::npos) << e.what();
  }
}
