#pragma once
// Per-frame checks an operator reviews (the GUI's residual column and lane, its swap flags;
// docs/gui.md): the reprojection residual of every marker at one frame, and left/right label
// swaps in a mirror view found by triangle winding. No Qt; the GUI calls these per frame and
// caches the results.
// Thread-safety: free functions, reentrant.

#include <limits>
#include <string>
#include <vector>

#include <opencv2/core/types.hpp>

#include "mirrorcap/calib/rig.h"
#include "mirrorcap/tracking/tracks.h"

namespace mirrorcap {

struct ViewLayout;

// One marker's reprojection residuals at one frame.
struct MarkerResidual {
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  std::string marker;
  double worst_px = kNaN;  // largest per-view residual, px; NaN: fewer than 2 views or no fit
  int views = 0;           // views with a position that took part
};

// Triangulates every marker of `frame_rows` (the rows of one frame, e.g. Tracks2D::AtFrame)
// that has a position (HasPosition) in two or more rig views, from all of them: no view is
// left out as an outlier and no residual threshold applies, because the operator wants to see
// how far the views disagree, not a cleaned point. Views are matched to the rig by name.
// Returns one entry per marker in `markers` order.
std::vector<MarkerResidual> FrameResiduals(const Rig& rig, const std::vector<Observation>& frame_rows,
                                           const std::vector<std::string>& markers);
// The largest worst_px of `residuals` (NaN if none has one).
double WorstResidualPx(const std::vector<MarkerResidual>& residuals);

// A marker position in one view, for the winding check.
struct LabeledPoint {
  std::string marker;
  cv::Point2d px;
};

struct WindingCheckOptions {
  int neighbours = 4;          // triples of a marker with pairs of its nearest front neighbours
  double min_sine = 0.2;       // skip triples flatter than this (|sin| of the smallest angle)
                               // in either view: their winding flips with noise
  // A marker is suspect when at least `min_kept` of its triples, and this share of them, keep
  // their winding. A label swapped with a neighbour keeps it in about a third of its triples
  // (those with its partner); a correct marker beside it in none.
  double suspect_share = 0.25;
  int min_kept = 2;
};

struct WindingSuspect {
  std::string marker;
  int kept = 0;     // triples whose winding is the same in front and mirror (should reverse)
  int triples = 0;  // usable triples the marker is in
};

// A planar mirror reverses the winding of every marker triple between the front view and the
// mirror view; a triple that keeps its winding contains a wrong label. Over the markers seen
// in both views, each marker's triples with pairs of its nearest neighbours (in the front
// view: small triangles of the face, seen from the same side in both views) are compared;
// markers where enough keep their winding are returned, by marker label. For a swapped pair
// both labels come out.
std::vector<WindingSuspect> WindingSuspects(const std::vector<LabeledPoint>& front,
                                            const std::vector<LabeledPoint>& mirror,
                                            const WindingCheckOptions& options = {});

// The same over one frame's rows: `front_view` against each of `mirror_views`, rows with a
// position only. Suspects per mirror view, in `mirror_views` order.
std::vector<std::vector<WindingSuspect>> FrameWindingSuspects(
    const std::vector<Observation>& frame_rows, const std::string& front_view,
    const std::vector<std::string>& mirror_views, const WindingCheckOptions& options = {});

// The same for every mirror view of `layout` against its front view (the first view that is
// not a mirror): suspects per layout view, by view index (empty for the front and plain
// views, and for every view when the layout has no front view or no mirror).
std::vector<std::vector<WindingSuspect>> LayoutWindingSuspects(
    const std::vector<Observation>& frame_rows, const ViewLayout& layout,
    const WindingCheckOptions& options = {});

}  // namespace mirrorcap
