// The randomised rig sweep of issue 15: rigs drawn from a seed (mirror angles 50-75 deg,
// 720x480 to 1280x720, 40-100 markers down to 10 mm apart, red/green/blue/yellow dots,
// noise sigma 0.5-4, strong radial and tangential distortion, head turns up to +-15 deg,
// markers toward the ears that one mirror sees), rendered by the project's simulator at test
// time, each tracked as rendered and as lossy copies (H.264 and MJPEG, through the ffmpeg
// program), then reconstructed in 3D with the rig. Every figure of the issue's table is
// measured against the simulator's ground truth and printed as median and worst rig
// (docs/tracking.md, "Rig sweep").
//
// Size: MIRRORCAP_SWEEP_RIGS (default 20), MIRRORCAP_SWEEP_FRAMES (default 14),
// MIRRORCAP_SWEEP_SEED (default 15), MIRRORCAP_SWEEP_SUPERSAMPLE (default 2) — the nightly
// variant is e.g. MIRRORCAP_SWEEP_RIGS=60 MIRRORCAP_SWEEP_FRAMES=36.
// MIRRORCAP_SWEEP_DIAG=1 prints every wrong trusted row, every far 3D point, every marker with
// two labels and why each missed dot is missed; MIRRORCAP_SWEEP_DETECT_DIAG=1 (or =<folder>)
// the detector's own figures (DetectorDiag);
// MIRRORCAP_SWEEP_ONLY=3,12 runs those rigs alone, MIRRORCAP_SWEEP_LOSSY=0 no lossy copies.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "mirrorcap/sim/simulator.h"
#include "mirrorcap/tracking/detector.h"
#include "mirrorcap/tracking/marker_color.h"
#include "mirrorcap/tracking/tracker.h"
#include "mirrorcap/trajectories/reconstruct.h"

using namespace mirrorcap;

namespace {

int EnvInt(const char* name, int fallback) {
  const char* s = std::getenv(name);
  return s && *s ? std::atoi(s) : fallback;
}
bool Diag() { return std::getenv("MIRRORCAP_SWEEP_DIAG") != nullptr; }

class ImagesSource : public FrameSource {
 public:
  ImagesSource(const std::vector<cv::Mat>& images, cv::Size size) : images_(images), size_(size) {}
  int FrameCount() const override { return static_cast<int>(images_.size()); }
  double Fps() const override { return 30; }
  cv::Size FrameSize() const override { return size_; }
  double TimestampS(int i) const override { return i / 30.0; }
  std::string Describe() const override { return "sweep take"; }
  Frame Read(int i) override { return Frame{images_.at(i), i, i / 30.0}; }

 private:
  const std::vector<cv::Mat>& images_;
  cv::Size size_;
};

struct SweepRig {
  std::string name;
  sim::RigOptions rig;
  sim::RenderOptions render;
  sim::FaceTakeOptions face;
  std::string color;
  int h264_crf = 28;   // x264 constant rate factor of the H.264 copy (higher = worse)
  int mjpeg_q = 8;     // ffmpeg's mjpeg -q:v of the MJPEG copy (2 best .. 31 worst)
};

// Rig `index` of the sweep with base seed `seed`: every parameter drawn independently.
SweepRig DrawRig(unsigned seed, int index, int frames, int supersample) {
  std::mt19937 rng(seed * 1000003u + static_cast<unsigned>(index) * 7919u);
  auto U = [&](double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); };
  auto I = [&](int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng); };
  static const cv::Size kSizes[] = {{720, 480}, {800, 450}, {854, 480}, {960, 540},
                                    {1024, 576}, {1152, 648}, {1280, 720}};
  static const char* kColors[] = {"red", "green", "blue", "yellow"};
  SweepRig r;
  // The extremes come first so that a short sweep still covers them.
  const cv::Size size = index == 0 ? kSizes[0] : index == 1 ? kSizes[6] : kSizes[I(0, 6)];
  r.rig.width_px = size.width;
  r.rig.height_px = size.height;
  r.rig.hfov_deg = U(58, 68);
  r.rig.left_mirror_angle_deg = index == 0 ? 50 : index == 1 ? 75 : U(50, 75);
  r.rig.right_mirror_angle_deg = index == 0 ? 75 : index == 1 ? 50 : U(50, 75);
  r.rig.mirror_tilt_deg = U(-3, 3);
  r.rig.dist = {U(-0.30, -0.05), U(0.0, 0.12), U(-0.002, 0.002), U(-0.002, 0.002), 0.0};
  r.render.supersample = supersample;
  r.render.noise_sigma = U(0.5, 4.0);
  r.render.seed = seed * 131u + static_cast<unsigned>(index) + 1u;
  r.face.frames = frames;
  r.face.markers = I(40, 100);
  // Spacing down to 10 mm; a dense rig packs its markers closer.
  r.face.marker_spacing_mm = U(10, 13);
  r.face.marker_radius_mm = U(2.0, 3.0);
  r.color = kColors[index % 4];
  r.face.marker_bgr = sim::ParseMarkerColor(r.color, "color");
  r.face.head_rotation_deg = (I(0, 1) ? 1 : -1) * U(5, 15);
  r.face.head_motion_mm = U(2, 8);
  r.face.ear_markers = I(2, 6);
  r.face.dense_every = 0;
  r.h264_crf = I(24, 32);
  r.mjpeg_q = I(5, 15);
  char name[200];
  std::snprintf(name, sizeof(name),
                "rig %02d: %dx%d mirrors %.0f/%.0f deg, %d+%d %s markers %.1f mm apart, sigma %.1f, "
                "k1 %.2f, turn %+.0f deg",
                index, size.width, size.height, r.rig.left_mirror_angle_deg,
                r.rig.right_mirror_angle_deg, r.face.markers, r.face.ear_markers, r.color.c_str(),
                r.face.marker_spacing_mm, r.render.noise_sigma, r.rig.dist[0],
                r.face.head_rotation_deg);
  r.name = name;
  return r;
}

