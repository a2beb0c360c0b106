#include "mirrorcap/details/session_input.h"

#include "mirrorcap/common/errors.h"
#include "mirrorcap/tracking/session.h"

namespace mirrorcap {
namespace fs = std::filesystem;

std::vector<MarkerSet> FrontMarkersFromTracks(const Tracks2D& tracks, const std::string& view,
                                              int frame_count, bool use_interpolated) {
  std::vector<MarkerSet> out(std::max(0, frame_count));
  for (const Observation& o : tracks.All()) {
    if (o.view != view || o.frame < 0 || o.frame >= frame_count) continue;
    if (!(IsObserved(o.status) || (use_interpolated && o.status == TrackStatus::kInterpolated))) continue;
    out[o.frame][o.marker] = {o.u_px, o.v_px};
  }
  return out;
}

namespace {

void FinishInput(DetailsSession& s, const Tracks2D& tracks, const std::string& layout_name,
                 bool use_interpolated) {
  int front = -1;
  for (size_t v = 0; v < s.layout.views.size() && front < 0; ++v)
    if (!s.layout.views[v].mirror) front = static_cast<int>(v);
  Require(front >= 0, layout_name, "no front (non-mirror) view");
  s.front_view = s.layout.views[front].name;
  s.input.source = s.source.get();
  s.input.front_mask = ViewMask(s.layout, front);
  s.input.markers = FrontMarkersFromTracks(tracks, s.front_view, s.source->FrameCount(), use_interpolated);
}

}  // namespace

DetailsSession LoadDetailsSession(const fs::path& dir, const fs::path& input, bool use_interpolated) {
  Require(fs::is_directory(dir), dir.string(), "session folder does not exist");
  DetailsSession s;
  if (fs::exists(dir / "session.json")) {
    const SessionData data = LoadSession(dir);
    s.source = OpenSessionFrames(data, input);
    s.layout = data.layout;
    CheckLayoutMatchesFrame(s.layout, s.source->FrameSize(), (dir / "layout.json").string());
    s.neutral_frame = data.config.neutral_frame;
    s.from_frame = data.config.from_frame;
    s.to_frame = data.config.to_frame;
    s.from_session_json = true;
    // Rows past the last frame are refused as `reconstruct` refuses them (one shared check).
    CheckTracksWithinFrames(data.tracks, s.source->FrameCount(), (dir / "tracks2d.csv").string(),
                            s.source->Describe());
    FinishInput(s, data.tracks, (dir / "layout.json").string(), use_interpolated);
    return s;
  }
  fs::path frames = input;
  if (frames.empty()) {
    if (fs::is_directory(dir / "frames")) frames = dir / "frames";
    for (const char* name : {"input.mkv", "input.avi", "input.mp4"})
      if (frames.empty() && fs::exists(dir / name)) frames = dir / name;
  }
  Require(!frames.empty(), dir.string(), "no frames (frames/ or input.mkv/.avi/.mp4; or pass --input)");
  s.source = OpenReplay(frames);
  if (fs::exists(dir / "layout.json")) {
    s.layout = LoadLayout(dir / "layout.json");
    CheckLayoutMatchesFrame(s.layout, s.source->FrameSize(), (dir / "layout.json").string());
  } else {
    s.layout = WholeImageLayout(s.source->FrameSize());
  }
  const fs::path tracks_path = dir / "tracks2d.csv";
  Require(fs::exists(tracks_path), tracks_path.string(), "missing (track the take first)");
  const Tracks2D tracks = LoadTracks2D(tracks_path);
  CheckTracksWithinFrames(tracks, s.source->FrameCount(), tracks_path.string(), s.source->Describe());
  FinishInput(s, tracks, (dir / "layout.json").string(), use_interpolated);
  return s;
}

}  // namespace mirrorcap
