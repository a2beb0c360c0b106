#include "mirrorcap/tracking/tracker.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "assignment.h"
#include "surface_prior.h"
#include "label_stitch.h"
#include "path_review.h"
#include "take_review.h"
#include "mirrorcap/common/errors.h"

namespace mirrorcap {


const char* TerminationName(TrackRunSummary::Termination t) {
  switch (t) {
    case TrackRunSummary::Termination::kCompleted: return "completed";
    case TrackRunSummary::Termination::kCancelled: return "cancelled";
    case TrackRunSummary::Termination::kTooManyLost: return "too_many_lost";
    case TrackRunSummary::Termination::kConverged: return "converged";
    case TrackRunSummary::Termination::kSuddenMotion: return "sudden_motion";
  }
  return "unknown";
}

std::string TrackRunSummary::FlaggedFrameRanges(int max_ranges) const {
  std::set<int> frames_set;
  for (const Observation& o : flagged) frames_set.insert(o.frame);
  std::string out;
  int ranges = 0, start = -2, prev = -2;
  auto flush = [&] {
    if (start < 0) return;
    if (ranges < max_ranges) {
      out += (out.empty() ? "" : ", ") +
             (start == prev ? std::to_string(start) : std::to_string(start) + "-" + std::to_string(prev));
    }
    ++ranges;
  };
  for (int f : frames_set) {
    if (f != prev + 1) {
      flush();
      start = f;
    }
    prev = f;
  }
  flush();
  if (ranges > max_ranges) out += ", ... (" + std::to_string(ranges) + " ranges)";
  return out;
}

namespace {

struct TrackState {
  bool exists = false;     // this marker has a track in this view
  bool known = false;      // has been seen in this view at least once
  bool active = false;     // has a position to predict from
  cv::Point2d pos{0, 0}, vel{0, 0};
  bool vel_valid = false;
  TrackStatus status = TrackStatus::kLost;
  int misses = 0;
  double ref_area = 0;     // coverage area when first seen, px^2
  double last_area = 0;
  bool last_partial = false;
  bool editable = true;
  bool doubt = false;      // rig, mirror view: the pairing with the front marker had a rival
                           // nearly as good; observations stay "ambiguous" until a frame
                           // shows no unexplained rival (ReviewDoubts)
  bool doubt_flagged = false;  // this frame's "ambiguous" comes from `doubt` alone
};

// cv::norm of a point is the plain root: pixel distances are far from overflow, and
// std::hypot's care is slow.
double Dist(cv::Point2d a, cv::Point2d b) { return cv::norm(a - b); }

// One view's detections during a step, and which of them are already taken.
struct ViewDetections {
  const std::vector<Detection>& D;
  std::vector<bool>& taken;
  int nd;

  // The nearest free detection within `radius` of p (-1 if none); *second, if given, the
  // runner-up.
  int NearestFree(cv::Point2d p, double radius, int* second) const {
    int best = -1;
    double bd = radius, sd = 1e18;
    if (second) *second = -1;
    for (int j = 0; j < nd; ++j) {
      if (taken[j]) continue;
      const double d = Dist({D[j].u_px, D[j].v_px}, p);
      if (d < bd) {
        if (best >= 0 && second) { *second = best; sd = bd; }
        bd = d;
        best = j;
      } else if (d < sd && second) {
        sd = d;
        *second = j;
      }
    }
    (void)sd;
    return best;
  }

  // Gated assignment of the rows `subset` (predictions p, gates g) to the free detections.
  std::vector<int> Assign(const std::vector<cv::Point2d>& p, const std::vector<double>& g,
                          const std::vector<int>& subset) const {
    std::vector<std::vector<double>> cost(subset.size(), std::vector<double>(nd, internal::kNoEdge));
    double gmax = 0;
    for (size_t r = 0; r < subset.size(); ++r) {
      const int rr = subset[r];
      gmax = std::max(gmax, g[rr]);
      for (int j = 0; j < nd; ++j) {
        if (taken[j]) continue;
        const double d = Dist({D[j].u_px, D[j].v_px}, p[rr]);
        if (d < g[rr]) cost[r][j] = d * d;
      }
    }
    return internal::SolveGatedAssignment(cost, gmax * gmax);
  }
};

// One view's editable active tracks during a step (row r is marker rows[r]): their
// predictions, gates, matched detections (-1: none) and optical-flow predictions.
struct ViewRows {
  std::vector<int> rows;
  int nr = 0;
  std::vector<cv::Point2d> pred;
  std::vector<double> gate;
  std::vector<int> match;
  std::vector<std::optional<cv::Point2d>> flow;
  std::vector<bool> ambiguous;
  bool sudden = false;
};

}  // namespace

struct Tracker::Impl {
  ViewLayout layout;
  std::optional<Rig> rig;
  std::vector<int> rig_view;  // layout view -> rig view
  TrackerOptions opt;
  MarkerDetector detector;
  int front = -1;
  std::vector<std::string> labels;
  std::vector<std::vector<TrackState>> st;  // [view][marker]
  std::vector<std::optional<Eigen::Vector3d>> X;  // per marker, last triangulated
  std::vector<int> X_frame;  // per marker, the frame X was last triangulated from >= 2 views
  double pair_tol_px = 2;    // this frame's front/mirror pair tolerance (PairTolerance), px
  int cur_frame = -1;
  std::vector<cv::Mat> inner;  // per view, full-image mask eroded (occlusion test)
  cv::Mat prev_gray, gray;
  // LK pyramids of prev_gray and gray, built once per frame when Flow first needs them (it is
  // called per view and per step of the view; building them on every call was a third of a
  // tracked frame's time).
  std::vector<cv::Mat> prev_pyramid, pyramid;
  int last_frame = -1;
  std::set<std::pair<std::string, std::string>> editable;

  Impl(const ViewLayout& l, const Rig* r, const TrackerOptions& o)
      : layout(l), opt(o), detector(l, o.detector) {
    std::string why;
    Require(opt.Check(&why), "tracker options", why);
    for (size_t v = 0; v < layout.views.size(); ++v)
      if (!layout.views[v].mirror) {
        front = static_cast<int>(v);
        break;
      }
    Require(front >= 0, "layout", "needs a non-mirror (front) view");
    if (r) {
      rig = *r;
      Require(rig->image_size == layout.image_size, "rig",
              "image_size does not match the layout's");
      for (const ViewRegion& vr : layout.views) {
        const int i = rig->ViewIndex(vr.name);
        Require(i >= 0, "rig", "has no view '" + vr.name + "' named in the layout");
        Require(rig->views[i].mirror == vr.mirror, "rig",
                "view '" + vr.name + "' is a mirror in one of rig/layout but not the other");
        rig_view.push_back(i);
      }
    }
    for (size_t v = 0; v < layout.views.size(); ++v) {
      cv::Mat m = ViewMask(layout, static_cast<int>(v));
      cv::erode(m, m, cv::getStructuringElement(cv::MORPH_RECT, {5, 5}));
      inner.push_back(m);
    }
  }

  int NumViews() const { return static_cast<int>(layout.views.size()); }
  int NumMarkers() const { return static_cast<int>(labels.size()); }

  bool Inside(int v, cv::Point2d p) const {
    const int x = cvRound(p.x), y = cvRound(p.y);
    if (x < 0 || y < 0 || x >= inner[v].cols || y >= inner[v].rows) return false;
    return inner[v].at<uchar>(y, x) != 0;
  }

  int AddMarker(const std::string& label) {
    labels.push_back(label);
    for (auto& view : st) view.emplace_back();
    X.emplace_back();
    X_frame.push_back(-1);
    return NumMarkers() - 1;
  }

  void Observe(TrackState& s, cv::Point2d p, const Detection* d, TrackStatus status) {
    if (s.active && (IsObserved(s.status) || s.status == TrackStatus::kJumped ||
                     s.status == TrackStatus::kAmbiguous || s.status == TrackStatus::kPartial)) {
      s.vel = p - s.pos;
      s.vel_valid = true;
    } else {
      s.vel = {0, 0};
      s.vel_valid = false;
    }
    s.pos = p;
    s.active = true;
    s.known = true;
    s.status = status;
    s.doubt_flagged = false;
    if (s.doubt && (status == TrackStatus::kTracked || status == TrackStatus::kPartial)) {
      s.status = TrackStatus::kAmbiguous;
      s.doubt_flagged = true;
    }
    s.misses = 0;
    if (d) {
      if (s.ref_area <= 0 && !d->partial) s.ref_area = d->area_px;
      s.last_area = d->area_px;
      s.last_partial = d->partial;
    }
  }

