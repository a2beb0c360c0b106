// Mirror-rig calibration against the simulator's ground truth, OpenCV's own calibration on
// real photos, and the error paths.

#include <cmath>
#include <memory>
#include <filesystem>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "calib_memory_source.h"
#include "mirrorcap/calib/calibration.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/sim/simulator.h"

namespace fs = std::filesystem;
using namespace mirrorcap;

namespace {

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180 / M_PI;
}

// RMS distance of every detected corner to the nearest true corner of its view: the corner
// noise the images allow, against which the adjustment's RMS is judged.
double DetectionNoiseRms(const std::vector<FrameDetections>& dets, const sim::CalibTake& take) {
  double sum = 0;
  int n = 0;
  for (const auto& fd : dets) {
    for (const auto& [v, det] : fd.views) {
      const auto& truth = take.frames[fd.frame].views[v].corners;
      for (const auto& p : det.px) {
        double best = 1e18;
        for (const auto& q : truth) best = std::min(best, std::hypot(p.x - q.x, p.y - q.y));
        sum += best * best;
        ++n;
      }
    }
  }
  return std::sqrt(sum / std::max(1, n));
}

struct RigCase {
  const char* name;
  int width, height;
  double mirror_angle_deg;
  double noise_sigma;
  unsigned seed;
};

void PrintTo(const RigCase& c, std::ostream* os) { *os << c.name; }

class SimulatedRigCalibration : public ::testing::TestWithParam<RigCase> {};

TEST_P(SimulatedRigCalibration, RecoversTheRigWithinTolerance) {
  const RigCase& c = GetParam();
  sim::RigOptions rig;
  rig.width_px = c.width;
  rig.height_px = c.height;
  rig.left_mirror_angle_deg = c.mirror_angle_deg;
  rig.right_mirror_angle_deg = c.mirror_angle_deg + 2;  // a rig is never quite symmetric
  sim::RenderOptions render;
  render.supersample = 4;
  render.noise_sigma = c.noise_sigma;
  render.seed = c.seed;
  sim::CalibTakeOptions calib;
  calib.frames = 30;
  calib.square_mm = 15;
  const sim::CalibTake take = sim::RenderCalibTake(rig, render, calib);
  const Rig& truth = take.rig.rig;

  testutil::MemorySource source(take.images);
  CalibrationOptions options;
  options.target = ParseTargetSpec("chessboard:9x6:15");
  auto detections = DetectTargets(source, take.rig.layout, options.target, 2);
  CalibrationResult result = CalibrateRig(detections, take.rig.layout, options);
  const Rig& est = result.rig;

  const double fx_err = std::abs(est.camera.fx - truth.camera.fx) / truth.camera.fx;
  const double fy_err = std::abs(est.camera.fy - truth.camera.fy) / truth.camera.fy;
  std::printf("[%s] fx err %.4f %%, fy err %.4f %%, cx err %.3f px, cy err %.3f px, frames %d\n",
              c.name, 100 * fx_err, 100 * fy_err, est.camera.cx - truth.camera.cx,
              est.camera.cy - truth.camera.cy, result.frames_used);
  EXPECT_LT(fx_err, 0.002);
  EXPECT_LT(fy_err, 0.002);
  EXPECT_LT(std::abs(est.camera.cx - truth.camera.cx), 1.0);
  EXPECT_LT(std::abs(est.camera.cy - truth.camera.cy), 1.0);
  for (int v = 1; v < 3; ++v) {
    const MirrorPlane& pt = *truth.views[v].plane;
    const MirrorPlane& pe = *est.views[v].plane;
    const double angle = AngleDeg(pt.normal, pe.normal);
    std::printf("[%s] %s: normal err %.4f deg, d err %.3f mm, RMS %.3f px, stddev normal %.4f deg d %.3f mm\n",
                c.name, truth.views[v].name.c_str(), angle, pe.d_mm - pt.d_mm,
                result.rms_px.at(truth.views[v].name),
                result.stddev.at(truth.views[v].name + ".normal_deg"),
                result.stddev.at(truth.views[v].name + ".d_mm"));
    EXPECT_EQ(est.views[v].name, truth.views[v].name);
    EXPECT_LT(angle, 0.05) << truth.views[v].name;
    EXPECT_LT(std::abs(pe.d_mm - pt.d_mm), 0.5) << truth.views[v].name;
  }
  const double noise_rms = DetectionNoiseRms(detections, take);
  const double rms = result.rms_px.at("all");
  std::printf("[%s] adjustment RMS %.4f px, corner noise RMS %.4f px (ratio %.3f)\n", c.name, rms,
              noise_rms, rms / noise_rms);
  EXPECT_LT(std::abs(rms / noise_rms - 1.0), 0.15);
  EXPECT_GE(result.frames_used, 20);
  // rig.json carries the contract fields.
  nlohmann::json j = result.ToJson();
  EXPECT_EQ(j["image_size"][0], c.width);
  EXPECT_TRUE(j["rms_px"].contains("left"));
  EXPECT_TRUE(j["views"][1].contains("plane"));
  EXPECT_GT(j["views"][2]["plane"]["d"].get<double>(), 0);
  EXPECT_NO_THROW(RigFromJson(j, "rig.json"));
}

