#include "mirrorcap/ui/presenter.h"

#include <algorithm>
#include <cmath>
#include <chrono>
#include <condition_variable>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <mutex>
#include <string>
#include <thread>

#include <QElapsedTimer>
#include <QMetaObject>
#include <QTimer>
#include <opencv2/imgproc.hpp>

#include "mirrorcap/capture/frame_cache.h"
#include "mirrorcap/capture/frame_source.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/jobs/review.h"
#include "mirrorcap/jobs/track_job.h"
#include "mirrorcap/tracking/association.h"
#include "mirrorcap/tracking/detector.h"
#include "mirrorcap/trajectories/frame_review.h"
#include "ui_text.h"

namespace fs = std::filesystem;

namespace mirrorcap::ui {

namespace {
constexpr int kStatusCount = static_cast<int>(TrackStatus::kPartial) + 1;
constexpr int kPrefetchFrames = 8;     // decoded ahead in the direction of motion
constexpr double kSnapRadiusPx = 8.0;  // a click snaps to a detected dot this close, px
constexpr int kCheckSliceMs = 8;       // background review checks per idle tick, ms: the
                                       // window stays responsive while a long take is checked

// MemAvailable from /proc/meminfo, bytes; 0 where it cannot be read.
size_t AvailableMemoryBytes() {
  std::ifstream meminfo("/proc/meminfo");
  std::string key;
  size_t kib = 0;
  while (meminfo >> key >> kib) {
    if (key == "MemAvailable:") return kib << 10;
    meminfo.ignore(std::numeric_limits<std::streamsize>::max(), '\n');
  }
  return 0;
}

// The frame cache's byte budget: MIRRORCAP_GUI_CACHE_MB if set, else a quarter of the memory
// free at start (a long take scrubs from memory on a large machine without starving the rest
// of the system on a small one), kept within 256 MiB .. 8 GiB; never under 16 MiB (a budget
// that holds no frame would decode on every paint).
size_t CacheBudgetBytes() {
  constexpr size_t kMiB = size_t(1) << 20;
  if (const char* mb = std::getenv("MIRRORCAP_GUI_CACHE_MB"))
    return std::max<size_t>(16, size_t(std::max(0LL, std::atoll(mb)))) * kMiB;
  return std::clamp(AvailableMemoryBytes() / 4, 256 * kMiB, 8192 * kMiB);
}

}  // namespace

// Decodes frames on its own thread: the newest request wins (stale ones are dropped), frames
// come from the byte-budget cache when held, and after each request the next kPrefetchFrames
// in the direction of motion are decoded into the cache while no new request is waiting.
class FrameLoader {
 public:
  using Deliver = std::function<void(int frame, QImage image, cv::Mat bgr, QString error)>;
  FrameLoader(fs::path input, int first, int last, Deliver deliver)
      : input_(std::move(input)), first_(first), last_(last), deliver_(std::move(deliver)),
        cache_(std::make_shared<FrameCache>(CacheBudgetBytes() / 4 * 3)),
        source_id_(FrameCache::SourceId("gui|" + input_.string())) {
    thread_ = std::thread([this] { Run(); });
  }
  ~FrameLoader() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      stop_ = true;
    }
    cv_.notify_all();
    thread_.join();
  }
  // `step`: frames from the previous request (its sign is the direction of motion).
  void Request(int frame, int step) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      want_ = frame;
      direction_ = step >= 0 ? 1 : -1;
      // After a jump farther than the prefetch depth nothing is read ahead: the operator is
      // seeking, not stepping, and a decode under way would only delay the next request.
      prefetch_ = std::abs(step) <= kPrefetchFrames;
    }
    cv_.notify_all();
  }

 private:
  bool Pending() {
    std::lock_guard<std::mutex> lock(mu_);
    return stop_ || want_ >= 0;
  }
  cv::Mat Load(FrameSource& source, int frame, bool prefetch) {
    cv::Mat m;
    if (cache_->Get(source_id_, frame, &m)) return m;
    m = source.Read(frame).image;
    cache_->Put(source_id_, frame, m, prefetch);
    return m;
  }
  void Run() {
    std::unique_ptr<FrameSource> source;
    QString open_error;
    try {
      ReplayOptions options;
      // The video reader keeps the frames it decodes on the way (a long GOP) in a cache of
      // its own, a quarter of the budget; sharing this loader's cache would store every frame
      // twice and halve what scrubbing finds cached.
      options.cache = std::make_shared<FrameCache>(CacheBudgetBytes() / 4);
      options.prefetch = false;  // this loader prefetches in the direction of scrubbing
      source = OpenReplay(input_, options);
    } catch (const std::exception& e) {
      open_error = QString::fromStdString(e.what());
    }
    for (;;) {
      int frame, direction;
      bool prefetch;
      {
        std::unique_lock<std::mutex> lock(mu_);
        cv_.wait(lock, [this] { return stop_ || want_ >= 0; });
        if (stop_) return;
        frame = want_;
        direction = direction_;
        prefetch = prefetch_;
        want_ = -1;
      }
      if (!source) {
        deliver_(frame, {}, {}, open_error);
        continue;
      }
      try {
        cv::Mat bgr = Load(*source, frame, false);
        deliver_(frame, BgrToQImage(bgr), bgr, {});
      } catch (const std::exception& e) {
        deliver_(frame, {}, {}, QString::fromStdString(e.what()));
        continue;
      }
      for (int k = 1; prefetch && k <= kPrefetchFrames && !Pending(); ++k) {
        const int next = frame + direction * k;
        if (next < first_ || next > last_ || next >= source->FrameCount()) break;
        if (cache_->Contains(source_id_, next)) continue;
        try {
          Load(*source, next, true);
        } catch (const std::exception&) {
          break;  // reported when the frame is asked for
        }
      }
    }
  }

  fs::path input_;
  int first_, last_;
  Deliver deliver_;
  std::shared_ptr<FrameCache> cache_;
  uint64_t source_id_;
  std::mutex mu_;
  std::condition_variable cv_;
  bool stop_ = false;
  int want_ = -1, direction_ = 1;
  bool prefetch_ = true;
  std::thread thread_;
};

