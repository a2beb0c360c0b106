#pragma once
// A small synthetic mirror-rig scene for the tracking tests: a shaded sphere "face" with
// green disc markers, two vertical mirrors, exact 2D truth per view (projection of each
// marker's 3D centre) and visibility (cosine between the surface normal and the view ray).
// Markers are rendered with 8x8 supersampled coverage, so centroid accuracy can be tested.

#include <cmath>
#include <random>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>

#include "mirrorcap/calib/rig.h"
#include "mirrorcap/capture/view_layout.h"
#include "mirrorcap/common/errors.h"

namespace mirrorcap::synth {

struct SynthTruth {
  std::vector<std::vector<cv::Point2d>> px;  // [view][marker]
  std::vector<std::vector<double>> cos_view; // [view][marker], <= 0: back-facing
  std::vector<std::vector<bool>> visible;    // fully visible: facing well, inside the view
};

struct SynthScene {
  Rig rig;
  ViewLayout layout;
  Eigen::Vector3d head_center{0, 0, 600};
  double head_radius_mm = 90;
  double marker_radius_mm = 2.2;
  std::vector<Eigen::Vector3d> dirs;  // marker directions on the sphere (neutral)
  double noise_sigma = 1.5;

  SynthScene(int markers, bool three_views, unsigned seed = 7) {
    rig.image_size = {1280, 720};
    rig.camera.fx = rig.camera.fy = 1024;
    rig.camera.cx = 639.5;
    rig.camera.cy = 359.5;
    layout.image_size = rig.image_size;
    auto poly = [](double x0, double x1) {
      return std::vector<cv::Point2d>{{x0, 20}, {x1, 20}, {x1, 700}, {x0, 700}};
    };
    rig.views.push_back({"front", false, std::nullopt});
    if (three_views) {
      const double a = 66 * M_PI / 180;
      for (int side : {-1, 1}) {
        // Vertical mirror through (side*150, 0, 600) at 66 deg to the image plane.
        Eigen::Vector3d n(side * std::sin(a), 0, std::cos(a));
        MirrorPlane plane{n, n.dot(Eigen::Vector3d(side * 150.0, 0, 600))};
        plane = plane.Canonical();
        rig.views.push_back({side < 0 ? "left" : "right", true, plane});
      }
      layout.views.push_back({"left", true, poly(215, 470)});
      layout.views.push_back({"front", false, poly(480, 800)});
      layout.views.push_back({"right", true, poly(810, 1065)});
    } else {
      layout.views.push_back({"front", false, poly(380, 900)});
    }
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> U(-1, 1);
    // Markers spread over the front of the sphere, at least ~14 mm apart.
    while (static_cast<int>(dirs.size()) < markers) {
      Eigen::Vector3d d(U(rng), U(rng) * 0.8, -std::abs(U(rng)) - 0.15);
      d.normalize();
      if (-d.z() < std::cos(70 * M_PI / 180)) continue;
      bool ok = true;
      for (const auto& e : dirs)
        if ((e - d).norm() * head_radius_mm < 14) ok = false;
      if (ok) dirs.push_back(d);
    }
  }

  int ViewIndex(const std::string& n) const { return rig.ViewIndex(n); }

  // Head pose at frame t: a yaw sweep and a small translation; markers also drift on the
  // surface a little (the "expression").
  Eigen::Matrix3d Rot(double t) const {
    return Eigen::AngleAxisd(0.35 * std::sin(t * 0.15), Eigen::Vector3d::UnitY()).toRotationMatrix() *
           Eigen::AngleAxisd(0.05 * std::sin(t * 0.21), Eigen::Vector3d::UnitX()).toRotationMatrix();
  }
  Eigen::Vector3d Trans(double t) const { return Eigen::Vector3d(6 * std::sin(t * 0.1), 3 * std::sin(t * 0.13), 0); }
  Eigen::Vector3d Dir(int k, double t) const {
    Eigen::Vector3d d = dirs[k];
    d.y() += 0.04 * std::sin(t * 0.3 + k);
    return d.normalized();
  }
  Eigen::Vector3d Center(double t) const { return head_center + Trans(t); }
  Eigen::Vector3d MarkerPoint(int k, double t) const { return Center(t) + Rot(t) * Dir(k, t) * head_radius_mm; }
  Eigen::Vector3d MarkerNormal(int k, double t) const { return Rot(t) * Dir(k, t); }

  Eigen::Vector3d ViewCenter(int rv) const {
    const RigView& v = rig.views[rv];
    return v.plane ? v.plane->Reflect(Eigen::Vector3d::Zero()) : Eigen::Vector3d::Zero();
  }

  SynthTruth Truth(double t) const {
    SynthTruth tr;
    for (const ViewRegion& vr : layout.views) {
      const int rv = rig.ViewIndex(vr.name);
      std::vector<cv::Point2d> px;
      std::vector<double> cv;
      std::vector<bool> vis;
      cv::Mat mask = ViewMask(layout, layout.ViewIndex(vr.name));
      for (size_t k = 0; k < dirs.size(); ++k) {
        const Eigen::Vector3d X = MarkerPoint(static_cast<int>(k), t);
        const Eigen::Vector3d N = MarkerNormal(static_cast<int>(k), t);
        const double c = N.dot((ViewCenter(rv) - X).normalized());
        auto p = rig.Project(rv, X);
        cv::Point2d q = p ? cv::Point2d(p->x(), p->y()) : cv::Point2d(-100, -100);
        px.push_back(q);
        cv.push_back(c);
        bool inside = q.x > vr.polygon[0].x + 8 && q.x < vr.polygon[1].x - 8 && q.y > 28 && q.y < 692;
        vis.push_back(c > 0.35 && inside);
      }
      tr.px.push_back(px);
      tr.cos_view.push_back(cv);
      tr.visible.push_back(vis);
    }
    return tr;
  }