  void Write(Tracks2D* tracks, int frame, int v, int m, TrackFrameReport* rep) {
    const TrackState& s = st[v][m];
    Observation o;
    o.frame = frame;
    o.view = layout.views[v].name;
    o.marker = labels[m];
    o.u_px = s.pos.x;
    o.v_px = s.pos.y;
    o.status = s.status;
    tracks->Set(o);
    rep->counts[s.status]++;
    rep->tracks++;
    if (NeedsReview(s.status)) rep->flagged++;
  }

  bool IsEditable(int v, int m) const {
    return editable.empty() || editable.count({layout.views[v].name, labels[m]}) > 0;
  }

  // Forgets every marker and track and starts over on `frame` (Initialize, Seed).
  void Restart(const cv::Mat& frame) {
    labels.clear();
    X.clear();
    X_frame.clear();
    st.assign(NumViews(), {});
    gray.release();
    pyramid.clear();
    UpdateGray(frame);
  }

  void UpdateGray(const cv::Mat& frame) {
    prev_gray = gray;
    prev_pyramid = std::move(pyramid);
    pyramid.clear();
    gray = cv::Mat();  // a fresh buffer: prev_gray keeps the old one
    cv::cvtColor(frame, gray, cv::COLOR_BGR2GRAY);
  }

  // `pyr` (prev_pyramid or pyramid) for `image`, built if it is not yet.
  const std::vector<cv::Mat>& Pyramid(const cv::Mat& image, std::vector<cv::Mat>& pyr) {
    if (pyr.empty())
      cv::buildOpticalFlowPyramid(image, pyr, cv::Size(opt.flow_window_px, opt.flow_window_px),
                                  opt.flow_levels);
    return pyr;
  }

  // LK predictions for the given tracks (previous position -> this frame).
  std::vector<std::optional<cv::Point2d>> Flow(const std::vector<cv::Point2d>& from) {
    std::vector<std::optional<cv::Point2d>> out(from.size());
    if (!opt.optical_flow || from.empty() || prev_gray.empty() ||
        prev_gray.size() != gray.size())
      return out;
    std::vector<cv::Point2f> p0, p1;
    for (const auto& p : from) p0.emplace_back(static_cast<float>(p.x), static_cast<float>(p.y));
    std::vector<uchar> ok;
    std::vector<float> err;
    cv::calcOpticalFlowPyrLK(Pyramid(prev_gray, prev_pyramid), Pyramid(gray, pyramid), p0, p1, ok, err,
                             cv::Size(opt.flow_window_px, opt.flow_window_px), opt.flow_levels,
                             cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 20, 0.03));
    for (size_t i = 0; i < from.size(); ++i)
      if (ok[i]) out[i] = cv::Point2d(p1[i].x, p1[i].y);
    return out;
  }

  std::optional<cv::Point2d> ProjectMarker(int v, int m) const {
    if (!rig || !X[m]) return std::nullopt;
    auto p = rig->Project(rig_view[v], *X[m]);
    if (!p) return std::nullopt;
    return cv::Point2d(p->x(), p->y());
  }

  // How far a front/mirror pair may miss the reflection model this frame: five times the
  // median miss of this frame's tracked pairs (how good the calibration and the centres are),
  // at least 0.8 px and at most consistency_tol_px. A track that slid onto a neighbour's dot
  // near the epipolar curve misses by more than a good pair.
  double PairTolerance(const std::vector<double>& tracked_pair_errors_px) const {
    std::vector<double> errs = tracked_pair_errors_px;
    if (errs.size() < 8) return opt.consistency_tol_px;
    std::nth_element(errs.begin(), errs.begin() + errs.size() / 2, errs.end());
    return std::clamp(5 * errs[errs.size() / 2], 0.8, opt.consistency_tol_px);
  }

  // Triangulates every marker from the views that observed it this frame; flags mirror
  // observations that disagree with the front.
  void CrossViewCheck(int frame, const Tracks2D* tracks) {
    (void)tracks;
    if (!rig) return;
    auto observed = [](const TrackState& t) {
      return t.exists && t.active &&
             (t.status == TrackStatus::kTracked || t.status == TrackStatus::kManual);
    };
    // Every front/mirror pair of the frame, triangulated once.
    std::vector<std::vector<std::optional<Triangulation>>> pair(
        NumMarkers(), std::vector<std::optional<Triangulation>>(NumViews()));
    std::vector<double> tracked_errs;
    for (int m = 0; m < NumMarkers(); ++m) {
      const TrackState& f = st[front][m];
      if (!observed(f)) continue;
      for (int v = 0; v < NumViews(); ++v) {
        const TrackState& s = st[v][m];
        if (v == front || !observed(s)) continue;
        pair[m][v] = TriangulatePixels(*rig, {rig_view[front], rig_view[v]}, {f.pos, s.pos});
        if (pair[m][v] && f.status == TrackStatus::kTracked && s.status == TrackStatus::kTracked)
          tracked_errs.push_back(pair[m][v]->max_error_px);
      }
    }
    pair_tol_px = PairTolerance(tracked_errs);
    for (int m = 0; m < NumMarkers(); ++m) {
      const TrackState& f = st[front][m];
      const bool front_ok = observed(f);
      std::vector<int> views;
      std::vector<cv::Point2d> px;
      if (front_ok) {
        views.push_back(rig_view[front]);
        px.push_back(f.pos);
      }
      for (int v = 0; v < NumViews(); ++v) {
        if (v == front) continue;
        TrackState& s = st[v][m];
        if (!observed(s)) continue;
        if (front_ok) {
          const std::optional<Triangulation>& t = pair[m][v];
          if (!t || t->max_error_px > pair_tol_px) {
            if (s.status != TrackStatus::kManual && s.editable) {
              s.status = TrackStatus::kAmbiguous;
              // Back to tracked only once a frame settles the pairing, unless the front dot
              // is the likely culprit: fading as it turns away (its centre drifts to the
              // visible part) just before it leaves the front view.
              const bool front_whole =
                  !f.last_partial && (f.ref_area <= 0 || f.last_area >= 0.7 * f.ref_area);
              if (front_whole) s.doubt = true;
            }
            continue;
          }
        }
        views.push_back(rig_view[v]);
        px.push_back(s.pos);
      }
      if (views.size() >= 2) {
        auto t = TriangulatePixels(*rig, views, px);
        if (t) {
          X[m] = t->point_mm;
          X_frame[m] = frame;
        }
      } else if (front_ok && X[m] && std::abs(frame - X_frame[m]) <= 10) {
        // Keep the last depth along the new front ray: the marker moved with the face.
        const Ray3d r = PixelRay3d(*rig, rig_view[front], f.pos);
        const double depth = (*X[m] - r.origin_mm).norm();
        X[m] = r.origin_mm + r.dir * depth;
      }
    }
  }

  // A marker entering a view is paired along an epipolar curve, and a dot of another
  // (unlabelled, or hidden elsewhere) marker can lie on that curve when the right one is
  // hidden. Such a wrong pair triangulates off the face. The surface this frame's triangulated
  // markers describe, keyed by their pixels in `key_view`:
  internal::SurfacePrior FramePrior(int key_view, int frame) const {
    std::vector<internal::SurfaceSample> samples;
    for (int m = 0; m < NumMarkers(); ++m)
      if (X[m] && X_frame[m] == frame && st[key_view][m].active &&
          IsObserved(st[key_view][m].status))
        samples.push_back({m, st[key_view][m].pos, *X[m]});
    return internal::SurfacePrior(std::move(samples));
  }
  // Markers seen in `key_view` but without a track in `to_view` are paired with the free
  // detections of `to_view` on their epipolar curves; every marker tracked in both competes for
  // the same dots, so one sitting on the same curve makes the pair ambiguous instead of
  // silently wrong. Stricter than at the neutral frame: half the epipolar tolerance, and only
  // where the surface of this frame's triangulated markers vouches for the pair (within
  // entering_depth_tol_mm); a pair it cannot vouch for waits for the operator.
  void PairEntering(int key_view, int to_view, const std::vector<Detection>& D,
                    std::vector<bool>* taken, const std::vector<char>& wrote, int frame);

