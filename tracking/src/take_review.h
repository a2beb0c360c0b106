#pragma once
// The automatic pass's last step with a rig: every trusted front/mirror pairing of the take
// must be vouched for by something beyond its own two-view residual (internal).
//
// A front dot paired with the mirror image of another marker on the same epipolar curve fits
// the reflection model perfectly (residual < 0.01 px), so no residual reveals it; it lands
// 10-40 mm in front of or behind the face. Per frame, each marker's trusted rows (tracked,
// manual) in two or more views are triangulated; the point is vouched for by
//   (1) a third view that agrees (all three rows within the pair tolerance),
//   (2) the face surface of the frame's other markers (a plane through its neighbours, robust
//       to a few wrong ones): the point within `review_surface_tol_mm` of where its ray meets it,
//   (3) its own 3D trajectory: within `review_trajectory_tol_mm` of the constant-velocity
//       prediction from vouched points of the previous (or, backward, the next) frames.
// Rows of a pairing nobody vouches for are flagged `ambiguous` (the mirror rows; both rows of
// a mirror-mirror pair); a three-view disagreement flags the view outside the one agreeing
// pair, or every mirror row if none or several agree. Manual rows never change.
// Thread-safety: reentrant.

#include <climits>
#include <set>
#include <string>
#include <utility>

#include "mirrorcap/calib/rig.h"
#include "mirrorcap/tracking/tracker.h"
#include "mirrorcap/tracking/tracks.h"

namespace mirrorcap::internal {

struct TakeReviewReport {
  int points = 0;               // (frame, marker) pairings reviewed
  int by_third_view = 0;        // vouched for by a third view
  int by_surface = 0;           // by the surface of the neighbours
  int by_trajectory = 0;        // by the marker's own trajectory
  int flagged_rows = 0;         // rows set to ambiguous
};

// Reviews frames from_frame..to_frame; flags rows only in flag_from..flag_to (default: all of
// them) and, when `which` is not empty, only of those (view, marker) tracks (a re-track).
TakeReviewReport ReviewTakeIn3D(const Rig& rig, const TrackerOptions& options, int from_frame,
                                int to_frame, Tracks2D* tracks, int flag_from = INT_MIN,
                                int flag_to = INT_MAX,
                                const std::set<std::pair<std::string, std::string>>& which = {});

}  // namespace mirrorcap::internal
