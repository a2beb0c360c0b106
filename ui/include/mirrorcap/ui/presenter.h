#pragma once
// The operator application's presenter: it owns the open session (Session::Open in kJournal
// mode: every edit is on disk before the call returns), the current frame, the selection and
// the active view, the frame loader and the re-track job. Widgets show its state and forward
// intent to it; no widget calls the correction model itself.
//
// Every correction goes through the session's CorrectionModel as one undo step; bad targets
// (InputError) are reported through errorOccurred() and change nothing. While a re-track runs,
// corrections are refused (the job works from a snapshot; its edit is applied on this thread
// with model().Apply when it ends, cancelled runs keep the frames finished so far).
// Thread-safety: thread-bound (the GUI thread). The frame loader and the re-track job run on
// threads of their own and come back only through queued calls.

#include <map>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <QImage>
#include <QObject>
#include <QPointF>
#include <QString>

#include <opencv2/core/mat.hpp>

#include "mirrorcap/capture/view_layout.h"
#include "mirrorcap/jobs/job.h"
#include "mirrorcap/tracking/corrections.h"
#include "mirrorcap/tracking/session.h"
#include "mirrorcap/tracking/tracks.h"

class QTimer;

namespace mirrorcap {
class MarkerDetector;  // tracking/detector.h
}

namespace mirrorcap::ui {

class FrameLoader;  // presenter.cc

class SessionPresenter : public QObject {
  Q_OBJECT
 public:
  enum class JobState { kIdle, kRunning };

  explicit SessionPresenter(QObject* parent = nullptr);
  ~SessionPresenter() override;

  // Opens a session folder (Session::Open, kJournal). False with *error set for bad input.
  bool Open(const QString& dir, QString* error);
  // Flushes and closes the session (the destructor does it too).
  void Close();
  bool IsOpen() const { return session_ != nullptr; }
  Session* session() { return session_.get(); }
  QString SessionName() const;  // the folder's name

  const Tracks2D& tracks() const;
  const std::vector<std::string>& labels() const;
  const ViewLayout& layout() const;
  const Rig* rig() const;
  int FirstFrame() const { return first_frame_; }
  int LastFrame() const { return last_frame_; }

  // Navigation.
  int frame() const { return frame_; }
  void SetFrame(int frame);  // clamped to the session's frames
  // The next frame after (dir +1) or before (dir -1) the current one holding a flagged
  // observation (NeedsReview) or a likely label swap (SwapSuspect); -1 if none.
  int NextFlaggedFrame(int direction);
  // Flagged observations at `frame` per status (index = TrackStatus), from the per-frame index.
  const std::vector<int>& FlaggedAt(int frame) const;
  int FlaggedTotal() const;
  // Frames the last re-track changed (marked on the timeline), all markers and per marker.
  const std::vector<int>& RetrackedFrames() const { return retracked_frames_; }
  const std::vector<int>& RetrackedFrames(const std::string& marker) const;

  // Review checks (trajectories/frame_review.h), computed per frame on demand and in the
  // background while idle, cached, and recomputed over the frames an edit touches.
  // The reprojection residual of `marker` at the current frame (largest over its views, px;
  // NaN: no rig, or fewer than two views).
  double ResidualPx(const std::string& marker);
  // The frame's worst residual, px: NaN if not computed yet (the timeline asks without
  // computing) or nothing to triangulate.
  double WorstResidualAt(int frame) const;
  bool ResidualKnownAt(int frame) const;
  // Likely left/right label swap of `marker` in mirror view `view` at the current frame.
  bool SwapSuspect(int view, const std::string& marker);
  // Swap suspects (marker-view pairs) at `frame`; computes them if needed.
  int SwapSuspectsAt(int frame);

  // Selection: a marker label ("" none) and the active view (layout index).
  const std::string& selected() const { return selected_; }
  void Select(const std::string& marker);
  int active_view() const { return active_view_; }
  void SetActiveView(int view);
  // Tab / Shift+Tab: the next/previous label (display order, wrapping) with a position in the
  // active view at this frame. False if there is none.
  bool SelectNextWithPosition(int direction);

  // The observation of `marker` in `view` (layout index) at the current frame, if any.
  const Observation* At(int view, const std::string& marker) const;

  // The image of the current frame, once the loader delivered it (null before).
  const QImage& image() const { return image_; }
  int image_frame() const { return image_frame_; }
  const cv::Mat& image_bgr() const { return image_bgr_; }

