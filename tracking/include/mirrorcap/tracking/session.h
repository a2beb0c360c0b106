#pragma once
// The session folder: everything a take's tracking work needs to be reopened exactly.
//
//   session.json        input, layout and rig file names, neutral frame, frame range,
//                       settings (marker colour, tracker options), marker labels
//   layout.json         the view layout (capture/view_layout.h), a copy
//   rig.json            the calibrated rig (calib/rig.h), a copy; absent without calibration
//   tracks2d.csv        the current 2D tracks (the contract, tracks.h / docs/tracking.md)
//   tracks2d.base.csv   the tracks as the last automatic pass left them
//   history.json        the edit history: undo and redo stacks (corrections.h) on top of
//                       the base, with a digest of the base they belong to
//
// Every file is written atomically (common/atomic_file.h). A Session autosaves after every
// edit, undo and redo: history.json first, then tracks2d.csv and session.json. The history is
// the authority: reopening replays its undo stack onto the base, so a process killed between
// two writes loses at most the edit being saved, and a stale tracks2d.csv is rewritten.
// Thread-safety: LoadSession is reentrant; a Session is thread-bound (its model's owner).

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "mirrorcap/calib/rig.h"
#include "mirrorcap/capture/view_layout.h"
#include "mirrorcap/tracking/corrections.h"
#include "mirrorcap/tracking/tracker.h"
#include "mirrorcap/tracking/tracks.h"

namespace mirrorcap {

struct SessionConfig {
  std::string input;                 // frames: image folder or video file (absolute path)
  int neutral_frame = 0;             // the neutral (rest) frame tracking starts from, frame
  int from_frame = 0;                // first tracked frame, frame index
  int to_frame = -1;                 // last tracked frame, frame index; -1: the input's last
  std::string marker_color = "green";  // a colour name or "hsv:H1-H2,S1-S2,V1-V2"
  TrackerOptions tracker;            // detector and tracker settings (the colour is set from
                                     // marker_color when the session is loaded)

  bool Check(std::string* why) const;
};

// session.json's "settings" object (every TrackerOptions field, docs/tracking.md).
nlohmann::json TrackerOptionsToJson(const TrackerOptions& options);
// Missing fields keep their defaults; InputError names `context` and the bad field.
TrackerOptions TrackerOptionsFromJson(const nlohmann::json& j, const std::string& context);

// A session's content, read-only: what reconstruction and the detail jobs use.
struct SessionData {
  std::filesystem::path dir;
  SessionConfig config;
  ViewLayout layout;
  std::optional<Rig> rig;
  Tracks2D tracks;                  // the current state (base + undo stack)
  std::vector<std::string> labels;  // markers in display order
  std::vector<Edit> undo, redo;     // the edit history
  bool recovered = false;           // tracks2d.csv was stale (a crash between writes)

  std::filesystem::path InputPath() const;  // config.input, relative paths against dir
};

// Reads a session folder. Throws InputError naming the missing or bad file and field.
SessionData LoadSession(const std::filesystem::path& dir);

class Session {
 public:
  // Creates a session folder (made if missing; an existing session there is replaced) with
  // the config, a copy of the layout and of the rig (may be null), and empty tracks.
  static std::unique_ptr<Session> Create(const std::filesystem::path& dir,
                                         const SessionConfig& config, const ViewLayout& layout,
                                         const Rig* rig);
  // Opens an existing session (LoadSession), with its undo history.
  static std::unique_ptr<Session> Open(const std::filesystem::path& dir);
  ~Session();
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;

  const std::filesystem::path& dir() const { return data_.dir; }
  const SessionConfig& config() const { return data_.config; }
  const ViewLayout& layout() const { return data_.layout; }
  const Rig* rig() const { return data_.rig ? &*data_.rig : nullptr; }
  // The edit model; every change made through it is saved before the call returns.
  CorrectionModel& model() { return model_; }
  const CorrectionModel& model() const { return model_; }

  // Stores the result of an automatic pass as the new base: clears the history, saves.
  void SetAutomaticResult(const Tracks2D& tracks, const std::vector<std::string>& labels);
  // Replaces the config (new range, colour or settings) and saves session.json.
  void SetConfig(const SessionConfig& config);
  // Writes every file again.
  void SaveAll();

 private:
  Session() = default;
  void SaveHistory();
  void SaveCurrent();

  SessionData data_;
  CorrectionModel model_;
  std::string base_digest_;
  int listener_ = 0;
};

}  // namespace mirrorcap