  cv::Mat Render(double t, unsigned seed) const {
    cv::Mat img(rig.image_size, CV_32FC3, cv::Scalar(0.12, 0.12, 0.12));
    const Eigen::Vector3d light = Eigen::Vector3d(-0.3, -0.4, -1).normalized();
    const Eigen::Vector3d C = Center(t);
    const Eigen::Matrix3d R = Rot(t);
    const cv::Vec3f skin(0.50f, 0.62f, 0.85f), green(0.12f, 0.72f, 0.14f);
    for (int v = 0; v < static_cast<int>(layout.views.size()); ++v) {
      const ViewRegion& vr = layout.views[v];
      const int rv = rig.ViewIndex(vr.name);
      const MirrorPlane* plane = rig.views[rv].plane ? &*rig.views[rv].plane : nullptr;
      const float refl = plane ? 0.9f : 1.0f;
      cv::Mat mask = ViewMask(layout, v);
      // Background: ray-cast the sphere (pixel centres), Lambert shading.
      for (int y = 0; y < img.rows; ++y)
        for (int x = 0; x < img.cols; ++x) {
          if (!mask.at<uchar>(y, x)) continue;
          Eigen::Vector3d d((x - rig.camera.cx) / rig.camera.fx, (y - rig.camera.cy) / rig.camera.fy, 1);
          d.normalize();
          Eigen::Vector3d o = Eigen::Vector3d::Zero();
          if (plane) {
            o = plane->Reflect(o);
            d = d - 2 * plane->normal.dot(d) * plane->normal;
          }
          const Eigen::Vector3d oc = o - C;
          const double b = oc.dot(d), c = oc.squaredNorm() - head_radius_mm * head_radius_mm;
          const double disc = b * b - c;
          cv::Vec3f col(0.2f, 0.2f, 0.2f);
          if (disc > 0) {
            const double s = -b - std::sqrt(disc);
            const Eigen::Vector3d N = (o + s * d - C).normalized();
            const double sh = 0.25 + 0.75 * std::max(0.0, N.dot(-light));
            col = skin * static_cast<float>(sh);
          }
          img.at<cv::Vec3f>(y, x) = col * refl;
        }
      // Markers: supersampled coverage of the projected disc boundary polygon.
      for (size_t k = 0; k < dirs.size(); ++k) {
        const Eigen::Vector3d X = MarkerPoint(static_cast<int>(k), t);
        const Eigen::Vector3d N = R * Dir(static_cast<int>(k), t);
        if (N.dot((ViewCenter(rv) - X).normalized()) <= 0.02) continue;
        Eigen::Vector3d e1 = N.cross(Eigen::Vector3d::UnitY()).normalized();
        Eigen::Vector3d e2 = N.cross(e1);
        std::vector<cv::Point2d> ring;
        for (int i = 0; i < 64; ++i) {
          const double a = 2 * M_PI * i / 64;
          auto p = rig.Project(rv, X + marker_radius_mm * (std::cos(a) * e1 + std::sin(a) * e2));
          if (p) ring.emplace_back(p->x(), p->y());
        }
        if (ring.size() < 64) continue;
        cv::Rect box = cv::boundingRect(std::vector<cv::Point2f>(ring.begin(), ring.end()));
        box = cv::Rect(box.x - 2, box.y - 2, box.width + 4, box.height + 4) & cv::Rect(0, 0, img.cols, img.rows);
        if (box.width < 2 || box.height < 2) continue;
        constexpr int S = 8;
        cv::Mat hi = cv::Mat::zeros(box.height * S, box.width * S, CV_8U);
        std::vector<cv::Point> pts;
        for (const auto& p : ring)  // pixel (x, y) covers [x-0.5, x+0.5]
          pts.emplace_back(cvRound(((p.x - box.x + 0.5) * S - 0.5) * 16), cvRound(((p.y - box.y + 0.5) * S - 0.5) * 16));
        cv::fillPoly(hi, std::vector<std::vector<cv::Point>>{pts}, cv::Scalar(255), cv::LINE_8, 4);
        cv::Mat cov;
        cv::resize(hi, cov, box.size(), 0, 0, cv::INTER_AREA);
        const double sh = 0.25 + 0.75 * std::max(0.0, N.dot(-light));
        for (int y = 0; y < box.height; ++y)
          for (int x = 0; x < box.width; ++x) {
            const int fx = box.x + x, fy = box.y + y;
            if (!mask.at<uchar>(fy, fx)) continue;
            const float c = cov.at<uchar>(y, x) / 255.0f;
            cv::Vec3f& px = img.at<cv::Vec3f>(fy, fx);
            px = px * (1 - c) + green * static_cast<float>(sh) * refl * c;
          }
      }
    }
    cv::Mat out;
    img.convertTo(out, CV_8UC3, 255.0);
    if (noise_sigma > 0) {
      cv::Mat n(out.size(), CV_16SC3);
      cv::theRNG().state = seed + 1;
      cv::randn(n, 0, noise_sigma);
      cv::Mat o16;
      out.convertTo(o16, CV_16SC3);
      o16 += n;
      o16.convertTo(out, CV_8UC3);
    }
    return out;
  }
};

}  // namespace mirrorcap::synth