  // Where marker `m`, seen at `px` in `key_view`, is expected in 3D: its own position when it
  // was triangulated this frame, else the surface's.
  std::optional<Eigen::Vector3d> ExpectedAt(const internal::SurfacePrior& prior, int key_view,
                                            int m, cv::Point2d px, int frame) const {
    if (X[m] && X_frame[m] == frame) return X[m];
    return Expected(prior, PixelRay3d(*rig, rig_view[key_view], px), px, m,
                    opt.entering_depth_tol_mm);
  }

  // The neutral frame's front/mirror pairs, per layout view (empty for the front). Dots near
  // one epipolar curve cannot be told apart by a pair's reprojection error alone, so the pairs
  // that are unambiguous by it describe the face's surface, and the association is repeated
  // weighing each pair's distance from the surface its neighbours predict as well (a wrong
  // pair lies 10-60 mm in front of or behind the face; the prediction is good to a few mm):
  // twice, so that the pairs settled in the first round help their neighbours in the second.
  std::vector<ViewAssociation> AssociateNeutral(const std::vector<std::vector<Detection>>& dets,
                                                const std::vector<cv::Point2d>& fp) const {
    std::vector<ViewAssociation> out(NumViews());
    if (!rig) return out;
    const int nf = static_cast<int>(fp.size());
    std::vector<std::vector<cv::Point2d>> mp(NumViews());
    for (int v = 0; v < NumViews(); ++v)
      for (const Detection& d : dets[v]) mp[v].emplace_back(d.u_px, d.v_px);
    std::vector<std::optional<Eigen::Vector3d>> expected;
    for (int round = 0; round < 3; ++round) {
      for (int v = 0; v < NumViews(); ++v)
        if (v != front)
          out[v] = AssociateViews(*rig, rig_view[front], fp, rig_view[v], mp[v],
                                  opt.association, expected);
      if (round == 2) break;
      std::vector<internal::SurfaceSample> samples;
      for (int i = 0; i < nf; ++i) {
        std::vector<int> views{rig_view[front]};
        std::vector<cv::Point2d> px{fp[i]};
        for (int v = 0; v < NumViews(); ++v) {
          if (v == front || out[v].front_to_mirror[i] < 0 || out[v].ambiguous[i]) continue;
          views.push_back(rig_view[v]);
          px.push_back(mp[v][out[v].front_to_mirror[i]]);
        }
        if (views.size() < 2) continue;
        auto t = TriangulatePixels(*rig, views, px);
        if (t && t->max_error_px <= opt.association.epipolar_tol_px)
          samples.push_back({i, fp[i], t->point_mm});
      }
      const internal::SurfacePrior prior(std::move(samples));
      expected.assign(nf, std::nullopt);
      for (int i = 0; i < nf; ++i)
        expected[i] = Expected(prior, PixelRay3d(*rig, rig_view[front], fp[i]), fp[i], i,
                               opt.association.surface_tol_mm);
    }
    return out;
  }

  // The prior's prediction, if its neighbours fit their plane well enough to trust it at
  // `tol_mm` (a strongly curved patch predicts nothing rather than something wrong).
  static std::optional<Eigen::Vector3d> Expected(const internal::SurfacePrior& prior,
                                                 const Ray3d& ray, cv::Point2d key_px,
                                                 int marker, double tol_mm) {
    auto p = prior.Predict(ray, key_px, marker);
    if (!p || p->fit_rms_mm > 0.5 * tol_mm) return std::nullopt;
    return p->point_mm;
  }

  // A mirror row flagged jumped (far from both 2D predictions: typically the first frame of a
  // head turn, with no velocity yet, where a side of the face moves several mm in depth) is
  // explained when it pairs with its tracked front observation and its point lies on the
  // surface this frame's settled markers describe (within half entering_depth_tol_mm); a
  // neighbour's dot on the epipolar curve lies 10-60 mm off it. Then it is tracked and
  // triangulated like the others.
  void RelieveJumps(int frame) {
    if (!rig) return;
    const internal::SurfacePrior prior = FramePrior(front, frame);
    for (int m = 0; m < NumMarkers(); ++m) {
      const TrackState& f = st[front][m];
      if (!f.exists || !f.active || f.status != TrackStatus::kTracked) continue;
      for (int v = 0; v < NumViews(); ++v) {
        TrackState& s = st[v][m];
        if (v == front || !s.exists || !s.active || !s.editable ||
            s.status != TrackStatus::kJumped)
          continue;
        auto t = TriangulatePixels(*rig, {rig_view[front], rig_view[v]}, {f.pos, s.pos});
        if (!t || t->max_error_px > opt.consistency_tol_px) continue;
        const auto expected = Expected(prior, PixelRay3d(*rig, rig_view[front], f.pos), f.pos,
                                       m, opt.entering_depth_tol_mm);
        if (!expected || (t->point_mm - *expected).norm() > 0.5 * opt.entering_depth_tol_mm)
          continue;
        s.status = s.last_partial ? TrackStatus::kPartial : TrackStatus::kTracked;
        X[m] = t->point_mm;
        X_frame[m] = frame;
      }
    }
  }

  TrackFrameReport StepView(const std::vector<std::vector<Detection>>& dets, int frame,
                       Tracks2D* tracks);
  // StepView's stages. For one view: its tracks followed to this frame's detections.
  void TrackView(int v, const std::vector<Detection>& D, int frame, Tracks2D* tracks,
                 std::vector<bool>& taken, std::vector<char>& wrote, TrackFrameReport* rep);
  std::vector<int> HoldFixed(int v, ViewDetections& vd, int frame, Tracks2D* tracks,
                             std::vector<char>& wrote);
  void Predict(int v, ViewRows& r) const;
  void FlowWithoutVelocity(int v, ViewRows& r);
  bool SuddenMotion(int v, const ViewDetections& vd, const ViewRows& r) const;
  void FlowReassign(int v, ViewDetections& vd, ViewRows& r);
  void FlagAmbiguous(const ViewDetections& vd, ViewRows& r) const;
  void SetStatuses(int v, const ViewDetections& vd, const ViewRows& r);
  // The whole frame after a sudden motion in a view.
  void FlagSuddenFrame(int frame, Tracks2D* tracks, const std::vector<std::vector<char>>& wrote,
                       TrackFrameReport* rep);
  // For one view, after the cross-view check: inactive tracks found again, entering markers.
  void ReacquireView(int v, const std::vector<Detection>& D, int frame, std::vector<bool>& taken,
                     const std::vector<char>& wrote, TrackFrameReport* rep);
  void Reacquire(int v, ViewDetections& vd, int frame, const std::vector<char>& wrote);
  // Clears the doubt of mirror pairings whose epipolar curve holds no rival this frame (every
  // other dot near it belongs to a settled pair of another marker).
  void ReviewDoubts(const std::vector<std::vector<Detection>>& dets, int frame);
};

Tracker::Tracker(const ViewLayout& layout, const Rig* rig, const TrackerOptions& options)
    : impl_(std::make_unique<Impl>(layout, rig, options)) {}
Tracker::~Tracker() = default;
const std::vector<std::string>& Tracker::labels() const { return impl_->labels; }
bool Tracker::has_rig() const { return impl_->rig.has_value(); }
MarkerDetector& Tracker::detector() { return impl_->detector; }

void Tracker::SetEditable(const std::set<std::pair<std::string, std::string>>& editable) {
  impl_->editable = editable;
  for (int v = 0; v < impl_->NumViews(); ++v)
    for (int m = 0; m < impl_->NumMarkers(); ++m) impl_->st[v][m].editable = impl_->IsEditable(v, m);
}