struct SessionPresenter::Job {
  JobContext context;
  std::thread thread;
  int direction = 1;
  RetrackJobSummary result;
  std::string error;
};

SessionPresenter::SessionPresenter(QObject* parent) : QObject(parent) {
  check_timer_ = new QTimer(this);
  check_timer_->setInterval(0);  // runs whenever the event loop is idle
  connect(check_timer_, &QTimer::timeout, this, [this] { CheckInBackground(); });
}

SessionPresenter::~SessionPresenter() { Close(); }

const Tracks2D& SessionPresenter::tracks() const { return session_->model().tracks(); }
const std::vector<std::string>& SessionPresenter::labels() const {
  return session_->model().labels();
}
const ViewLayout& SessionPresenter::layout() const { return session_->layout(); }
const Rig* SessionPresenter::rig() const { return session_ ? session_->rig() : nullptr; }

QString SessionPresenter::SessionName() const {
  if (!session_) return {};
  fs::path dir = session_->dir();
  if (dir.filename().empty()) dir = dir.parent_path();
  return QString::fromStdString(dir.filename().string());
}

bool SessionPresenter::Open(const QString& dir, QString* error) {
  std::unique_ptr<Session> session;
  try {
    session = Session::Open(fs::path(dir.toStdString()), SessionSaveMode::kJournal);
  } catch (const std::exception& e) {
    if (error) *error = QString::fromStdString(e.what());
    return false;
  }
  Close();
  session_ = std::move(session);
  const SessionFrames frames = CorrectableFrames(*session_);
  first_frame_ = frames.first;
  last_frame_ = std::max(frames.first, frames.last);
  frame_ = first_frame_;
  selected_.clear();
  active_view_ = std::max(0, layout().ViewIndex("front"));
  retracked_frames_.clear();
  retracked_by_marker_.clear();
  flagged_.assign(last_frame_ - first_frame_ + 1, std::vector<int>(kStatusCount, 0));
  ReindexFrames(first_frame_, last_frame_);
  checks_.assign(last_frame_ - first_frame_ + 1, FrameChecks());
  check_cursor_ = 0;
  check_timer_->start();
  listener_ = session_->model().Subscribe([this](const TracksChange& c) { OnModelChange(c); });

  fs::path input = session_->config().input;
  if (input.is_relative()) input = session_->dir() / input;
  const int generation = ++generation_;
  loader_ = std::make_unique<FrameLoader>(
      input, first_frame_, last_frame_,
      [this, generation](int frame, QImage image, cv::Mat bgr, QString error) {
        QMetaObject::invokeMethod(
            this,
            [this, generation, frame, image = std::move(image), bgr, error] {
              if (generation != generation_) return;
              if (!error.isEmpty()) {
                Q_EMIT errorOccurred(QStringLiteral("frame %1: %2").arg(frame).arg(error));
                return;
              }
              OnImage(frame, image, bgr);
            },
            Qt::QueuedConnection);
      });
  image_ = QImage();
  image_bgr_ = cv::Mat();
  image_frame_ = -1;
  loader_->Request(frame_, +1);
  Q_EMIT sessionOpened();
  Q_EMIT frameChanged(frame_);
  Q_EMIT selectionChanged();
  Q_EMIT activeViewChanged(active_view_);
  return true;
}

