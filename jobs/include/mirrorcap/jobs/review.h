#pragma once
// What the operator acts on: the review list (every observation that needs a person, in frame
// order, with why) and the checks every correction's target passes, shared by
// `mirrorcap review`, `mirrorcap correct` and the GUI.

#include <string>
#include <vector>

#include "mirrorcap/tracking/session.h"
#include "mirrorcap/tracking/tracks.h"

namespace mirrorcap {

struct ReviewItem {
  int frame = 0;
  std::string view, marker;
  TrackStatus status = TrackStatus::kLost;
  bool has_position = false;  // u_px, v_px meaningful
  double u_px = 0, v_px = 0;  // full-image px
  std::string why;            // one line for a person
};

// Why a status needs review, one line (docs/tracking.md's status table).
std::string ReviewReason(TrackStatus status);

// Every observation whose status needs review (NeedsReview), by frame, view, marker.
std::vector<ReviewItem> ReviewList(const Tracks2D& tracks);

// A likely left/right label swap in a mirror view: the marker's triangles with its neighbours
// keep their winding between the front view and the mirror, which a planar mirror reverses
// (WindingSuspects in mirrorcap/trajectories/frame_review.h; the GUI shows the same flags).
struct SwapSuspectItem {
  int frame = 0;
  std::string view, marker;  // a mirror view
  int kept = 0, triples = 0;  // triples that kept their winding, of those usable
};

// Every swap suspect of the take, by frame, then view (layout order), then marker.
std::vector<SwapSuspectItem> SwapSuspectList(const Tracks2D& tracks, const ViewLayout& layout);

// The frames a correction may touch: the session's tracked range (to_frame -1: up to the
// last frame with tracks).
struct SessionFrames {
  int first = 0, last = -1;
};
SessionFrames CorrectableFrames(const Session& session);

// Throws InputError (naming the frame, view or marker) unless `view` is in the session's
// layout, `frame` is in CorrectableFrames and, with `marker_must_exist`, `marker` is one of
// its labels.
void CheckCorrectionTarget(const Session& session, int frame, const std::string& view,
                           const std::string& marker, bool marker_must_exist = true);
void CheckView(const Session& session, const std::string& view);
void CheckMarker(const Session& session, const std::string& marker);
void CheckFrame(const Session& session, int frame, const std::string& option = "--frame");

}  // namespace mirrorcap
