// The record job (jobs/record_job.h) through its API on the emulated V4L2 device: stages and
// progress, cancel (the operator's stop), a camera that goes away mid-take, and preview
// consumers beside the recorder (slow, failing, refused).

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <thread>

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

// A GUI-like watcher that is far too slow: it sleeps 100 ms on every frame of a 30 fps take.
class SlowPreview : public FrameConsumer {
 public:
  void Consume(ConsumerQueue& queue) override {
    if (!queue.WaitStart()) return;
    LiveFramePtr frame;
    uint64_t lost = 0;
    while (queue.Pop(&frame, &lost)) {
      if (!frame->Bgr().empty()) ++seen;
      last_index = frame->index;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  }
  std::atomic<int64_t> seen{0};
  std::atomic<int64_t> last_index{-1};
};

TEST(RecordJob, ASlowPreviewDropsItsOwnFramesAndTheTakeKeepsEvery) {
  FakeEnv env({{"FAKE_V4L2_SIZES", "320x240"}});
  const fs::path dir = test_util::ScratchDir("record_job_slow_preview");
  RecordJobOptions o = SmallTake(dir / "take.mkv");
  o.max_frames = 60;  // 2 s at 30 fps: the preview can look at about 20 of them
  auto preview = std::make_shared<SlowPreview>();
  o.preview_consumers.push_back({preview});  // the default queue: "preview", the newest 2
  JobContext ctx;
  std::vector<std::string> log;
  ctx.OnLog([&](JobLogLevel, const std::string& line) { log.push_back(line); });
  int64_t preview_dropped_live = 0;
  const RecordJobSummary sum = RunRecordJob(o, ctx, [&](const CaptureProgress& p) {
    ASSERT_EQ(p.consumers.size(), 2u);
    preview_dropped_live = p.consumers[1].dropped;
  });
  EXPECT_EQ(sum.termination, JobTermination::kCompleted) << sum.message;
  EXPECT_TRUE(sum.take.complete);
  EXPECT_EQ(sum.take.frames_written, 60);
  EXPECT_EQ(sum.take.lost_in_queue, 0);
  EXPECT_EQ(sum.take.dropped_by_camera, 0);
  EXPECT_EQ(OpenReplay(dir / "take.mkv")->FrameCount(), 60);

  ASSERT_EQ(sum.capture.consumers.size(), 2u);
  const ConsumerStats& rec = sum.capture.consumers[0];
  const ConsumerStats& view = sum.capture.consumers[1];
  EXPECT_EQ(rec.name, "recording");
  EXPECT_EQ(rec.dropped, 0);
  EXPECT_EQ(rec.delivered, 60);
  EXPECT_EQ(view.name, "preview");
  EXPECT_TRUE(view.may_drop);
  EXPECT_LE(view.max_queue_frames, 2u);
  // It saw a fraction, the rest is counted as its own drops: every frame is accounted for.
  EXPECT_GT(view.dropped, 20) << "a 100 ms consumer on a 30 fps stream must drop";
  EXPECT_LT(preview->seen.load(), 40);
  EXPECT_GT(preview->seen.load(), 5);
  EXPECT_EQ(view.delivered - view.dropped, preview->seen.load());
  EXPECT_EQ(preview->last_index.load(), 59) << "the newest frame is what it keeps";
  EXPECT_GT(preview_dropped_live, 0) << "the status reports had the preview's drops too";
  std::printf("slow preview: saw %lld of 60 frames, dropped %lld; recorder dropped %lld\n",
              static_cast<long long>(preview->seen.load()), static_cast<long long>(view.dropped),
              static_cast<long long>(rec.dropped));
  // And the job's log says so, apart from the take.
  const std::string said = "preview: " + std::to_string(view.dropped) + " of 60 frames skipped";
  bool found = false;
  for (const std::string& line : log) found = found || line.rfind(said, 0) == 0;
  EXPECT_TRUE(found) << "no line starting with: " << said;
}

// A preview consumer that throws ends itself, never the take.
TEST(RecordJob, AFailingPreviewDoesNotEndTheTake) {
  FakeEnv env({{"FAKE_V4L2_SIZES", "320x240"}});
  const fs::path dir = test_util::ScratchDir("record_job_failing_preview");
  RecordJobOptions o = SmallTake(dir / "take.mkv");
  o.max_frames = 30;
  std::atomic<int> calls{0};
  auto failing = std::make_shared<CallbackConsumer>([&](const LiveFramePtr&, uint64_t) {
    if (++calls == 5) throw std::runtime_error("the view went away");
  });
  o.preview_consumers.push_back({failing, {.name = "failing view", .may_drop = true}});
  JobContext ctx;
  std::vector<std::string> warnings;
  ctx.OnLog([&](JobLogLevel level, const std::string& line) {
    if (level == JobLogLevel::kWarning) warnings.push_back(line);
  });
  const RecordJobSummary sum = RunRecordJob(o, ctx);
  EXPECT_EQ(sum.termination, JobTermination::kCompleted) << sum.message;
  EXPECT_EQ(sum.take.end_reason, "frame_limit");
  EXPECT_EQ(sum.take.frames_written, 30);
  EXPECT_EQ(calls.load(), 5);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_EQ(warnings[0], "preview consumer failing view failed (the take went on): the view went away");
}

// A preview that may not drop could cost the take frames: refused before the camera opens.
TEST(RecordJob, APreviewConsumerMustDrop) {
  FakeEnv env({{"FAKE_V4L2_SIZES", "320x240"}});
  const fs::path dir = test_util::ScratchDir("record_job_preview_refused");
  RecordJobOptions o = SmallTake(dir / "take.mkv");
  o.max_frames = 10;
  o.preview_consumers.push_back({std::make_shared<PreviewConsumer>(), {.name = "view", .may_drop = false}});
  std::string why;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_EQ(why, "preview consumer view: its queue must drop (may_drop), or it could cost the take frames");
  o.preview_consumers[0] = {nullptr};
  EXPECT_FALSE(o.Check(&why));
  EXPECT_EQ(why, "preview consumer preview: not set");
  JobContext ctx;
  EXPECT_THROW(RunRecordJob(o, ctx), InputError);
  EXPECT_FALSE(fs::exists(dir / "take.mkv"));
}

}  // namespace
}  // namespace mirrorcap
