#pragma once
// The automatic pass's last step, with or without a rig: a trusted row that leaves its track's
// path where its neighbours' tracks do not is flagged (internal).
//
// On lossy video the detector's centres scatter by 1.5-4 px on single frames (the chroma's
// blocks and smear), within the association gates, so nothing during the pass doubts them. A
// row's kink, p(t) - (p(t-1) + p(t+1)) / 2, is the path's bend at t; the face's own motion bends
// the paths of neighbouring markers alike, so the row's kink less the median kink of its
// `path_review_neighbours` nearest tracks in that view is what the row alone did. Above
// `path_review_tol_px` the row is flagged `ambiguous`. An outlier E at t gives that residual E
// at t and -E/2 at t-1 and t+1: rows are flagged where the residual is largest along their
// track first, then the kinks are taken again without them (a flagged row vouches for
// nothing), until none is above the tolerance. Rows at a track's ends (no trusted row on one
// side) are judged by the one-sided second difference p(t) - 2 p(t-1) + p(t-2) against the
// same of the neighbours, at half weight (its noise is twice the centred kink's). Manual rows
// never change.
// Thread-safety: reentrant.

#include <climits>
#include <set>
#include <string>
#include <utility>

#include "mirrorcap/tracking/tracker.h"
#include "mirrorcap/tracking/tracks.h"

namespace mirrorcap::internal {

struct PathReviewReport {
  int rows = 0;          // trusted rows judged
  int flagged_rows = 0;  // set to ambiguous
};

// Reviews frames from_frame..to_frame; flags rows only in flag_from..flag_to and, when `which`
// is not empty, only of those (view, marker) tracks (a re-track).
PathReviewReport ReviewTakePaths(const TrackerOptions& options, int from_frame, int to_frame,
                                 Tracks2D* tracks, int flag_from = INT_MIN, int flag_to = INT_MAX,
                                 const std::set<std::pair<std::string, std::string>>& which = {});

}  // namespace mirrorcap::internal
