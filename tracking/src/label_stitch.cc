#include "label_stitch.h"

#include <cstdio>
#include <cstdlib>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "mirrorcap/tracking/association.h"
#include "surface_prior.h"

namespace mirrorcap::internal {
namespace {

// Fewer shared frames prove little: on a still head one wrong partner can sit on the curve.
constexpr int kMinFrames = 3;

int FrontView(const Rig& rig) {
  for (size_t v = 0; v < rig.views.size(); ++v)
    if (!rig.views[v].mirror) return static_cast<int>(v);
  return -1;
}

// Trusted pixel of `label` in `view` at `frame`, if any.
const Observation* Trusted(const Tracks2D& tracks, int frame, const std::string& view,
                           const std::string& label) {
  const Observation* o = tracks.Find(frame, view, label);
  return o && IsObserved(o->status) ? o : nullptr;
}

// Per frame, the face surface the front labels with a trusted mirror partner describe
// (surface_prior.h), built when first asked for.
class FrameSurfaces {
 public:
  FrameSurfaces(const Rig& rig, int fv, const std::vector<std::string>& front_labels,
                double tol_px, const Tracks2D& tracks)
      : rig_(rig), fv_(fv), labels_(front_labels), tol_px_(tol_px), tracks_(tracks) {}

  const SurfacePrior& At(int frame) {
    auto& p = priors_[frame];
    if (p) return *p;
    std::vector<SurfaceSample> samples;
    const std::string& fname = rig_.views[fv_].name;
    for (size_t i = 0; i < labels_.size(); ++i) {
      const Observation* fr = Trusted(tracks_, frame, fname, labels_[i]);
      if (!fr) continue;
      std::vector<int> views = {fv_};
      std::vector<cv::Point2d> px = {{fr->u_px, fr->v_px}};
      for (size_t w = 0; w < rig_.views.size(); ++w)
        if (static_cast<int>(w) != fv_)
          if (const Observation* o = Trusted(tracks_, frame, rig_.views[w].name, labels_[i])) {
            views.push_back(static_cast<int>(w));
            px.emplace_back(o->u_px, o->v_px);
          }
      if (views.size() < 2) continue;
      const auto t = TriangulatePixels(rig_, views, px);
      if (t && t->max_error_px <= tol_px_)
        samples.push_back({static_cast<int>(i), px[0], t->point_mm});
    }
    p = std::make_unique<SurfacePrior>(std::move(samples));
    return *p;
  }

