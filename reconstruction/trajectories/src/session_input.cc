#include "mirrorcap/trajectories/session_input.h"

#include "mirrorcap/capture/frame_source.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/tracking/session.h"

namespace mirrorcap {

namespace fs = std::filesystem;

namespace {

// A tracking session (session.json): its rig, current tracks (base + edit history) and input.
ReconstructInput FromTrackingSession(const fs::path& dir, const fs::path& input) {
  const SessionData session = LoadSession(dir);
  Require(session.rig.has_value(), (dir / "session.json").string(),
          "the session has no calibrated rig (track with --rig rig.json, after mirrorcap calibrate)");
  ReconstructInput in;
  in.context = dir.string();
  in.rig = *session.rig;
  const auto source = OpenSessionFrames(session, input);
  in.input_size = source->FrameSize();
  in.frame_count = source->FrameCount();
  in.rate_hz = source->Fps();
  in.observations = session.tracks.All();
  in.markers = session.labels.empty() ? session.tracks.Markers() : session.labels;
  CheckTracksWithinFrames(session.tracks, in.frame_count, (dir / "tracks2d.csv").string(),
                          source->Describe());
  return in;
}

}  // namespace

ReconstructInput LoadReconstructSession(const fs::path& dir, const fs::path& input) {
  Require(fs::is_directory(dir), dir.string(), "session folder not found");
  if (fs::exists(dir / "session.json")) return FromTrackingSession(dir, input);
  const fs::path rig_path = dir / "rig.json";
  Require(fs::exists(rig_path), rig_path.string(),
          "missing: the session has no calibrated rig (run mirrorcap calibrate first)");
  const fs::path tracks_path = dir / "tracks2d.csv";
  Require(fs::exists(tracks_path), tracks_path.string(), "missing (track the take first)");
  fs::path frames = input;
  if (frames.empty()) {
    if (fs::is_directory(dir / "frames")) frames = dir / "frames";
    for (const char* name : {"input.mkv", "input.avi", "input.mp4"})
      if (frames.empty() && fs::exists(dir / name)) frames = dir / name;
  }
  Require(!frames.empty(), dir.string(),
          "no frames (frames/ or input.mkv/.avi/.mp4; or pass --input)");

  ReconstructInput in;
  in.context = dir.string();
  in.rig = LoadRig(rig_path);
  const auto source = OpenReplay(frames);
  in.input_size = source->FrameSize();
  in.frame_count = source->FrameCount();
  in.rate_hz = source->Fps();
  const Tracks2D tracks = LoadTracks2D(tracks_path);
  in.observations = tracks.All();
  in.markers = tracks.Markers();
  CheckTracksWithinFrames(tracks, in.frame_count, tracks_path.string(), source->Describe());
  return in;
}

}  // namespace mirrorcap
