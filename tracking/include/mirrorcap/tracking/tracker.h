#pragma once
// Semi-automatic frame-to-frame tracking from the neutral frame, in every view of the layout.
//
// Per view and per marker: prediction by constant velocity, with pyramidal Lucas-Kanade
// optical flow as the second predictor when the first finds nothing or something too far;
// gated Hungarian assignment of the frame's detections; and a status for every (frame, view,
// marker): tracked, partial, jumped, ambiguous (a swap or a second candidate is nearly as
// good), predicted (nothing detected, a guess for a couple of frames), lost (gave up), or
// occluded (left the view polygon, or faded out as it turned away). With a calibrated rig the
// mirror views are tied to the front view by the reflection model: identities come from the
// epipolar association at the neutral frame, every frame's front/mirror pair is checked for
// consistency (disagreement is flagged ambiguous, never silently kept), and a marker that comes
// back into a view is re-acquired at the projection of its triangulated position. Without a
// rig each view is tracked on its own by continuity; mirror-view markers then carry
// provisional labels "<view>-NN" for the operator to merge with their front markers.
// Observations the operator placed (status manual) are never overwritten: they are keyframes
// the tracker passes through.
// Thread-safety: a Tracker is thread-bound; the free functions are reentrant (each runs its
// own Tracker over its own FrameSource).

#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "mirrorcap/calib/rig.h"
#include "mirrorcap/capture/frame_source.h"
#include "mirrorcap/capture/view_layout.h"
#include "mirrorcap/tracking/association.h"
#include "mirrorcap/tracking/detector.h"
#include "mirrorcap/tracking/tracks.h"

namespace mirrorcap {

struct TrackerOptions {
  DetectorOptions detector;
  AssociationOptions association;
  double gate_px = 8;               // search radius around the prediction at rest, px
  double gate_speed_factor = 1.0;   // the radius grows by this times the speed, px per px/frame
  double max_gate_px = 40;          // largest search radius, px
  double jump_px = 5;               // accepted this far from both predictions: jumped, px
  double ambiguity_margin_px = 1.5; // a swap or a second candidate within this: ambiguous, px
  int max_predicted_frames = 2;     // frames a missing marker stays "predicted" before "lost"
  bool optical_flow = true;         // pyramidal LK as the second predictor
  int flow_window_px = 21;          // LK window side, px
  int flow_levels = 3;              // LK pyramid levels above the base
  double reacquire_px = 0;          // no rig: radius around the last position where a lost
                                    // marker may be picked up again (flagged jumped), px; 0:
                                    // never (a lost marker stays lost for the operator)
  double reacquire_rig_px = 5;      // rig: radius around the projected 3D position, px
  double consistency_tol_px = 2;    // rig: front/mirror pair reprojection error limit, px
  double max_lost_fraction = 0.5;   // a pass stops at a frame where more than this fraction of
                                    // the tracks is lost or ambiguous, unitless (1 = never)
  double sudden_fraction = 0.5;     // a view where more than this fraction of the tracks finds
                                    // nothing within jump_px of its constant-velocity prediction
                                    // has moved suddenly: the frame's rows there are flagged
                                    // jumped and the pass stops, unitless (> 1: never)
  int sudden_min_tracks = 6;        // the sudden-motion test needs this many tracks in a view
  double entering_depth_tol_mm = 10;// rig: a marker entering a view is paired only if the
                                    // pair's point is within this of the face's surface its
                                    // triangulated neighbours describe, mm
  // rig: the review of the whole take after the pass (src/take_review.h). A front/mirror
  // pairing stays trusted only if a third view agrees, or its point lies within
  // review_surface_tol_mm of the surface its neighbours describe, or within
  // review_trajectory_tol_mm of its own constant-velocity 3D prediction; else its mirror rows
  // are flagged ambiguous. 0: no review (the default for now: on the small simulated takes
  // of tracking_fixture_test it costs 2-5 points of recall; 5 is the value measured in
  // docs/tracking.md, "Rig sweep").
  double review_surface_tol_mm = 0;
  double review_trajectory_tol_mm = 2;
  // rig: and a two-view point whose depth off its neighbours' surface leaves the marker's own
  // median offset over the take by more than this is flagged too, mm (0: not used; off by
  // default: at 2 mm it cost the sweep 4 % recall for 5 of 22 far points on the worst rig).
  double review_offset_tol_mm = 0;
  // rig: three views vouch for each other when their point reprojects within this in each,
  // px (a pair absorbs a row's slide along its epipolar curve in the depth; three cannot).
  double review_three_view_tol_px = 1.0;
  // After the pass, with or without a rig (src/path_review.h): a trusted row whose path bends
  // at its frame by more than this beyond the median bend of its path_review_neighbours nearest
  // tracks in that view is flagged ambiguous, px (0: no review).
  double path_review_tol_px = 1.5;
  int path_review_neighbours = 6;