bool HaveFfmpeg() {
  static const bool have = std::system("ffmpeg -version > /dev/null 2>&1") == 0;
  return have;
}

// A lossy copy of `images` through the ffmpeg program (the encoder users' files come from),
// decoded back with OpenCV. Empty on failure.
std::vector<cv::Mat> LossyCopy(const std::vector<cv::Mat>& images, const std::string& codec_args,
                               const std::string& ext) {
  namespace fs = std::filesystem;
  const fs::path file =
      fs::temp_directory_path() / ("mirrorcap_sweep_" + std::to_string(::getpid()) + ext);
  const cv::Size size = images.at(0).size();
  const std::string cmd = "ffmpeg -v error -y -f rawvideo -pix_fmt bgr24 -s " +
                          std::to_string(size.width) + "x" + std::to_string(size.height) +
                          " -r 30 -i pipe: -threads 1 " + codec_args + " " + file.string();
  FILE* pipe = ::popen(cmd.c_str(), "w");
  if (!pipe) return {};
  for (const cv::Mat& m : images) {
    const cv::Mat c = m.isContinuous() ? m : m.clone();
    std::fwrite(c.data, 1, c.total() * c.elemSize(), pipe);
  }
  if (::pclose(pipe) != 0) return {};
  std::vector<cv::Mat> out;
  cv::VideoCapture cap(file.string(), cv::CAP_FFMPEG);
  cv::Mat frame;
  while (cap.read(frame)) out.push_back(frame.clone());
  fs::remove(file);
  if (out.size() != images.size()) return {};
  return out;
}

double Median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}
double Rms(const std::vector<double>& v) {
  if (v.empty()) return NAN;
  double s = 0;
  for (double x : v) s += x * x;
  return std::sqrt(s / v.size());
}

// A fully visible dot whose image is at least a pixel across (its minor axis): what a person
// can see in the frame (as tests/tracking_fixture_test.cc counts recall).
bool Resolvable(const sim::FaceTake& take, int rv, const sim::MarkerFrameTruth& m) {
  const sim::MarkerViewTruth& t = m.views[rv];
  if (t.visibility != sim::MarkerVisibility::kVisible) return false;
  const RigView& view = take.rig.rig.views[rv];
  const Eigen::Vector3d centre = view.mirror && view.plane
                                     ? view.plane->Reflect(Eigen::Vector3d::Zero())
                                     : Eigen::Vector3d::Zero();
  const double radius_px =
      take.options.marker_radius_mm * take.rig.rig.camera.fx / (m.center_mm - centre).norm();
  return 2 * radius_px * t.cos_view >= 1.0;
}

// The issue's figures for one take (a rig as rendered, or one of its lossy copies).
struct RunFigures {
  std::string name;
  bool completed = false;
  int width_px = 0;
  int visible = 0, tracked = 0;          // resolvable fully visible (frame, view, marker)
  std::vector<double> err_px;            // 2D error of the rows that cover them
  int wrong_trusted = 0;                 // tracked/manual rows > 1.5 px from their marker
  int clutter_trusted = 0;               // tracked/manual rows of labels that own no marker
                                         // (a blob that is no marker: lips, skin, noise)
  int wrong_flagged = 0;                 // review rows sitting on another marker
  int markers_seen = 0, markers_untracked = 0;  // physical markers seen fully; with no label
  int labels = 0, max_labels_per_marker = 0;     // labels of the pass; worst marker
  // Measured 3D points (the reconstruction keeps no flagged row, so every one is unflagged);
  // those > 1.5 mm off.
  int points = 0, points_far = 0;
  double far_max_mm = 0;                 // largest error of an unflagged far point
  std::vector<double> err3d_mm;          // 3D error of the points within 5 mm (for the RMS)
  double rms3d_mm = NAN, rms3d_sim_mm = NAN;  // absolute; after a best similarity fit