INSTANTIATE_TEST_SUITE_P(
    Rigs, SimulatedRigCalibration,
    ::testing::Values(RigCase{"qhd_66deg_noise1.5", 960, 540, 66, 1.5, 1},
                      RigCase{"hd_60deg_noise2.5", 1280, 720, 60, 2.5, 2},
                      RigCase{"hd_72deg_noise0.8", 1280, 720, 72, 0.8, 3}),
    [](const auto& info) {
      std::string n = info.param.name;
      for (char& ch : n) if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
      return n;
    });

// ChArUco boards in the mirrors: flipped before detection, ids exact, partial boards used.
TEST(CharucoCalibration, RecoversTheRigFromMirroredCharucoBoards) {
  sim::RigOptions rig;
  rig.width_px = 960;
  rig.height_px = 540;
  rig.left_mirror_angle_deg = 64;
  rig.right_mirror_angle_deg = 67;
  sim::RenderOptions render;
  render.noise_sigma = 1.5;
  render.seed = 11;
  sim::CalibTakeOptions calib;
  calib.frames = 40;
  sim::ParseBoardSpec("charuco:7x5:20:13:DICT_4X4_50", "test", &calib);
  const sim::CalibTake take = sim::RenderCalibTake(rig, render, calib);
  const Rig& truth = take.rig.rig;
  testutil::MemorySource source(take.images);
  CalibrationOptions options;
  options.target = ParseTargetSpec("charuco:7x5:20:13:DICT_4X4_50");
  auto detections = DetectTargets(source, take.rig.layout, options.target, 2);
  // Every detected id is a corner the truth calls visible in that view, at its true place.
  int corners = 0;
  double worst_px = 0;
  for (const auto& fd : detections) {
    for (const auto& [v, det] : fd.views) {
      const auto& vt = take.frames[fd.frame].views[v];
      for (size_t k = 0; k < det.ids.size(); ++k) {
        ASSERT_TRUE(vt.corner_visible.at(det.ids[k])) << "frame " << fd.frame << " view " << v;
        const cv::Point2d& q = vt.corners[det.ids[k]];
        worst_px = std::max(worst_px, std::hypot(det.px[k].x - q.x, det.px[k].y - q.y));
        ++corners;
      }
    }
  }
  std::printf("[charuco] %d corners, worst %.3f px from truth\n", corners, worst_px);
  EXPECT_LT(worst_px, 0.4);
  CalibrationResult result = CalibrateRig(detections, take.rig.layout, options);
  const double fx_err = std::abs(result.rig.camera.fx - truth.camera.fx) / truth.camera.fx;
  std::printf("[charuco] fx err %.4f %%, RMS %.3f px, frames %d\n", 100 * fx_err,
              result.rms_px.at("all"), result.frames_used);
  EXPECT_LT(fx_err, 0.002);
  for (int v = 1; v < 3; ++v) {
    const double angle = AngleDeg(truth.views[v].plane->normal, result.rig.views[v].plane->normal);
    const double d_err = result.rig.views[v].plane->d_mm - truth.views[v].plane->d_mm;
    std::printf("[charuco] %s: normal err %.4f deg, d err %.3f mm\n", truth.views[v].name.c_str(), angle, d_err);
    EXPECT_LT(angle, 0.05);
    EXPECT_LT(std::abs(d_err), 0.5);
  }
}

