#pragma once
// The correction model: the operator's edits of the 2D tracks, as undoable commands.
//
// Every edit (move, add, delete, relabel, merge, swap, mark occluded, re-track, fill gaps) is
// turned into an Edit: a one-line description plus the exact list of observation changes
// (before / after) and, when the marker list changes, the labels before and after. Applying,
// undoing and redoing an Edit only sets those rows, so undo/redo is exact and cheap (a
// re-track is not run again on redo) and the history can be stored and replayed
// (session.h). The GUI builds its tools on this class; listeners hear about every change.
// Thread-safety: thread-bound (one owner thread; listeners run on it, inside the call).

#include <functional>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json_fwd.hpp>
#include <opencv2/core/types.hpp>

#include "mirrorcap/calib/rig.h"
#include "mirrorcap/capture/frame_source.h"
#include "mirrorcap/capture/view_layout.h"
#include "mirrorcap/tracking/tracker.h"
#include "mirrorcap/tracking/tracks.h"

namespace mirrorcap {

enum class EditKind {
  kMove, kAdd, kDelete, kRelabel, kMerge, kSwap, kMarkOccluded, kRetrack, kFillGaps, kAccept
};
// Stable names stored in the edit history: move, add, delete, relabel, merge, swap, occlude,
// retrack, fill, accept.
const char* EditKindName(EditKind kind);
std::optional<EditKind> ParseEditKind(const std::string& name);

// One row of an edit: the observation at (frame, view, marker) before and after (nullopt: no
// row).
struct ObservationChange {
  int frame = 0;
  std::string view, marker;
  std::optional<Observation> before, after;
};

struct Edit {
  EditKind kind = EditKind::kMove;
  std::string description;  // one line, e.g. "move m07 in left at frame 12"
  std::vector<ObservationChange> changes;
  std::optional<std::vector<std::string>> labels_before, labels_after;  // when the list changes

  bool empty() const { return changes.empty() && !labels_after; }
  // Frames touched, [first, last]; {0, -1} when no row changes.
  std::pair<int, int> FrameRange() const;
};

// The edit history's JSON form (docs/tracking.md); FromJson throws InputError naming
// `context` and the field.
nlohmann::json EditToJson(const Edit& edit);
Edit EditFromJson(const nlohmann::json& j, const std::string& context);

// What a listener hears: the edit just applied, undone or redone.
struct TracksChange {
  enum class Cause { kApply, kUndo, kRedo, kReset };
  Cause cause = Cause::kApply;
  const Edit* edit = nullptr;  // null for kReset
};
using TracksListener = std::function<void(const TracksChange&)>;

// Spline: cubic Hermite whose end tangents are those of the parabola through each end, the
// other end and the next anchor outside the gap (exact for quadratic motion; linear when the
// gap has no outer neighbours).
enum class GapFill { kLinear, kSpline };

class CorrectionModel {
 public:
  CorrectionModel() = default;
  // `labels`: the session's markers in display order (the tracks' markers are added if
  // missing).
  CorrectionModel(Tracks2D tracks, std::vector<std::string> labels);

  const Tracks2D& tracks() const { return tracks_; }
  const std::vector<std::string>& labels() const { return labels_; }
  // Replaces everything and clears the history (a new automatic pass).
  void Reset(Tracks2D tracks, std::vector<std::string> labels);

