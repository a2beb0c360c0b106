#pragma once
// Reads what reconstruction needs from a session folder:
//   - a tracking session (session.json present): through LoadSession (tracking/session.h):
//     its rig (required), current tracks (base + edit history), labels and input;
//   - otherwise a bare folder (sessions written by other tools):
//   <session>/rig.json       calibrated rig (calib/rig.h), required
//   <session>/tracks2d.csv   2D tracks (docs/tracking.md), required
//   frames: `input` if given, else <session>/frames/ (image folder) or the first of
//           <session>/input.{mkv,avi,mp4} that exists; they give the frame size (checked
//           against the rig), the frame count and the frame rate
// Marker order: the labels of tracks2d.csv, sorted. Thread-safety: reentrant.

#include <filesystem>

#include "mirrorcap/trajectories/reconstruct.h"

namespace mirrorcap {

// Throws InputError naming the missing or bad file (no rig.json: "calibrate first").
ReconstructInput LoadReconstructSession(const std::filesystem::path& session_dir,
                                        const std::filesystem::path& input = {});

}  // namespace mirrorcap