// OpenCV's sample chessboard photos (Debian package opencv-doc): `prefix`01..14.jpg.
std::vector<cv::Mat> SamplePhotos(const std::string& prefix) {
  const fs::path data = OPENCV_SAMPLE_DATA;
  std::vector<cv::Mat> photos;
  for (int i = 1; i <= 14; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "%s%02d.jpg", prefix.c_str(), i);
    if (fs::exists(data / name)) photos.push_back(cv::imread((data / name).string()));
  }
  return photos;
}

// OpenCV's sample photos of one set, calibrated intrinsics-only (skips without opencv-doc).
class RealPhotos : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    photos_ = SamplePhotos(GetParam());
    if (photos_.size() < 10) GTEST_SKIP() << "OpenCV sample photos not found in " << OPENCV_SAMPLE_DATA << " (package opencv-doc)";
    source_ = std::make_unique<testutil::MemorySource>(photos_);
    layout_ = WholeImageLayout(source_->FrameSize());
    options_.target = ParseTargetSpec("chessboard:9x6:25");
    detections_ = DetectTargets(*source_, layout_, options_.target, 2);
    result_ = CalibrateRig(detections_, layout_, options_);
  }
  std::vector<cv::Mat> photos_;
  std::unique_ptr<testutil::MemorySource> source_;
  ViewLayout layout_;
  CalibrationOptions options_;
  std::vector<FrameDetections> detections_;
  CalibrationResult result_;
};

// Intrinsics-only mode on OpenCV's real sample photos agrees with cv::calibrateCamera on the
// same detections.
TEST_P(RealPhotos, IntrinsicsOnlyAgreesWithOpenCv) {
  const auto& detections = detections_;
  const CalibrationResult& result = result_;
  const CalibrationOptions& options = options_;
  const testutil::MemorySource& source = *source_;

  std::vector<std::vector<cv::Point3f>> object;
  std::vector<std::vector<cv::Point2f>> image;
  for (const auto& fd : detections) {
    auto it = fd.views.find(0);
    if (it == fd.views.end()) continue;
    object.emplace_back();
    image.emplace_back();
    for (size_t k = 0; k < it->second.ids.size(); ++k) {
      const Eigen::Vector3d X = options.target.CornerPosition(it->second.ids[k]);
      object.back().emplace_back(X.x(), X.y(), 0);
      image.back().emplace_back(it->second.px[k].x, it->second.px[k].y);
    }
  }
  ASSERT_GE(object.size(), 10u);
  cv::Mat K, dist;
  std::vector<cv::Mat> rvecs, tvecs;
  const double cv_rms = cv::calibrateCamera(object, image, source.FrameSize(), K, dist, rvecs, tvecs);
  const double fx = K.at<double>(0, 0), fy = K.at<double>(1, 1);
  std::printf("[%s] ours fx %.3f fy %.3f rms %.4f; OpenCV fx %.3f fy %.3f rms %.4f (frames %d)\n",
              GetParam().c_str(), result.rig.camera.fx, result.rig.camera.fy, result.rms_px.at("all"), fx,
              fy, cv_rms, result.frames_used);
  EXPECT_EQ(result.frames_used, static_cast<int>(object.size()));
  EXPECT_LT(std::abs(result.rig.camera.fx - fx) / fx, 0.005);
  EXPECT_LT(std::abs(result.rig.camera.fy - fy) / fy, 0.005);
  EXPECT_LT(std::abs(result.rms_px.at("all") - cv_rms) / cv_rms, 0.02);
}