InitReport Tracker::Initialize(const cv::Mat& frame, int frame_index, Tracks2D* tracks) {
  Impl& I = *impl_;
  I.Restart(frame);
  const auto dets = I.detector.Detect(frame);
  InitReport rep;
  rep.frame = frame_index;
  rep.used_rig = I.rig.has_value();
  for (int v = 0; v < I.NumViews(); ++v) rep.detections[I.layout.views[v].name] = static_cast<int>(dets[v].size());
  const auto& fd = dets[I.front];
  const int nf = static_cast<int>(fd.size());
  const int width = nf >= 100 ? 3 : 2;
  auto label = [&](const std::string& prefix, int i) {
    char buf[32];
    std::snprintf(buf, sizeof(buf), "%0*d", width, i);
    return prefix + buf;
  };
  std::vector<cv::Point2d> fp;
  for (int i = 0; i < nf; ++i) {
    const int m = I.AddMarker(label("M", i));
    TrackState& s = I.st[I.front][m];
    s.exists = true;
    I.Observe(s, {fd[i].u_px, fd[i].v_px}, &fd[i],
              fd[i].partial ? TrackStatus::kPartial : TrackStatus::kTracked);
    fp.emplace_back(fd[i].u_px, fd[i].v_px);
  }
  std::vector<bool> assoc(nf, false);
  const std::vector<ViewAssociation> pairs = I.AssociateNeutral(dets, fp);
  for (int v = 0; v < I.NumViews(); ++v) {
    if (v == I.front) continue;
    const auto& md = dets[v];
    std::vector<cv::Point2d> mp;
    for (const Detection& d : md) mp.emplace_back(d.u_px, d.v_px);
    std::vector<int> unmatched;
    if (I.rig) {
      const ViewAssociation& a = pairs[v];
      for (int i = 0; i < nf; ++i) {
        TrackState& s = I.st[v][i];
        s.exists = true;  // with a rig every marker may appear in every view
        const int j = a.front_to_mirror[i];
        if (j < 0) {
          s.status = TrackStatus::kOccluded;
          s.pos = {-1, -1};
          continue;
        }
        // An ambiguous pairing is written "ambiguous" through the doubt (Observe), which
        // ReviewDoubts can clear once the surface of the settled pairs vouches for it.
        const TrackStatus status = md[j].partial ? TrackStatus::kPartial : TrackStatus::kTracked;
        s.doubt = a.ambiguous[i];
        I.Observe(s, mp[j], &md[j], status);
        assoc[i] = true;
      }
      unmatched = a.unmatched_mirror;
    } else {
      for (int j = 0; j < static_cast<int>(md.size()); ++j) unmatched.push_back(j);
    }
    for (int k = 0; k < static_cast<int>(unmatched.size()); ++k) {
      const int j = unmatched[k];
      const int m = I.AddMarker(label(I.layout.views[v].name + "-", k));
      TrackState& s = I.st[v][m];
      s.exists = true;
      I.Observe(s, mp[j], &md[j], md[j].partial ? TrackStatus::kPartial : TrackStatus::kTracked);
      if (I.rig) {  // a mirror-only marker may show up in the other views later
        for (int w = 0; w < I.NumViews(); ++w)
          if (w != v) {
            I.st[w][m].exists = true;
            I.st[w][m].status = TrackStatus::kOccluded;
            I.st[w][m].pos = {-1, -1};
          }
      }
      ++rep.mirror_only;
    }
  }
  rep.associated = static_cast<int>(std::count(assoc.begin(), assoc.end(), true));
  SetEditable(I.editable);
  I.CrossViewCheck(frame_index, tracks);
  I.ReviewDoubts(dets, frame_index);
  for (int v = 0; v < I.NumViews(); ++v)
    for (int m = 0; m < I.NumMarkers(); ++m)
      if (v != I.front && I.st[v][m].doubt && I.st[v][m].active) ++rep.ambiguous_pairs;
  TrackFrameReport fr;
  for (int v = 0; v < I.NumViews(); ++v)
    for (int m = 0; m < I.NumMarkers(); ++m)
      if (I.st[v][m].exists) I.Write(tracks, frame_index, v, m, &fr);
  I.last_frame = frame_index;
  rep.labels = I.labels;
  char buf[256];
  if (I.rig) {
    std::snprintf(buf, sizeof(buf),
                  "%d front markers, %d associated with a mirror view by the rig's reflection "
                  "model, %d ambiguous pairs, %d mirror-only",
                  nf, rep.associated, rep.ambiguous_pairs, rep.mirror_only);
  } else {
    std::snprintf(buf, sizeof(buf),
                  "%d front markers; no rig: views tracked independently by continuity, %d "
                  "mirror-view markers carry provisional labels <view>-NN (merge them)",
                  nf, rep.mirror_only);
  }
  rep.message = buf;
  return rep;
}

void Tracker::Seed(const cv::Mat& frame, const Tracks2D& tracks, int frame_index, int direction) {
  Impl& I = *impl_;
  I.Restart(frame);
  for (const std::string& m : tracks.Markers()) I.AddMarker(m);
  const std::vector<std::string> markers = I.labels;
  for (int v = 0; v < I.NumViews(); ++v) {
    const std::string& vn = I.layout.views[v].name;
    for (int m = 0; m < I.NumMarkers(); ++m) {
      TrackState& s = I.st[v][m];
      // A track exists in a view if the marker has any row there.
      const Observation* o = tracks.Find(frame_index, vn, markers[m]);
      bool any = o != nullptr;
      if (!any) {
        for (int d : {1, -1, 2, -2})
          if (tracks.Find(frame_index + d, vn, markers[m])) any = true;
      }
      if (!any && I.rig) any = true;
      s.exists = any;
      if (!o) {
        s.status = TrackStatus::kOccluded;
        continue;
      }
      s.status = o->status;
      s.pos = {o->u_px, o->v_px};
      s.active = HasPosition(o->status);
      s.known = true;
      // A stored ambiguous mirror row may be an unsettled pairing: keep doubting it.
      s.doubt = I.rig && v != I.front && o->status == TrackStatus::kAmbiguous;
      const Observation* p = tracks.Find(frame_index - direction, vn, markers[m]);
      // Velocity only from a trusted neighbour (a jumped one would carry the jump along).
      if (s.active && p && (IsObserved(p->status) || p->status == TrackStatus::kInterpolated)) {
        s.vel = s.pos - cv::Point2d(p->u_px, p->v_px);
        s.vel_valid = true;
      }
    }
  }
  // Reference areas for the fade-out test come from this frame's detections.
  const auto dets = I.detector.Detect(frame);
  for (int v = 0; v < I.NumViews(); ++v)
    for (int m = 0; m < I.NumMarkers(); ++m) {
      TrackState& s = I.st[v][m];
      if (!s.active) continue;
      for (const Detection& d : dets[v])
        if (Dist({d.u_px, d.v_px}, s.pos) < 1.5) {
          s.ref_area = s.last_area = d.area_px;
          s.last_partial = d.partial;
        }
    }
  SetEditable(I.editable);
  I.CrossViewCheck(frame_index, &tracks);
  I.last_frame = frame_index;
}

TrackFrameReport Tracker::Step(const cv::Mat& frame, int frame_index, Tracks2D* tracks) {
  Impl& I = *impl_;
  I.UpdateGray(frame);
  const auto dets = I.detector.Detect(frame);
  TrackFrameReport rep = I.StepView(dets, frame_index, tracks);
  I.last_frame = frame_index;
  return rep;
}

TrackFrameReport Tracker::Impl::StepView(const std::vector<std::vector<Detection>>& dets, int frame,
                                    Tracks2D* tracks) {
  TrackFrameReport rep;
  rep.frame = frame;
  std::vector<std::vector<bool>> taken(NumViews());
  std::vector<std::vector<char>> wrote(NumViews(), std::vector<char>(NumMarkers(), 0));
  for (int v = 0; v < NumViews(); ++v) TrackView(v, dets[v], frame, tracks, taken[v], wrote[v], &rep);
  if (rep.sudden_motion) {
    FlagSuddenFrame(frame, tracks, wrote, &rep);
    return rep;
  }
  CrossViewCheck(frame, tracks);
  RelieveJumps(frame);
  for (int v = 0; v < NumViews(); ++v) ReacquireView(v, dets[v], frame, taken[v], wrote[v], &rep);
  ReviewDoubts(dets, frame);
  for (int v = 0; v < NumViews(); ++v)
    for (int m = 0; m < NumMarkers(); ++m)
      if (st[v][m].exists && wrote[v][m] != 2) Write(tracks, frame, v, m, &rep);
  return rep;
}

void Tracker::Impl::TrackView(int v, const std::vector<Detection>& D, int frame, Tracks2D* tracks,
                              std::vector<bool>& taken, std::vector<char>& wrote,
                              TrackFrameReport* rep) {
  const int nd = static_cast<int>(D.size());
  taken.assign(nd, false);
  ViewDetections vd{D, taken, nd};
  ViewRows r;
  r.rows = HoldFixed(v, vd, frame, tracks, wrote);
  r.nr = static_cast<int>(r.rows.size());
  Predict(v, r);
  FlowWithoutVelocity(v, r);
  std::vector<int> all(r.nr);
  for (int i = 0; i < r.nr; ++i) all[i] = i;
  r.match = vd.Assign(r.pred, r.gate, all);
  r.sudden = SuddenMotion(v, vd, r);
  if (r.sudden) rep->sudden_motion = true;
  FlowReassign(v, vd, r);
  for (int i = 0; i < r.nr; ++i)
    if (r.match[i] >= 0) taken[r.match[i]] = true;
  FlagAmbiguous(vd, r);
  SetStatuses(v, vd, r);
}