void SessionPresenter::Close() {
  if (job_) {
    job_->context.Cancel();
    job_->thread.join();
    job_.reset();  // a closing session drops an unfinished re-track
  }
  loader_.reset();
  ++generation_;
  detector_.reset();
  check_timer_->stop();
  checks_.clear();
  if (session_) {
    session_->model().Unsubscribe(listener_);
    try {
      session_->Flush();
    } catch (const std::exception& e) {
      // The journal still holds every edit: reopening restores them.
      Q_EMIT errorOccurred(QString::fromStdString(e.what()));
    }
    session_.reset();
    Q_EMIT sessionClosed();
  }
}

void SessionPresenter::SetFrame(int frame) {
  if (!session_) return;
  frame = std::clamp(frame, first_frame_, last_frame_);
  if (frame == frame_) return;
  last_direction_ = frame > frame_ ? +1 : -1;
  const int step = frame - frame_;
  frame_ = frame;
  loader_->Request(frame_, step);
  Q_EMIT frameChanged(frame_);
}

void SessionPresenter::OnImage(int frame, QImage image, cv::Mat bgr) {
  if (frame != frame_) return;  // a stale frame: the newest request wins
  image_ = std::move(image);
  image_bgr_ = std::move(bgr);
  image_frame_ = frame;
  Q_EMIT imageReady(frame);
}

int SessionPresenter::NextFlaggedFrame(int direction) {
  for (int f = frame_ + direction; f >= first_frame_ && f <= last_frame_; f += direction)
    if (!flagged_.empty()) {
      const auto& counts = flagged_[f - first_frame_];
      for (int s = 0; s < kStatusCount; ++s)
        if (counts[s] > 0) return f;
      if (SwapSuspectsAt(f) > 0) return f;  // a likely label swap needs a person too
    }
  return -1;
}

const std::vector<int>& SessionPresenter::RetrackedFrames(const std::string& marker) const {
  static const std::vector<int> kNone;
  const auto it = retracked_by_marker_.find(marker);
  return it == retracked_by_marker_.end() ? kNone : it->second;
}

SessionPresenter::FrameChecks& SessionPresenter::Checks(int frame, bool residuals) {
  FrameChecks& c = checks_[frame - first_frame_];
  if (!c.suspects_done || (residuals && !c.residuals_done)) {
    const std::vector<Observation> rows = tracks().AtFrame(frame);
    if (!c.suspects_done) {
      // Each mirror view against the front view (the layout's first real view).
      const auto& views = layout().views;
      c.suspects.assign(views.size(), {});
      int front = -1;
      std::vector<std::string> mirrors;
      std::vector<int> mirror_index;
      for (int v = 0; v < int(views.size()); ++v) {
        if (!views[v].mirror && front < 0) front = v;
        if (views[v].mirror) mirrors.push_back(views[v].name), mirror_index.push_back(v);
      }
      if (front >= 0 && !mirrors.empty()) {
        const auto found = FrameWindingSuspects(rows, views[front].name, mirrors);
        for (size_t i = 0; i < found.size(); ++i)
          for (const WindingSuspect& w : found[i]) c.suspects[mirror_index[i]].push_back(w.marker);
      }
      c.suspects_done = true;
    }
    if (residuals && !c.residuals_done) {
      c.residual_px.clear();
      c.worst_px = std::numeric_limits<double>::quiet_NaN();
      if (const Rig* r = rig()) {
        try {
          const auto res = FrameResiduals(*r, rows, labels());
          for (const MarkerResidual& m : res)
            if (std::isfinite(m.worst_px)) c.residual_px[m.marker] = m.worst_px;
          c.worst_px = WorstResidualPx(res);
        } catch (const std::exception&) {
          // A rig that does not fit the rows (view names): no residuals, nothing to show.
        }
      }
      c.residuals_done = true;
    }
  }
  return c;
}

