#include "mirrorcap/jobs/review.h"

#include <algorithm>

#include "mirrorcap/common/errors.h"
#include "mirrorcap/trajectories/frame_review.h"

namespace mirrorcap {

std::string ReviewReason(TrackStatus status) {
  switch (status) {
    case TrackStatus::kPredicted: return "nothing detected: the position is a guess";
    case TrackStatus::kLost: return "the tracker gave up: no position";
    case TrackStatus::kAmbiguous:
      return "two candidates (or a swap) nearly as good, or the front/mirror pair disagrees with "
             "the rig";
    case TrackStatus::kJumped: return "accepted far from both predictions: check the identity";
    case TrackStatus::kPartial: return "clipped or flattened dot: the centre may be biased";
    default: return "";
  }
}

std::vector<ReviewItem> ReviewList(const Tracks2D& tracks) {
  std::vector<ReviewItem> out;
  for (const Observation& o : tracks.All()) {
    if (!NeedsReview(o.status)) continue;
    ReviewItem r;
    r.frame = o.frame;
    r.view = o.view;
    r.marker = o.marker;
    r.status = o.status;
    r.has_position = HasPosition(o.status);
    r.u_px = o.u_px;
    r.v_px = o.v_px;
    r.why = ReviewReason(o.status);
    out.push_back(std::move(r));
  }
  return out;  // All() is sorted by frame, view, marker
}

std::vector<SwapSuspectItem> SwapSuspectList(const Tracks2D& tracks, const ViewLayout& layout) {
  std::vector<SwapSuspectItem> out;
  for (int frame : tracks.Frames()) {
    const auto per_view = LayoutWindingSuspects(tracks.AtFrame(frame), layout);
    for (size_t v = 0; v < per_view.size(); ++v) {
      std::vector<WindingSuspect> suspects = per_view[v];
      std::sort(suspects.begin(), suspects.end(),
                [](const WindingSuspect& a, const WindingSuspect& b) { return a.marker < b.marker; });
      for (const WindingSuspect& w : suspects)
        out.push_back({frame, layout.views[v].name, w.marker, w.kept, w.triples});
    }
  }
  return out;
}

SessionFrames CorrectableFrames(const Session& session) {
  SessionFrames f;
  f.first = session.config().from_frame;
  f.last = session.config().to_frame >= 0 ? session.config().to_frame
                                          : session.model().tracks().FrameCount() - 1;
  return f;
}

void CheckView(const Session& session, const std::string& view) {
  if (session.layout().ViewIndex(view) >= 0) return;
  std::string names;
  for (const ViewRegion& v : session.layout().views) names += (names.empty() ? "" : ", ") + v.name;
  throw InputError("--view: no view '" + view.substr(0, 64) + "' in the session (views: " +
                   names + ")");
}

void CheckMarker(const Session& session, const std::string& marker) {
  const auto& labels = session.model().labels();
  Require(std::find(labels.begin(), labels.end(), marker) != labels.end(), "--marker",
          "no marker '" + marker.substr(0, 64) + "' in the session");
}

void CheckFrame(const Session& session, int frame, const std::string& option) {
  const SessionFrames f = CorrectableFrames(session);
  Require(frame >= f.first && frame <= f.last, option,
          "frame " + std::to_string(frame) + " is outside the session's frames " +
              std::to_string(f.first) + ".." + std::to_string(f.last));
}

void CheckCorrectionTarget(const Session& session, int frame, const std::string& view,
                           const std::string& marker, bool marker_must_exist) {
  CheckFrame(session, frame);
  CheckView(session, view);
  if (marker_must_exist) CheckMarker(session, marker);
}

}  // namespace mirrorcap