  double Recall() const { return visible ? double(tracked) / visible : 1.0; }
  // The issue's 3D goal after a similarity fit: 0.2 mm at 1280x720, 0.4 mm at 720x480,
  // in between linear in the image width.
  double Rms3dGoalMm() const {
    return 0.4 - 0.2 * std::clamp((width_px - 720) / 560.0, 0.0, 1.0);
  }
  int UnflaggedFar() const { return points_far; }
};

// Labels belong to the truth marker most of their trusted rows sit on (within 1.5 px).
std::map<std::string, int> LabelOwners(const sim::FaceTake& take, const Tracks2D& tracks) {
  std::map<std::string, std::map<int, int>> votes;
  for (const Observation& o : tracks.All()) {
    if (!IsObserved(o.status)) continue;
    const int rv = take.rig.rig.ViewIndex(o.view);
    const auto& ms = take.frames.at(o.frame).markers;
    int best = -1;
    double best_d = 1.5;
    for (size_t k = 0; k < ms.size(); ++k) {
      const cv::Point2d p = ms[k].views[rv].center_px;
      const double d = std::hypot(o.u_px - p.x, o.v_px - p.y);
      if (d < best_d) best_d = d, best = static_cast<int>(k);
    }
    if (best >= 0) ++votes[o.marker][best];
  }
  std::map<std::string, int> owner;
  for (const auto& [label, v] : votes) {
    int best = -1, n = 0;
    for (const auto& [k, c] : v)
      if (c > n) n = c, best = k;
    owner[label] = best;
  }
  return owner;
}