// 1. Fixed observations: tracks we may not write, and the operator's keyframes. Returns the
// other active tracks (the rows to follow).
std::vector<int> Tracker::Impl::HoldFixed(int v, ViewDetections& vd, int frame,
                                          Tracks2D* tracks, std::vector<char>& wrote) {
  const auto& D = vd.D;
  const std::string& vn = layout.views[v].name;
  std::vector<int> rows;
  for (int m = 0; m < NumMarkers(); ++m) {
    TrackState& s = st[v][m];
    if (!s.exists) continue;
    const Observation* o = tracks->Find(frame, vn, labels[m]);
    if (!s.editable || (o && o->status == TrackStatus::kManual)) {
      if (o && HasPosition(o->status)) {
        const cv::Point2d p(o->u_px, o->v_px);
        const int j = vd.NearestFree(p, 2.0, nullptr);
        if (j >= 0) vd.taken[j] = true;
        Observe(s, p, j >= 0 ? &D[j] : nullptr, o->status);
      } else if (o) {
        s.status = o->status;
        s.active = false;
      }
      wrote[m] = 2;  // fixed: not rewritten
      continue;
    }
    if (s.active) rows.push_back(m);
  }
  return rows;
}

// 2. Constant-velocity prediction, and its gate (the assignment follows in TrackView).
void Tracker::Impl::Predict(int v, ViewRows& r) const {
  const int nr = r.nr;
  std::vector<cv::Point2d>& pred = r.pred;
  std::vector<double>& gate = r.gate;
  pred.resize(nr);
  gate.resize(nr);
  for (int i = 0; i < nr; ++i) {
    const TrackState& s = st[v][r.rows[i]];
    pred[i] = s.pos + (s.vel_valid ? s.vel : cv::Point2d(0, 0));
    const double speed = s.vel_valid ? std::hypot(s.vel.x, s.vel.y) : 0.0;
    gate[i] = std::min(opt.max_gate_px, opt.gate_px + opt.gate_speed_factor * speed);
  }
}

// 2b. Rows with no velocity yet (the first frame after the neutral one, after a gap) are
// predicted by optical flow: standing still is a poor guess when the head already moves, and
// with markers 10 px apart a motion of half that lands the nearest-neighbour assignment on the
// neighbouring dot (seen on the sweep's dense rigs: labels hopping between neighbours over the
// first frames of a head turn).
void Tracker::Impl::FlowWithoutVelocity(int v, ViewRows& r) {
  std::vector<int> rows;
  std::vector<cv::Point2d> from;
  for (int i = 0; i < r.nr; ++i)
    if (!st[v][r.rows[i]].vel_valid) rows.push_back(i), from.push_back(st[v][r.rows[i]].pos);
  if (rows.empty()) return;
  const auto flow = Flow(from);
  // A row's own flow can lock onto a neighbouring dot; the motion of the face is smooth, so
  // each row moves by the median flow of its nearest rows (itself included).
  std::vector<int> ok;
  for (size_t k = 0; k < rows.size(); ++k)
    if (flow[k]) ok.push_back(static_cast<int>(k));
  if (ok.empty()) return;
  constexpr size_t kNeighbours = 7;
  std::vector<std::pair<double, int>> near;
  std::vector<double> dx, dy;
  for (size_t k = 0; k < rows.size(); ++k) {
    near.clear();
    for (int j : ok) near.push_back({Dist(from[k], from[j]), j});
    const size_t n = std::min(kNeighbours, near.size());
    std::partial_sort(near.begin(), near.begin() + n, near.end());
    dx.clear(), dy.clear();
    for (size_t i = 0; i < n; ++i) {
      const int j = near[i].second;
      dx.push_back(flow[j]->x - from[j].x), dy.push_back(flow[j]->y - from[j].y);
    }
    std::nth_element(dx.begin(), dx.begin() + n / 2, dx.end());
    std::nth_element(dy.begin(), dy.begin() + n / 2, dy.end());
    r.pred[rows[k]] = from[k] + cv::Point2d(dx[n / 2], dy[n / 2]);
  }
}

// Sudden motion (a dropped stretch of video, a jerk of the head): when most tracks of the
// view find nothing near their constant-velocity prediction, nearest-neighbour assignment
// can land on the neighbouring dots. Such a frame is flagged whole (jumped) and the pass
// stops there for a person, instead of guessing.
bool Tracker::Impl::SuddenMotion(int v, const ViewDetections& vd, const ViewRows& rv) const {
  const auto& D = vd.D;
  const int nr = rv.nr;
  const std::vector<int>& rows = rv.rows;
  const std::vector<int>& match = rv.match;
  const std::vector<cv::Point2d>& pred = rv.pred;
  bool sudden = false;
  if (nr >= opt.sudden_min_tracks) {
    int far = 0, counted = 0;
    for (int r = 0; r < nr; ++r) {
      if (!st[v][rows[r]].vel_valid) continue;  // no motion model yet: nothing to test
      if (match[r] < 0 && !Inside(v, pred[r])) continue;  // leaving the view: expected
      ++counted;
      if (match[r] < 0 || Dist({D[match[r]].u_px, D[match[r]].v_px}, pred[r]) > opt.jump_px)
        ++far;
    }
    sudden = counted >= opt.sudden_min_tracks && far > opt.sudden_fraction * counted;
  }
  return sudden;
}

// 3. Optical flow for the rows that found nothing or something far from the prediction.
void Tracker::Impl::FlowReassign(int v, ViewDetections& vd, ViewRows& rv) {
  const auto& D = vd.D;
  const int nd = vd.nd;
  const int nr = rv.nr;
  const std::vector<int>& rows = rv.rows;
  std::vector<int>& match = rv.match;
  std::vector<cv::Point2d>& pred = rv.pred;
  const std::vector<double>& gate = rv.gate;
  std::vector<int> need;
  for (int r = 0; r < nr; ++r) {
    if (match[r] < 0 || Dist({D[match[r]].u_px, D[match[r]].v_px}, pred[r]) > opt.jump_px)
      need.push_back(r);
  }
  std::vector<std::optional<cv::Point2d>>& flow = rv.flow;
  flow.resize(nr);
  if (!need.empty() && opt.optical_flow) {
    std::vector<cv::Point2d> from;
    for (int r : need) from.push_back(st[v][rows[r]].pos);
    auto f = Flow(from);
    for (size_t k = 0; k < need.size(); ++k) flow[need[k]] = f[k];
    // Re-assign those rows around their flow prediction, among detections the others left.
    std::vector<bool> held(nd, false);
    for (int r = 0; r < nr; ++r)
      if (match[r] >= 0 && std::find(need.begin(), need.end(), r) == need.end()) held[match[r]] = true;
    std::vector<int> sub;
    std::vector<cv::Point2d> p2 = pred;
    std::vector<double> g2 = gate;
    for (int r : need)
      if (flow[r]) {
        sub.push_back(r);
        p2[r] = *flow[r];
        g2[r] = std::max(3.0, 0.5 * opt.gate_px);
      }
    if (!sub.empty()) {
      for (int j = 0; j < nd; ++j) if (held[j]) vd.taken[j] = true;
      std::vector<int> m2 = vd.Assign(p2, g2, sub);
      for (int j = 0; j < nd; ++j) if (held[j]) vd.taken[j] = false;
      for (size_t k = 0; k < sub.size(); ++k) {
        const int r = sub[k];
        if (m2[k] >= 0) {
          match[r] = m2[k];
          pred[r] = *flow[r];  // the flow prediction explains it: not a jump
        }
      }
      // Two rows must not share a detection after the re-assignment.
      std::vector<int> owner(nd, -1);
      for (int r = 0; r < nr; ++r) {
        if (match[r] < 0) continue;
        if (owner[match[r]] >= 0) {
          const int o = owner[match[r]];
          const bool keep_o = std::find(sub.begin(), sub.end(), o) == sub.end();
          if (keep_o) match[r] = -1; else { match[o] = -1; owner[match[r]] = r; }
        } else {
          owner[match[r]] = r;
        }
      }
    }
  }
}