 private:
  const Rig& rig_;
  int fv_;
  const std::vector<std::string>& labels_;
  double tol_px_;
  const Tracks2D& tracks_;
  std::map<int, std::unique_ptr<SurfacePrior>> priors_;
};

struct Fit {
  int frames = 0;    // frames both labels are trusted and the surface vouches for the pair
  bool all_agree = true;
};

// How the mirror-only track `mirror_label` (view `mv`) fits the front track of
// front_labels[fi]: reprojection within `tol_px` on every frame both are trusted, and the
// point on the face (within `surface_tol_mm` of the surface of the other markers) wherever
// that surface is known.
Fit FitPair(const Rig& rig, int fv, int mv, const std::vector<std::string>& front_labels,
            int fi, const std::string& mirror_label, int from, int to, double tol_px,
            double surface_tol_mm, const Tracks2D& tracks, FrameSurfaces& surfaces) {
  const std::string& front_label = front_labels[fi];
  Fit fit;
  const std::string& fname = rig.views[fv].name;
  const std::string& mname = rig.views[mv].name;
  for (int f = from; f <= to && fit.all_agree; ++f) {
    const Observation* m = Trusted(tracks, f, mname, mirror_label);
    if (!m) continue;
    const Observation* fr = Trusted(tracks, f, fname, front_label);
    if (!fr) continue;
    // The front label trusted in this mirror too: another dot is its partner there.
    if (Trusted(tracks, f, mname, front_label)) {
      fit.all_agree = false;
      break;
    }
    std::vector<int> views = {fv, mv};
    std::vector<cv::Point2d> px = {{fr->u_px, fr->v_px}, {m->u_px, m->v_px}};
    for (size_t w = 0; w < rig.views.size(); ++w) {
      if (static_cast<int>(w) == fv || static_cast<int>(w) == mv) continue;
      if (const Observation* o = Trusted(tracks, f, rig.views[w].name, front_label)) {
        views.push_back(static_cast<int>(w));
        px.emplace_back(o->u_px, o->v_px);
      }
    }
    const auto t = TriangulatePixels(rig, views, px);
    if (!t || t->max_error_px > tol_px || t->point_mm.z() <= 0) {
      fit.all_agree = false;
      break;
    }
    // On the epipolar curve is not enough: a wrong partner there triangulates off the face.
    const cv::Point2d fpx(fr->u_px, fr->v_px);
    const auto s = surfaces.At(f).Predict(PixelRay3d(rig, fv, fpx), fpx, fi);
    if (!s) continue;
    if ((s->point_mm - t->point_mm).norm() > surface_tol_mm) {
      fit.all_agree = false;
      break;
    }
    ++fit.frames;
  }
  return fit;
}

}  // namespace

StitchReport StitchMirrorOnlyLabels(const Rig& rig, const TrackerOptions& options,
                                    int from_frame, int to_frame, Tracks2D* tracks) {
  StitchReport rep;
  const int fv = FrontView(rig);
  if (fv < 0) return rep;
  const double tol_px = options.association.epipolar_tol_px;

  // Labels with trusted front rows, and mirror-only labels with the mirror view they live in:
  // trusted there, and with no row that has a position in any other view (a label whose front
  // rows are all flagged is a front label a person must look at, not a mirror-only one; the
  // merge removes every row of the label it merges).
  struct Counts {
    std::vector<int> trusted, placed;
  };
  std::map<std::string, Counts> counts;
  for (const Observation& o : tracks->All()) {
    const int v = rig.ViewIndex(o.view);
    if (v < 0) continue;
    Counts& c = counts[o.marker];
    if (c.trusted.empty()) c.trusted.assign(rig.views.size(), 0), c.placed.assign(rig.views.size(), 0);
    if (o.frame >= from_frame && o.frame <= to_frame && IsObserved(o.status)) ++c.trusted[v];
    if (HasPosition(o.status)) ++c.placed[v];
  }
  std::vector<std::string> front_labels;
  std::vector<std::pair<std::string, int>> mirror_only;
  for (const auto& [label, c] : counts) {
    if (c.trusted[fv] > 0) {
      front_labels.push_back(label);
      continue;
    }
    int mirror = -1, placed_views = 0;
    for (size_t v = 0; v < rig.views.size(); ++v) {
      placed_views += c.placed[v] > 0;
      if (static_cast<int>(v) != fv && c.trusted[v] > 0) mirror = static_cast<int>(v);
    }
    if (mirror >= 0 && placed_views == 1) mirror_only.emplace_back(label, mirror);
  }

  // Every mirror-only label's fitting front labels; a front label may take one per mirror.
  std::map<std::pair<std::string, int>, std::vector<std::string>> takers;  // (front, view)
  struct Merge {
    std::string mirror_label;
    int view;
    std::string front_label;
  };
  std::vector<Merge> merges;
  FrameSurfaces surfaces(rig, fv, front_labels, tol_px, *tracks);
  for (const auto& [ml, mv] : mirror_only) {
    std::vector<std::string> fits;
    for (size_t fi = 0; fi < front_labels.size(); ++fi) {
      const Fit fit = FitPair(rig, fv, mv, front_labels, static_cast<int>(fi), ml, from_frame,
                              to_frame, tol_px, options.association.surface_tol_mm, *tracks,
                              surfaces);
      if (fit.all_agree && fit.frames >= kMinFrames) fits.push_back(front_labels[fi]);
    }
    static const bool diag = std::getenv("MIRRORCAP_STITCH_DIAG") != nullptr;
    if (diag) {
      std::string f;
      for (const std::string& l : fits) f += " " + l;
      std::fprintf(stderr, "[ stitch  ] %s (%s): fits%s\n", ml.c_str(), rig.views[mv].name.c_str(),
                   f.empty() ? " none" : f.c_str());
    }
    if (fits.size() != 1) continue;  // none, or rivals on one curve all take long: leave it
    takers[{fits[0], mv}].push_back(ml);
    merges.push_back({ml, mv, fits[0]});
  }

  // The merged labels' rows, from one read of the take (a merge touches only its own
  // mirror-only label and, in that mirror, its front label, which no other merge takes).
  std::map<std::string, std::vector<Observation>> rows_of;
  for (const Merge& m : merges) rows_of[m.mirror_label];
  for (const Observation& o : tracks->All())
    if (auto it = rows_of.find(o.marker); it != rows_of.end()) it->second.push_back(o);
  for (const auto& [ml, mv, fl] : merges) {
    if (takers[{fl, mv}].size() != 1) continue;  // two mirror-only labels fit one front label
    const std::string& mname = rig.views[mv].name;
    for (const Observation& o : rows_of[ml]) {
      tracks->Erase(o.frame, o.view, o.marker);
      if (o.view != mname || !HasPosition(o.status)) continue;
      const Observation* have = tracks->Find(o.frame, o.view, fl);
      // The front label's own trusted or manual rows in that mirror stay (FitPair saw none
      // where the mirror-only label was trusted).
      if (have && (IsObserved(have->status) ||
                   (HasPosition(have->status) && !IsObserved(o.status))))
        continue;
      Observation moved = o;
      moved.marker = fl;
      tracks->Set(moved);
      ++rep.moved_rows;
    }
    ++rep.merged_labels;
  }
  return rep;
}

}  // namespace mirrorcap::internal
