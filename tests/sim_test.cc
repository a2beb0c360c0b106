// Self-consistency of the simulated mirror rig (fixtures/): rendered chessboard corners and
// markers are re-detected where the ground truth says, the ratio truth is exact at frame 0,
// reflections and visibility agree with the rig model, and bad options are refused.
#include <unistd.h>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <tuple>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/aruco/charuco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "mirrorcap/calib/camera_model.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/sim/simulator.h"

namespace mirrorcap::sim {
namespace {

cv::Mat PolygonMask(const ViewLayout& layout, int view) {
  cv::Mat mask = cv::Mat::zeros(layout.image_size, CV_8U);
  std::vector<cv::Point> poly;
  for (const auto& p : layout.views[view].polygon)
    poly.emplace_back(int(std::lround(p.x)), int(std::lround(p.y)));
  cv::fillPoly(mask, std::vector<std::vector<cv::Point>>{poly}, cv::Scalar(255));
  return mask;
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

struct CornerStats {
  int complete_views = 0, detected_views = 0;
  std::vector<double> errors;
};

// Detects the board in every view the truth calls complete (mirror views flipped first) and
// matches each detected corner to the nearest true corner.
CornerStats CheckCorners(const CalibTake& take) {
  CornerStats st;
  const cv::Size pattern(take.options.board_cols, take.options.board_rows);
  for (size_t f = 0; f < take.frames.size(); ++f) {
    cv::Mat gray;
    cv::cvtColor(take.images[f], gray, cv::COLOR_BGR2GRAY);
    for (size_t v = 0; v < take.frames[f].views.size(); ++v) {
      const BoardViewTruth& vt = take.frames[f].views[v];
      if (!vt.complete) continue;
      ++st.complete_views;
      const cv::Mat mask = PolygonMask(take.rig.layout, int(v));
      cv::Mat view(gray.size(), CV_8U, cv::Scalar(90));
      gray.copyTo(view, mask);
      const cv::Rect roi = cv::boundingRect(mask) & cv::Rect(cv::Point(0, 0), gray.size());
      cv::Mat crop = view(roi).clone();
      const bool mirror = take.rig.rig.views[v].mirror;
      if (mirror) cv::flip(crop, crop, 1);
      std::vector<cv::Point2f> found;
      if (!cv::findChessboardCorners(crop, pattern, found,
                                     cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE))
        continue;
      // A refinement window smaller than the squares (mirror views foreshorten them).
      double spacing = 1e9;
      for (int r = 0; r < pattern.height; ++r)
        for (int c = 0; c + 1 < pattern.width; ++c)
          spacing = std::min(spacing, double(cv::norm(found[r * pattern.width + c + 1] -
                                                      found[r * pattern.width + c])));
      const int win = std::clamp(int(0.3 * spacing), 2, 5);
      cv::cornerSubPix(crop, found, cv::Size(win, win), cv::Size(-1, -1),
                       cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 100, 1e-4));
      ++st.detected_views;
      for (const auto& p : found) {
        const cv::Point2d full(mirror ? roi.x + (roi.width - 1) - p.x : roi.x + p.x, roi.y + p.y);
        double best = 1e9;
        for (const auto& c : vt.corners) best = std::min(best, cv::norm(full - c));
        st.errors.push_back(best);
        if (best > 0.3)
          std::printf("[sim]   frame %zu view %zu: corner error %.3f px\n", f, v, best);
      }
    }
  }
  return st;
}

TEST(SimCalib, ChessboardCornersMatchTruthOnTwoRigs) {
  struct Case {
    int w, h;
    double angle, tilt;
    unsigned seed;
  };
  for (const Case c : {Case{640, 360, 66, 0, 1}, Case{800, 450, 60, 4, 7}}) {
    RigOptions rig;
    rig.width_px = c.w;
    rig.height_px = c.h;
    rig.left_mirror_angle_deg = c.angle;
    rig.right_mirror_angle_deg = c.angle + 2;
    rig.mirror_tilt_deg = c.tilt;
    RenderOptions render;
    render.supersample = 4;
    render.seed = c.seed;
    CalibTakeOptions calib;
    calib.frames = 6;
    const CalibTake take = RenderCalibTake(rig, render, calib);
    ASSERT_EQ(take.images.size(), 6u);
    int seen[3] = {0, 0, 0};
    for (const auto& f : take.frames)
      for (int v = 0; v < 3; ++v) seen[v] += f.views[v].visible;
    EXPECT_GE(seen[0], 3);
    EXPECT_GE(seen[1], 2);
    EXPECT_GE(seen[2], 2);
    const CornerStats st = CheckCorners(take);
    double rms = 0, max = 0;
    for (double e : st.errors) {
      rms += e * e;
      max = std::max(max, e);
    }
    rms = st.errors.empty() ? 0 : std::sqrt(rms / st.errors.size());
    std::printf("[sim] %dx%d angle %.0f: board complete in %d views, detected in %d, %zu corners: "
                "median %.3f px, rms %.3f px, max %.3f px\n",
                c.w, c.h, c.angle, st.complete_views, st.detected_views, st.errors.size(),
                Median(st.errors), rms, max);
    EXPECT_GE(st.detected_views, st.complete_views * 2 / 3);
    EXPECT_GT(st.errors.size(), 100u);
    EXPECT_LT(max, 0.3) << "a detected corner is more than 0.3 px from its truth";
  }
}

// Largest per-pixel difference (8-bit levels) between two takes' frames, and how many pixels
// differ at all.
std::pair<double, long> FrameDifference(const std::vector<cv::Mat>& a, const std::vector<cv::Mat>& b) {
  double worst = 0;
  long differing = 0;
  for (size_t f = 0; f < a.size(); ++f) {
    cv::Mat d;
    cv::absdiff(a[f], b[f], d);
    worst = std::max(worst, cv::norm(d, cv::NORM_INF));
    cv::Mat any;
    cv::transform(d, any, cv::Matx13f(1, 1, 1));
    differing += cv::countNonZero(any);
  }
  return {worst, differing};
}

double CpuSeconds() { return double(std::clock()) / CLOCKS_PER_SEC; }

// The adaptive renderer against the reference (S x S everywhere): same pictures up to
// rounding, in a fraction of the time.
TEST(SimRender, AdaptiveSupersamplingMatchesReference) {
  RigOptions rig;
  rig.width_px = 480;
  rig.height_px = 270;
  rig.mirror_tilt_deg = 2;
  RenderOptions reference;
  reference.noise_sigma = 0;
  reference.adaptive = false;
  RenderOptions adaptive = reference;
  adaptive.adaptive = true;
  CalibTakeOptions calib;
  calib.frames = 3;
  calib.pose_attempts = 10;
  double t0 = CpuSeconds();
  const CalibTake ref_calib = RenderCalibTake(rig, reference, calib);
  double t1 = CpuSeconds();
  const CalibTake ada_calib = RenderCalibTake(rig, adaptive, calib);
  double t2 = CpuSeconds();
  auto [worst, differing] = FrameDifference(ref_calib.images, ada_calib.images);
  const long pixels = long(rig.width_px) * rig.height_px * calib.frames;
  std::printf("[sim] calib 480x270 x3: reference %.2f s CPU, adaptive %.2f s CPU; max difference "
              "%.0f levels, %ld of %ld pixels differ\n", t1 - t0, t2 - t1, worst, differing, pixels);
  EXPECT_LE(worst, 1.0);
  EXPECT_LT(differing, pixels / 1000);
  EXPECT_LT(t2 - t1, 0.5 * (t1 - t0));

  FaceTakeOptions face;
  face.frames = 2;
  face.markers = 30;
  t0 = CpuSeconds();
  const FaceTake ref_face = RenderFaceTake(rig, reference, face);
  t1 = CpuSeconds();
  const FaceTake ada_face = RenderFaceTake(rig, adaptive, face);
  t2 = CpuSeconds();
  std::tie(worst, differing) = FrameDifference(ref_face.images, ada_face.images);
  const long face_pixels = long(rig.width_px) * rig.height_px * face.frames;
  std::printf("[sim] face 480x270 x2: reference %.2f s CPU, adaptive %.2f s CPU; max difference "
              "%.0f levels, %ld of %ld pixels differ\n", t1 - t0, t2 - t1, worst, differing, face_pixels);
  EXPECT_LE(worst, 1.0);
  EXPECT_LT(differing, face_pixels / 100);
}

// ChArUco: OpenCV's own detector finds the rendered markers in the front view and in the
// flipped mirror views, and its interpolated corners carry the truth's ids, within 0.3 px.
TEST(SimCalib, CharucoCornersMatchTruthIds) {
  RigOptions rig;
  rig.width_px = 1280;
  rig.height_px = 720;
  rig.left_mirror_angle_deg = 66;
  rig.right_mirror_angle_deg = 68;
  RenderOptions render;
  render.seed = 5;
  CalibTakeOptions calib;
  calib.frames = 4;
  ParseBoardSpec("charuco:7x5:20:13:DICT_4X4_50", "board", &calib);
  ASSERT_EQ(calib.board, CalibTakeOptions::Board::kCharuco);
  const CalibTake take = RenderCalibTake(rig, render, calib);
  ASSERT_EQ(take.board_points_mm.size(), 24u);
  const auto dict = cv::aruco::getPredefinedDictionary(cv::aruco::DICT_4X4_50);
  const auto board = cv::aruco::CharucoBoard::create(7, 5, 20.f, 13.f, dict);
  // The truth's board frame is OpenCV's shifted by (-square, -square).
  for (size_t id = 0; id < take.board_points_mm.size(); ++id) {
    EXPECT_NEAR(take.board_points_mm[id].x(), board->chessboardCorners[id].x - 20, 1e-9);
    EXPECT_NEAR(take.board_points_mm[id].y(), board->chessboardCorners[id].y - 20, 1e-9);
  }
  std::vector<double> errors;
  int views_with_corners[3] = {0, 0, 0};
  for (size_t f = 0; f < take.frames.size(); ++f) {
    cv::Mat gray;
    cv::cvtColor(take.images[f], gray, cv::COLOR_BGR2GRAY);
    for (int v = 0; v < 3; ++v) {
      const BoardViewTruth& vt = take.frames[f].views[v];
      const cv::Mat mask = PolygonMask(take.rig.layout, v);
      cv::Mat view(gray.size(), CV_8U, cv::Scalar(90));
      gray.copyTo(view, mask);
      const cv::Rect roi = cv::boundingRect(mask);
      cv::Mat crop = view(roi).clone();
      const bool mirror = take.rig.rig.views[v].mirror;
      if (mirror) cv::flip(crop, crop, 1);
      std::vector<int> marker_ids, ids;
      std::vector<std::vector<cv::Point2f>> marker_corners;
      cv::aruco::detectMarkers(crop, dict, marker_corners, marker_ids);
      if (marker_ids.size() < 2) continue;
      std::vector<cv::Point2f> corners;
      cv::aruco::interpolateCornersCharuco(marker_corners, marker_ids, crop, board, corners, ids);
      if (ids.size() >= 6) ++views_with_corners[v];
      // interpolateCornersCharuco starts from the marker contours (biased by about half a
      // pixel); refine as for the chessboard, with a window that stays off the markers (they
      // are 3.5 mm from the corner, 0.175 of a square).
      double spacing = 1e9;
      for (size_t i = 0; i < corners.size(); ++i)
        for (size_t k = i + 1; k < corners.size(); ++k)
          spacing = std::min(spacing, double(cv::norm(corners[i] - corners[k])));
      if (!corners.empty())
        cv::cornerSubPix(crop, corners, cv::Size(std::clamp(int(0.15 * spacing), 2, 5), std::clamp(int(0.15 * spacing), 2, 5)),
                         cv::Size(-1, -1),
                         cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 100, 1e-4));
      for (size_t i = 0; i < ids.size(); ++i) {
        const cv::Point2d full(mirror ? roi.x + (roi.width - 1) - corners[i].x : roi.x + corners[i].x,
                               roi.y + corners[i].y);
        ASSERT_GE(ids[i], 0);
        ASSERT_LT(ids[i], int(vt.corners.size()));
        const double e = cv::norm(full - vt.corners[ids[i]]);
        EXPECT_TRUE(vt.corner_visible[ids[i]]) << "frame " << f << " view " << v << " id " << ids[i];
        if (e > 0.3) std::printf("[sim]   charuco frame %zu view %d id %d: error %.3f px\n", f, v, ids[i], e);
        errors.push_back(e);
      }
    }
  }
  const double max = errors.empty() ? 0 : *std::max_element(errors.begin(), errors.end());
  std::printf("[sim] charuco 7x5 1280x720: corners found in front %d, left %d, right %d views; %zu "
              "corners: median %.3f px, max %.3f px\n", views_with_corners[0], views_with_corners[1],
              views_with_corners[2], errors.size(), Median(errors), max);
  EXPECT_GE(views_with_corners[0], 3);
  EXPECT_GE(views_with_corners[1] + views_with_corners[2], 2);
  EXPECT_GT(errors.size(), 80u);
  EXPECT_LT(max, 0.3);
}

TEST(SimRig, ReflectionLayoutAndRayConsistency) {
  RigOptions o;
  o.width_px = 640;
  o.height_px = 360;
  o.mirror_tilt_deg = 3;
  const SimRig rig = BuildSimRig(o);
  std::string why;
  EXPECT_TRUE(ValidateLayout(rig.layout, &why)) << why;
  ASSERT_EQ(rig.rig.views.size(), 3u);
  EXPECT_EQ(rig.rig.views[1].name, "left");
  EXPECT_EQ(rig.rig.views[2].name, "right");
  // Left mirror polygon is on the image's left, right on its right.
  EXPECT_LT(rig.layout.views[1].polygon[0].x, rig.layout.views[0].polygon[0].x);
  EXPECT_GT(rig.layout.views[2].polygon[0].x, rig.layout.views[0].polygon[1].x);
  // The planes in the rig are the simulated mirrors'; the camera is on the reflective side.
  for (int m = 0; m < 2; ++m) {
    const MirrorPlane& p = *rig.rig.views[1 + m].plane;
    EXPECT_NEAR(p.normal.norm(), 1.0, 1e-12);
    EXPECT_GE(p.d_mm, 0);
    EXPECT_NEAR(p.normal.dot(rig.mirrors[m].center_mm), p.d_mm, 1e-9);
    const Eigen::Vector3d x(10, -20, 580);
    const auto uv = rig.rig.Project(1 + m, x);
    ASSERT_TRUE(uv);
    // The reflected camera ray through the projection passes through x.
    const Eigen::Vector3d d = PixelRay(rig.rig.camera, cv::Point2d((*uv)[0], (*uv)[1]));
    const Eigen::Vector3d xr = p.Reflect(x);
    EXPECT_LT((xr - xr.dot(d) * d).norm(), 1e-6);
  }
  // PixelRay inverts the distortion everywhere in the image.
  const auto K = rig.rig.camera.Packed();
  for (double u : {0.0, 100.3, 319.5, 639.0})
    for (double v : {0.0, 180.2, 359.0}) {
      const Eigen::Vector3d d = PixelRay(rig.rig.camera, cv::Point2d(u, v));
      double px[2];
      ASSERT_TRUE(ProjectCameraPoint(K.data(), d.data(), px));
      EXPECT_NEAR(px[0], u, 1e-9);
      EXPECT_NEAR(px[1], v, 1e-9);
    }
}

TEST(SimFace, MarkersRatioAndVisibility) {
  RigOptions rig;
  rig.width_px = 800;
  rig.height_px = 450;
  rig.left_mirror_angle_deg = rig.right_mirror_angle_deg = 64;
  RenderOptions render;
  render.supersample = 4;
  render.seed = 3;
  FaceTakeOptions face;
  face.frames = 3;
  face.markers = 50;
  face.marker_radius_mm = 3.0;
  const FaceTake take = RenderFaceTake(rig, render, face);
  ASSERT_EQ(take.frames.size(), 3u);
  ASSERT_EQ(take.labels.size(), 50u);
  EXPECT_EQ(take.labels[0], "M00");

  // Markers: colour threshold, intensity-weighted centroid per blob, nearest to the truth.
  std::vector<double> errors;
  int matched = 0, candidates = 0;
  for (int f = 0; f < 3; ++f) {
    std::vector<cv::Mat> ch;
    cv::split(take.images[f], ch);
    // Chromaticity (G - max(R, B)) / (B + G + R): shading cancels, so the weights are the
    // marker's coverage of the pixel, not its brightness.
    cv::Mat b, g, r, score, chroma;
    ch[0].convertTo(b, CV_32F);
    ch[1].convertTo(g, CV_32F);
    ch[2].convertTo(r, CV_32F);
    score = g - cv::max(b, r);
    cv::divide(score, b + g + r + 1.0f, chroma);
    for (int v = 0; v < 3; ++v) {
      const cv::Mat mask = PolygonMask(take.rig.layout, v);
      cv::Mat blobs = (score > 40) & mask;
      cv::Mat labels;
      const int n = cv::connectedComponents(blobs, labels, 8, CV_32S);
      std::vector<cv::Point2d> centroids;
      for (int b = 1; b < n; ++b) {
        const cv::Rect box = cv::boundingRect(labels == b);
        const cv::Rect grown = cv::Rect(box.x - 2, box.y - 2, box.width + 4, box.height + 4) &
                               cv::Rect(cv::Point(0, 0), score.size());
        double sw = 0, sx = 0, sy = 0;
        for (int y = grown.y; y < grown.br().y; ++y)
          for (int x = grown.x; x < grown.br().x; ++x) {
            const double w = std::clamp((chroma.at<float>(y, x) + 0.05) / 0.6, 0.0, 1.0);
            sw += w;
            sx += w * x;
            sy += w * y;
          }
        centroids.emplace_back(sx / sw, sy / sw);
      }
      for (const MarkerFrameTruth& mt : take.frames[f].markers) {
        const MarkerViewTruth& vt = mt.views[v];
        if (vt.visibility != MarkerVisibility::kVisible) continue;
        // Visible markers project inside their view's polygon.
        EXPECT_EQ(mask.at<uchar>(cv::Point(int(std::lround(vt.center_px.x)), int(std::lround(vt.center_px.y)))), 255);
        // And consistently with the rig model (reflection for mirror views).
        const auto uv = take.rig.rig.Project(v, mt.center_mm);
        ASSERT_TRUE(uv);
        EXPECT_NEAR((*uv)[0], vt.center_px.x, 1e-9);
        if (vt.cos_view < 0.6) continue;  // grazing dots: centroid bias, not a truth error
        ++candidates;
        double best = 1e9;
        for (const auto& c : centroids) best = std::min(best, cv::norm(c - vt.center_px));
        if (best > 0.3)
          std::printf("[sim]   frame %d view %d marker %d at (%.1f, %.1f): error %.3f px (cos %.2f)\n", f,
                      v, int(&mt - &take.frames[f].markers[0]), vt.center_px.x, vt.center_px.y, best,
                      vt.cos_view);
        if (best < 2) {
          ++matched;
          errors.push_back(best);
        }
      }
    }
  }
  const double max = errors.empty() ? 0 : *std::max_element(errors.begin(), errors.end());
  std::printf("[sim] markers: %d fully visible (cos > 0.6), %d matched: median %.3f px, max %.3f px\n",
              candidates, matched, Median(errors), max);
  EXPECT_GT(candidates, 60);
  EXPECT_GE(matched, candidates * 95 / 100);
  EXPECT_LT(Median(errors), 0.15);
  EXPECT_LT(max, 0.3);

  // Markers seen in several views; the frame-0 pose is the identity.
  int in_front = 0, in_mirror = 0;
  for (const auto& mt : take.frames[0].markers) {
    in_front += mt.views[0].visibility == MarkerVisibility::kVisible;
    in_mirror += mt.views[1].visibility == MarkerVisibility::kVisible ||
                 mt.views[2].visibility == MarkerVisibility::kVisible;
  }
  EXPECT_GT(in_front, 40);
  EXPECT_GT(in_mirror, 20);
  EXPECT_TRUE(take.frames[0].R_head_to_cam.isIdentity(0));

  // Ratio truth: exactly 1 at frame 0; < 1 in wrinkle grooves at the last frame.
  const cv::Mat& r0 = take.frames[0].ratio;
  ASSERT_FALSE(r0.empty());
  EXPECT_EQ(cv::countNonZero(r0.reshape(1) != 1.0f), 0);
  EXPECT_GT(cv::countNonZero(take.face_mask), 5000);
  EXPECT_GT(cv::countNonZero(take.marker_mask), 200);
  EXPECT_EQ(cv::countNonZero(take.face_mask & take.marker_mask), 0);
  const cv::Mat& r2 = take.frames[2].ratio;
  ASSERT_FALSE(r2.empty());
  cv::Mat r2g;
  cv::extractChannel(r2, r2g, 1);
  double rmin, rmax;
  cv::minMaxLoc(r2g, &rmin, &rmax, nullptr, nullptr, take.face_mask);
  std::printf("[sim] ratio truth of the last frame: %.3f .. %.3f on the face mask\n", rmin, rmax);
  EXPECT_GT(cv::countNonZero((r2g < 0.9) & take.face_mask), 50);
  EXPECT_EQ(cv::countNonZero((r2g != 1.0f) & ~take.face_mask), 0);
  // Correspondence of frame 0 is the identity on the mask.
  double worst = 0;
  for (int y = 0; y < r0.rows; ++y)
    for (int x = 0; x < r0.cols; ++x) {
      if (!take.face_mask.at<uchar>(y, x)) continue;
      const cv::Vec3f c = take.frames[0].correspondence.at<cv::Vec3f>(y, x);
      EXPECT_EQ(c[2], 1.0f);
      worst = std::max(worst, double(std::hypot(c[0] - x, c[1] - y)));
    }
  EXPECT_LT(worst, 1e-3);
}

TEST(SimFiles, WritesTruthFiles) {
  RigOptions rig;
  rig.width_px = 320;
  rig.height_px = 180;
  RenderOptions render;
  render.supersample = 1;
  CalibTakeOptions calib;
  calib.frames = 2;
  calib.pose_attempts = 5;
  const auto dir = std::filesystem::path(MIRRORCAP_BINARY_DIR) / ("sim_test_out_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  const CalibTake take = RenderCalibTake(rig, render, calib);
  WriteCalibTake(take, dir);
  for (const char* name : {"frame_0000.png", "frame_0001.png", "calib_truth.json", "rig_truth.json",
                           "layout.json"})
    EXPECT_TRUE(std::filesystem::exists(dir / name)) << name;
  const cv::Mat back = cv::imread((dir / "frame_0001.png").string(), cv::IMREAD_COLOR);
  EXPECT_EQ(cv::norm(back, take.images[1], cv::NORM_INF), 0);
  const Rig loaded = LoadRig(dir / "rig_truth.json");
  EXPECT_NEAR(loaded.camera.fx, take.rig.rig.camera.fx, 1e-9);
  const ViewLayout layout = LoadLayout(dir / "layout.json");
  EXPECT_EQ(layout.views.size(), 3u);
  std::ifstream in(dir / "calib_truth.json");
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j["frames"].size(), 2u);
  EXPECT_EQ(j["frames"][0]["views"]["front"]["corners_px"].size(), 54u);
  // Same seed, same pictures.
  const CalibTake again = RenderCalibTake(rig, render, calib);
  EXPECT_EQ(cv::norm(again.images[0], take.images[0], cv::NORM_INF), 0);
  std::filesystem::remove_all(dir);
}

TEST(SimOptions, RefusesBadInput) {
  std::string why;
  RigOptions rig;
  rig.width_px = 10;
  EXPECT_FALSE(rig.Check(&why));
  EXPECT_NE(why.find("width_px"), std::string::npos);
  rig = RigOptions();
  rig.left_mirror_angle_deg = 20;
  EXPECT_FALSE(rig.Check(&why));
  EXPECT_NE(why.find("left_mirror_angle_deg"), std::string::npos);
  EXPECT_THROW(BuildSimRig(rig), InputError);
  RenderOptions render;
  render.noise_sigma = -1;
  EXPECT_FALSE(render.Check(&why));
  EXPECT_NE(why.find("noise_sigma"), std::string::npos);
  CalibTakeOptions calib;
  calib.board_rows = calib.board_cols;
  EXPECT_FALSE(calib.Check(&why));
  EXPECT_THROW(RenderCalibTake(RigOptions(), RenderOptions(), calib), InputError);
  FaceTakeOptions face;
  face.markers = -3;
  EXPECT_FALSE(face.Check(&why));
  EXPECT_NE(why.find("markers"), std::string::npos);
  EXPECT_THROW(RenderFaceTake(RigOptions(), RenderOptions(), face), InputError);
  EXPECT_NEAR(ParseMarkerColor("Blue", "c")[0], 0.8, 1e-9);
  EXPECT_NEAR(ParseMarkerColor("0.1,0.2,0.3", "c")[2], 0.3, 1e-9);
  EXPECT_THROW(ParseMarkerColor("purple-ish", "--marker-color"), InputError);
  // Board specs.
  CalibTakeOptions b;
  ParseBoardSpec("chessboard:7x5:12.5", "--board", &b);
  EXPECT_EQ(b.board, CalibTakeOptions::Board::kChessboard);
  EXPECT_EQ(b.InnerCols(), 7);
  EXPECT_NEAR(b.square_mm, 12.5, 1e-12);
  ParseBoardSpec("charuco:8x6:15:11:DICT_5X5_100", "--board", &b);
  EXPECT_EQ(b.board, CalibTakeOptions::Board::kCharuco);
  EXPECT_EQ(b.InnerCols(), 7);
  EXPECT_EQ(b.InnerRows(), 5);
  EXPECT_TRUE(b.Check(&why)) << why;
  for (const char* bad : {"charuco:8x6:15", "chessboard:9x6", "charuco:8x6:15:11:", "ring:3x3:1",
                          "chessboard:99999999999x6:15"}) {
    try {
      ParseBoardSpec(bad, "--board", &b);
      ADD_FAILURE() << bad;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("--board"), std::string::npos) << bad;
    }
  }
  ParseBoardSpec("charuco:8x6:15:11:DICT_9X9_7", "--board", &b);
  EXPECT_FALSE(b.Check(&why));
  EXPECT_NE(why.find("dictionary"), std::string::npos);
  ParseBoardSpec("charuco:8x6:15:16:DICT_5X5_100", "--board", &b);
  EXPECT_FALSE(b.Check(&why));
  EXPECT_NE(why.find("marker_mm"), std::string::npos);
  ParseBoardSpec("charuco:20x20:15:11:DICT_4X4_50", "--board", &b);
  EXPECT_FALSE(b.Check(&why));
  EXPECT_THROW(RenderCalibTake(RigOptions(), RenderOptions(), b), InputError);
}