  bool Check(std::string* why) const;
};

// What Initialize found in the neutral frame.
struct InitReport {
  int frame = 0;
  std::vector<std::string> labels;           // every marker, front markers first
  std::map<std::string, int> detections;     // per view name
  int associated = 0;                        // front markers paired with >= 1 mirror view
  int ambiguous_pairs = 0;                   // front/mirror pairs flagged ambiguous
  int mirror_only = 0;                       // mirror detections with no front partner
  bool used_rig = false;
  std::string message;                       // one line for the summary
};

// What one Step did.
struct TrackFrameReport {
  int frame = 0;
  std::map<TrackStatus, int> counts;  // observations written, by status
  int unassigned_detections = 0;      // detections no marker claimed (new dots, clutter)
  int flagged = 0;                    // observations that need review
  int tracks = 0;                     // (view, marker) tracks written this frame
  bool sudden_motion = false;         // a view moved suddenly (TrackerOptions::sudden_fraction)
};

class Tracker {
 public:
  // `rig` may be null (no calibration: views tracked independently). Throws InputError if the
  // options fail Check() or the rig does not name the layout's views.
  Tracker(const ViewLayout& layout, const Rig* rig, const TrackerOptions& options);
  ~Tracker();
  Tracker(const Tracker&) = delete;
  Tracker& operator=(const Tracker&) = delete;

  // Detects, labels and associates the markers of the neutral frame and writes its
  // observations into `tracks`.
  InitReport Initialize(const cv::Mat& frame_bgr, int frame_index, Tracks2D* tracks);
  // Restarts from the observations stored at `frame_index` (a corrected frame); `direction`
  // (+1 forward, -1 backward) says which neighbour gives the velocity.
  void Seed(const cv::Mat& frame_bgr, const Tracks2D& tracks, int frame_index, int direction);
  // Restricts writing to these (view, marker) tracks; the others are read from `tracks` as
  // fixed (their detections are taken). Empty set: write all.
  void SetEditable(const std::set<std::pair<std::string, std::string>>& editable);
  // Tracks `frame_index` (the next frame in the current direction) and writes it.
  TrackFrameReport Step(const cv::Mat& frame_bgr, int frame_index, Tracks2D* tracks);

  const std::vector<std::string>& labels() const;
  bool has_rig() const;
  MarkerDetector& detector();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Why a pass ended, and what it left for a person.
struct TrackRunSummary {
  enum class Termination { kCompleted, kCancelled, kTooManyLost, kConverged, kSuddenMotion };
  Termination termination = Termination::kCompleted;
  std::string message;                  // one line
  int first_frame = 0, last_frame = -1; // frames written
  int frames = 0;
  int markers = 0;
  std::map<TrackStatus, int> counts;    // observations written, by status
  std::vector<Observation> flagged;     // observations needing review, by frame
  int unassigned_detections = 0;
  InitReport init;                      // automatic pass only

  bool IsUsable() const { return frames > 0; }
  // Up to `max_ranges` "F1-F2" ranges of frames holding flagged observations.
  std::string FlaggedFrameRanges(int max_ranges = 8) const;
};
const char* TerminationName(TrackRunSummary::Termination t);

// Called after each frame: (frames done, frames total); return false to cancel.
using TrackProgressFn = std::function<bool(int done, int total)>;

// The automatic pass: initialise at `neutral_frame`, track forward to `to_frame` and backward
// to `from_frame` (inclusive). Writes into `tracks` (cleared first).
TrackRunSummary RunAutomaticPass(FrameSource& source, const ViewLayout& layout, const Rig* rig,
                                 const TrackerOptions& options, int neutral_frame,
                                 int from_frame, int to_frame, Tracks2D* tracks,
                                 const TrackProgressFn& progress = {});

// Re-tracks from corrected frame `frame` in `direction` (+1 / -1) up to `limit_frame`
// (inclusive), only the (view, marker) tracks in `which` (empty: all), keeping every manual
// observation fixed. Stops early once the new result agrees with `tracks` for 3 frames in a
// row (nothing further would change). Writes into `tracks`.
TrackRunSummary Retrack(FrameSource& source, const ViewLayout& layout, const Rig* rig,
                        const TrackerOptions& options, int frame, int direction,
                        int limit_frame,
                        const std::set<std::pair<std::string, std::string>>& which,
                        Tracks2D* tracks, const TrackProgressFn& progress = {});

}  // namespace mirrorcap