// 4. Ambiguity: an unclaimed second candidate or a nearly-as-good swap.
void Tracker::Impl::FlagAmbiguous(const ViewDetections& vd, ViewRows& rv) const {
  const auto& D = vd.D;
  const int nd = vd.nd;
  const int nr = rv.nr;
  const std::vector<int>& match = rv.match;
  const std::vector<cv::Point2d>& pred = rv.pred;
  const std::vector<double>& gate = rv.gate;
  std::vector<bool>& ambiguous = rv.ambiguous;
  ambiguous.assign(nr, false);
  std::vector<int> owner(nd, -1);
  for (int r = 0; r < nr; ++r) if (match[r] >= 0) owner[match[r]] = r;
  for (int r = 0; r < nr; ++r) {
    if (match[r] < 0) continue;
    const double d1 = Dist({D[match[r]].u_px, D[match[r]].v_px}, pred[r]);
    for (int k = 0; k < nd; ++k) {
      if (k == match[r]) continue;
      const double dk = Dist({D[k].u_px, D[k].v_px}, pred[r]);
      if (dk >= gate[r]) continue;
      if (owner[k] < 0) {
        if (dk < d1 + opt.ambiguity_margin_px && !vd.taken[k]) ambiguous[r] = true;
      } else {
        const int r2 = owner[k];
        const double d2 = Dist({D[k].u_px, D[k].v_px}, pred[r2]);
        const double swapped = dk + Dist({D[match[r]].u_px, D[match[r]].v_px}, pred[r2]);
        if (swapped < d1 + d2 + opt.ambiguity_margin_px) ambiguous[r] = ambiguous[r2] = true;
      }
    }
  }
}

// 5. Statuses.
void Tracker::Impl::SetStatuses(int v, const ViewDetections& vd, const ViewRows& rv) {
  const auto& D = vd.D;
  const int nr = rv.nr;
  const std::vector<int>& rows = rv.rows;
  const std::vector<int>& match = rv.match;
  const std::vector<cv::Point2d>& pred = rv.pred;
  const std::vector<std::optional<cv::Point2d>>& flow = rv.flow;
  const std::vector<bool>& ambiguous = rv.ambiguous;
  const bool sudden = rv.sudden;
  for (int r = 0; r < nr; ++r) {
    const int m = rows[r];
    TrackState& s = st[v][m];
    if (match[r] >= 0) {
      const Detection& d = D[match[r]];
      const cv::Point2d p(d.u_px, d.v_px);
      TrackStatus status = TrackStatus::kTracked;
      const bool far_cv = Dist(p, pred[r]) > opt.jump_px;
      const bool far_flow = !flow[r] || Dist(p, *flow[r]) > 0.5 * opt.jump_px;
      if (d.partial) status = TrackStatus::kPartial;
      if (far_cv && far_flow) status = TrackStatus::kJumped;
      if (ambiguous[r]) {
        status = TrackStatus::kAmbiguous;
        // Rig, mirror view: which of two close dots this track follows decides its pairing
        // with the front; doubt it until a frame settles it (ReviewDoubts).
        if (rig && v != front) s.doubt = true;
      }
      if (sudden) status = TrackStatus::kJumped;
      Observe(s, p, &d, status);
      continue;
    }
    const cv::Point2d p = flow[r] ? *flow[r] : pred[r];
    const bool faded = s.last_partial || (s.ref_area > 0 && s.last_area < 0.5 * s.ref_area);
    if (!Inside(v, p) || faded) {
      s.status = TrackStatus::kOccluded;
      s.active = false;
      s.pos = p;
      continue;
    }
    ++s.misses;
    if (s.misses <= opt.max_predicted_frames) {
      s.status = TrackStatus::kPredicted;
      s.pos = p;
    } else {
      s.status = TrackStatus::kLost;
      s.active = false;
    }
  }
}

// One view moved suddenly: the whole frame did (the views are one exposure). Nothing of it
// is trusted, nothing is re-acquired; the pass stops here for a person.
void Tracker::Impl::FlagSuddenFrame(int frame, Tracks2D* tracks,
                                    const std::vector<std::vector<char>>& wrote,
                                    TrackFrameReport* rep) {
  for (int v = 0; v < NumViews(); ++v)
    for (int m = 0; m < NumMarkers(); ++m) {
      TrackState& s = st[v][m];
      if (!s.exists || wrote[v][m] == 2) continue;
      if (s.active && s.status != TrackStatus::kPredicted) s.status = TrackStatus::kJumped;
      Write(tracks, frame, v, m, rep);
    }
}

void Tracker::Impl::ReacquireView(int v, const std::vector<Detection>& D, int frame,
                                  std::vector<bool>& taken, const std::vector<char>& wrote,
                                  TrackFrameReport* rep) {
  const int nd = static_cast<int>(D.size());
  ViewDetections vd{D, taken, nd};
  Reacquire(v, vd, frame, wrote);
  // Rig: front-tracked markers entering a mirror view; markers coming back into the front
  // (they turned away, or were seen in a mirror only at the neutral frame), from each mirror
  // view in turn.
  if (rig && v != front) PairEntering(front, v, D, &taken, wrote, frame);
  if (rig && v == front)
    for (int w = 0; w < NumViews(); ++w)
      if (w != front) PairEntering(w, front, D, &taken, wrote, frame);
  for (int j = 0; j < nd; ++j)
    if (!taken[j]) ++rep->unassigned_detections;
}

// 6. Re-acquisition of inactive tracks: at the projection of the marker's 3D position (rig),
// or near the last position (no rig, flagged jumped).
void Tracker::Impl::Reacquire(int v, ViewDetections& vd, int frame,
                              const std::vector<char>& wrote) {
  const auto& D = vd.D;
  const int nd = vd.nd;
  for (int m = 0; m < NumMarkers(); ++m) {
    TrackState& s = st[v][m];
    if (!s.exists || s.active || !s.editable || wrote[m] == 2) continue;
    // Only a position this frame's other views support (not a stale one) may re-acquire.
    const bool fresh = rig && ((std::abs(X_frame[m] - frame) <= 10 && st[front][m].active &&
                                v != front && IsObserved(st[front][m].status)) ||
                               (v == front && X_frame[m] == frame));  // from >= 2 mirrors
    std::optional<cv::Point2d> target = fresh ? ProjectMarker(v, m) : std::nullopt;
    // A position triangulated this frame projects to within a pixel; an older one moved
    // along the front ray may be a few pixels off.
    double radius = X_frame[m] == frame ? std::min(2.0, opt.reacquire_rig_px)
                                        : opt.reacquire_rig_px;
    TrackStatus status = TrackStatus::kTracked;
    if (!target) {
      if (rig) continue;
      if (!s.known || opt.reacquire_px <= 0) continue;
      target = s.pos;
      radius = opt.reacquire_px;
      status = TrackStatus::kJumped;
    }
    if (!Inside(v, *target)) continue;
    int best = -1, count = 0;
    double bd = 1e18;
    for (int j = 0; j < nd; ++j) {
      if (vd.taken[j]) continue;
      const double d = Dist({D[j].u_px, D[j].v_px}, *target);
      if (d < 2 * radius) ++count;
      if (d < radius && d < bd) {
        bd = d;
        best = j;
      }
    }
    if (best < 0) continue;
    if (fresh && v != front) {
      auto t = TriangulatePixels(*rig, {rig_view[front], rig_view[v]},
                                 {st[front][m].pos, {D[best].u_px, D[best].v_px}});
      if (!t || t->max_error_px > opt.consistency_tol_px) continue;
      // The dot of a neighbour near the projection lies off the marker's own depth.
      if ((t->point_mm - *X[m]).norm() > 0.5 * opt.entering_depth_tol_mm) continue;
    }
    if (count > 1) status = TrackStatus::kAmbiguous;
    if (D[best].partial && status == TrackStatus::kTracked) status = TrackStatus::kPartial;
    vd.taken[best] = true;
    s.active = false;  // no velocity across the gap
    s.doubt = false;   // found where the trusted 3D position says
    Observe(s, {D[best].u_px, D[best].v_px}, &D[best], status);
    s.ref_area = s.ref_area > 0 ? s.ref_area : D[best].area_px;
  }
}