void SessionPresenter::InvalidateChecks(int first, int last) {
  first = std::max(first, first_frame_);
  last = std::min(last, last_frame_);
  if (checks_.empty() || first > last) return;
  for (int f = first; f <= last; ++f) checks_[f - first_frame_] = FrameChecks();
  check_cursor_ = std::min(check_cursor_, first - first_frame_);
  check_timer_->start();
}

void SessionPresenter::CheckInBackground() {
  if (!session_ || checks_.empty()) {
    check_timer_->stop();
    return;
  }
  QElapsedTimer t;
  t.start();
  const int n = int(checks_.size());
  const int before = check_cursor_;
  while (check_cursor_ < n && t.elapsed() < kCheckSliceMs) {
    Checks(first_frame_ + check_cursor_, true);
    ++check_cursor_;
  }
  if (check_cursor_ > before) Q_EMIT checksUpdated();
  if (check_cursor_ >= n) check_timer_->stop();
}

double SessionPresenter::ResidualPx(const std::string& marker) {
  if (!session_ || checks_.empty()) return std::numeric_limits<double>::quiet_NaN();
  const FrameChecks& c = Checks(frame_, true);
  const auto it = c.residual_px.find(marker);
  return it == c.residual_px.end() ? std::numeric_limits<double>::quiet_NaN() : it->second;
}

double SessionPresenter::WorstResidualAt(int frame) const {
  if (frame < first_frame_ || frame > last_frame_ || checks_.empty())
    return std::numeric_limits<double>::quiet_NaN();
  return checks_[frame - first_frame_].worst_px;
}

bool SessionPresenter::ResidualKnownAt(int frame) const {
  return frame >= first_frame_ && frame <= last_frame_ && !checks_.empty() &&
         checks_[frame - first_frame_].residuals_done;
}

bool SessionPresenter::SwapSuspect(int view, const std::string& marker) {
  if (!session_ || checks_.empty() || view < 0 || view >= int(layout().views.size())) return false;
  const auto& s = Checks(frame_, false).suspects[view];
  return std::binary_search(s.begin(), s.end(), marker);
}

int SessionPresenter::SwapSuspectsAt(int frame) {
  if (!session_ || checks_.empty() || frame < first_frame_ || frame > last_frame_) return 0;
  int n = 0;
  for (const auto& s : Checks(frame, false).suspects) n += int(s.size());
  return n;
}

const std::vector<int>& SessionPresenter::FlaggedAt(int frame) const {
  static const std::vector<int> kNone(kStatusCount, 0);
  if (frame < first_frame_ || frame > last_frame_ || flagged_.empty()) return kNone;
  return flagged_[frame - first_frame_];
}

int SessionPresenter::FlaggedTotal() const {
  int n = 0;
  for (const auto& counts : flagged_)
    for (int c : counts) n += c;
  return n;
}

void SessionPresenter::ReindexFrames(int first, int last) {
  first = std::max(first, first_frame_);
  last = std::min(last, last_frame_);
  const Tracks2D& t = tracks();
  for (int f = first; f <= last; ++f) {
    std::vector<int>& counts = flagged_[f - first_frame_];
    std::fill(counts.begin(), counts.end(), 0);
    for (const Observation& o : t.AtFrame(f))
      if (NeedsReview(o.status)) ++counts[static_cast<int>(o.status)];
  }
}

void SessionPresenter::OnModelChange(const TracksChange& change) {
  if (change.edit && change.cause != TracksChange::Cause::kReset) {
    const auto [a, b] = change.edit->FrameRange();
    if (a <= b) {
      ReindexFrames(a, b);
      InvalidateChecks(a, b);
    }
  } else {
    ReindexFrames(first_frame_, last_frame_);
    InvalidateChecks(first_frame_, last_frame_);
  }
  const auto& l = labels();
  if (!selected_.empty() && std::find(l.begin(), l.end(), selected_) == l.end()) {
    selected_.clear();
    Q_EMIT selectionChanged();
  }
  Q_EMIT tracksChanged();
}

