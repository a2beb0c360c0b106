#pragma once
// Reads what the detail jobs need from a session folder:
//   - a tracking session (session.json present): read with the tracking module's LoadSession
//     (tracking/session.h): its layout, current tracks (base + edit history), neutral frame,
//     and frames from session.json's input (or `input` if given);
//   - otherwise a bare folder (sessions written by other tools):
//       <session>/tracks2d.csv   2D tracks (docs/tracking.md), required
//       <session>/layout.json    view layout (optional: whole image = front view)
//       frames: `input` if given, else <session>/frames/ (image folder) or the first of
//               <session>/input.{mkv,avi,mp4} that exists
// The front view is the layout's first non-mirror view. Markers per frame are the front-view
// observations with status tracked or manual (and interpolated when asked).
// Thread-safety: reentrant; the returned source is thread-bound.

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "mirrorcap/capture/frame_source.h"
#include "mirrorcap/capture/view_layout.h"
#include "mirrorcap/details/details_job.h"
#include "mirrorcap/tracking/tracks.h"

namespace mirrorcap {

struct DetailsSession {
  std::unique_ptr<FrameSource> source;
  ViewLayout layout;
  std::string front_view;
  int neutral_frame = 0;       // session.json's neutral frame (0 for a bare folder)
  int from_frame = 0;          // session.json's tracked range (0..-1 for a bare folder)
  int to_frame = -1;
  bool from_session_json = false;
  DetailsInput input;  // input.source points into `source`
};

// Front-view markers per frame (index = frame, `frame_count` entries).
std::vector<MarkerSet> FrontMarkersFromTracks(const Tracks2D& tracks, const std::string& view,
                                              int frame_count, bool use_interpolated);

// Throws InputError naming the missing or bad file.
DetailsSession LoadDetailsSession(const std::filesystem::path& session_dir,
                                  const std::filesystem::path& input = {},
                                  bool use_interpolated = false);

}  // namespace mirrorcap
