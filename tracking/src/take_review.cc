#include "take_review.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "mirrorcap/tracking/association.h"
#include "surface_prior.h"

namespace mirrorcap::internal {

namespace {

enum class Vouch { kNone, kThirdView, kSurface, kTrajectory };

struct Row {
  int view = -1;  // rig view index
  cv::Point2d px;
  TrackStatus status = TrackStatus::kTracked;
  std::string view_name;
};

// One (frame, marker) pairing under review.
struct Pairing {
  int marker = -1;
  std::vector<Row> rows;          // the trusted rows the point is made from
  std::vector<Row> suspects;      // trusted rows left out (a three-view disagreement)
  bool unusable = false;          // the rows disagree: every non-manual mirror row is flagged
  Eigen::Vector3d point_mm = Eigen::Vector3d::Zero();
  bool three_views = false;       // made from three agreeing views
  Vouch vouch = Vouch::kNone;
  bool has_offset = false;
  double offset_mm = 0;           // signed depth of the point beyond its neighbours' surface
  double surface_dist_mm = -1;    // distance from the surface's prediction (-1: none)
  double surface_rms_mm = 0;      // how well the neighbours fit it
};

std::optional<Triangulation> Triangulate(const Rig& rig, const std::vector<Row>& rows) {
  std::vector<int> views;
  std::vector<cv::Point2d> px;
  for (const Row& r : rows) views.push_back(r.view), px.push_back(r.px);
  return TriangulatePixels(rig, views, px);
}

// Builds the frame's pairings from its rows; `tol_px` is the largest reprojection error of a
// two-view pairing, `tol3_px` of three views that agree (overdetermined: a row off along its
// epipolar curve shows in the residual, which a pair absorbs in the depth).
std::vector<Pairing> FramePairings(const Rig& rig, const std::vector<Observation>& rows,
                                   const std::map<std::string, int>& marker_index, double tol_px,
                                   double tol3_px) {
  std::map<int, std::vector<Row>> by_marker;
  for (const Observation& o : rows) {
    if (!IsObserved(o.status)) continue;
    const int v = rig.ViewIndex(o.view);
    if (v < 0) continue;
    by_marker[marker_index.at(o.marker)].push_back({v, {o.u_px, o.v_px}, o.status, o.view});
  }
  std::vector<Pairing> out;
  for (auto& [m, rs] : by_marker) {
    if (rs.size() < 2) continue;
    Pairing p;
    p.marker = m;
    const auto all = Triangulate(rig, rs);
    if (all && all->max_error_px <= (rs.size() >= 3 ? tol3_px : tol_px)) {
      p.rows = rs;
      p.point_mm = all->point_mm;
      p.three_views = rs.size() >= 3;
    } else if (rs.size() >= 3) {
      // Which two views agree, with the third off their point? Exactly one such pair: the
      // other view is the odd one; none or several: nobody can tell which row is wrong.
      int agreeing = 0;
      for (size_t a = 0; a < rs.size(); ++a)
        for (size_t b = a + 1; b < rs.size(); ++b) {
          const auto t = Triangulate(rig, {rs[a], rs[b]});
          if (!t || t->max_error_px > tol3_px) continue;
          bool third_off = true;
          for (size_t c = 0; c < rs.size(); ++c) {
            if (c == a || c == b) continue;
            const auto q = rig.Project(rs[c].view, t->point_mm);
            third_off = third_off && (!q || std::hypot(q->x() - rs[c].px.x, q->y() - rs[c].px.y) > 2 * tol3_px);
          }
          if (!third_off) continue;
          ++agreeing;
          p.rows = {rs[a], rs[b]};
          p.point_mm = t->point_mm;
        }
      if (agreeing != 1) {
        p.rows = rs;
        p.unusable = true;
      } else {
        for (const Row& r : rs)
          if (r.view != p.rows[0].view && r.view != p.rows[1].view) p.suspects.push_back(r);
      }
    } else {
      p.rows = rs;
      p.unusable = true;
    }
    out.push_back(std::move(p));
  }
  return out;
}

}  // namespace

TakeReviewReport ReviewTakeIn3D(const Rig& rig, const TrackerOptions& opt, int from, int to,
                                Tracks2D* tracks, int flag_from, int flag_to,
                                const std::set<std::pair<std::string, std::string>>& which) {
  TakeReviewReport rep;
  if (opt.review_surface_tol_mm <= 0 || from > to) return rep;
  int front = -1;
  for (int v = 0; v < static_cast<int>(rig.views.size()); ++v)
    if (!rig.views[v].mirror) front = v;
  if (front < 0) return rep;
  const std::vector<std::string> labels = tracks->Markers();
  std::map<std::string, int> marker_index;
  for (size_t i = 0; i < labels.size(); ++i) marker_index[labels[i]] = static_cast<int>(i);
  const int nf = to - from + 1, nm = static_cast<int>(labels.size());
  // The pair tolerance of the tracker's own cross-view check.
  const double tol_px = opt.consistency_tol_px;

  std::vector<std::vector<Pairing>> frames(nf);
  // index[f][m]: the pairing of marker m in frame f, or -1.
  std::vector<std::vector<int>> index(nf, std::vector<int>(nm, -1));
  for (int f = from; f <= to; ++f) {
    frames[f - from] =
        FramePairings(rig, tracks->AtFrame(f), marker_index, tol_px, opt.review_three_view_tol_px);
    for (size_t i = 0; i < frames[f - from].size(); ++i)
      index[f - from][frames[f - from][i].marker] = static_cast<int>(i);
  }

  // (1) and (2): a third view, or the surface of the frame's other pairings. Twice: the
  // second time the surface is made of the pairings the first round vouched for only, so
  // that wrong pairs do not hold each other up.
  auto key_px = [&](const Pairing& p) -> cv::Point2d {
    const auto q = rig.Project(front, p.point_mm);
    return q ? cv::Point2d(q->x(), q->y()) : p.rows[0].px;
  };
  for (int round = 0; round < 2; ++round) {
    for (auto& ps : frames) {
      std::vector<SurfaceSample> samples;
      for (const Pairing& p : ps)
        if (!p.unusable && (round == 0 || p.vouch != Vouch::kNone))
          samples.push_back({p.marker, key_px(p), p.point_mm});
      const SurfacePrior prior(std::move(samples));
      for (Pairing& p : ps) {
        if (p.unusable) continue;
        p.vouch = Vouch::kNone;
        if (p.three_views) {
          p.vouch = Vouch::kThirdView;
          continue;
        }
        // The ray of the pairing's front row (the depth is what a wrong pair gets wrong), else
        // of its first view.
        const Row* r = &p.rows[0];
        for (const Row& x : p.rows)
          if (x.view == front) r = &x;
        const Ray3d ray = PixelRay3d(rig, r->view, r->px);
        const auto s = prior.Predict(ray, key_px(p), p.marker);
        p.has_offset = s.has_value();
        if (s) p.offset_mm = (p.point_mm - s->point_mm).dot(ray.dir);
        p.surface_dist_mm = s ? (s->point_mm - p.point_mm).norm() : -1;
        p.surface_rms_mm = s ? s->fit_rms_mm : 0;
        if (s && p.surface_dist_mm <= opt.review_surface_tol_mm) p.vouch = Vouch::kSurface;
      }
    }
  }

  // (3) The marker's own trajectory, forward then backward, from vouched points: the
  // constant-velocity prediction (the previous point alone when there is one).
  const double ttol = opt.review_trajectory_tol_mm;
  auto vouched_at = [&](int f, int m) -> const Pairing* {
    if (f < from || f > to) return nullptr;
    const int i = index[f - from][m];
    if (i < 0) return nullptr;
    const Pairing& p = frames[f - from][i];
    return !p.unusable && p.vouch != Vouch::kNone ? &p : nullptr;
  };
  if (ttol > 0) {
    for (int pass = 0; pass < 2; ++pass) {
      for (int dir : {+1, -1}) {
        for (int k = 0; k < nf; ++k) {
          const int f = dir > 0 ? from + k : to - k;
          for (Pairing& p : frames[f - from]) {
            if (p.unusable || p.vouch != Vouch::kNone) continue;
            const Pairing* a = vouched_at(f - dir, p.marker);
            if (!a) continue;
            const Pairing* b = vouched_at(f - 2 * dir, p.marker);
            const Eigen::Vector3d pred = b ? Eigen::Vector3d(2 * a->point_mm - b->point_mm) : a->point_mm;
            // Without a velocity the previous point alone, with room for one frame's motion.
            const double tol = b ? ttol : 2 * ttol;
            if ((pred - p.point_mm).norm() <= tol) p.vouch = Vouch::kTrajectory;
          }
        }
      }
    }
  }

  // A marker sits at about the same depth off its neighbours' (planar) surface all take long:
  // the offset is the face's local curvature, which an expression changes slowly. A two-view
  // point whose offset leaves the marker's median by more than review_offset_tol_mm has
  // jumped against its neighbours (a mirror row slid onto the edge of another dot, or a
  // centroid biased at a grazing angle) even when each frame moved it only a little.
  if (opt.review_offset_tol_mm > 0) {
    std::vector<std::vector<double>> offsets(nm);
    for (const auto& ps : frames)
      for (const Pairing& p : ps)
        if (!p.unusable && p.has_offset && p.vouch != Vouch::kNone) offsets[p.marker].push_back(p.offset_mm);
    std::vector<double> median(nm, 0);
    std::vector<bool> known(nm, false);
    for (int m = 0; m < nm; ++m) {
      auto& o = offsets[m];
      if (o.size() < 3) continue;  // too few frames to know the marker's own offset
      std::nth_element(o.begin(), o.begin() + o.size() / 2, o.end());
      median[m] = o[o.size() / 2];
      known[m] = true;
    }
    for (auto& ps : frames)
      for (Pairing& p : ps)
        if (!p.unusable && p.vouch != Vouch::kNone && p.vouch != Vouch::kThirdView &&
            p.has_offset && known[p.marker] &&
            std::abs(p.offset_mm - median[p.marker]) > opt.review_offset_tol_mm)
          p.vouch = Vouch::kNone;
  }

  // Flag what nobody vouched for.
  auto flag = [&](int f, const std::string& marker, const Row& r) {
    if (r.status != TrackStatus::kTracked) return;  // manual rows are the operator's
    if (f < flag_from || f > flag_to || (!which.empty() && !which.count({r.view_name, marker})))
      return;
    const Observation* o = tracks->Find(f, r.view_name, marker);
    if (!o || o->status != TrackStatus::kTracked) return;
    Observation x = *o;
    x.status = TrackStatus::kAmbiguous;
    tracks->Set(x);
    ++rep.flagged_rows;
  };
  for (int f = from; f <= to; ++f) {
    for (const Pairing& p : frames[f - from]) {
      ++rep.points;
      const std::string& marker = labels[p.marker];
      for (const Row& r : p.suspects) flag(f, marker, r);
      if (!p.unusable) {
        if (p.vouch == Vouch::kThirdView) ++rep.by_third_view;
        if (p.vouch == Vouch::kSurface) ++rep.by_surface;
        if (p.vouch == Vouch::kTrajectory) ++rep.by_trajectory;
        if (p.vouch != Vouch::kNone) continue;
      }
      // MIRRORCAP_TAKE_DIAG=1: every pairing nobody vouched for, with its surface distance.
      static const bool diag = std::getenv("MIRRORCAP_TAKE_DIAG") != nullptr;
      if (diag) {
        std::string views;
        for (const Row& r : p.rows) views += " " + r.view_name;
        std::fprintf(stderr, "[ take    ] frame %d %s:%s %s surface %.1f mm (fit %.1f)\n", f,
                     marker.c_str(), views.c_str(), p.unusable ? "unusable" : "unvouched",
                     p.surface_dist_mm, p.surface_rms_mm);
      }
      const bool has_front = [&] {
        for (const Row& r : p.rows)
          if (r.view == front) return true;
        return false;
      }();
      for (const Row& r : p.rows)
        if (!has_front || r.view != front) flag(f, marker, r);
    }
  }
  return rep;
}

}  // namespace mirrorcap::internal