RunFigures Score(const std::string& name, const sim::FaceTake& take, const Tracks2D& tracks,
                 bool completed) {
  RunFigures fig;
  fig.name = name;
  fig.completed = completed;
  fig.width_px = take.rig.rig.image_size.width;
  const auto owner = LabelOwners(take, tracks);
  const int nm = static_cast<int>(take.labels.size());
  const int nf = static_cast<int>(take.frames.size());
  std::vector<int> labels_of(nm, 0);
  for (const auto& [label, k] : owner) ++labels_of[k];
  fig.labels = static_cast<int>(tracks.Markers().size());
  for (int k = 0; k < nm; ++k) fig.max_labels_per_marker = std::max(fig.max_labels_per_marker, labels_of[k]);
  if (Diag())
    for (int k = 0; k < nm; ++k) {
      if (labels_of[k] < 2) continue;
      std::string which;
      for (const auto& [label, o] : owner)
        if (o == k) {
          int rows = 0;
          std::string views;
          for (const std::string& vn : tracks.Views()) {
            int n = 0;
            for (int f = 0; f < nf; ++f) {
              const Observation* ob = tracks.Find(f, vn, label);
              n += ob && IsObserved(ob->status);
            }
            if (n) views += " " + vn + ":" + std::to_string(n);
            rows += n;
          }
          which += " " + label + " (" + views.substr(1) + ")";
        }
      std::printf("[ diag    ] %s: marker %d has labels%s\n", name.c_str(), k, which.c_str());
    }

  // MIRRORCAP_SWEEP_DIAG_LABEL=M000: every row of that label, with the marker it sits on.
  if (const char* dl = std::getenv("MIRRORCAP_SWEEP_DIAG_LABEL"))
    for (const Observation& o : tracks.All()) {
      if (o.marker != dl) continue;
      const int rv = take.rig.rig.ViewIndex(o.view);
      const auto& ms = take.frames.at(o.frame).markers;
      int on = -1;
      double on_d = 1e9;
      for (int j = 0; j < nm && HasPosition(o.status); ++j) {
        const double dj = std::hypot(o.u_px - ms[j].views[rv].center_px.x, o.v_px - ms[j].views[rv].center_px.y);
        if (dj < on_d) on_d = dj, on = j;
      }
      std::printf("[ label   ] %s frame %d %s %s at (%.1f, %.1f): marker %d at %.1f px\n", dl, o.frame,
                  o.view.c_str(), TrackStatusName(o.status), o.u_px, o.v_px, on, on_d);
    }
  // 2D: recall, error, wrong rows.
  std::vector<bool> seen(nm, false);
  for (const std::string& vn : tracks.Views()) {
    const int rv = take.rig.rig.ViewIndex(vn);
    if (rv < 0) continue;
    for (int f = 0; f < nf; ++f) {
      const auto& ms = take.frames[f].markers;
      std::vector<bool> covered(nm, false);
      for (const std::string& label : tracks.Markers()) {
        const Observation* o = tracks.Find(f, vn, label);
        if (!o || !HasPosition(o->status)) continue;
        const auto it = owner.find(label);
        const int k = it == owner.end() ? -1 : it->second;
        if (k < 0) {
          if (IsObserved(o->status)) ++fig.clutter_trusted;
          continue;
        }
        const double d = std::hypot(o->u_px - ms[k].views[rv].center_px.x,
                                    o->v_px - ms[k].views[rv].center_px.y);
        if (IsObserved(o->status)) {
          if (d > 1.5) {
            ++fig.wrong_trusted;
            if (Diag()) {
              // Which marker the row sits on instead (if any), and whether that one is seen.
              int on = -1;
              double on_d = 1e9;
              for (int j = 0; j < nm; ++j) {
                const double dj = std::hypot(o->u_px - ms[j].views[rv].center_px.x,
                                             o->v_px - ms[j].views[rv].center_px.y);
                if (dj < on_d) on_d = dj, on = j;
              }
              std::printf("[ diag    ] %s: wrong trusted frame %d view %s label %s (owner %d) %.1f px "
                          "off, %s, nearest marker %d at %.1f px (visibility %d)\n",
                          name.c_str(), f, vn.c_str(), label.c_str(), k, std::min(d, 999.0),
                          TrackStatusName(o->status), on, on_d,
                          on >= 0 ? int(ms[on].views[rv].visibility) : -1);
            }
          } else if (ms[k].views[rv].visibility == sim::MarkerVisibility::kVisible) {
            covered[k] = true;
            fig.err_px.push_back(d);
          }
        } else if (NeedsReview(o->status) && d > 1.5) {
          for (int j = 0; j < nm; ++j)
            if (j != k && std::hypot(o->u_px - ms[j].views[rv].center_px.x,
                                     o->v_px - ms[j].views[rv].center_px.y) < 1.5) {
              ++fig.wrong_flagged;
              break;
            }
        }
      }
      for (int k = 0; k < nm; ++k) {
        if (!Resolvable(take, rv, ms[k])) continue;
        seen[k] = true;
        ++fig.visible;
        if (covered[k]) {
          ++fig.tracked;
          continue;
        }
        if (!Diag()) continue;
        // Why a visible dot is not covered: a row of its own label on it but flagged (which
        // status), a row of its label elsewhere, or no row of a label of its at all.
        std::string why = "no row of its labels";
        for (const auto& [label, o] : owner) {
          if (o != k) continue;
          const Observation* ob = tracks.Find(f, vn, label);
          if (!ob) continue;
          const double d = std::hypot(ob->u_px - ms[k].views[rv].center_px.x,
                                      ob->v_px - ms[k].views[rv].center_px.y);
          why = std::string(TrackStatusName(ob->status)) + (d <= 1.5 ? " on it" : " elsewhere") +
                " (" + label + ")";
          if (d <= 1.5) break;
        }
        std::printf("[ missed  ] %s: frame %d view %s marker %d: %s\n", name.c_str(), f, vn.c_str(), k,
                    why.c_str());
      }
    }
  }
  for (int k = 0; k < nm; ++k) {
    if (!seen[k]) continue;
    ++fig.markers_seen;
    if (labels_of[k] == 0) ++fig.markers_untracked;
  }

  // 3D: the reconstruction job on the tracks with the rig.
  ReconstructInput in;
  in.rig = take.rig.rig;
  in.input_size = take.rig.rig.image_size;
  in.observations = tracks.All();
  in.frame_count = nf;
  in.rate_hz = 30;
  ReconstructResult rec;
  try {
    rec = Reconstruct(in, ReconstructOptions{});
  } catch (const std::exception& e) {
    std::printf("[ figures ] %s: reconstruct failed: %s\n", name.c_str(), e.what());
    return fig;
  }
  std::vector<Eigen::Vector3d> got, truth;
  for (int m = 0; m < rec.trajectories.marker_count(); ++m) {
    const auto it = owner.find(rec.trajectories.markers[m]);
    const int k = it == owner.end() ? -1 : it->second;
    if (k < 0) continue;  // clutter: counted in 2D
    for (int f = 0; f < rec.trajectories.frame_count; ++f) {
      const Point3D& p = rec.trajectories.at(f, m);
      if (p.status != PointStatus::kMeasured) continue;
      ++fig.points;
      const double e = (p.position_mm - take.frames[f].markers[k].center_mm).norm();
      if (e > 1.5) {
        ++fig.points_far;
        fig.far_max_mm = std::max(fig.far_max_mm, std::min(e, 1e3));
        if (Diag())
          std::printf("[ diag    ] %s: 3D frame %d label %s %.1f mm off, rms %.3f px, views %s\n",
                      name.c_str(), f, rec.trajectories.markers[m].c_str(), std::min(e, 999.0),
                      p.rms_px, ViewMaskToString(p.views_used, rec.trajectories.views).c_str());
      }
      if (e <= 5.0) {
        fig.err3d_mm.push_back(e);
        got.push_back(p.position_mm);
        truth.push_back(take.frames[f].markers[k].center_mm);
      }
    }
  }
  if (got.size() >= 4) {
    Eigen::Matrix3Xd A(3, got.size()), B(3, got.size());
    for (size_t i = 0; i < got.size(); ++i) A.col(i) = got[i], B.col(i) = truth[i];
    fig.rms3d_mm = std::sqrt((A - B).colwise().squaredNorm().mean());
    const Eigen::Matrix4d T = Eigen::umeyama(A, B, true);  // best similarity: got -> truth
    const Eigen::Matrix3Xd C = (T.topLeftCorner<3, 3>() * A).colwise() + T.topRightCorner<3, 1>();
    fig.rms3d_sim_mm = std::sqrt((C - B).colwise().squaredNorm().mean());
  }
  return fig;
}

