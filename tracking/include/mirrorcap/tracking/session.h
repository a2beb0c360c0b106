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
//   journal.jsonl       edits made since history.json was last written, one JSON line each,
//                       fsynced before the edit is acknowledged (SessionSaveMode::kJournal)
//   previous/           the session this folder held before the last automatic pass replaced
//                       it (its files, so its history stays recoverable)
//
// Every file is written atomically (common/atomic_file.h). The base plus history.json plus
// the journal are the authority: reopening replays them (checking every edit's `before` rows
// against the tracks it applies to), so a process killed at any point loses at most the edit
// being saved, and a stale tracks2d.csv is rewritten.
// Thread-safety: LoadSession and WriteNewSession are reentrant; a Session is thread-bound (its
// model's owner); in kJournal mode it runs one background writer thread of its own.

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "mirrorcap/calib/rig.h"
#include "mirrorcap/capture/image_numbering.h"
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
  // An image folder's numbering when it was tracked (session.json "input_numbering"): frame
  // indices in the tracks count from its first file. Unset for a video, and in sessions
  // written before it was recorded (those load as before, unchecked).
  std::optional<ImageFolderNumbering> input_numbering;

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
  int journal_seq = 0;              // last journal.jsonl line folded in (0: none)

  std::filesystem::path InputPath() const;  // config.input, relative paths against dir
};

// Reads a session folder. Throws InputError naming the missing or bad file and field, and
// (CheckSessionNumbering) when session.json's input is an image folder that no longer starts
// at the file number it was tracked from.
SessionData LoadSession(const std::filesystem::path& dir);

// Throws InputError naming the folder and both numbers when `now` (the folder's numbering
// today) does not start at the number the session recorded: every frame index would shift.
// Nothing to check for a session without a recorded numbering.
void CheckSessionNumbering(const SessionData& session, const std::filesystem::path& folder,
                           const ImageFolderNumbering& now);

// Opens the session's frames: `input` if given, else session.json's input; an image folder
// is checked with CheckSessionNumbering. Throws InputError naming the file or folder.
std::unique_ptr<FrameSource> OpenSessionFrames(const SessionData& session,
                                               const std::filesystem::path& input = {});

// The names of the files a session folder holds (session.json, layout.json, ...), for
// checks that no output overwrites one of them.
const std::vector<std::string>& SessionFileNames();

// Writes a complete session (config, layout, rig or null, tracks, labels, an empty history)
// at `dir`. It is built in a folder beside `dir` and swapped in only once complete: if this
// throws, nothing at `dir` has changed. A session already at `dir` moves to dir/previous/
// (replacing an older previous/); a folder at `dir` that is neither empty nor a session is
// refused.
void WriteNewSession(const std::filesystem::path& dir, const SessionConfig& config,
                     const ViewLayout& layout, const Rig* rig, const Tracks2D& tracks,
                     const std::vector<std::string>& labels);

enum class SessionSaveMode {
  kRewrite,  // every change rewrites history.json, tracks2d.csv and session.json before it
             // returns (simple; the cost grows with the take)
  kJournal,  // every change is appended to journal.jsonl and fsynced before it returns (cost
             // independent of the take); the other files follow on a background thread, and
             // Flush() (also run by the destructor) writes them all and empties the journal
};

class Session {
 public:
  // Creates a session folder (WriteNewSession with empty tracks) and opens it.
  static std::unique_ptr<Session> Create(const std::filesystem::path& dir,
                                         const SessionConfig& config, const ViewLayout& layout,
                                         const Rig* rig,
                                         SessionSaveMode mode = SessionSaveMode::kRewrite);
  // Opens an existing session (LoadSession), with its undo history.
  static std::unique_ptr<Session> Open(const std::filesystem::path& dir,
                                       SessionSaveMode mode = SessionSaveMode::kRewrite);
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
  // Writes every file again (and empties the journal).
  void SaveAll();
  // kJournal: waits for the background writer, writes every derived file from the current
  // state and empties the journal. kRewrite: nothing to do. Throws InputError on a write
  // failure (the journal still holds every edit then).
  void Flush();
  SessionSaveMode save_mode() const { return mode_; }
  // Lines in journal.jsonl not yet folded into history.json.
  int journal_entries() const { return journal_entries_; }

 private:
  class BackgroundWriter;
  Session() = default;
  void OnChange(const TracksChange& change);
  void SaveHistory(int journal_seq);
  void SaveCurrent();
  void AppendJournal(const std::string& line);
  void ResetJournal();

  SessionData data_;
  CorrectionModel model_;
  std::string base_digest_;
  int listener_ = 0;
  SessionSaveMode mode_ = SessionSaveMode::kRewrite;
  int journal_fd_ = -1;
  int journal_seq_ = 0;      // seq of the last journal line written
  int journal_entries_ = 0;  // lines since the journal was last emptied
  std::unique_ptr<BackgroundWriter> writer_;
};

}  // namespace mirrorcap
