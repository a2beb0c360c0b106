#pragma once
// Tracking jobs: the automatic pass over a take into a session folder (`mirrorcap track`),
// and a re-track from a corrected frame (`mirrorcap correct ... retrack`, the GUI's re-track).
// docs/tracking.md has the session folder and the statuses.

#include <filesystem>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "mirrorcap/jobs/job.h"
#include "mirrorcap/tracking/corrections.h"
#include "mirrorcap/tracking/marker_color.h"
#include "mirrorcap/tracking/session.h"
#include "mirrorcap/tracking/tracker.h"

namespace mirrorcap {


struct TrackJobOptions {
  std::filesystem::path input;    // image folder or video file
  std::filesystem::path layout;   // layout.json
  std::filesystem::path rig;      // rig.json; empty: views tracked independently
  std::filesystem::path session;  // session folder to write (an existing session is replaced
                                  // only when the pass succeeds, and kept under previous/)
  int from_frame = -1;            // first frame, frame index; -1: 0
  int to_frame = -1;              // last frame, frame index; -1: the take's last
  int neutral_frame = -1;         // frame the pass starts from, frame index; -1: from_frame
  std::string marker_color = kDefaultMarkerColor;  // a name (red, green, ...) or hsv:...
  TrackerOptions tracker;         // detector and tracker settings (colour from marker_color)
  bool Check(std::string* why) const;  // what can be checked without opening the files
};

struct TrackJobSummary : JobResult {
  TrackRunSummary run;                // the pass: counts, flagged observations, frames
  std::filesystem::path session;      // absolute session folder written
  SessionConfig config;               // what the session records (resolved frames, colour)
};

// Stages: "open", "tracking", "save". Checks everything (files, layout against the frames,
// rig against layout and frames, frame range) before it writes; writes the session only when
// the pass found markers and was not cancelled (WriteNewSession), so a failing or cancelled
// run leaves whatever was at `session` untouched. Throws InputError for bad input.
TrackJobSummary RunTrackJob(const TrackJobOptions& options, JobContext& context);

// The resolved frame range of a take of `frame_count` frames: -1 fields take their defaults,
// then from <= neutral <= to < frame_count is checked (InputError naming the option).
struct FrameRange {
  int from_frame = 0, to_frame = 0, neutral_frame = 0;
};
FrameRange ResolveFrameRange(int from_frame, int to_frame, int neutral_frame, int frame_count,
                             const std::string& frames_description);

struct RetrackJobOptions {
  int frame = 0;          // the corrected frame to restart from, frame index
  int direction = +1;     // +1 forward, -1 backward
  int limit_frame = -1;   // last frame to re-track, frame index; -1: the session's range end
  std::vector<std::string> markers;  // only these markers (every view); empty: all
  bool Check(std::string* why) const;
};

struct RetrackJobSummary : JobResult {
  TrackRunSummary run;
  Edit edit;  // the prepared edit: apply it with session.model().Apply(edit) on its owner
};

// Stages: "open", "re-track". Reads only `snapshot` (a copy of the model's tracks(), cheap
// and safe on a worker thread) and the session's files; changes nothing. Cancelled: the edit
// holds the frames finished so far. `input` overrides the session's recorded frames.
RetrackJobSummary RunRetrackJob(const SessionData& session, const Tracks2D& snapshot,
                                const RetrackJobOptions& options, JobContext& context,
                                const std::filesystem::path& input = {});

}  // namespace mirrorcap
