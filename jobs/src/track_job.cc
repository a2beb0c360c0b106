#include "mirrorcap/jobs/track_job.h"

#include <algorithm>

#include "mirrorcap/calib/rig_layout_check.h"
#include "mirrorcap/common/errors.h"
#include "take_inputs.h"

namespace mirrorcap {

namespace fs = std::filesystem;

namespace {

JobTermination FromTrackTermination(TrackRunSummary::Termination t) {
  switch (t) {
    case TrackRunSummary::Termination::kCompleted:
    case TrackRunSummary::Termination::kConverged: return JobTermination::kCompleted;
    case TrackRunSummary::Termination::kCancelled: return JobTermination::kCancelled;
    case TrackRunSummary::Termination::kTooManyLost:
    case TrackRunSummary::Termination::kSuddenMotion: return JobTermination::kPartial;
  }
  return JobTermination::kFailed;
}

}  // namespace

bool TrackJobOptions::Check(std::string* why) const {
  if (input.empty()) return FailCheck(why, "--input: empty (an image folder or a video file)");
  if (layout.empty()) return FailCheck(why, "--layout: empty (layout.json)");
  if (session.empty()) return FailCheck(why, "--session: empty (the session folder to write)");
  if (from_frame < -1) return FailCheck(why, "--from: negative");
  if (to_frame < -1) return FailCheck(why, "--to: negative");
  if (neutral_frame < -1) return FailCheck(why, "--neutral: negative");
  try {
    ParseMarkerColor(marker_color, "--marker-color");
  } catch (const InputError& e) {
    return FailCheck(why, e.what());
  }
  std::string w;
  if (!tracker.Check(&w)) return FailCheck(why, "tracker settings: " + w);
  return true;
}

FrameRange ResolveFrameRange(int from_frame, int to_frame, int neutral_frame, int frame_count,
                             const std::string& frames) {
  FrameRange r;
  r.from_frame = from_frame < 0 ? 0 : from_frame;
  r.to_frame = to_frame < 0 ? frame_count - 1 : to_frame;
  r.neutral_frame = neutral_frame < 0 ? r.from_frame : neutral_frame;
  const std::string last = std::to_string(frame_count - 1);
  Require(r.from_frame < frame_count, "--from",
          std::to_string(r.from_frame) + " is past the last frame (" + last + ") of " + frames);
  Require(r.to_frame < frame_count, "--to",
          std::to_string(r.to_frame) + " is past the last frame (" + last + ") of " + frames);
  Require(r.from_frame <= r.to_frame, "--from/--to",
          std::to_string(r.from_frame) + " is after " + std::to_string(r.to_frame));
  Require(r.neutral_frame >= r.from_frame && r.neutral_frame <= r.to_frame, "--neutral",
          std::to_string(r.neutral_frame) + " is outside the tracked range " +
              std::to_string(r.from_frame) + ".." + std::to_string(r.to_frame));
  return r;
}

TrackJobSummary RunTrackJob(const TrackJobOptions& o, JobContext& ctx) {
  std::string why;
  Require(o.Check(&why), "track", why);
  ctx.BeginStage("open", 1);
  jobs_internal::TakeInputs take = jobs_internal::OpenTake(o.input, o.layout, o.rig);
  const FrameRange range =
      ResolveFrameRange(o.from_frame, o.to_frame, o.neutral_frame, take.source->FrameCount(),
                        take.source->Describe());
  TrackJobSummary sum;
  SessionConfig& config = sum.config;
  config.input = fs::absolute(o.input).lexically_normal().string();
  // Frame indices count from the folder's first file: recorded, so that losing it is noticed.
  config.input_numbering = ImageFolderNumberingOf(*take.source);
  config.from_frame = range.from_frame;
  config.to_frame = range.to_frame;
  config.neutral_frame = range.neutral_frame;
  config.marker_color = o.marker_color;
  config.tracker = o.tracker;
  config.tracker.detector.color = ParseMarkerColor(o.marker_color, "--marker-color");
  Require(config.Check(&why), "track", why);
  // The folder must be one we may replace: checked now, before the pass, not after it.
  const fs::path session_dir = fs::absolute(o.session).lexically_normal();
  if (fs::exists(session_dir))
    Require(fs::is_directory(session_dir) &&
                (fs::exists(session_dir / "session.json") || fs::is_empty(session_dir)),
            session_dir.string(),
            "is neither empty nor a session folder; choose a new folder for the session");
  ctx.Advance(1);

  const Rig* rig = take.rig ? &*take.rig : nullptr;
  ctx.BeginStage("tracking", range.to_frame - range.from_frame + 1);
  Tracks2D tracks;
  sum.run = RunAutomaticPass(*take.source, take.layout, rig, config.tracker, range.neutral_frame,
                             range.from_frame, range.to_frame, &tracks, ctx.StageCallback());
  sum.session = session_dir;
  if (sum.run.markers == 0) {
    // Nothing to keep: the old session (if any) stays as it was.
    throw InputError(o.input.string() + ": " + sum.run.message);
  }
  sum.termination = FromTrackTermination(sum.run.termination);
  sum.message = sum.run.message;
  if (sum.termination == JobTermination::kCancelled) {
    sum.message += "; nothing written";
    return sum;
  }
  if (sum.termination == JobTermination::kPartial) ctx.Warn("tracking stopped early: " + sum.message);
  ctx.BeginStage("save", 1);
  WriteNewSession(session_dir, config, take.layout, rig, tracks, sum.run.init.labels);
  ctx.Advance(1);
  return sum;
}

bool RetrackJobOptions::Check(std::string* why) const {
  if (frame < 0) return FailCheck(why, "--frame: negative");
  if (direction != 1 && direction != -1) return FailCheck(why, "--direction: must be forward or backward");
  if (limit_frame < -1) return FailCheck(why, "--to: negative");
  return true;
}

RetrackJobSummary RunRetrackJob(const SessionData& session, const Tracks2D& snapshot,
                                const RetrackJobOptions& o, JobContext& ctx,
                                const fs::path& input) {
  std::string why;
  Require(o.Check(&why), "retrack", why);
  ctx.BeginStage("open", 1);
  auto source = OpenSessionFrames(session, input);
  CheckLayoutMatchesFrame(session.layout, source->FrameSize(), (session.dir / "layout.json").string());
  if (session.rig)
    CheckRigMatchesFrames(*session.rig, source->FrameSize(), (session.dir / "rig.json").string(),
                          source->Describe());
  const int last = session.config.to_frame >= 0
                       ? std::min(session.config.to_frame, source->FrameCount() - 1)
                       : source->FrameCount() - 1;
  const int first = session.config.from_frame;
  Require(o.frame >= first && o.frame <= last, "--frame",
          std::to_string(o.frame) + " is outside the session's frames " + std::to_string(first) +
              ".." + std::to_string(last));
  int limit = o.limit_frame;
  if (limit < 0) limit = o.direction > 0 ? last : first;
  Require(limit >= first && limit <= last, "--to",
          std::to_string(limit) + " is outside the session's frames " + std::to_string(first) +
              ".." + std::to_string(last));
  Require(o.direction > 0 ? limit >= o.frame : limit <= o.frame, "--to",
          std::to_string(limit) + " is " + (o.direction > 0 ? "before" : "after") + " --frame " +
              std::to_string(o.frame));
  std::set<std::pair<std::string, std::string>> which;
  const std::vector<std::string> known = snapshot.Markers();
  for (const std::string& m : o.markers) {
    Require(std::find(known.begin(), known.end(), m) != known.end(), "--markers",
            "no marker '" + m + "' in the session");
    for (const ViewRegion& v : session.layout.views) which.insert({v.name, m});
  }
  ctx.Advance(1);

  ctx.BeginStage("re-track", std::abs(limit - o.frame));
  RetrackJobSummary sum;
  sum.edit = PrepareRetrackEdit(snapshot, *source, session.layout,
                                session.rig ? &*session.rig : nullptr, session.config.tracker,
                                o.frame, o.direction, limit, which, &sum.run, ctx.StageCallback());
  sum.termination = FromTrackTermination(sum.run.termination);
  sum.message = sum.run.message + "; " + std::to_string(sum.edit.changes.size()) +
                " observations changed";
  return sum;
}

}  // namespace mirrorcap