void SessionPresenter::Select(const std::string& marker) {
  if (marker == selected_) return;
  selected_ = marker;
  Q_EMIT selectionChanged();
}

void SessionPresenter::SetActiveView(int view) {
  if (!session_ || view < 0 || view >= int(layout().views.size()) || view == active_view_) return;
  active_view_ = view;
  Q_EMIT activeViewChanged(view);
}

const Observation* SessionPresenter::At(int view, const std::string& marker) const {
  if (!session_ || view < 0 || view >= int(layout().views.size())) return nullptr;
  return tracks().Find(frame_, layout().views[view].name, marker);
}

bool SessionPresenter::SelectNextWithPosition(int direction) {
  if (!session_) return false;
  const auto& l = labels();
  const int n = int(l.size());
  if (n == 0) return false;
  int start = int(std::find(l.begin(), l.end(), selected_) - l.begin());
  if (start >= n) start = direction > 0 ? -1 : n;
  for (int k = 1; k <= n; ++k) {
    const int i = ((start + direction * k) % n + n) % n;
    const Observation* o = At(active_view_, l[i]);
    if (o && HasPosition(o->status)) {
      Select(l[i]);
      return true;
    }
  }
  return false;
}

std::string SessionPresenter::ViewName(int view) const {
  if (view < 0 || view >= int(layout().views.size())) return {};
  return layout().views[view].name;
}

bool SessionPresenter::Guard(const char* what) {
  if (!session_) return false;
  if (job_) {
    Q_EMIT errorOccurred(QStringLiteral("%1: a re-track is running (cancel it first)").arg(what));
    return false;
  }
  return true;
}

template <typename Fn>
bool SessionPresenter::RunEdit(Fn&& fn) {
  try {
    const Edit edit = fn(session_->model());
    if (edit.empty()) {
      Q_EMIT statusMessage(QStringLiteral("nothing changed"));
      return false;
    }
    Q_EMIT statusMessage(QStringLiteral("done: %1 (%2 observations changed)")
                             .arg(QString::fromStdString(edit.description))
                             .arg(edit.changes.size()));
    return true;
  } catch (const std::exception& e) {
    Q_EMIT errorOccurred(QString::fromStdString(e.what()));
    return false;
  }
}

bool SessionPresenter::Move(int view, const std::string& marker, QPointF px) {
  if (!Guard("move")) return false;
  return RunEdit([&](CorrectionModel& m) {
    return m.Move(frame_, ViewName(view), marker, {px.x(), px.y()});
  });
}

std::optional<cv::Point2d> SessionPresenter::SnapToDetection(int view, cv::Point2d px) const {
  if (!session_ || image_frame_ != frame_ || image_bgr_.empty() || image_bgr_.depth() != CV_8U)
    return std::nullopt;
  try {
    if (!detector_)
      detector_ = std::make_shared<MarkerDetector>(layout(), session_->config().tracker.detector);
    const auto d = detector_->DetectNear(image_bgr_, view, px, kSnapRadiusPx);
    if (d) return cv::Point2d(d->u_px, d->v_px);
  } catch (const std::exception&) {
  }
  return std::nullopt;
}

bool SessionPresenter::Add(int view, const std::string& marker, QPointF px, bool snap) {
  if (!Guard("add")) return false;
  cv::Point2d p(px.x(), px.y());
  if (snap)
    if (auto s = SnapToDetection(view, p)) p = *s;
  return RunEdit([&](CorrectionModel& m) { return m.Add(frame_, ViewName(view), marker, p); });
}

bool SessionPresenter::Delete(int view, const std::string& marker, bool all_frames) {
  if (!Guard("delete")) return false;
  return RunEdit([&](CorrectionModel& m) {
    return m.Delete(frame_, ViewName(view), marker, all_frames);
  });
}

bool SessionPresenter::Relabel(const std::string& from, const std::string& to) {
  if (!Guard("relabel")) return false;
  std::string why;
  if (!IsValidTrackName(to, &why)) {
    Q_EMIT errorOccurred(QStringLiteral("relabel: '%1' %2")
                             .arg(QString::fromStdString(to), QString::fromStdString(why)));
    return false;
  }
  const bool ok = RunEdit([&](CorrectionModel& m) { return m.Relabel(from, to); });
  if (ok && selected_ == from) {
    selected_ = to;
    Q_EMIT selectionChanged();
  }
  return ok;
}