// The corner refinement is as precise on real photos as OpenCV's own cv::cornerSubPix at the
// window that suits these photos best (searched here, not assumed): the calibration's RMS on
// our corners is within 5 % of calibrateCamera's RMS on OpenCV's best-window corners.
TEST_P(RealPhotos, CornerRefinementMatchesOpenCvsBestWindow) {
  const std::vector<cv::Mat>& photos = photos_;
  const double ours_rms = result_.rms_px.at("all");

  const cv::Size pattern(9, 6);
  std::vector<cv::Point3f> board;
  for (int r = 0; r < pattern.height; ++r)
    for (int c = 0; c < pattern.width; ++c) board.emplace_back(25.0f * c, 25.0f * r, 0.0f);
  std::vector<cv::Mat> greys;
  std::vector<std::vector<cv::Point2f>> found;
  for (const cv::Mat& photo : photos) {
    cv::Mat grey;
    cv::cvtColor(photo, grey, cv::COLOR_BGR2GRAY);
    std::vector<cv::Point2f> corners;
    if (!cv::findChessboardCorners(grey, pattern, corners,
                                   cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE))
      continue;
    greys.push_back(grey);
    found.push_back(corners);
  }
  ASSERT_GE(found.size(), 10u);
  double best_rms = 1e9;
  int best_half = 0;
  for (int half = 2; half <= 15; ++half) {
    std::vector<std::vector<cv::Point2f>> refined = found;
    for (size_t i = 0; i < refined.size(); ++i)
      cv::cornerSubPix(greys[i], refined[i], {half, half}, {-1, -1},
                       cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 30, 0.01));
    std::vector<std::vector<cv::Point3f>> object(refined.size(), board);
    cv::Mat K, dist;
    std::vector<cv::Mat> rvecs, tvecs;
    const double rms = cv::calibrateCamera(object, refined, greys[0].size(), K, dist, rvecs, tvecs);
    if (rms < best_rms) best_rms = rms, best_half = half;
  }
  std::printf("[%s] ours RMS %.4f px (frames %d); cornerSubPix best RMS %.4f px at winSize %d (frames %zu)\n",
              GetParam().c_str(), ours_rms, result_.frames_used, best_rms, best_half, found.size());
  EXPECT_GE(result_.frames_used, static_cast<int>(found.size()));
  EXPECT_LT(ours_rms, 1.05 * best_rms);
}

INSTANTIATE_TEST_SUITE_P(OpenCvSamples, RealPhotos, ::testing::Values("left", "right"),
                         [](const auto& info) { return info.param; });


// --- Error paths, on detections synthesised from a known rig (no rendering needed). ---

struct SyntheticBoards {
  ViewLayout layout;
  Rig rig;
  std::vector<FrameDetections> detections;
};

// Boards in front of a rig; `tilts_deg` per frame (yaw about y), seen in `views`.
SyntheticBoards MakeBoards(const std::vector<double>& tilts_deg, const std::vector<int>& views) {
  SyntheticBoards s;
  s.rig.image_size = {1280, 720};
  s.rig.camera = {1000, 1000, 640, 360, {0, 0, 0, 0, 0}};
  s.rig.views = {{"front", false, std::nullopt},
                 {"left", true, MirrorPlane{Eigen::Vector3d(-0.91, 0, 0.41).normalized(), 300}},
                 {"right", true, MirrorPlane{Eigen::Vector3d(0.91, 0, 0.41).normalized(), 300}}};
  s.layout.image_size = s.rig.image_size;
  s.layout.views = {{"front", false, {{400, 0}, {880, 0}, {880, 719}, {400, 719}}},
                    {"left", true, {{0, 0}, {399, 0}, {399, 719}, {0, 719}}},
                    {"right", true, {{881, 0}, {1279, 0}, {1279, 719}, {881, 719}}}};
  TargetSpec target = ParseTargetSpec("chessboard:9x6:12");
  for (size_t f = 0; f < tilts_deg.size(); ++f) {
    FrameDetections fd;
    fd.frame = static_cast<int>(f);
    const double a = tilts_deg[f] * M_PI / 180;
    Eigen::Matrix3d R;
    R << std::cos(a), 0, std::sin(a), 0, 1, 0, -std::sin(a), 0, std::cos(a);
    const Eigen::Vector3d t(-48, -30, 550);
    for (int v : views) {
      TargetDetection det;
      det.view = v;
      for (int id = 0; id < target.CornerCount(); ++id) {
        auto uv = s.rig.Project(v, R * target.CornerPosition(id) + t);
        det.ids.push_back(id);
        det.px.emplace_back((*uv)[0], (*uv)[1]);
      }
      fd.views.emplace(v, det);
    }
    s.detections.push_back(fd);
  }
  return s;
}