TEST(SimFixtures, CommittedFixturesAreConsistent) {
  const std::filesystem::path dir = std::filesystem::path(MIRRORCAP_SOURCE_DIR) / "fixtures/data";
  if (!std::filesystem::exists(dir / "calib/calib_truth.json")) GTEST_SKIP() << "no committed fixtures";
  const Rig rig = LoadRig(dir / "calib/rig_truth.json");
  std::ifstream in(dir / "calib/calib_truth.json");
  const auto j = nlohmann::json::parse(in);
  // Stored corner projections agree with the stored rig and board poses.
  double worst = 0;
  for (const auto& f : j["frames"]) {
    Eigen::Matrix3d R;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) R(r, c) = f["R_board_to_cam"][r][c];
    const Eigen::Vector3d t(f["t_mm"][0], f["t_mm"][1], f["t_mm"][2]);
    const int cols = j["board"]["cols"];
    const double s = j["board"]["square_mm"];
    for (size_t v = 0; v < rig.views.size(); ++v) {
      const auto& corners = f["views"][rig.views[v].name]["corners_px"];
      for (size_t k = 0; k < corners.size(); ++k) {
        const Eigen::Vector3d x = R * Eigen::Vector3d((k % cols) * s, (k / cols) * s, 0) + t;
        const auto uv = rig.Project(int(v), x);
        if (!uv) continue;
        worst = std::max(worst, std::hypot((*uv)[0] - corners[k][0].get<double>(),
                                           (*uv)[1] - corners[k][1].get<double>()));
      }
    }
  }
  EXPECT_LT(worst, 1e-6);
}

}  // namespace
}  // namespace mirrorcap::sim