struct Sweep {
  std::vector<RunFigures> lossless, h264, mjpeg;
};

// MIRRORCAP_SWEEP_DETECT_DIAG=1: the detector alone, before any tracking. Per frame its recall
// (resolvable dots with a detection within 1.5 px), the dots whose detection is 1.5-4 px off,
// and its detections on no dot; per take the share of detections more than 1.5 px off by the
// detection's minor semi-axis, and their mean offset. With a folder as the value the frames
// are written there too (3x, true centres green, detections red).
void DetectorDiag(const std::string& name, const sim::FaceTake& take, const std::vector<cv::Mat>& images,
                  const DetectorOptions& options, const std::string& folder) {
  MarkerDetector det(take.rig.layout, options);
  const char* bin_names[] = {"<1", "<1.5", "<2", "<3", ">=3"};
  int by_minor[5][2] = {};  // [bin][all, off > 1.5 px]
  double sum_dx = 0, sum_dy = 0;
  int n_near = 0;
  for (size_t f = 0; f < images.size(); ++f) {
    const auto dets = det.Detect(images[f]);
    const auto& ms = take.frames[f].markers;
    int vis = 0, hit = 0, off = 0, stray = 0, total = 0;
    for (size_t v = 0; v < dets.size(); ++v) {
      const int rv = take.rig.rig.ViewIndex(take.rig.layout.views[v].name);
      if (rv < 0) continue;
      auto dist = [&](const Detection& d, const sim::MarkerFrameTruth& m) {
        return std::hypot(d.u_px - m.views[rv].center_px.x, d.v_px - m.views[rv].center_px.y);
      };
      for (const auto& m : ms) {
        if (!Resolvable(take, rv, m)) continue;
        ++vis;
        double best = 1e9;
        for (const Detection& d : dets[v]) best = std::min(best, dist(d, m));
        hit += best < 1.5;
        off += best >= 1.5 && best < 4;
      }
      for (const Detection& d : dets[v]) {
        ++total;
        const sim::MarkerFrameTruth* nearest = nullptr;
        double best = 1e9;
        for (const auto& m : ms)
          if (m.views[rv].visibility == sim::MarkerVisibility::kVisible && dist(d, m) < best)
            best = dist(d, m), nearest = &m;
        if (best >= 1.5) ++stray;
        if (!nearest || best > 4) continue;
        const int bin = d.minor_px < 1 ? 0 : d.minor_px < 1.5 ? 1 : d.minor_px < 2 ? 2 : d.minor_px < 3 ? 3 : 4;
        by_minor[bin][0]++;
        by_minor[bin][1] += best > 1.5;
        sum_dx += d.u_px - nearest->views[rv].center_px.x;
        sum_dy += d.v_px - nearest->views[rv].center_px.y;
        ++n_near;
      }
    }
    std::printf("[ detect  ] %s frame %zu: %d/%d dots (%.1f %%), %d more 1.5-4 px off, %d of %d on no dot%s\n",
                name.c_str(), f, hit, vis, vis ? 100.0 * hit / vis : 0.0, off, stray, total,
                det.reduced_chroma() ? ", reduced chroma" : "");
    if (std::filesystem::is_directory(folder)) {
      cv::Mat big;
      cv::resize(images[f], big, {}, 3, 3, cv::INTER_NEAREST);
      for (size_t v = 0; v < dets.size(); ++v) {
        const int rv = take.rig.rig.ViewIndex(take.rig.layout.views[v].name);
        for (const auto& m : ms)
          if (rv >= 0 && m.views[rv].visibility == sim::MarkerVisibility::kVisible)
            cv::circle(big, m.views[rv].center_px * 3, 2, {0, 255, 0}, -1);
        for (const Detection& d : dets[v]) cv::circle(big, cv::Point2d(d.u_px, d.v_px) * 3, 4, {0, 0, 255}, 1);
      }
      std::string file = name.substr(0, 6) + (name.find("H.264") != std::string::npos   ? "_h264"
                                              : name.find("MJPEG") != std::string::npos ? "_mjpeg"
                                                                                        : "");
      for (char& c : file)
        if (c == ' ') c = '_';
      cv::imwrite(folder + "/" + file + "_f" + std::to_string(f) + ".png", big);
    }
  }
  std::string bins;
  for (int b = 0; b < 5; ++b)
    bins += std::string(b ? ", " : "") + bin_names[b] + " " + std::to_string(by_minor[b][1]) + "/" +
            std::to_string(by_minor[b][0]);
  std::printf("[ detect  ] %s: detections > 1.5 px off by minor semi-axis (px): %s; mean offset (%.3f, %.3f) px\n",
              name.c_str(), bins.c_str(), n_near ? sum_dx / n_near : 0.0, n_near ? sum_dy / n_near : 0.0);
}