void ExpectCalibrationError(const SyntheticBoards& s, const std::string& needle) {
  CalibrationOptions options;
  options.target = ParseTargetSpec("chessboard:9x6:12");
  try {
    CalibrateRig(s.detections, s.layout, options);
    ADD_FAILURE() << "expected an error mentioning '" << needle << "'";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

}  // namespace

TEST(CalibrationErrors, BoardNeverSeenInAView) {
  ExpectCalibrationError(MakeBoards({-20, -10, 0, 10, 20, 30}, {0, 1}), "view 'right'");
}

TEST(CalibrationErrors, TooFewFrames) {
  ExpectCalibrationError(MakeBoards({-20, 10}, {0, 1, 2}), "too few usable frames");
}

TEST(CalibrationErrors, ParallelBoardsAreDegenerate) {
  ExpectCalibrationError(MakeBoards({5, 5, 5, 5, 5, 5}, {0, 1, 2}), "degenerate");
}

TEST(CalibrationErrors, MirrorNeverPairedWithFront) {
  SyntheticBoards s = MakeBoards({-20, -10, 0, 10, 20, 30}, {0, 1});
  for (FrameDetections fd : MakeBoards({-15, 5}, {2}).detections) {
    fd.frame += 6;
    s.detections.push_back(fd);
  }
  ExpectCalibrationError(s, "never seen in this mirror and the front view in the same frame");
}

TEST(CalibrationErrors, NoiseFreeSyntheticBoardsAreRecoveredExactly) {
  SyntheticBoards s = MakeBoards({-25, -15, -5, 5, 15, 25, 35}, {0, 1, 2});
  CalibrationOptions options;
  options.target = ParseTargetSpec("chessboard:9x6:12");
  options.fix_distortion = true;
  CalibrationResult r = CalibrateRig(s.detections, s.layout, options);
  EXPECT_LT(r.rms_px.at("all"), 1e-3);
  EXPECT_NEAR(r.rig.camera.fx, 1000, 0.05);
  EXPECT_LT(AngleDeg(r.rig.views[1].plane->normal, s.rig.views[1].plane->normal), 1e-3);
  EXPECT_NEAR(r.rig.views[2].plane->d_mm, 300, 0.01);
}

TEST(TargetSpec, ParsesAndRejects) {
  TargetSpec c = ParseTargetSpec("chessboard:9x6:20");
  EXPECT_EQ(c.CornerCount(), 54);
  EXPECT_EQ(c.ToString(), "chessboard:9x6:20");
  TargetSpec a = ParseTargetSpec("charuco:8x6:15:11.5:DICT_5X5_100");
  EXPECT_EQ(a.CornerCount(), 35);
  EXPECT_DOUBLE_EQ(a.marker_mm, 11.5);
  for (const char* bad : {"chessboard:9x6", "chessboard:2x6:20", "board:9x6:20", "charuco:8x6:15:20:DICT_5X5_100",
                          "chessboard:9x6:-1", "charuco:8x6:15:10"}) {
    EXPECT_THROW(ParseTargetSpec(bad), InputError) << bad;
  }
  // Grid symmetries of a 9x6 board: identity and the half turn, both permutations.
  auto sym = c.GridSymmetries();
  ASSERT_EQ(sym.size(), 2u);
  EXPECT_EQ(sym[1][0], 53);
  EXPECT_EQ(ParseTargetSpec("chessboard:7x7:10").GridSymmetries().size(), 4u);
}