bool SessionPresenter::Merge(const std::string& kept, const std::string& absorbed, int view) {
  if (!Guard("merge")) return false;
  return RunEdit([&](CorrectionModel& m) {
    return m.Merge(kept, absorbed, view < 0 ? std::string() : ViewName(view));
  });
}

bool SessionPresenter::Swap(int view, const std::string& a, const std::string& b, int from,
                            int to) {
  if (!Guard("swap")) return false;
  return RunEdit([&](CorrectionModel& m) { return m.Swap(ViewName(view), a, b, from, to); });
}

bool SessionPresenter::Occlude(int view, const std::string& marker) {
  if (!Guard("occlude")) return false;
  return RunEdit(
      [&](CorrectionModel& m) { return m.MarkOccluded(frame_, ViewName(view), marker); });
}

bool SessionPresenter::Accept(int view, const std::string& marker) {
  if (!Guard("accept")) return false;
  return RunEdit([&](CorrectionModel& m) { return m.Accept(frame_, ViewName(view), marker); });
}

bool SessionPresenter::FillGaps(GapFill method, int max_gap, int view, const std::string& marker) {
  if (!Guard("fill")) return false;
  return RunEdit([&](CorrectionModel& m) {
    return m.FillGaps(method, max_gap, view < 0 ? std::string() : ViewName(view), marker);
  });
}

bool SessionPresenter::Undo() {
  if (!Guard("undo")) return false;
  if (!session_->model().CanUndo()) {
    Q_EMIT statusMessage(QStringLiteral("nothing to undo"));
    return false;
  }
  const std::string what = session_->model().undo_stack().back().description;
  try {
    session_->model().Undo();
  } catch (const std::exception& e) {
    Q_EMIT errorOccurred(QString::fromStdString(e.what()));
    return false;
  }
  Q_EMIT statusMessage(QStringLiteral("undone: %1").arg(QString::fromStdString(what)));
  return true;
}

bool SessionPresenter::Redo() {
  if (!Guard("redo")) return false;
  if (!session_->model().CanRedo()) {
    Q_EMIT statusMessage(QStringLiteral("nothing to redo"));
    return false;
  }
  const std::string what = session_->model().redo_stack().back().description;
  try {
    session_->model().Redo();
  } catch (const std::exception& e) {
    Q_EMIT errorOccurred(QString::fromStdString(e.what()));
    return false;
  }
  Q_EMIT statusMessage(QStringLiteral("redone: %1").arg(QString::fromStdString(what)));
  return true;
}

bool SessionPresenter::StartRetrack(int direction, bool selected_only) {
  if (!Guard("re-track")) return false;
  if (selected_only && selected_.empty()) {
    Q_EMIT errorOccurred(QStringLiteral("re-track: select a marker first"));
    return false;
  }
  SessionData data;
  data.dir = session_->dir();
  data.config = session_->config();
  data.layout = session_->layout();
  if (session_->rig()) data.rig = *session_->rig();
  RetrackJobOptions options;
  options.frame = frame_;
  options.direction = direction > 0 ? +1 : -1;
  if (selected_only) options.markers = {selected_};
  if ((direction > 0 && frame_ >= last_frame_) || (direction < 0 && frame_ <= first_frame_)) {
    Q_EMIT errorOccurred(QStringLiteral("re-track: no frame %1 frame %2")
                             .arg(direction > 0 ? "after" : "before")
                             .arg(frame_));
    return false;
  }
  job_ = std::make_unique<Job>();
  job_->direction = options.direction;
  const int delay_ms = retrack_delay_ms_;
  job_->context.OnProgress([this, delay_ms](const JobProgress& p) {
    if (p.stage != "re-track") return;
    QMetaObject::invokeMethod(
        this, [this, done = p.done, total = p.total] { Q_EMIT retrackProgress(done, total); },
        Qt::QueuedConnection);
    if (delay_ms > 0 && p.done > 0)
      std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms));
  });
  Job* job = job_.get();
  job->thread = std::thread([this, job, data = std::move(data), snapshot = tracks(), options] {
    try {
      job->result = RunRetrackJob(data, snapshot, options, job->context);
    } catch (const std::exception& e) {
      job->error = e.what();
    }
    QMetaObject::invokeMethod(this, [this] { OnRetrackDone(); }, Qt::QueuedConnection);
  });
  Q_EMIT retrackStarted();
  Q_EMIT statusMessage(QStringLiteral("re-tracking %1 from frame %2 ...")
                           .arg(direction > 0 ? "forward" : "backward")
                           .arg(frame_));
  return true;
}