  // Corrections at the current frame (views as layout indices). Each is one undo step;
  // false (and errorOccurred) for a bad target, or when nothing changed (no step recorded).
  bool Move(int view, const std::string& marker, QPointF px);
  // `snap`: the position snaps to the detected centre of a marker blob within 8 px.
  bool Add(int view, const std::string& marker, QPointF px, bool snap);
  bool Delete(int view, const std::string& marker, bool all_frames);
  bool Relabel(const std::string& from, const std::string& to);
  bool Merge(const std::string& kept, const std::string& absorbed, int view /* -1: all */);
  bool Swap(int view, const std::string& a, const std::string& b, int from, int to);
  bool Occlude(int view, const std::string& marker);
  bool Accept(int view, const std::string& marker);
  bool FillGaps(GapFill method, int max_gap, int view /* -1 all */, const std::string& marker);
  bool Undo();
  bool Redo();
  // Where the detector would put a dot clicked at `px` in `view`, if one is within 8 px.
  std::optional<cv::Point2d> SnapToDetection(int view, cv::Point2d px) const;

  // Re-track from the current frame in `direction` (+1/-1) to the session's end, all markers
  // or only the selected one, on a worker thread. False if one is running or nothing is open.
  bool StartRetrack(int direction, bool selected_only);
  void CancelRetrack();
  JobState job_state() const { return job_ ? JobState::kRunning : JobState::kIdle; }
  // Tests: sleep this long per re-tracked frame on the worker (to cancel one halfway).
  void SetRetrackFrameDelayForTesting(int ms) { retrack_delay_ms_ = ms; }

  // Mirror geometry (needs a rig): the epipolar curve in `to_view` of the marker seen at `px`
  // in `from_view`; and where `marker` should be in `view` given its positions in the other
  // views at this frame (triangulated, projected through the distortion).
  std::vector<cv::Point2d> EpipolarCurve(int from_view, cv::Point2d px, int to_view) const;
  std::optional<cv::Point2d> PredictedPosition(int view, const std::string& marker) const;

 Q_SIGNALS:
  void sessionOpened();
  void sessionClosed();
  void frameChanged(int frame);
  void imageReady(int frame);
  void tracksChanged();  // any edit, undo, redo
  void selectionChanged();
  void activeViewChanged(int view);
  void retrackStarted();
  void retrackProgress(int done, int total);
  void retrackFinished(const QString& message);
  void errorOccurred(const QString& message);
  void statusMessage(const QString& message);
  void checksUpdated();  // more frames' review checks are known (the timeline repaints)

 private:
  struct Job;
  bool Guard(const char* what);  // false (and a message) while a job runs or nothing is open
  template <typename Fn>
  bool RunEdit(Fn&& fn);
  void OnModelChange(const TracksChange& change);
  void ReindexFrames(int first, int last);
  void OnImage(int frame, QImage image, cv::Mat bgr);
  void OnRetrackDone();
  std::string ViewName(int view) const;
  // Review checks of one frame (residuals need a rig; suspects need a front and a mirror view).
  struct FrameChecks {
    bool suspects_done = false, residuals_done = false;
    std::vector<std::vector<std::string>> suspects;  // per layout view, sorted labels
    std::map<std::string, double> residual_px;       // per marker with a residual
    double worst_px = std::numeric_limits<double>::quiet_NaN();
  };
  FrameChecks& Checks(int frame, bool residuals);
  void InvalidateChecks(int first, int last);
  void CheckInBackground();  // a slice of the not yet computed frames, then again while idle

  std::unique_ptr<Session> session_;
  int listener_ = 0;
  int first_frame_ = 0, last_frame_ = -1;
  int frame_ = 0;
  int last_direction_ = +1;
  std::string selected_;
  int active_view_ = 0;
  std::vector<std::vector<int>> flagged_;  // per frame (from first_frame_), per status
  std::vector<int> retracked_frames_;
  std::map<std::string, std::vector<int>> retracked_by_marker_;
  std::vector<FrameChecks> checks_;  // per frame from first_frame_
  QTimer* check_timer_ = nullptr;
  int check_cursor_ = 0;  // the background pass's next frame index
  QImage image_;
  cv::Mat image_bgr_;
  int image_frame_ = -1;
  std::unique_ptr<FrameLoader> loader_;
  std::unique_ptr<Job> job_;
  int retrack_delay_ms_ = 0;
  int generation_ = 0;  // frames from a loader of an earlier session are dropped
  mutable std::shared_ptr<MarkerDetector> detector_;  // for snapping, made on first use
};

}  // namespace mirrorcap::ui