  // The edits. Each checks its arguments (InputError naming the frame, view or marker),
  // records one undo step (none when nothing would change; the returned edit is then empty),
  // clears the redo stack and notifies the listeners. Positions are full-image px.
  //
  // Sets the marker's position at `frame` in `view`, status manual (a keyframe).
  Edit Move(int frame, const std::string& view, const std::string& marker, cv::Point2d px);
  // Adds an observation, status manual; a new label is added to the marker list. Fails if the
  // marker already has a position there (use Move).
  Edit Add(int frame, const std::string& view, const std::string& marker, cv::Point2d px);
  // Removes the observation at `frame` in `view`; with `all_frames`, the marker's whole track
  // in that view (and the label when it has no observation left).
  Edit Delete(int frame, const std::string& view, const std::string& marker,
              bool all_frames = false);
  // Renames a marker everywhere. `to` must be a new label.
  Edit Relabel(const std::string& from, const std::string& to);
  // Moves the observations of `absorbed` onto `kept` (the wrong association across views, or
  // a marker the tracker split in two), in `view` only or in every view if `view` is empty;
  // where both have a row, the better status wins (manual, tracked, ... , lost). `absorbed`
  // leaves the marker list when it has no observation left.
  Edit Merge(const std::string& kept, const std::string& absorbed, const std::string& view = "");
  // Swaps the identities of `a` and `b` in `view` over frames [from, to].
  Edit Swap(const std::string& view, const std::string& a, const std::string& b, int from,
            int to);
  // Marks the marker occluded at `frame` in `view` (status occluded, no position). Unlike a
  // manual row this is not a keyframe: a later re-track over the frame may overwrite it.
  Edit MarkOccluded(int frame, const std::string& view, const std::string& marker);
  // Fills every interior gap of at most `max_gap` frames (rows missing, lost, occluded or
  // predicted between two observed or manual rows) with status interpolated. `view` /
  // `marker` empty: all.
  Edit FillGaps(GapFill method, int max_gap, const std::string& view = "",
                const std::string& marker = "");
  // Re-tracks from corrected frame `frame` in `direction` (+1 / -1) up to `limit_frame`, only
  // the tracks in `which` (empty: all), keeping every manual row fixed (tracker.h Retrack).
  // One undo step; `summary` receives the run's summary if given.
  Edit Retrack(FrameSource& source, const ViewLayout& layout, const Rig* rig,
               const TrackerOptions& options, int frame, int direction, int limit_frame,
               const std::set<std::pair<std::string, std::string>>& which = {},
               TrackRunSummary* summary = nullptr);
  // Accepts a flagged observation as it is: status manual, position kept (a keyframe).
  // InputError if there is no row or it has no position (occluded, lost).
  Edit Accept(int frame, const std::string& view, const std::string& marker);
  // Applies a prepared edit (one whose `before` rows match the current state; InputError if
  // not), as one undo step. With PrepareRetrackEdit: compute on a worker, apply here.
  void Apply(const Edit& edit);

  bool CanUndo() const { return !undo_.empty(); }
  bool CanRedo() const { return !redo_.empty(); }
  void Undo();  // InputError if nothing to undo
  void Redo();  // InputError if nothing to redo
  const std::vector<Edit>& undo_stack() const { return undo_; }  // oldest first
  const std::vector<Edit>& redo_stack() const { return redo_; }  // next redo last
  // Restores a stored history: `undo` must already be reflected in the current tracks.
  void SetHistory(std::vector<Edit> undo, std::vector<Edit> redo);

  int Subscribe(TracksListener listener);  // returns an id for Unsubscribe
  void Unsubscribe(int id);

 private:
  Edit Commit(Edit edit);  // applies as a new undo step, notifies
  void ApplyRows(const Edit& edit, bool forward);
  void Notify(TracksChange::Cause cause, const Edit* edit);
  void RequireMarker(const std::string& marker) const;

  Tracks2D tracks_;
  std::vector<std::string> labels_;
  std::vector<Edit> undo_, redo_;
  std::map<int, TracksListener> listeners_;
  int next_listener_ = 1;
};

// A re-track computed without a model: from `snapshot` (a copy of the model's tracks(), cheap
// and safe to read on another thread, tracks.h), returns the edit for CorrectionModel::Apply
// on the owner thread. Reentrant. `progress` returning false cancels: the edit then holds the
// frames finished so far.
Edit PrepareRetrackEdit(const Tracks2D& snapshot, FrameSource& source, const ViewLayout& layout,
                        const Rig* rig, const TrackerOptions& options, int frame, int direction,
                        int limit_frame,
                        const std::set<std::pair<std::string, std::string>>& which,
                        TrackRunSummary* summary = nullptr,
                        const TrackProgressFn& progress = {});

// True when `tracks` holds the rows `edit` starts from (its `before` rows going forward, its
// `after` rows going backward); `why` names the first row that differs.
bool EditMatches(const Edit& edit, bool forward, const Tracks2D& tracks, std::string* why);

// Applies `edit` forward (after rows) or backward (before rows) onto bare tracks and labels,
// without checks (use EditMatches first): the replay used when a session is reopened.
void ApplyEditRows(const Edit& edit, bool forward, Tracks2D* tracks,
                   std::vector<std::string>* labels);

}  // namespace mirrorcap
