#include "mirrorcap/tracking/corrections.h"

#include <algorithm>
#include <cmath>
#include <tuple>

#include <nlohmann/json.hpp>

#include "mirrorcap/common/errors.h"
#include "mirrorcap/common/input_limits.h"

namespace mirrorcap {

namespace {

using json = nlohmann::json;

struct KindName {
  EditKind kind;
  const char* name;
};
constexpr KindName kKindNames[] = {
    {EditKind::kMove, "move"},       {EditKind::kAdd, "add"},
    {EditKind::kDelete, "delete"},   {EditKind::kRelabel, "relabel"},
    {EditKind::kMerge, "merge"},     {EditKind::kSwap, "swap"},
    {EditKind::kMarkOccluded, "occlude"}, {EditKind::kRetrack, "retrack"},
    {EditKind::kFillGaps, "fill"},   {EditKind::kAccept, "accept"},
};

// Positions are kept at the resolution of tracks2d.csv (1e-4 px), so that a session reopened
// from its files is exactly the state that was saved. Non-finite positions become -1 (what the
// csv writes for them).
Observation Quantize(Observation o) {
  auto q = [](double x) { return std::isfinite(x) ? std::round(x * 1e4) / 1e4 : -1.0; };
  o.u_px = q(o.u_px);
  o.v_px = q(o.v_px);
  return o;
}

Tracks2D QuantizeAll(const Tracks2D& t) {
  Tracks2D out;
  for (const Observation& o : t.All()) out.Set(Quantize(o));
  return out;
}

// Quantizes the frames of `t` that it no longer shares with `base` (the ones a re-track
// rewrote), leaving the shared ones shared.
void QuantizeUnshared(const Tracks2D& base, Tracks2D* t) {
  for (int frame : t->Frames()) {
    if (t->SharesFrame(base, frame)) continue;
    for (const Observation& o : t->AtFrame(frame)) t->Set(Quantize(o));
  }
}

bool SameRow(const Observation& a, const Observation& b) {
  return a.status == b.status && a.u_px == b.u_px && a.v_px == b.v_px;
}

// The same rule as tracks2d.csv's names (tracks.h IsValidTrackName: 1-64 bytes of UTF-8, no
// comma, quote, space or control character), so an edit can never write an unreadable file.
bool ValidLabel(const std::string& s) { return IsValidTrackName(s); }

// Lower is better: which row survives a merge.
int Rank(TrackStatus s) {
  switch (s) {
    case TrackStatus::kManual: return 0;
    case TrackStatus::kTracked: return 1;
    case TrackStatus::kInterpolated: return 2;
    case TrackStatus::kPartial: return 3;
    case TrackStatus::kJumped: return 4;
    case TrackStatus::kAmbiguous: return 5;
    case TrackStatus::kPredicted: return 6;
    case TrackStatus::kOccluded: return 7;
    case TrackStatus::kLost: return 8;
  }
  return 9;
}

// The changes that turn `from` into `to`. Frames the two share unchanged (copy-on-write,
// tracks.h) are skipped, so a re-track over a few frames of a long take diffs those only.
std::vector<ObservationChange> Diff(const Tracks2D& from, const Tracks2D& to) {
  std::vector<int> frames;
  {
    const std::vector<int> fa = from.Frames(), fb = to.Frames();
    std::set_union(fa.begin(), fa.end(), fb.begin(), fb.end(), std::back_inserter(frames));
  }
  std::vector<ObservationChange> out;
  auto key = [](const Observation& o) { return std::tie(o.view, o.marker); };
  for (int frame : frames) {
    if (from.SharesFrame(to, frame)) continue;
    const auto a = from.AtFrame(frame), b = to.AtFrame(frame);
    size_t i = 0, j = 0;
    while (i < a.size() || j < b.size()) {
      if (j == b.size() || (i < a.size() && key(a[i]) < key(b[j]))) {
        out.push_back({a[i].frame, a[i].view, a[i].marker, a[i], std::nullopt});
        ++i;
      } else if (i == a.size() || key(b[j]) < key(a[i])) {
        out.push_back({b[j].frame, b[j].view, b[j].marker, std::nullopt, b[j]});
        ++j;
      } else {
        if (!SameRow(a[i], b[j])) out.push_back({a[i].frame, a[i].view, a[i].marker, a[i], b[j]});
        ++i;
        ++j;
      }
    }
  }
  return out;
}

json ObsToJson(const std::optional<Observation>& o) {
  if (!o) return nullptr;
  return json{{"u_px", o->u_px}, {"v_px", o->v_px}, {"status", TrackStatusName(o->status)}};
}

std::optional<Observation> ObsFromJson(const json& j, int frame, const std::string& view,
                                       const std::string& marker, const std::string& ctx) {
  if (j.is_null()) return std::nullopt;
  if (!j.is_object() || !j.contains("u_px") || !j.contains("v_px") || !j.contains("status") ||
      !j["u_px"].is_number() || !j["v_px"].is_number() || !j["status"].is_string())
    throw InputError(ctx + ": row needs numbers u_px, v_px and a status string");
  Observation o;
  o.frame = frame;
  o.view = view;
  o.marker = marker;
  o.u_px = j["u_px"].get<double>();
  o.v_px = j["v_px"].get<double>();
  auto s = ParseTrackStatus(j["status"].get<std::string>());
  if (!s) throw InputError(ctx + ": unknown status '" + j["status"].get<std::string>() + "'");
  o.status = *s;
  return o;
}

std::vector<std::string> LabelsFromJson(const json& j, const std::string& ctx) {
  if (!j.is_array()) throw InputError(ctx + ": must be an array of labels");
  std::vector<std::string> out;
  for (const json& e : j) {
    if (!e.is_string() || !ValidLabel(e.get<std::string>()))
      throw InputError(ctx + ": bad label " + QuoteInput(e.dump()));
    out.push_back(e.get<std::string>());
  }
  return out;
}

}  // namespace

const char* EditKindName(EditKind kind) {
  for (const auto& k : kKindNames)
    if (k.kind == kind) return k.name;
  return "unknown";
}

std::optional<EditKind> ParseEditKind(const std::string& name) {
  for (const auto& k : kKindNames)
    if (name == k.name) return k.kind;
  return std::nullopt;
}

std::pair<int, int> Edit::FrameRange() const {
  if (changes.empty()) return {0, -1};
  int lo = changes.front().frame, hi = lo;
  for (const auto& c : changes) {
    lo = std::min(lo, c.frame);
    hi = std::max(hi, c.frame);
  }
  return {lo, hi};
}

json EditToJson(const Edit& e) {
  json changes = json::array();
  for (const ObservationChange& c : e.changes)
    changes.push_back({{"frame", c.frame}, {"view", c.view}, {"marker", c.marker},
                       {"before", ObsToJson(c.before)}, {"after", ObsToJson(c.after)}});
  json j{{"kind", EditKindName(e.kind)}, {"description", e.description}, {"changes", changes}};
  if (e.labels_after) {
    j["labels_before"] = e.labels_before.value_or(std::vector<std::string>{});
    j["labels_after"] = *e.labels_after;
  }
  return j;
}

Edit EditFromJson(const json& j, const std::string& ctx) {
  if (!j.is_object()) throw InputError(ctx + ": an edit must be an object");
  Edit e;
  if (!j.contains("kind") || !j["kind"].is_string())
    throw InputError(ctx + ": field 'kind' missing or not a string");
  auto kind = ParseEditKind(j["kind"].get<std::string>());
  if (!kind) throw InputError(ctx + ": unknown edit kind '" + j["kind"].get<std::string>() + "'");
  e.kind = *kind;
  if (j.contains("description") && j["description"].is_string())
    e.description = j["description"].get<std::string>();
  if (!j.contains("changes") || !j["changes"].is_array())
    throw InputError(ctx + ": field 'changes' missing or not an array");
  int n = 0;
  for (const json& c : j["changes"]) {
    const std::string cctx = ctx + ": changes[" + std::to_string(n++) + "]";
    if (!c.is_object() || !c.contains("frame") || !c["frame"].is_number_integer() ||
        !c.contains("view") || !c["view"].is_string() || !c.contains("marker") ||
        !c["marker"].is_string() || !c.contains("before") || !c.contains("after"))
      throw InputError(cctx + ": needs frame, view, marker, before, after");
    ObservationChange oc;
    oc.frame = c["frame"].get<int>();
    oc.view = c["view"].get<std::string>();
    oc.marker = c["marker"].get<std::string>();
    if (oc.frame < 0 || !ValidLabel(oc.view) || !ValidLabel(oc.marker))
      throw InputError(cctx + ": bad frame, view or marker");
    oc.before = ObsFromJson(c["before"], oc.frame, oc.view, oc.marker, cctx + ".before");
    oc.after = ObsFromJson(c["after"], oc.frame, oc.view, oc.marker, cctx + ".after");
    e.changes.push_back(std::move(oc));
  }
  if (j.contains("labels_after")) {
    e.labels_after = LabelsFromJson(j["labels_after"], ctx + ": labels_after");
    e.labels_before = LabelsFromJson(j.value("labels_before", json::array()),
                                     ctx + ": labels_before");
  }
  return e;
}

bool EditMatches(const Edit& edit, bool forward, const Tracks2D& tracks, std::string* why) {
  for (const ObservationChange& c : edit.changes) {
    const std::optional<Observation>& expect = forward ? c.before : c.after;
    const Observation* now = tracks.Find(c.frame, c.view, c.marker);
    const bool ok = expect ? (now && SameRow(*now, Quantize(*expect))) : now == nullptr;
    if (!ok) {
      if (why)
        *why = "frame " + std::to_string(c.frame) + ", view " + c.view + ", marker " + c.marker +
               ": does not match the tracks it was made on";
      return false;
    }
  }
  return true;
}

void ApplyEditRows(const Edit& edit, bool forward, Tracks2D* tracks,
                   std::vector<std::string>* labels) {
  for (const ObservationChange& c : edit.changes) {
    const auto& row = forward ? c.after : c.before;
    if (row)
      tracks->Set(*row);
    else
      tracks->Erase(c.frame, c.view, c.marker);
  }
  if (edit.labels_after) *labels = forward ? *edit.labels_after : *edit.labels_before;
}

CorrectionModel::CorrectionModel(Tracks2D tracks, std::vector<std::string> labels) {
  Reset(std::move(tracks), std::move(labels));
}

void CorrectionModel::Reset(Tracks2D tracks, std::vector<std::string> labels) {
  tracks_ = QuantizeAll(tracks);
  labels_ = std::move(labels);
  for (const std::string& m : tracks_.Markers())
    if (std::find(labels_.begin(), labels_.end(), m) == labels_.end()) labels_.push_back(m);
  undo_.clear();
  redo_.clear();
  Notify(TracksChange::Cause::kReset, nullptr);
}

void CorrectionModel::RequireMarker(const std::string& marker) const {
  Require(std::find(labels_.begin(), labels_.end(), marker) != labels_.end(),
          "marker " + marker, "no such marker in this session");
}

void CorrectionModel::ApplyRows(const Edit& edit, bool forward) {
  ApplyEditRows(edit, forward, &tracks_, &labels_);
}

void CorrectionModel::Notify(TracksChange::Cause cause, const Edit* edit) {
  // Copy: a listener may unsubscribe itself.
  const auto listeners = listeners_;
  for (const auto& [id, fn] : listeners) fn(TracksChange{cause, edit});
}

Edit CorrectionModel::Commit(Edit edit) {
  if (edit.empty()) return edit;
  ApplyRows(edit, true);
  undo_.push_back(edit);
  redo_.clear();
  Notify(TracksChange::Cause::kApply, &undo_.back());
  return edit;
}

void CorrectionModel::Apply(const Edit& edit) {
  std::string why;
  Require(EditMatches(edit, true, tracks_, &why), "edit '" + edit.description + "'", why);
  Edit e = edit;
  for (auto& c : e.changes) {
    if (c.before) c.before = Quantize(*c.before);
    if (c.after) c.after = Quantize(*c.after);
  }
  Commit(std::move(e));
}

Edit CorrectionModel::Move(int frame, const std::string& view, const std::string& marker,
                           cv::Point2d px) {
  RequireMarker(marker);
  Require(frame >= 0, "frame " + std::to_string(frame), "negative frame");
  Require(ValidLabel(view), "view " + QuoteInput(view), "bad view name");
  Require(std::isfinite(px.x) && std::isfinite(px.y), "move " + marker, "non-finite position");
  Edit e;
  e.kind = EditKind::kMove;
  e.description = "move " + marker + " in " + view + " at frame " + std::to_string(frame);
  const Observation* now = tracks_.Find(frame, view, marker);
  const Observation after = Quantize({frame, view, marker, px.x, px.y, TrackStatus::kManual});
  if (now && SameRow(*now, after)) return {};
  e.changes.push_back({frame, view, marker, now ? std::optional(*now) : std::nullopt, after});
  return Commit(std::move(e));
}

Edit CorrectionModel::Add(int frame, const std::string& view, const std::string& marker,
                          cv::Point2d px) {
  Require(ValidLabel(marker), "marker " + QuoteInput(marker),
          "bad label (1-64 bytes, no space, comma, quote or control character)");
  Require(ValidLabel(view), "view " + QuoteInput(view), "bad view name");
  Require(frame >= 0, "frame " + std::to_string(frame), "negative frame");
  Require(std::isfinite(px.x) && std::isfinite(px.y), "add " + marker, "non-finite position");
  const Observation* now = tracks_.Find(frame, view, marker);
  Require(!now || !HasPosition(now->status), "marker " + marker,
          "already has a position in " + view + " at frame " + std::to_string(frame) +
              " (move it instead)");
  Edit e;
  e.kind = EditKind::kAdd;
  e.description = "add " + marker + " in " + view + " at frame " + std::to_string(frame);
  e.changes.push_back({frame, view, marker, now ? std::optional(*now) : std::nullopt,
                       Quantize({frame, view, marker, px.x, px.y, TrackStatus::kManual})});
  if (std::find(labels_.begin(), labels_.end(), marker) == labels_.end()) {
    e.labels_before = labels_;
    e.labels_after = labels_;
    e.labels_after->push_back(marker);
  }
  return Commit(std::move(e));
}

Edit CorrectionModel::Delete(int frame, const std::string& view, const std::string& marker,
                             bool all_frames) {
  RequireMarker(marker);
  Edit e;
  e.kind = EditKind::kDelete;
  e.description = all_frames ? "delete the track of " + marker + " in " + view
                             : "delete " + marker + " in " + view + " at frame " +
                                   std::to_string(frame);
  bool other_rows = false;
  for (const Observation& o : tracks_.All()) {
    if (o.marker != marker) continue;
    if (o.view == view && (all_frames || o.frame == frame))
      e.changes.push_back({o.frame, o.view, o.marker, o, std::nullopt});
    else
      other_rows = true;
  }
  Require(!e.changes.empty(), "marker " + marker,
          all_frames ? "has no observation in " + view
                     : "has no observation in " + view + " at frame " + std::to_string(frame));
  if (all_frames && !other_rows) {
    e.labels_before = labels_;
    e.labels_after = labels_;
    std::erase(*e.labels_after, marker);
  }
  return Commit(std::move(e));
}

Edit CorrectionModel::Relabel(const std::string& from, const std::string& to) {
  RequireMarker(from);
  Require(ValidLabel(to), "label " + QuoteInput(to),
          "bad label (1-64 bytes, no space, comma, quote or control character)");
  Require(std::find(labels_.begin(), labels_.end(), to) == labels_.end(), "label " + to,
          "already in use (merge the markers instead)");
  Edit e;
  e.kind = EditKind::kRelabel;
  e.description = "relabel " + from + " as " + to;
  for (const Observation& o : tracks_.All()) {
    if (o.marker != from) continue;
    Observation n = o;
    n.marker = to;
    e.changes.push_back({o.frame, o.view, from, o, std::nullopt});
    e.changes.push_back({o.frame, o.view, to, std::nullopt, n});
  }
  e.labels_before = labels_;
  e.labels_after = labels_;
  std::replace(e.labels_after->begin(), e.labels_after->end(), from, to);
  return Commit(std::move(e));
}

Edit CorrectionModel::Merge(const std::string& kept, const std::string& absorbed,
                            const std::string& view) {
  RequireMarker(kept);
  RequireMarker(absorbed);
  Require(kept != absorbed, "merge " + kept, "a marker cannot be merged with itself");
  Edit e;
  e.kind = EditKind::kMerge;
  e.description = "merge " + absorbed + " into " + kept + (view.empty() ? "" : " in " + view);
  bool absorbed_left = false;
  for (const Observation& o : tracks_.All()) {
    if (o.marker != absorbed) continue;
    if (!view.empty() && o.view != view) {
      absorbed_left = true;
      continue;
    }
    e.changes.push_back({o.frame, o.view, absorbed, o, std::nullopt});
    const Observation* k = tracks_.Find(o.frame, o.view, kept);
    if (!k || Rank(o.status) < Rank(k->status)) {
      Observation n = o;
      n.marker = kept;
      e.changes.push_back({o.frame, o.view, kept, k ? std::optional(*k) : std::nullopt, n});
    }
  }
  Require(!e.changes.empty(), "marker " + absorbed,
          "has no observation" + (view.empty() ? std::string() : " in " + view) + " to merge");
  if (!absorbed_left) {
    e.labels_before = labels_;
    e.labels_after = labels_;
    std::erase(*e.labels_after, absorbed);
  }
  return Commit(std::move(e));
}

Edit CorrectionModel::Swap(const std::string& view, const std::string& a, const std::string& b,
                           int from, int to) {
  RequireMarker(a);
  RequireMarker(b);
  Require(a != b, "swap " + a, "a marker cannot be swapped with itself");
  Require(from >= 0 && from <= to, "swap " + a + "/" + b,
          "bad frame range " + std::to_string(from) + ".." + std::to_string(to));
  Edit e;
  e.kind = EditKind::kSwap;
  e.description = "swap " + a + " and " + b + " in " + view + " at frames " +
                  std::to_string(from) + ".." + std::to_string(to);
  for (int f = from; f <= to; ++f) {
    const Observation* oa = tracks_.Find(f, view, a);
    const Observation* ob = tracks_.Find(f, view, b);
    if (!oa && !ob) continue;
    std::optional<Observation> na, nb;
    if (ob) {
      na = *ob;
      na->marker = a;
    }
    if (oa) {
      nb = *oa;
      nb->marker = b;
    }
    e.changes.push_back({f, view, a, oa ? std::optional(*oa) : std::nullopt, na});
    e.changes.push_back({f, view, b, ob ? std::optional(*ob) : std::nullopt, nb});
  }
  Require(!e.changes.empty(), "swap " + a + "/" + b,
          "neither marker has an observation in " + view + " in that range");
  return Commit(std::move(e));
}

Edit CorrectionModel::MarkOccluded(int frame, const std::string& view,
                                   const std::string& marker) {
  RequireMarker(marker);
  Require(frame >= 0, "frame " + std::to_string(frame), "negative frame");
  Require(ValidLabel(view), "view " + QuoteInput(view), "bad view name");
  const Observation* now = tracks_.Find(frame, view, marker);
  if (now && now->status == TrackStatus::kOccluded) return {};
  Edit e;
  e.kind = EditKind::kMarkOccluded;
  e.description = "mark " + marker + " occluded in " + view + " at frame " + std::to_string(frame);
  Observation after{frame, view, marker, -1, -1, TrackStatus::kOccluded};
  e.changes.push_back({frame, view, marker, now ? std::optional(*now) : std::nullopt, after});
  return Commit(std::move(e));
}

Edit CorrectionModel::FillGaps(GapFill method, int max_gap, const std::string& view,
                               const std::string& marker) {
  Require(max_gap >= 1, "fill gaps", "max gap must be at least 1 frame");
  if (!marker.empty()) RequireMarker(marker);
  // Anchors per (view, marker): frames with an observed position.
  std::map<std::pair<std::string, std::string>, std::vector<const Observation*>> anchors;
  const auto all = tracks_.All();
  for (const Observation& o : all) {
    if ((!view.empty() && o.view != view) || (!marker.empty() && o.marker != marker)) continue;
    if (IsObserved(o.status)) anchors[{o.view, o.marker}].push_back(tracks_.Find(o.frame, o.view, o.marker));
  }
  auto fillable = [](const Observation* o) {
    return !o || o->status == TrackStatus::kLost || o->status == TrackStatus::kOccluded ||
           o->status == TrackStatus::kPredicted;
  };
  Edit e;
  e.kind = EditKind::kFillGaps;
  e.description = std::string(method == GapFill::kLinear ? "fill gaps (linear" : "fill gaps (spline") +
                  ", up to " + std::to_string(max_gap) + " frames)" +
                  (marker.empty() ? "" : " of " + marker) + (view.empty() ? "" : " in " + view);
  for (const auto& [key, a] : anchors) {
    for (size_t i = 0; i + 1 < a.size(); ++i) {
      const Observation* p1 = a[i];
      const Observation* p2 = a[i + 1];
      const int gap = p2->frame - p1->frame - 1;
      if (gap < 1 || gap > max_gap) continue;
      bool all_fillable = true;
      for (int f = p1->frame + 1; f < p2->frame && all_fillable; ++f)
        all_fillable = fillable(tracks_.Find(f, key.first, key.second));
      if (!all_fillable) continue;
      // Cubic Hermite on [t1, t2]. Spline: each end's tangent is the derivative of the
      // parabola through that end, the other end and the outer neighbouring anchor (exact for
      // quadratic motion at any spacing); without a neighbour, or linear: the secant.
      const double t1 = p1->frame, t2 = p2->frame;
      const cv::Point2d x1(p1->u_px, p1->v_px), x2(p2->u_px, p2->v_px);
      const cv::Point2d secant = (x2 - x1) / (t2 - t1);
      cv::Point2d m1 = secant, m2 = secant;
      // Derivative at tb of the parabola through (ta, xa), (tb, xb), (tc, xc).
      auto parabola_slope = [](double ta, cv::Point2d xa, double tb, cv::Point2d xb, double tc,
                               cv::Point2d xc) {
        return xa * ((tb - tc) / ((ta - tb) * (ta - tc))) +
               xb * ((2 * tb - ta - tc) / ((tb - ta) * (tb - tc))) +
               xc * ((tb - ta) / ((tc - ta) * (tc - tb)));
      };
      if (method == GapFill::kSpline) {
        if (i > 0)
          m1 = parabola_slope(a[i - 1]->frame, {a[i - 1]->u_px, a[i - 1]->v_px}, t1, x1, t2, x2);
        if (i + 2 < a.size())
          m2 = parabola_slope(t1, x1, t2, x2, a[i + 2]->frame, {a[i + 2]->u_px, a[i + 2]->v_px});
      }
      const double h = t2 - t1;
      for (int f = p1->frame + 1; f < p2->frame; ++f) {
        const double s = (f - t1) / h, s2 = s * s, s3 = s2 * s;
        const cv::Point2d x = (2 * s3 - 3 * s2 + 1) * x1 + (s3 - 2 * s2 + s) * h * m1 +
                              (-2 * s3 + 3 * s2) * x2 + (s3 - s2) * h * m2;
        const Observation* now = tracks_.Find(f, key.first, key.second);
        e.changes.push_back({f, key.first, key.second, now ? std::optional(*now) : std::nullopt,
                             Quantize({f, key.first, key.second, x.x, x.y,
                                       TrackStatus::kInterpolated})});
      }
    }
  }
  return Commit(std::move(e));
}

Edit PrepareRetrackEdit(const Tracks2D& snapshot, FrameSource& source, const ViewLayout& layout,
                       const Rig* rig, const TrackerOptions& options, int frame, int direction,
                       int limit_frame,
                       const std::set<std::pair<std::string, std::string>>& which,
                       TrackRunSummary* summary, const TrackProgressFn& progress) {
  Tracks2D work = snapshot;  // shares every frame until the tracker writes it
  TrackRunSummary sum = mirrorcap::Retrack(source, layout, rig, options, frame, direction,
                                           limit_frame, which, &work, progress);
  if (summary) *summary = sum;
  QuantizeUnshared(snapshot, &work);
  Edit e;
  e.kind = EditKind::kRetrack;
  e.description = std::string("re-track ") + (direction > 0 ? "forward" : "backward") +
                  " from frame " + std::to_string(frame) + " (" + sum.message + ")";
  // A cancelled run keeps what it tracked so far (the frames it finished).
  e.changes = Diff(snapshot, work);
  return e;
}

Edit CorrectionModel::Retrack(FrameSource& source, const ViewLayout& layout, const Rig* rig,
                              const TrackerOptions& options, int frame, int direction,
                              int limit_frame,
                              const std::set<std::pair<std::string, std::string>>& which,
                              TrackRunSummary* summary) {
  return Commit(PrepareRetrackEdit(tracks_, source, layout, rig, options, frame, direction,
                                   limit_frame, which, summary));
}

Edit CorrectionModel::Accept(int frame, const std::string& view, const std::string& marker) {
  RequireMarker(marker);
  const Observation* now = tracks_.Find(frame, view, marker);
  const std::string where =
      "frame " + std::to_string(frame) + ", view " + view + ", marker " + marker;
  Require(now != nullptr, where, "no observation to accept (use add)");
  Require(HasPosition(now->status), where,
          std::string("a ") + TrackStatusName(now->status) +
              " observation has no position to accept (use move or add)");
  if (now->status == TrackStatus::kManual) return {};
  Edit e;
  e.kind = EditKind::kAccept;
  e.description = "accept " + marker + " in " + view + " at frame " + std::to_string(frame) +
                  " (was " + TrackStatusName(now->status) + ")";
  Observation after = *now;
  after.status = TrackStatus::kManual;
  e.changes.push_back({frame, view, marker, *now, after});
  return Commit(std::move(e));
}

void CorrectionModel::Undo() {
  Require(!undo_.empty(), "undo", "nothing to undo");
  Edit e = std::move(undo_.back());
  undo_.pop_back();
  ApplyRows(e, false);
  redo_.push_back(std::move(e));
  Notify(TracksChange::Cause::kUndo, &redo_.back());
}

void CorrectionModel::Redo() {
  Require(!redo_.empty(), "redo", "nothing to redo");
  Edit e = std::move(redo_.back());
  redo_.pop_back();
  ApplyRows(e, true);
  undo_.push_back(std::move(e));
  Notify(TracksChange::Cause::kRedo, &undo_.back());
}

void CorrectionModel::SetHistory(std::vector<Edit> undo, std::vector<Edit> redo) {
  undo_ = std::move(undo);
  redo_ = std::move(redo);
}

int CorrectionModel::Subscribe(TracksListener listener) {
  listeners_[next_listener_] = std::move(listener);
  return next_listener_++;
}

void CorrectionModel::Unsubscribe(int id) { listeners_.erase(id); }

}  // namespace mirrorcap