RunFigures TrackAndScore(const std::string& name, const sim::FaceTake& take,
                         const std::vector<cv::Mat>& images, const std::string& color) {
  TrackerOptions opt;
  opt.detector.color = ParseMarkerColor(color, "color");
  // The take's 3D review (off by default in the tracker); MIRRORCAP_SWEEP_REVIEW=0: without
  // it (the figures before it).
  opt.review_surface_tol_mm = EnvInt("MIRRORCAP_SWEEP_REVIEW", 1) == 0 ? 0.0 : 5.0;
  // Other review tolerances, for measuring them (mm).
  if (const char* t = std::getenv("MIRRORCAP_SWEEP_SURFACE_TOL_MM")) opt.review_surface_tol_mm = std::atof(t);
  if (const char* t = std::getenv("MIRRORCAP_SWEEP_OFFSET_TOL_MM")) opt.review_offset_tol_mm = std::atof(t);
  if (const char* t = std::getenv("MIRRORCAP_SWEEP_THREE_VIEW_TOL_PX")) opt.review_three_view_tol_px = std::atof(t);
  if (const char* t = std::getenv("MIRRORCAP_SWEEP_PATH_TOL_PX")) opt.path_review_tol_px = std::atof(t);
  if (const char* t = std::getenv("MIRRORCAP_SWEEP_MIN_CONTRAST")) opt.detector.min_marker_contrast = std::atof(t);
  if (const char* dd = std::getenv("MIRRORCAP_SWEEP_DETECT_DIAG")) DetectorDiag(name, take, images, opt.detector, dd);
  ImagesSource src(images, take.rig.rig.image_size);
  Tracks2D tracks;
  const TrackRunSummary sum = RunAutomaticPass(src, take.rig.layout, &take.rig.rig, opt, 0, 0,
                                               src.FrameCount() - 1, &tracks);
  RunFigures fig = Score(name, take, tracks, sum.termination == TrackRunSummary::Termination::kCompleted);
  std::printf("[ run     ] %s: %s; recall %d/%d (%.2f %%), 2D median %.3f RMS %.3f px, wrong trusted"
              " %d, clutter %d, wrong flagged %d, untracked %d/%d, labels %d (max %d per marker), 3D far %d/%d"
              " (%d unflagged, max %.1f mm), 3D RMS %.3f / %.3f mm\n",
              name.c_str(), sum.message.c_str(), fig.tracked, fig.visible, 100 * fig.Recall(),
              Median(fig.err_px), Rms(fig.err_px), fig.wrong_trusted, fig.clutter_trusted, fig.wrong_flagged,
              fig.markers_untracked, fig.markers_seen, fig.labels, fig.max_labels_per_marker,
              fig.points_far, fig.points, fig.UnflaggedFar(), fig.far_max_mm, fig.rms3d_mm,
              fig.rms3d_sim_mm);
  std::fflush(stdout);
  return fig;
}

// Renders, tracks and scores the whole sweep once per test program.
const Sweep& RunSweep() {
  static const Sweep sweep = [] {
    Sweep s;
    const int rigs = EnvInt("MIRRORCAP_SWEEP_RIGS", 20);
    // 14 frames: a 15-degree turn there and back takes the head 3-5 degrees per frame (fewer
  // frames turn it faster than the tracker's sudden-motion test allows).
  const int frames = EnvInt("MIRRORCAP_SWEEP_FRAMES", 14);
    const unsigned seed = static_cast<unsigned>(EnvInt("MIRRORCAP_SWEEP_SEED", 15));
    const int supersample = EnvInt("MIRRORCAP_SWEEP_SUPERSAMPLE", 2);
    // For measuring: MIRRORCAP_SWEEP_ONLY=3,12 runs those rigs alone, MIRRORCAP_SWEEP_LOSSY=0
    // skips the lossy copies.
    std::set<int> only;
    if (const char* o = std::getenv("MIRRORCAP_SWEEP_ONLY"))
      for (std::stringstream in(o); in.good();) {
        int k;
        if (in >> k) only.insert(k);
        in.ignore(1);
      }
    const bool lossy = EnvInt("MIRRORCAP_SWEEP_LOSSY", 1) != 0;
    for (int i = 0; i < rigs; ++i) {
      if (!only.empty() && !only.count(i)) continue;
      const SweepRig r = DrawRig(seed, i, frames, supersample);
      std::printf("[ rig     ] %s, H.264 crf %d, MJPEG q %d\n", r.name.c_str(), r.h264_crf, r.mjpeg_q);
      const sim::FaceTake take = sim::RenderFaceTake(r.rig, r.render, r.face);
      s.lossless.push_back(TrackAndScore(r.name, take, take.images, r.color));
      if (!lossy || !HaveFfmpeg()) continue;
      const auto h264 = LossyCopy(take.images,
                                  "-c:v libx264 -preset veryfast -pix_fmt yuv420p -crf " +
                                      std::to_string(r.h264_crf), ".mp4");
      if (!h264.empty()) s.h264.push_back(TrackAndScore(r.name + " H.264", take, h264, r.color));
      const auto mjpeg = LossyCopy(take.images,
                                   "-c:v mjpeg -pix_fmt yuvj420p -q:v " + std::to_string(r.mjpeg_q),
                                   ".avi");
      if (!mjpeg.empty()) s.mjpeg.push_back(TrackAndScore(r.name + " MJPEG", take, mjpeg, r.color));
    }
    return s;
  }();
  return sweep;
}