void Tracker::Impl::PairEntering(int key_view, int to_view, const std::vector<Detection>& D,
                                 std::vector<bool>* taken, const std::vector<char>& wrote,
                                 int frame) {
  std::vector<int> markers, dj;  // entering markers first, then the competitors
  std::vector<cv::Point2d> px, dp;
  for (int m = 0; m < NumMarkers(); ++m) {
    const TrackState& s = st[to_view][m];
    const TrackState& k = st[key_view][m];
    if (!s.exists || s.active || !s.editable || wrote[m] == 2) continue;
    if (!k.active || !IsObserved(k.status)) continue;
    markers.push_back(m);
    px.push_back(k.pos);
  }
  if (markers.empty()) return;
  const size_t entering = markers.size();
  for (int m = 0; m < NumMarkers(); ++m) {
    if (std::find(markers.begin(), markers.begin() + entering, m) != markers.begin() + entering)
      continue;
    const TrackState& k = st[key_view][m];
    if (k.active && IsObserved(k.status) && st[to_view][m].active) {
      markers.push_back(m);
      px.push_back(k.pos);
    }
  }
  for (int j = 0; j < static_cast<int>(D.size()); ++j)
    if (!(*taken)[j] && Inside(to_view, {D[j].u_px, D[j].v_px})) {
      dj.push_back(j);
      dp.emplace_back(D[j].u_px, D[j].v_px);
    }
  if (dp.empty()) return;
  AssociationOptions strict = opt.association;
  strict.epipolar_tol_px *= 0.5;
  strict.surface_tol_mm = opt.entering_depth_tol_mm;
  const internal::SurfacePrior prior = FramePrior(key_view, frame);
  std::vector<std::optional<Eigen::Vector3d>> expected;
  for (size_t i = 0; i < px.size(); ++i)
    expected.push_back(ExpectedAt(prior, key_view, markers[i], px[i], frame));
  const ViewAssociation a =
      AssociateViews(*rig, rig_view[key_view], px, rig_view[to_view], dp, strict, expected);
  for (size_t i = 0; i < entering; ++i) {
    const int k = a.front_to_mirror[i];
    if (k < 0 || a.ambiguous[i] || (*taken)[dj[k]] || !expected[i]) continue;
    const Detection& d = D[dj[k]];
    if ((a.point_mm[i] - *expected[i]).norm() > opt.entering_depth_tol_mm) continue;
    (*taken)[dj[k]] = true;
    TrackState& s = st[to_view][markers[i]];
    s.active = false;
    s.doubt = false;
    Observe(s, {d.u_px, d.v_px}, &d, d.partial ? TrackStatus::kPartial : TrackStatus::kTracked);
    if (s.ref_area <= 0) s.ref_area = d.area_px;
  }
}

void Tracker::Impl::ReviewDoubts(const std::vector<std::vector<Detection>>& dets, int frame) {
  if (!rig) return;
  // The surface this frame's settled markers describe (triangulated by CrossViewCheck).
  const internal::SurfacePrior prior = FramePrior(front, frame);
  const double stol = opt.association.surface_tol_mm;
  for (int v = 0; v < NumViews(); ++v) {
    if (v == front) continue;
    const auto& D = dets[v];
    std::vector<cv::Point2d> dp;
    for (const Detection& d : D) dp.emplace_back(d.u_px, d.v_px);
    std::vector<Ray3d> rays;  // the detections' rays, once the first doubt needs them
    // Which marker holds each detection, and whether that pairing is settled.
    std::vector<int> owner(D.size(), -1);
    for (int m = 0; m < NumMarkers(); ++m) {
      const TrackState& s = st[v][m];
      if (!s.exists || !s.active) continue;
      for (size_t j = 0; j < D.size(); ++j)
        if (Dist(dp[j], s.pos) < 1e-6) owner[j] = m;
    }
    auto settled = [&](int m) {
      return m >= 0 && !st[v][m].doubt && IsObserved(st[v][m].status) &&
             st[front][m].active && IsObserved(st[front][m].status);
    };
    for (int m = 0; m < NumMarkers(); ++m) {
      TrackState& s = st[v][m];
      const TrackState& f = st[front][m];
      if (!s.exists || !s.doubt || !s.active || !s.editable) continue;
      if (!f.active || !IsObserved(f.status)) continue;
      if (rays.empty()) rays = PixelRays3d(*rig, rig_view[v], dp);
      const Ray3d front_ray = PixelRay3d(*rig, rig_view[front], f.pos);
      const auto cands = FindPairCandidates(*rig, rig_view[front], {f.pos}, {front_ray},
                                            rig_view[v], dp, rays, opt.association)[0];
      const PairCandidate* mine = nullptr;
      for (const PairCandidate& c : cands)
        if (owner[c.mirror] == m) mine = &c;
      if (!mine || mine->err_px > pair_tol_px) continue;
      // With a surface to compare with, the pairing must lie on it and every unexplained
      // rival clearly off it; without one, there must be no unexplained rival at all.
      const auto expected = Expected(prior, front_ray, f.pos, m, stol);
      const double mine_mm = expected ? (mine->point_mm - *expected).norm() : 0.0;
      // Without a surface, a lone pair is no proof: a dot the front does not see (the right
      // partner hidden in this mirror) can sit on the curve alone.
      bool doubt = !expected || mine_mm > stol;
      for (const PairCandidate& c : cands) {
        if (&c == mine || settled(owner[c.mirror])) continue;
        if (c.err_px >= mine->err_px + opt.association.ambiguity_margin_px) continue;
        if (expected && (c.point_mm - *expected).norm() > std::max(stol, mine_mm + 0.7 * stol))
          continue;
        doubt = true;
      }
      if (doubt) continue;
      s.doubt = false;
      if (s.doubt_flagged) {
        s.status = s.last_partial ? TrackStatus::kPartial : TrackStatus::kTracked;
        s.doubt_flagged = false;
      }
    }
  }
}

namespace {

void Accumulate(const TrackFrameReport& fr, const Tracks2D& tracks, TrackRunSummary* sum) {
  for (const auto& [status, n] : fr.counts) sum->counts[status] += n;
  sum->unassigned_detections += fr.unassigned_detections;
  if (fr.flagged > 0)
    for (const Observation& o : tracks.AtFrame(fr.frame))
      if (NeedsReview(o.status)) sum->flagged.push_back(o);
  sum->frames++;
  sum->first_frame = sum->frames == 1 ? fr.frame : std::min(sum->first_frame, fr.frame);
  sum->last_frame = std::max(sum->last_frame, fr.frame);
}

bool TooManyLost(const TrackFrameReport& fr, double max_fraction) {
  if (fr.tracks == 0) return false;
  const int lost = (fr.counts.count(TrackStatus::kLost) ? fr.counts.at(TrackStatus::kLost) : 0) +
                   (fr.counts.count(TrackStatus::kAmbiguous) ? fr.counts.at(TrackStatus::kAmbiguous) : 0);
  // Occluded tracks do not count: a marker out of a mirror's view is expected.
  const int occluded = fr.counts.count(TrackStatus::kOccluded) ? fr.counts.at(TrackStatus::kOccluded) : 0;
  const int live = fr.tracks - occluded;
  return live > 0 && lost > max_fraction * live && max_fraction < 1;
}

void SortFlagged(TrackRunSummary* sum) {
  std::sort(sum->flagged.begin(), sum->flagged.end(),
            [](const Observation& a, const Observation& b) {
              return std::tie(a.frame, a.view, a.marker) < std::tie(b.frame, b.view, b.marker);
            });
}

// The summary's counts and flagged rows taken again from the rows of its frames (of the
// `which` tracks, all when empty), after a review changed statuses; sorted as SortFlagged.
void RecountSummary(const Tracks2D& tracks, const std::set<std::pair<std::string, std::string>>& which,
                    TrackRunSummary* sum) {
  sum->counts.clear();
  sum->flagged.clear();
  for (int f = sum->first_frame; f <= sum->last_frame; ++f)
    for (const Observation& o : tracks.AtFrame(f)) {
      if (!which.empty() && !which.count({o.view, o.marker})) continue;
      sum->counts[o.status]++;
      if (NeedsReview(o.status)) sum->flagged.push_back(o);
    }
}

void CheckRange(const FrameSource& source, int from, int to, const std::string& what) {
  const int n = source.FrameCount();
  Require(from >= 0 && to < n && from <= to, source.Describe(),
          what + ": frame range " + std::to_string(from) + ".." + std::to_string(to) +
              " is outside 0.." + std::to_string(n - 1));
}

}  // namespace

