// The job layer through its API (jobs/include/mirrorcap/jobs/*.h): stages and progress,
// cancellation, failures that leave what was there untouched, and `process` with a neutral
// frame other than 0. Runs on the committed face take with its true rig.

#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/capture/frame_source.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/jobs/calibrate_job.h"
#include "mirrorcap/jobs/details_jobs.h"
#include "mirrorcap/jobs/job.h"
#include "mirrorcap/jobs/process_job.h"
#include "mirrorcap/jobs/reconstruct_job.h"
#include "mirrorcap/jobs/review.h"
#include "mirrorcap/jobs/track_job.h"
#include "test_util.h"

namespace mirrorcap {
namespace {

namespace fs = std::filesystem;

const fs::path kData = fs::path(MIRRORCAP_SOURCE_DIR) / "fixtures" / "data";

TrackJobOptions FaceTrack(const fs::path& session) {
  TrackJobOptions o;
  o.input = kData / "face";
  o.layout = kData / "face" / "layout.json";
  o.rig = kData / "face" / "rig_truth.json";
  o.session = session;
  return o;
}

// Every file of a folder (recursively) with its contents.
std::map<std::string, std::string> Snapshot(const fs::path& dir) {
  std::map<std::string, std::string> out;
  if (!fs::exists(dir)) return out;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file())
      out[fs::relative(e.path(), dir).string()] = test_util::ReadFile(e.path());
  return out;
}

TEST(JobContext, StagesProgressLogAndCancelAcrossThreads) {
  JobContext ctx;
  std::vector<std::string> stages;
  int last_done = -1;
  ctx.OnProgress([&](const JobProgress& p) {
    if (stages.empty() || stages.back() != p.stage) stages.push_back(p.stage);
    last_done = p.done;
  });
  ctx.BeginStage("first", 3);
  EXPECT_TRUE(ctx.Advance(1));
  EXPECT_TRUE(ctx.Advance(3));
  ctx.BeginStage("second", 10);
  ctx.Warn("something odd");
  std::thread other([&] { ctx.Cancel(); });
  other.join();
  EXPECT_FALSE(ctx.Advance(4));
  const JobProgress p = ctx.Snapshot();
  EXPECT_EQ(p.stage, "second");
  EXPECT_EQ(p.stage_index, 1);
  EXPECT_EQ(p.done, 4);
  EXPECT_EQ(p.total, 10);
  EXPECT_TRUE(p.cancel_requested);
  EXPECT_EQ(stages, (std::vector<std::string>{"first", "second"}));
  EXPECT_EQ(last_done, 4);
  ASSERT_EQ(ctx.LogLines().size(), 1u);
  EXPECT_EQ(ctx.LogLines()[0].first, JobLogLevel::kWarning);
  EXPECT_STREQ(JobTerminationName(JobTermination::kPartial), "partial");
  JobResult r;
  r.termination = JobTermination::kCancelled;
  EXPECT_FALSE(r.IsUsable());
  r.termination = JobTermination::kPartial;
  EXPECT_TRUE(r.IsUsable());
}

TEST(TrackJob, ReportsItsStagesAndWritesTheSession) {
  const fs::path dir = test_util::ScratchDir("jobs_track");
  JobContext ctx;
  std::vector<std::string> stages;
  int tracking_done = 0, tracking_total = 0;
  ctx.OnProgress([&](const JobProgress& p) {
    if (stages.empty() || stages.back() != p.stage) stages.push_back(p.stage);
    if (p.stage == "tracking") {
      tracking_done = p.done;
      tracking_total = p.total;
    }
  });
  const TrackJobSummary sum = RunTrackJob(FaceTrack(dir / "s"), ctx);
  EXPECT_EQ(sum.termination, JobTermination::kCompleted) << sum.message;
  EXPECT_TRUE(sum.IsUsable());
  EXPECT_EQ(stages, (std::vector<std::string>{"open", "tracking", "save"}));
  EXPECT_EQ(tracking_total, 12);
  EXPECT_EQ(tracking_done, 12);
  EXPECT_GE(sum.run.markers, 50);
  const SessionData s = LoadSession(dir / "s");
  EXPECT_EQ(s.tracks.size(), static_cast<size_t>([&] {
              int n = 0;
              for (const auto& [st, c] : sum.run.counts) n += c;
              return n;
            }()));
  EXPECT_EQ(s.config.neutral_frame, 0);
  EXPECT_EQ(s.config.to_frame, 11);
  EXPECT_FALSE(fs::exists(dir / "s" / "previous"));
}

TEST(TrackJob, CancelledHalfwayWritesNothingAndKeepsTheOldSession) {
  const fs::path dir = test_util::ScratchDir("jobs_track_cancel");
  {
    JobContext ctx;
    RunTrackJob(FaceTrack(dir / "s"), ctx);
  }
  const auto before = Snapshot(dir / "s");
  JobContext ctx;
  ctx.OnProgress([&](const JobProgress& p) {
    if (p.stage == "tracking" && p.done >= 4) ctx.Cancel();
  });
  TrackJobOptions o = FaceTrack(dir / "s");
  o.marker_color = "hsv:80-160,30-100,10-100";
  const TrackJobSummary sum = RunTrackJob(o, ctx);
  EXPECT_EQ(sum.termination, JobTermination::kCancelled);
  EXPECT_FALSE(sum.IsUsable());
  EXPECT_LT(sum.run.frames, 12);
  EXPECT_EQ(Snapshot(dir / "s"), before);
  // And no staging folder left beside it.
  for (const auto& e : fs::directory_iterator(dir)) EXPECT_EQ(e.path().filename(), "s");
}

TEST(TrackJob, FailuresLeaveTheExistingSessionAndItsHistoryUntouched) {
  const fs::path dir = test_util::ScratchDir("jobs_track_fail");
  {
    JobContext ctx;
    RunTrackJob(FaceTrack(dir / "s"), ctx);
    auto session = Session::Open(dir / "s");
    const Observation o = session->model().tracks().AtFrame(3).front();
    session->model().Move(3, o.view, o.marker, {o.u_px + 1, o.v_px});
  }
  const auto before = Snapshot(dir / "s");
  ASSERT_FALSE(before.empty());

  struct Case {
    const char* what;
    std::function<void(TrackJobOptions*)> change;
  };
  const fs::path bad_layout = dir / "mirror_mismatch_layout.json";
  {
    nlohmann::json l = ReadJsonFile(kData / "face" / "layout.json");
    l["views"][1]["mirror"] = false;  // the rig says it is a mirror
    WriteJsonAtomic(bad_layout, l);
  }
  const std::vector<Case> cases = {
      {"no markers in the neutral frame",
       [](TrackJobOptions* o) { o->marker_color = "hsv:300-301,90-100,90-100"; }},
      {"rig and layout disagree on mirrors", [&](TrackJobOptions* o) { o->layout = bad_layout; }},
      {"a frame past the end", [](TrackJobOptions* o) { o->to_frame = 40; }},
      {"neutral outside the range",
       [](TrackJobOptions* o) {
         o->from_frame = 2;
         o->neutral_frame = 1;
       }},
      {"a missing input", [&](TrackJobOptions* o) { o->input = dir / "nope"; }},
  };
  for (const Case& c : cases) {
    TrackJobOptions o = FaceTrack(dir / "s");
    c.change(&o);
    JobContext ctx;
    EXPECT_THROW(RunTrackJob(o, ctx), InputError) << c.what;
    EXPECT_EQ(Snapshot(dir / "s"), before) << c.what;
  }
  for (const auto& e : fs::directory_iterator(dir))
    EXPECT_TRUE(e.path().filename() == "s" || e.path() == bad_layout) << e.path();
}

TEST(TrackJob, ReplacingASessionKeepsTheOldOneUnderPrevious) {
  const fs::path dir = test_util::ScratchDir("jobs_track_replace");
  {
    JobContext ctx;
    RunTrackJob(FaceTrack(dir / "s"), ctx);
    auto session = Session::Open(dir / "s");
    const Observation o = session->model().tracks().AtFrame(2).front();
    session->model().Move(2, o.view, o.marker, {o.u_px + 2, o.v_px});
  }
  const auto old_files = Snapshot(dir / "s");
  JobContext ctx;
  TrackJobOptions o = FaceTrack(dir / "s");
  o.from_frame = 1;
  const TrackJobSummary sum = RunTrackJob(o, ctx);
  ASSERT_TRUE(sum.IsUsable());
  EXPECT_EQ(LoadSession(dir / "s").config.from_frame, 1);
  EXPECT_TRUE(LoadSession(dir / "s").undo.empty());
  // The old session, history included, opens from previous/.
  const SessionData prev = LoadSession(dir / "s" / "previous");
  EXPECT_EQ(prev.undo.size(), 1u);
  EXPECT_EQ(prev.config.from_frame, 0);
  // A folder that is not a session is never replaced.
  fs::create_directories(dir / "other");
  WriteFileAtomic(dir / "other" / "notes.txt", "mine");
  TrackJobOptions o2 = FaceTrack(dir / "other");
  JobContext ctx2;
  EXPECT_THROW(RunTrackJob(o2, ctx2), InputError);
  EXPECT_EQ(test_util::ReadFile(dir / "other" / "notes.txt"), "mine");
}

TEST(RetrackJob, PreparesAnEditOnASnapshotAndCancelsHalfway) {
  const fs::path dir = test_util::ScratchDir("jobs_retrack");
  {
    JobContext ctx;
    RunTrackJob(FaceTrack(dir / "s"), ctx);
  }
  auto session = Session::Open(dir / "s", SessionSaveMode::kJournal);
  // Wreck frames 4..11 of one marker so that a re-track has something to put back.
  const Observation ref = *session->model().tracks().Find(3, "front", "M07");
  const SessionData data = LoadSession(dir / "s");

  RetrackJobOptions o;
  o.frame = 3;
  o.direction = +1;
  JobContext full;
  const RetrackJobSummary sum = RunRetrackJob(data, session->model().tracks(), o, full);
  EXPECT_TRUE(sum.IsUsable()) << sum.message;
  EXPECT_EQ(full.Snapshot().stage, "re-track");
  session->model().Apply(sum.edit);  // nothing changed since: applies

  // Move M07 at frame 3 by 3 px: the re-track follows it forward.
  session->model().Move(3, "front", "M07", {ref.u_px + 3, ref.v_px});
  RetrackJobOptions one = o;
  one.markers = {"M07"};
  JobContext cancel;
  int steps = 0;
  cancel.OnProgress([&](const JobProgress& p) {
    if (p.stage == "re-track" && p.done >= 2 && ++steps == 1) cancel.Cancel();
  });
  const Tracks2D snapshot = session->model().tracks();
  const RetrackJobSummary part = RunRetrackJob(data, snapshot, one, cancel);
  EXPECT_EQ(part.termination, JobTermination::kCancelled);
  // Only frames up to where it stopped changed, and only M07.
  for (const ObservationChange& c : part.edit.changes) {
    EXPECT_EQ(c.marker, "M07");
    EXPECT_GT(c.frame, 3);
    EXPECT_LE(c.frame, 3 + part.run.frames + 1);
  }
  session->model().Apply(part.edit);
  // The snapshot was not touched by the job or by the edit applied since.
  EXPECT_DOUBLE_EQ(snapshot.Find(3, "front", "M07")->u_px, ref.u_px + 3);

  // Bad requests name the option.
  RetrackJobOptions bad = o;
  bad.frame = 50;
  JobContext c2;
  EXPECT_THROW(RunRetrackJob(data, session->model().tracks(), bad, c2), InputError);
  bad = o;
  bad.markers = {"NOPE"};
  EXPECT_THROW(RunRetrackJob(data, session->model().tracks(), bad, c2), InputError);
}

TEST(ReconstructJob, ExportsAndNeverOverwritesItsOwnInput) {
  const fs::path dir = test_util::ScratchDir("jobs_reconstruct");
  {
    JobContext ctx;
    RunTrackJob(FaceTrack(dir / "s"), ctx);
  }
  const std::string tracks_before = test_util::ReadFile(dir / "s" / "tracks2d.csv");
  ReconstructJobOptions o;
  o.session = dir / "s";
  o.out = dir / "s" / "tracks2d.csv";
  JobContext ctx;
  EXPECT_THROW(RunReconstructJob(o, ctx), InputError);
  o.out = dir / "s" / "." / "tracks2d.base.csv";
  EXPECT_THROW(RunReconstructJob(o, ctx), InputError);
  EXPECT_EQ(test_util::ReadFile(dir / "s" / "tracks2d.csv"), tracks_before);

  o.out = dir / "t.trc";
  std::set<std::string> stages;
  JobContext ok;
  ok.OnProgress([&](const JobProgress& p) { stages.insert(p.stage); });
  const ReconstructJobSummary sum = RunReconstructJob(o, ok);
  EXPECT_TRUE(sum.IsUsable()) << sum.message;
  EXPECT_TRUE(fs::exists(dir / "t.trc"));
  EXPECT_EQ(stages, (std::set<std::string>{"load", "reconstruct", "export"}));
  EXPECT_EQ(sum.report.find("nan"), std::string::npos) << sum.report;
}

TEST(ProcessJob, NeutralFrameOtherThanZeroStartsTrackingAndRatiosThere) {
  const fs::path dir = test_util::ScratchDir("jobs_process");
  ProcessJobOptions o;
  o.input = kData / "face";
  o.layout = kData / "face" / "layout.json";
  o.rig = kData / "face" / "rig_truth.json";
  o.out = dir / "out";
  o.neutral_frame = 3;
  o.every = 2;
  JobContext ctx;
  std::vector<std::string> stages;
  ctx.OnProgress([&](const JobProgress& p) {
    if (stages.empty() || stages.back() != p.stage) stages.push_back(p.stage);
  });
  const ProcessJobSummary sum = RunProcessJob(o, ctx);
  ASSERT_TRUE(sum.IsUsable()) << sum.message;
  EXPECT_TRUE(sum.ratio_run);
  EXPECT_EQ(sum.ratio.neutral_frame, 3);
  EXPECT_TRUE(sum.ratio.ratio.failed_keyframes.empty());
  EXPECT_EQ(sum.ratio.ratio.frames_written, 9);  // frames 3..11
  EXPECT_FALSE(fs::exists(dir / "out" / "ratio" / "ratio_00000.exr"));
  EXPECT_FALSE(fs::exists(dir / "out" / "ratio" / "ratio_00002.exr"));
  EXPECT_TRUE(fs::exists(dir / "out" / "ratio" / "ratio_00003.exr"));
  EXPECT_TRUE(fs::exists(dir / "out" / "ratio" / "ratio_00011.exr"));
  EXPECT_TRUE(fs::exists(dir / "out" / "normal" / "normal_00003.png"));
  EXPECT_TRUE(fs::exists(dir / "out" / "trajectories.csv"));
  EXPECT_TRUE(fs::exists(dir / "out" / "trajectories.c3d"));
  const nlohmann::json summary = ReadJsonFile(dir / "out" / "summary.json");
  EXPECT_EQ(summary["settings"]["neutral_frame"], 3);
  EXPECT_EQ(summary["settings"]["marker_color"], "green");
  EXPECT_EQ(summary["ratio"]["neutral_frame"], 3);
  EXPECT_EQ(summary["ratio"]["every"], 2);
  EXPECT_EQ(LoadSession(dir / "out" / "session").config.neutral_frame, 3);
  const std::vector<std::string> expect{"open", "tracking", "save", "load", "reconstruct",
                                        "export", "load", "ratio"};
  EXPECT_EQ(stages, expect);

  // A neutral frame past the end is refused before anything is written.
  o.out = dir / "out2";
  o.neutral_frame = 12;
  JobContext c2;
  EXPECT_THROW(RunProcessJob(o, c2), InputError);
  EXPECT_TRUE(!fs::exists(dir / "out2") || fs::is_empty(dir / "out2"));
}

TEST(RatioJob, ProgressCancelAndFailureThroughTheJobApi) {
  const fs::path dir = test_util::ScratchDir("jobs_ratio");
  {
    JobContext ctx;
    TrackJobOptions t = FaceTrack(dir / "s");
    t.from_frame = 2;  // the ratio images start where the session does
    RunTrackJob(t, ctx);
  }
  RatioSessionJobOptions o;
  o.session = dir / "s";
  o.out = dir / "out";
  o.job.every = 3;
  o.plain = true;
  JobContext ctx;
  int ratio_total = 0, ratio_done = 0;
  ctx.OnProgress([&](const JobProgress& p) {
    if (p.stage == "ratio") {
      ratio_total = p.total;
      ratio_done = p.done;
    }
  });
  const RatioSessionJobSummary sum = RunRatioSessionJob(o, ctx);
  EXPECT_EQ(sum.termination, JobTermination::kCompleted) << sum.message;
  EXPECT_EQ(sum.neutral_frame, 2);
  EXPECT_EQ(ratio_total, 10);  // frames 2..11
  EXPECT_EQ(ratio_done, 10);
  EXPECT_FALSE(fs::exists(dir / "out" / "ratio" / "ratio_00001.exr"));
  EXPECT_TRUE(fs::exists(dir / "out" / "ratio" / "ratio_00002.exr"));
  const nlohmann::json summary = ReadJsonFile(dir / "out" / "details_summary.json");
  EXPECT_EQ(summary["kernel"], "exp");  // --plain: the paper's kernel, named
  EXPECT_EQ(summary["settings"]["refine"]["mode"], "none");
  EXPECT_EQ(summary["neutral_frame"], 2);

  JobContext cancel;
  cancel.OnProgress([&](const JobProgress& p) {
    if (p.stage == "ratio" && p.done >= 3) cancel.Cancel();
  });
  o.out = dir / "out_cancelled";
  const RatioSessionJobSummary part = RunRatioSessionJob(o, cancel);
  EXPECT_EQ(part.termination, JobTermination::kCancelled) << part.message;
  EXPECT_FALSE(part.IsUsable());
  EXPECT_LT(part.ratio.frames_written, 10);

  o.session = dir / "no_such_session";
  JobContext fail;
  EXPECT_THROW(RunRatioSessionJob(o, fail), InputError);
}

TEST(TransferJob, FailsOnAMissingTargetBeforeWriting) {
  const fs::path dir = test_util::ScratchDir("jobs_transfer");
  {
    JobContext ctx;
    RunTrackJob(FaceTrack(dir / "s"), ctx);
  }
  TransferSessionJobOptions o;
  o.session = dir / "s";
  o.target_image = dir / "missing.png";
  o.target_points = dir / "missing.json";
  o.out = dir / "out";
  JobContext ctx;
  EXPECT_THROW(RunTransferSessionJob(o, ctx), InputError);
  EXPECT_FALSE(fs::exists(dir / "out"));
  EXPECT_EQ(ctx.Snapshot().stage, "load");
}

TEST(CalibrateJob, WritesNoRigWhenThePlotFails) {
  const fs::path dir = test_util::ScratchDir("jobs_calibrate");
  CalibrateJobOptions o;
  o.input = kData / "calib";
  o.layout = kData / "calib" / "layout.json";
  o.target = "chessboard:9x6:15";
  o.out = dir / "rig.json";
  o.plot = dir / "no_such_folder" / "plot.png";
  JobContext ctx;
  EXPECT_THROW(RunCalibrateJob(o, ctx), InputError);
  EXPECT_FALSE(fs::exists(dir / "rig.json"));
  o.plot = dir / "plot.png";
  JobContext ok;
  std::set<std::string> stages;
  ok.OnProgress([&](const JobProgress& p) { stages.insert(p.stage); });
  const CalibrateJobSummary sum = RunCalibrateJob(o, ok);
  EXPECT_TRUE(sum.IsUsable()) << sum.message;
  EXPECT_TRUE(fs::exists(dir / "rig.json"));
  EXPECT_TRUE(fs::exists(dir / "plot.png"));
  EXPECT_TRUE(stages.count("open") && stages.count("write")) << stages.size();
  EXPECT_GT(stages.size(), 3u);  // the detection and calibration stages in between
}

TEST(CalibrateJob, APhotoSetWithAGapInItsNumberingIsCalibratedATakeIsNot) {
  const fs::path dir = test_util::ScratchDir("jobs_calibrate_gap");
  fs::copy(kData / "calib", dir / "boards", fs::copy_options::recursive);
  fs::path removed;
  for (const auto& e : fs::directory_iterator(dir / "boards"))
    if (e.path().filename().string().find("0005") != std::string::npos) removed = e.path();
  ASSERT_FALSE(removed.empty());
  fs::remove(removed);
  // As a take, a gap is a dropped frame.
  EXPECT_THROW(OpenReplay(dir / "boards"), InputError);
  CalibrateJobOptions o;
  o.input = dir / "boards";
  o.layout = kData / "calib" / "layout.json";
  o.target = "chessboard:9x6:15";
  o.out = dir / "rig.json";
  JobContext ctx;
  const CalibrateJobSummary sum = RunCalibrateJob(o, ctx);
  EXPECT_TRUE(sum.IsUsable()) << sum.message;
  EXPECT_EQ(sum.frames_read, 11);
  EXPECT_LT(sum.result.rms_px.at("all"), 0.2);
}

TEST(ReviewList, FlaggedObservationsInFrameOrderWithReasons) {
  Tracks2D t;
  t.Set({5, "front", "a", 1, 2, TrackStatus::kLost});
  t.Set({2, "left", "b", 3, 4, TrackStatus::kAmbiguous});
  t.Set({2, "front", "c", 3, 4, TrackStatus::kTracked});
  t.Set({3, "front", "a", 3, 4, TrackStatus::kManual});
  t.Set({9, "right", "a", 3, 4, TrackStatus::kPartial});
  const auto items = ReviewList(t);
  ASSERT_EQ(items.size(), 3u);
  EXPECT_EQ(items[0].frame, 2);
  EXPECT_EQ(items[0].marker, "b");
  EXPECT_TRUE(items[0].has_position);
  EXPECT_EQ(items[1].frame, 5);
  EXPECT_FALSE(items[1].has_position);
  EXPECT_EQ(items[2].status, TrackStatus::kPartial);
  for (const auto& i : items) EXPECT_FALSE(i.why.empty());
}

}  // namespace
}  // namespace mirrorcap
