// The record job (jobs/record_job.h) through its API on the emulated V4L2 device: stages and
// progress, cancel (the operator's stop), and a camera that goes away mid-take.

#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>

#include "live_test_util.h"
#include "mirrorcap/capture/frame_source.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/jobs/record_job.h"
#include "test_util.h"

namespace mirrorcap {
namespace {

namespace fs = std::filesystem;
using live_test::FakeEnv;
using live_test::kFakeDevice;

RecordJobOptions SmallTake(const fs::path& out) {
  RecordJobOptions o;
  o.device = kFakeDevice;
  o.request.fourcc = ParseFourcc("mjpeg", "test");
  o.request.size = {320, 240};
  o.request.fps = 30;
  o.recorder.out = out;
  return o;
}

TEST(RecordJob, RecordsTheFramesAskedWithProgress) {
  FakeEnv env({{"FAKE_V4L2_SIZES", "320x240"}});
  const fs::path dir = test_util::ScratchDir("record_job");
  RecordJobOptions o = SmallTake(dir / "take.mkv");
  o.max_frames = 40;
  JobContext ctx;
  std::vector<std::string> stages;
  ctx.OnProgress([&](const JobProgress& p) {
    if (stages.empty() || stages.back() != p.stage) stages.push_back(p.stage);
  });
  const RecordJobSummary sum = RunRecordJob(o, ctx);
  EXPECT_EQ(sum.termination, JobTermination::kCompleted) << sum.message;
  EXPECT_EQ(sum.take.frames_written, 40);
  EXPECT_EQ(stages, (std::vector<std::string>{"open", "recording"}));
  EXPECT_EQ(OpenReplay(dir / "take.mkv")->FrameCount(), 40);
}

TEST(RecordJob, CancelEndsAnOpenEndedTakeNormally) {
  FakeEnv env({{"FAKE_V4L2_SIZES", "320x240"}});
  const fs::path dir = test_util::ScratchDir("record_job_cancel");
  RecordJobOptions o = SmallTake(dir / "take.mkv");  // no limit: runs until stopped
  JobContext ctx;
  std::atomic<int> statuses{0};
  const RecordJobSummary sum = RunRecordJob(o, ctx, [&](const CaptureProgress& p) {
    if (p.frames_delivered >= 10 && ++statuses == 1) ctx.Cancel();
  });
  EXPECT_EQ(sum.termination, JobTermination::kCompleted) << sum.message;
  EXPECT_EQ(sum.take.end_reason, "stop_requested");
  EXPECT_GE(sum.take.frames_written, 10);
  EXPECT_EQ(OpenReplay(dir / "take.mkv")->FrameCount(), sum.take.frames_written);
}

TEST(RecordJob, CancelInterruptsATakeWithALimit) {
  FakeEnv env({{"FAKE_V4L2_SIZES", "320x240"}});
  const fs::path dir = test_util::ScratchDir("record_job_interrupt");
  RecordJobOptions o = SmallTake(dir / "take.mkv");
  o.max_frames = 3000;
  JobContext ctx;
  std::atomic<int> statuses{0};
  const RecordJobSummary sum = RunRecordJob(o, ctx, [&](const CaptureProgress& p) {
    if (p.frames_delivered >= 10 && ++statuses == 1) ctx.Cancel();
  });
  EXPECT_EQ(sum.termination, JobTermination::kCancelled) << sum.message;
  EXPECT_EQ(sum.take.end_reason, "interrupted");
  EXPECT_LT(sum.take.frames_written, 3000);
  EXPECT_EQ(OpenReplay(dir / "take.mkv")->FrameCount(), sum.take.frames_written);
}

TEST(RecordJob, ACameraThatGoesAwayFailsAndTheTakeIsKept) {
  FakeEnv env({{"FAKE_V4L2_SIZES", "320x240"}, {"FAKE_V4L2_VANISH_AFTER", "12"}});
  const fs::path dir = test_util::ScratchDir("record_job_vanish");
  RecordJobOptions o = SmallTake(dir / "take.mkv");
  o.max_frames = 100;
  JobContext ctx;
  const RecordJobSummary sum = RunRecordJob(o, ctx);
  EXPECT_EQ(sum.termination, JobTermination::kFailed) << sum.message;
  EXPECT_FALSE(sum.IsUsable());
  EXPECT_EQ(sum.take.frames_written, 12);
  // The take is finalised and plays up to the last frame.
  EXPECT_EQ(OpenReplay(dir / "take.mkv")->FrameCount(), 12);

  // Bad options fail before the camera is touched.
  RecordJobOptions bad = SmallTake(dir / "other.mkv");
  bad.max_frames = 10;
  bad.max_seconds = 1;
  JobContext c2;
  EXPECT_THROW(RunRecordJob(bad, c2), InputError);
  EXPECT_FALSE(fs::exists(dir / "other.mkv"));
}

}  // namespace
}  // namespace mirrorcap