// Median and worst over a group of runs for every figure; `worse` says which way is worse.
struct Row {
  std::string figure;
  std::vector<double> values;
  bool higher_is_worse = true;
};

void PrintTable(const std::string& group, const std::vector<RunFigures>& runs) {
  if (runs.empty()) return;
  std::vector<Row> rows = {
      {"recall of fully visible dots (%)", {}, false},
      {"2D error median (px)", {}, true},
      {"2D error RMS (px)", {}, true},
      {"wrong rows with a trusted status", {}, true},
      {"trusted rows on no marker (clutter)", {}, true},
      {"wrong rows flagged for review", {}, true},
      {"markers with no track at all", {}, true},
      {"labels per physical marker (max)", {}, true},
      {"labels / markers seen", {}, true},
      {"3D points > 1.5 mm off, unflagged", {}, true},
      {"3D RMS absolute (mm)", {}, true},
      {"3D RMS after similarity fit (mm)", {}, true},
  };
  for (const RunFigures& r : runs) {
    rows[0].values.push_back(100 * r.Recall());
    rows[1].values.push_back(Median(r.err_px));
    rows[2].values.push_back(Rms(r.err_px));
    rows[3].values.push_back(r.wrong_trusted);
    rows[4].values.push_back(r.clutter_trusted);
    rows[5].values.push_back(r.wrong_flagged);
    rows[6].values.push_back(r.markers_untracked);
    rows[7].values.push_back(r.max_labels_per_marker);
    rows[8].values.push_back(r.markers_seen ? double(r.labels) / r.markers_seen : 0);
    rows[9].values.push_back(r.UnflaggedFar());
    rows[10].values.push_back(r.rms3d_mm);
    rows[11].values.push_back(r.rms3d_sim_mm);
  }
  std::printf("[ table   ] %s, %zu runs: | figure | median | worst |\n", group.c_str(), runs.size());
  for (const Row& row : rows) {
    std::vector<double> v;
    for (double x : row.values)
      if (std::isfinite(x)) v.push_back(x);
    const double worst = v.empty() ? NAN
                         : row.higher_is_worse ? *std::max_element(v.begin(), v.end())
                                               : *std::min_element(v.begin(), v.end());
    std::printf("[ table   ] | %s | %.3f | %.3f |\n", row.figure.c_str(), Median(v), worst);
  }
  std::fflush(stdout);
}

const Sweep& Tables() {
  static const bool printed = [] {
    const Sweep& s = RunSweep();
    PrintTable("as rendered", s.lossless);
    PrintTable("H.264 copies", s.h264);
    PrintTable("MJPEG copies", s.mjpeg);
    return true;
  }();
  (void)printed;
  return RunSweep();
}

template <typename Fn>
double Worst(const std::vector<RunFigures>& runs, Fn fn, bool higher_is_worse = true) {
  double w = higher_is_worse ? -1e300 : 1e300;
  for (const RunFigures& r : runs) {
    const double x = fn(r);
    if (!std::isfinite(x)) return NAN;
    w = higher_is_worse ? std::max(w, x) : std::min(w, x);
  }
  return w;
}

}  // namespace

// Today's worst figures of the default sweep (with the take's 3D review and the first-frames
// flow; docs/tracking.md), with a margin: bounds that the figures must not get worse than.
// Worst rig as rendered: recall 84.2 %, 35 wrong trusted rows, 10 far 3D points; with the
// reduced-chroma detector on 4:2:0 frames and the path review, H.264 copies 176 wrong trusted
// rows, MJPEG copies 77.
constexpr double kRecallBound = 0.81;
constexpr double kWrongBound = 42, kFarBound = 14;
constexpr double kH264WrongBound = 200, kMjpegWrongBound = 90;