// The automatic pass up to its last frame, before the take is reviewed in 3D.
static TrackRunSummary RunPassUnreviewed(FrameSource& source, const ViewLayout& layout,
                                         const Rig* rig, const TrackerOptions& options,
                                         int neutral, int from, int to, Tracks2D* tracks,
                                         const TrackProgressFn& progress) {
  CheckRange(source, from, to, "track");
  Require(neutral >= from && neutral <= to, source.Describe(),
          "neutral frame " + std::to_string(neutral) + " is outside the tracked range");
  CheckLayoutMatchesFrame(layout, source.FrameSize(), source.Describe());
  *tracks = Tracks2D();
  Tracker tracker(layout, rig, options);
  TrackRunSummary sum;
  const int total = to - from + 1;
  Frame f0 = source.Read(neutral);
  sum.init = tracker.Initialize(f0.image, neutral, tracks);
  sum.markers = static_cast<int>(tracker.labels().size());
  TrackFrameReport fr0;
  fr0.frame = neutral;
  for (const Observation& o : tracks->AtFrame(neutral)) {
    fr0.counts[o.status]++;
    if (NeedsReview(o.status)) fr0.flagged++;
  }
  Accumulate(fr0, *tracks, &sum);
  if (sum.markers == 0) {
    sum.termination = TrackRunSummary::Termination::kTooManyLost;
    sum.message = "no markers detected in the neutral frame " + std::to_string(neutral) +
                  " (check --marker-color)";
    return sum;
  }
  int done = 1;
  if (progress && !progress(done, total)) {
    sum.termination = TrackRunSummary::Termination::kCancelled;
    sum.message = "cancelled";
    return sum;
  }
  for (int dir : {+1, -1}) {
    if (dir < 0) {
      if (neutral == from) break;
      tracker.Seed(f0.image, *tracks, neutral, -1);
    }
    for (int f = neutral + dir; dir > 0 ? f <= to : f >= from; f += dir) {
      Frame fr = source.Read(f);
      const TrackFrameReport rep = tracker.Step(fr.image, f, tracks);
      Accumulate(rep, *tracks, &sum);
      ++done;
      if (progress && !progress(done, total)) {
        sum.termination = TrackRunSummary::Termination::kCancelled;
        sum.message = "cancelled at frame " + std::to_string(f);
        return sum;
      }
      if (rep.sudden_motion) {
        sum.termination = TrackRunSummary::Termination::kSuddenMotion;
        sum.message = "stopped at frame " + std::to_string(f) +
                      ": sudden motion (most markers far from their predictions; flagged "
                      "jumped); correct this frame and re-track";
        SortFlagged(&sum);
        return sum;
      }
      if (TooManyLost(rep, options.max_lost_fraction)) {
        sum.termination = TrackRunSummary::Termination::kTooManyLost;
        sum.message = "stopped at frame " + std::to_string(f) +
                      ": most tracks lost or ambiguous; correct this frame and re-track";
        SortFlagged(&sum);
        return sum;
      }
    }
  }
  SortFlagged(&sum);
  sum.termination = TrackRunSummary::Termination::kCompleted;
  sum.message = "tracked frames " + std::to_string(sum.first_frame) + ".." +
                std::to_string(sum.last_frame);
  return sum;
}

TrackRunSummary RunAutomaticPass(FrameSource& source, const ViewLayout& layout, const Rig* rig,
                                 const TrackerOptions& options, int neutral, int from, int to,
                                 Tracks2D* tracks, const TrackProgressFn& progress) {
  TrackRunSummary sum =
      RunPassUnreviewed(source, layout, rig, options, neutral, from, to, tracks, progress);
  if (sum.termination == TrackRunSummary::Termination::kCancelled || sum.frames == 0) return sum;
  // No pairing stays trusted on its own two-view residual (take_review.h), no row that leaves
  // its path alone (path_review.h).
  int flagged = 0;
  bool stitched = false;
  if (rig) {
    // One label per marker where the neutral frame gave one two (label_stitch.h); before the
    // reviews, which then judge the merged rows too.
    const internal::StitchReport st =
        internal::StitchMirrorOnlyLabels(*rig, options, sum.first_frame, sum.last_frame, tracks);
    sum.markers -= st.merged_labels;
    stitched = st.merged_labels > 0;
  }
  if (rig)
    flagged += internal::ReviewTakeIn3D(*rig, options, sum.first_frame, sum.last_frame, tracks)
                   .flagged_rows;
  flagged +=
      internal::ReviewTakePaths(options, sum.first_frame, sum.last_frame, tracks).flagged_rows;
  if (flagged > 0 || stitched) RecountSummary(*tracks, {}, &sum);
  return sum;
}

static TrackRunSummary RetrackUnreviewed(FrameSource& source, const ViewLayout& layout,
                                         const Rig* rig, const TrackerOptions& options, int frame,
                                         int direction, int limit,
                                         const std::set<std::pair<std::string, std::string>>& which,
                                         Tracks2D* tracks, const TrackProgressFn& progress) {
  Require(direction == 1 || direction == -1, "retrack", "direction must be +1 or -1");
  CheckRange(source, std::min(frame, limit), std::max(frame, limit), "retrack");
  Tracker tracker(layout, rig, options);
  tracker.SetEditable(which);
  Frame f0 = source.Read(frame);
  tracker.Seed(f0.image, *tracks, frame, direction);
  tracker.SetEditable(which);
  const Tracks2D before = *tracks;
  TrackRunSummary sum;
  sum.markers = static_cast<int>(tracker.labels().size());
  const int total = std::abs(limit - frame);
  int agree = 0, done = 0;
  for (int f = frame + direction; direction > 0 ? f <= limit : f >= limit; f += direction) {
    Frame fr = source.Read(f);
    const TrackFrameReport rep = tracker.Step(fr.image, f, tracks);
    Accumulate(rep, *tracks, &sum);
    ++done;
    // Agreement with the previous result on the re-tracked tracks.
    bool same = true;
    for (const Observation& o : tracks->AtFrame(f)) {
      if (!which.empty() && !which.count({o.view, o.marker})) continue;
      const Observation* b = before.Find(f, o.view, o.marker);
      if (!b || b->status != o.status ||
          (HasPosition(o.status) && Dist({b->u_px, b->v_px}, {o.u_px, o.v_px}) > 0.01)) {
        same = false;
        break;
      }
    }
    agree = same ? agree + 1 : 0;
    if (progress && !progress(done, total)) {
      sum.termination = TrackRunSummary::Termination::kCancelled;
      sum.message = "cancelled at frame " + std::to_string(f);
      return sum;
    }
    if (agree >= 3) {
      sum.termination = TrackRunSummary::Termination::kConverged;
      sum.message = "re-tracked frames up to " + std::to_string(f) +
                    "; the rest agrees with the previous result";
      return sum;
    }
    if (rep.sudden_motion) {
      sum.termination = TrackRunSummary::Termination::kSuddenMotion;
      sum.message = "stopped at frame " + std::to_string(f) + ": sudden motion (flagged jumped)";
      return sum;
    }
    if (TooManyLost(rep, options.max_lost_fraction)) {
      sum.termination = TrackRunSummary::Termination::kTooManyLost;
      sum.message = "stopped at frame " + std::to_string(f) + ": most tracks lost or ambiguous";
      return sum;
    }
  }
  sum.termination = TrackRunSummary::Termination::kCompleted;
  sum.message = "re-tracked to frame " + std::to_string(limit);
  return sum;
}

TrackRunSummary Retrack(FrameSource& source, const ViewLayout& layout, const Rig* rig,
                        const TrackerOptions& options, int frame, int direction, int limit,
                        const std::set<std::pair<std::string, std::string>>& which,
                        Tracks2D* tracks, const TrackProgressFn& progress) {
  TrackRunSummary sum = RetrackUnreviewed(source, layout, rig, options, frame, direction, limit,
                                          which, tracks, progress);
  if (sum.termination == TrackRunSummary::Termination::kCancelled || sum.frames == 0) return sum;
  // The re-tracked rows get the automatic pass's reviews (take_review.h, path_review.h), with
  // the whole take as context, so that a re-track does not trust what the pass flagged.
  int flagged = 0;
  if (rig)
    flagged += internal::ReviewTakeIn3D(*rig, options, 0, tracks->FrameCount() - 1, tracks,
                                        sum.first_frame, sum.last_frame, which)
                   .flagged_rows;
  flagged += internal::ReviewTakePaths(options, 0, tracks->FrameCount() - 1, tracks,
                                       sum.first_frame, sum.last_frame, which)
                 .flagged_rows;
  if (flagged > 0) RecountSummary(*tracks, which, &sum);
  return sum;
}

}  // namespace mirrorcap