void SessionPresenter::CancelRetrack() {
  if (job_) job_->context.Cancel();
}

void SessionPresenter::OnRetrackDone() {
  if (!job_) return;
  job_->thread.join();
  std::unique_ptr<Job> job = std::move(job_);
  QString message;
  if (!job->error.empty()) {
    message = QStringLiteral("re-track failed: %1").arg(QString::fromStdString(job->error));
    Q_EMIT errorOccurred(message);
    Q_EMIT retrackFinished(message);
    return;
  }
  const RetrackJobSummary& r = job->result;
  message = QStringLiteral("re-track %1: %2 (%3)")
                .arg(job->direction > 0 ? "forward" : "backward",
                     QString::fromUtf8(JobTerminationName(r.termination)),
                     QString::fromStdString(r.message));
  if (!r.edit.empty()) {
    try {
      session_->model().Apply(r.edit);
      std::vector<int> frames;
      std::map<std::string, std::vector<int>> by_marker;
      for (const ObservationChange& c : r.edit.changes) {
        frames.push_back(c.frame);
        by_marker[c.marker].push_back(c.frame);
      }
      auto unique_sorted = [](std::vector<int>& v) {
        std::sort(v.begin(), v.end());
        v.erase(std::unique(v.begin(), v.end()), v.end());
      };
      unique_sorted(frames);
      for (auto& [marker, f] : by_marker) unique_sorted(f);
      retracked_frames_ = std::move(frames);
      retracked_by_marker_ = std::move(by_marker);
      Q_EMIT tracksChanged();
    } catch (const std::exception& e) {
      message = QStringLiteral("re-track not applied: %1").arg(QString::fromStdString(e.what()));
      Q_EMIT errorOccurred(message);
    }
  } else if (!retracked_frames_.empty()) {
    // The marks show what this run changed: nothing (a previous run's marks would mislead).
    retracked_frames_.clear();
    retracked_by_marker_.clear();
    Q_EMIT tracksChanged();
  }
  Q_EMIT statusMessage(message);
  Q_EMIT retrackFinished(message);
}

std::vector<cv::Point2d> SessionPresenter::EpipolarCurve(int from_view, cv::Point2d px,
                                                         int to_view) const {
  const Rig* r = rig();
  if (!r) return {};
  const int a = r->ViewIndex(ViewName(from_view)), b = r->ViewIndex(ViewName(to_view));
  if (a < 0 || b < 0 || a == b) return {};
  try {
    return mirrorcap::EpipolarCurve(*r, a, px, b, 150, 2000, 160);
  } catch (const std::exception&) {
    return {};
  }
}

std::optional<cv::Point2d> SessionPresenter::PredictedPosition(int view,
                                                               const std::string& marker) const {
  const Rig* r = rig();
  if (!r || marker.empty()) return std::nullopt;
  std::vector<int> views;
  std::vector<cv::Point2d> pixels;
  for (int v = 0; v < int(layout().views.size()); ++v) {
    if (v == view) continue;
    const Observation* o = At(v, marker);
    if (!o || !HasPosition(o->status) || o->status == TrackStatus::kPredicted) continue;
    const int rv = r->ViewIndex(ViewName(v));
    if (rv < 0) continue;
    views.push_back(rv);
    pixels.emplace_back(o->u_px, o->v_px);
  }
  const int target = r->ViewIndex(ViewName(view));
  if (views.size() < 2 || target < 0) return std::nullopt;
  try {
    const auto t = TriangulatePixels(*r, views, pixels);
    if (!t) return std::nullopt;
    const auto p = r->Project(target, t->point_mm);
    if (!p) return std::nullopt;
    return cv::Point2d((*p)(0), (*p)(1));
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

}  // namespace mirrorcap::ui