// What the sweep holds on its worst rig today (20 rigs, 14 frames, seed 15; the figures in
// docs/tracking.md). The goals already met are asserted as goals; the others at today's worst
// figure plus a margin, as a bound that must not get worse: the goals themselves are
// DISABLED_IssueGoalsOnWorstRig.
TEST(RigSweep, WorstRig) {
  const Sweep& s = Tables();
  ASSERT_GE(s.lossless.size(), 1u);
  if (EnvInt("MIRRORCAP_SWEEP_LOSSY", 1) != 0) {  // (=0: the measuring run without copies)
    ASSERT_TRUE(HaveFfmpeg()) << "the ffmpeg program is needed for the lossy copies";
    EXPECT_EQ(s.h264.size(), s.lossless.size());
    EXPECT_EQ(s.mjpeg.size(), s.lossless.size());
  }
  auto recall = [](const RunFigures& r) { return r.Recall(); };
  auto med = [](const RunFigures& r) { return Median(r.err_px); };
  auto rms = [](const RunFigures& r) { return Rms(r.err_px); };
  auto wrong = [](const RunFigures& r) { return double(r.wrong_trusted); };
  auto far = [](const RunFigures& r) { return double(r.UnflaggedFar()); };
  auto labels = [](const RunFigures& r) { return double(r.max_labels_per_marker); };
  for (const RunFigures& r : s.lossless) EXPECT_TRUE(r.completed) << r.name;
  // Goals met as rendered: 2D median < 0.15 px, RMS < 0.25 px; 3D RMS after a similarity fit
  // within its goal on every rig (worst today: 0.79 of it).
  EXPECT_LT(Worst(s.lossless, med), 0.15);
  EXPECT_LT(Worst(s.lossless, rms), 0.25);
  for (const RunFigures& r : s.lossless) EXPECT_LE(r.rms3d_sim_mm, r.Rms3dGoalMm()) << r.name;
  // Not met (DISABLED_IssueGoalsOnWorstRig): recall, wrong trusted rows, far 3D points,
  // labels per marker (2 today), on the lossy copies all of them.
  // The bounds are the default sweep's; another size or seed has another worst rig.
  for (const char* v : {"MIRRORCAP_SWEEP_RIGS", "MIRRORCAP_SWEEP_FRAMES", "MIRRORCAP_SWEEP_SEED",
                        "MIRRORCAP_SWEEP_SUPERSAMPLE", "MIRRORCAP_SWEEP_REVIEW",
                        "MIRRORCAP_SWEEP_ONLY", "MIRRORCAP_SWEEP_LOSSY",
                        "MIRRORCAP_SWEEP_SURFACE_TOL_MM", "MIRRORCAP_SWEEP_OFFSET_TOL_MM",
                        "MIRRORCAP_SWEEP_THREE_VIEW_TOL_PX", "MIRRORCAP_SWEEP_PATH_TOL_PX",
                        "MIRRORCAP_SWEEP_MIN_CONTRAST"})
    if (std::getenv(v)) GTEST_SKIP() << v << " set: the bounds are the default sweep's";
  EXPECT_GE(Worst(s.lossless, recall, false), kRecallBound);
  EXPECT_LE(Worst(s.lossless, wrong), kWrongBound);
  EXPECT_LE(Worst(s.lossless, far), kFarBound);
  EXPECT_LE(Worst(s.lossless, labels), 2);
  // Lossy copies (several H.264 ones stop early: most tracks lost): what holds today.
  EXPECT_LE(Worst(s.h264, wrong), kH264WrongBound);
  EXPECT_LE(Worst(s.mjpeg, wrong), kMjpegWrongBound);
}

// The issue's "done when" on the worst rig and on every lossy copy.
TEST(RigSweep, DISABLED_IssueGoalsOnWorstRig) {
  const Sweep& s = Tables();
  auto recall = [](const RunFigures& r) { return r.Recall(); };
  auto rms = [](const RunFigures& r) { return Rms(r.err_px); };
  auto med = [](const RunFigures& r) { return Median(r.err_px); };
  auto wrong = [](const RunFigures& r) { return double(r.wrong_trusted); };
  auto far = [](const RunFigures& r) { return double(r.UnflaggedFar()); };
  auto labels = [](const RunFigures& r) { return double(r.max_labels_per_marker); };
  auto untracked = [](const RunFigures& r) { return double(r.markers_untracked); };
  EXPECT_GE(Worst(s.lossless, recall, false), 0.99);
  EXPECT_LT(Worst(s.lossless, rms), 0.25);
  EXPECT_EQ(Worst(s.lossless, wrong), 0);
  EXPECT_EQ(Worst(s.lossless, far), 0);
  EXPECT_LE(Worst(s.lossless, labels), 1);
  EXPECT_EQ(Worst(s.lossless, untracked), 0);
  for (const auto* lossy : {&s.h264, &s.mjpeg}) {
    EXPECT_GE(Worst(*lossy, recall, false), 0.95);
    EXPECT_LT(Worst(*lossy, med), 0.25);
    EXPECT_LT(Worst(*lossy, rms), 0.4);
    EXPECT_EQ(Worst(*lossy, wrong), 0);
    EXPECT_EQ(Worst(*lossy, far), 0);
  }
}
