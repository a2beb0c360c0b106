#include "mirrorcap/tracking/session.h"

#include <fcntl.h>
#include <stdio.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <cstdio>
#include <ctime>
#include <deque>
#include <fstream>
#include <mutex>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "mirrorcap/calib/rig_layout_check.h"
#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/tracking/marker_color.h"

namespace mirrorcap {

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

constexpr const char* kFormat = "mirrorcap-session";
constexpr int kVersion = 1;
constexpr const char* kSessionFile = "session.json";
constexpr const char* kLayoutFile = "layout.json";
constexpr const char* kRigFile = "rig.json";
constexpr const char* kTracksFile = "tracks2d.csv";
constexpr const char* kBaseFile = "tracks2d.base.csv";
constexpr const char* kHistoryFile = "history.json";
constexpr const char* kJournalFile = "journal.jsonl";
constexpr const char* kPreviousDir = "previous";
// Past this size the journal is dropped as soon as the background writer has folded every
// line of it into history.json (cheap, on the owner thread); past the second, if the writer
// cannot keep up, Flush() folds it synchronously.
constexpr off_t kJournalRotateBytes = 8 << 20;
constexpr off_t kJournalFlushBytes = 256 << 20;

// FNV-1a 64: ties history.json to the base it was recorded on (not a security hash).
std::string Digest(const std::string& text) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : text) {
    h ^= c;
    h *= 1099511628211ull;
  }
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

std::string ReadText(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path.string() + ": cannot open (missing or unreadable)");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

template <typename T>
void GetField(const json& j, const char* name, T* out, const std::string& ctx) {
  if (!j.contains(name)) return;
  const json& v = j[name];
  if constexpr (std::is_same_v<T, bool>) {
    if (!v.is_boolean()) throw InputError(ctx + ": field '" + name + "' must be true or false");
  } else if constexpr (std::is_integral_v<T>) {
    if (!v.is_number_integer()) throw InputError(ctx + ": field '" + name + "' must be an integer");
  } else if constexpr (std::is_floating_point_v<T>) {
    if (!v.is_number()) throw InputError(ctx + ": field '" + name + "' must be a number");
  } else {
    if (!v.is_string()) throw InputError(ctx + ": field '" + name + "' must be a string");
  }
  *out = v.get<T>();
}

json ConfigToJson(const SessionConfig& c, bool has_rig, const std::vector<std::string>& labels) {
  json j{{"format", kFormat},
              {"version", kVersion},
              {"input", c.input},
              {"layout", kLayoutFile},
              {"rig", has_rig ? json(kRigFile) : json(nullptr)},
              {"neutral_frame", c.neutral_frame},
              {"from_frame", c.from_frame},
              {"to_frame", c.to_frame},
              {"marker_color", c.marker_color},
              {"settings", TrackerOptionsToJson(c.tracker)},
              {"labels", labels}};
  // Only for an image folder: older readers ignore the field, older sessions lack it.
  if (c.input_numbering)
    j["input_numbering"] = {{"first_number", c.input_numbering->first_number},
                            {"file_count", c.input_numbering->file_count}};
  return j;
}

// session.json's "input_numbering" (absent or null: not recorded).
std::optional<ImageFolderNumbering> NumberingFromJson(const json& j, const std::string& ctx) {
  if (!j.contains("input_numbering") || j["input_numbering"].is_null()) return std::nullopt;
  const json& n = j["input_numbering"];
  const std::string f = ctx + ": field 'input_numbering";
  Require(n.is_object(), f + "'", "must be an object {first_number, file_count} or null");
  // Bounds as the folder scanner's: at most 15 significant digits, an int's worth of files.
  Require(n.contains("first_number") && n["first_number"].is_number_integer() &&
              n["first_number"].get<int64_t>() >= 0 && n["first_number"].get<int64_t>() < 1000000000000000,
          f + ".first_number'", "must be an integer in 0..999999999999999");
  Require(n.contains("file_count") && n["file_count"].is_number_integer() &&
              n["file_count"].get<int64_t>() >= 1 && n["file_count"].get<int64_t>() <= INT32_MAX,
          f + ".file_count'", "must be a positive integer");
  ImageFolderNumbering out;
  out.first_number = n["first_number"].get<int64_t>();
  out.file_count = static_cast<int>(n["file_count"].get<int64_t>());
  return out;
}


// Replays journal.jsonl onto the state history.json left: the lines after `after_seq`, each
// checked against the tracks it applies to. A last line cut short (the process was killed
// while appending it, so the edit was never acknowledged) is ignored; anything else that does
// not read is an error naming the line.
// Returns the last seq replayed (after_seq if none).
int ReplayJournal(const fs::path& path, const std::string& base_digest, int after_seq,
                  Tracks2D* tracks, std::vector<std::string>* labels, std::vector<Edit>* undo,
                  std::vector<Edit>* redo) {
  int last_seq = after_seq;
  const std::string text = ReadText(path);
  const std::string ctx = path.string();
  size_t pos = 0;
  int line_no = 0;
  while (pos < text.size()) {
    const size_t end = text.find('\n', pos);
    ++line_no;
    const std::string lctx = ctx + ": line " + std::to_string(line_no);
    if (end == std::string::npos) return last_seq;  // cut short: never acknowledged
    const std::string line = text.substr(pos, end - pos);
    pos = end + 1;
    json j;
    try {
      j = json::parse(line);
    } catch (const json::exception&) {
      throw InputError(lctx + ": not a JSON line");
    }
    Require(j.is_object(), lctx, "must be a JSON object");
    if (line_no == 1) {
      // The header: the base this journal extends. Another base: the journal is stale.
      Require(j.contains("journal") && j.contains("base_digest") && j["base_digest"].is_string(),
              lctx, "the journal header is missing");
      if (j["base_digest"].get<std::string>() != base_digest) return last_seq;
      continue;
    }
    Require(j.contains("seq") && j["seq"].is_number_integer(), lctx, "field 'seq' missing");
    const int64_t seq = j["seq"].get<int64_t>();
    if (seq <= after_seq) continue;  // already in history.json
    Require(seq > last_seq && seq < (int64_t{1} << 30), lctx, "field 'seq' out of order");
    last_seq = static_cast<int>(seq);
    Require(j.contains("op") && j["op"].is_string(), lctx, "field 'op' missing");
    const std::string op = j["op"].get<std::string>();
    std::string why;
    if (op == "apply") {
      Require(j.contains("edit"), lctx, "field 'edit' missing");
      Edit e = EditFromJson(j["edit"], lctx + ": edit");
      Require(EditMatches(e, true, *tracks, &why), lctx, why);
      ApplyEditRows(e, true, tracks, labels);
      undo->push_back(std::move(e));
      redo->clear();
    } else if (op == "undo") {
      Require(!undo->empty(), lctx, "undo with nothing to undo");
      Require(EditMatches(undo->back(), false, *tracks, &why), lctx, why);
      ApplyEditRows(undo->back(), false, tracks, labels);
      redo->push_back(std::move(undo->back()));
      undo->pop_back();
    } else if (op == "redo") {
      Require(!redo->empty(), lctx, "redo with nothing to redo");
      Require(EditMatches(redo->back(), true, *tracks, &why), lctx, why);
      ApplyEditRows(redo->back(), true, tracks, labels);
      undo->push_back(std::move(redo->back()));
      redo->pop_back();
    } else {
      throw InputError(lctx + ": unknown op '" + op.substr(0, 40) + "'");
    }
  }
  return last_seq;
}

}  // namespace

bool SessionConfig::Check(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (input.empty()) return fail("input: empty (an image folder or a video file)");
  if (neutral_frame < 0) return fail("neutral_frame: negative");
  if (from_frame < 0) return fail("from_frame: negative");
  if (to_frame >= 0 && to_frame < from_frame) return fail("to_frame: before from_frame");
  if (neutral_frame < from_frame || (to_frame >= 0 && neutral_frame > to_frame))
    return fail("neutral_frame: outside from_frame..to_frame");
  try {
    ParseMarkerColor(marker_color, "marker_color");
  } catch (const InputError& e) {
    return fail(e.what());
  }
  std::string w;
  if (!tracker.Check(&w)) return fail("settings: " + w);
  return true;
}

const std::vector<std::string>& SessionFileNames() {
  static const std::vector<std::string> names = {kSessionFile, kLayoutFile, kRigFile,
                                                 kTracksFile,  kBaseFile,   kHistoryFile,
                                                 kJournalFile};
  return names;
}

fs::path SessionData::InputPath() const {
  const fs::path p(config.input);
  return p.is_absolute() ? p : dir / p;
}

void CheckSessionNumbering(const SessionData& session, const fs::path& folder,
                           const ImageFolderNumbering& now) {
  const std::optional<ImageFolderNumbering>& then = session.config.input_numbering;
  if (!then || then->first_number == now.first_number) return;
  throw InputError(
      folder.string() + ": the frames now start at file number " + std::to_string(now.first_number) +
      " (" + now.first_file + ", " + std::to_string(now.file_count) + " files) but the session was tracked from file number " +
      std::to_string(then->first_number) + " (" + std::to_string(then->file_count) + " files, " +
      (session.dir / kSessionFile).string() +
      "): every frame index would shift; restore the missing files or track the take again");
}

std::unique_ptr<FrameSource> OpenSessionFrames(const SessionData& session, const fs::path& input) {
  const fs::path frames = input.empty() ? session.InputPath() : input;
  Require(fs::exists(frames), frames.string(),
          input.empty() ? "frames not found (session.json's input; or pass --input)" : "frames not found");
  std::unique_ptr<FrameSource> source = OpenReplay(frames);
  if (const auto now = ImageFolderNumberingOf(*source)) CheckSessionNumbering(session, frames, *now);
  return source;
}

SessionData LoadSession(const fs::path& dir) {
  Require(fs::is_directory(dir), dir.string(), "session folder not found");
  SessionData s;
  s.dir = dir;
  const fs::path sp = dir / kSessionFile;
  Require(fs::exists(sp), sp.string(), "missing (not a tracking session; run mirrorcap track)");
  const json j = ReadJsonFile(sp);
  const std::string ctx = sp.string();
  Require(j.is_object(), ctx, "must be a JSON object");
  Require(j.value("format", std::string()) == kFormat, ctx,
          std::string("field 'format' must be '") + kFormat + "'");
  Require(j.contains("version") && j["version"].is_number_integer() &&
              j["version"].get<int>() == kVersion,
          ctx, "field 'version' must be " + std::to_string(kVersion));
  Require(j.contains("input") && j["input"].is_string(), ctx,
          "field 'input' missing or not a string");
  SessionConfig& c = s.config;
  c.input = j["input"].get<std::string>();
  GetField(j, "neutral_frame", &c.neutral_frame, ctx);
  GetField(j, "from_frame", &c.from_frame, ctx);
  GetField(j, "to_frame", &c.to_frame, ctx);
  GetField(j, "marker_color", &c.marker_color, ctx);
  if (j.contains("settings")) c.tracker = TrackerOptionsFromJson(j["settings"], ctx + ": settings");
  c.tracker.detector.color = ParseMarkerColor(c.marker_color, ctx + ": marker_color");
  c.input_numbering = NumberingFromJson(j, ctx);
  std::string why;
  Require(c.Check(&why), ctx, why);
  // A frame folder that lost its first file would shift every frame index: refused here, so
  // every reader of the session (the GUI and correct included) sees it. A folder that cannot
  // be listed at all is left to whoever opens the frames (it may be replaced through --input).
  if (c.input_numbering && fs::is_directory(s.InputPath())) {
    std::optional<ImageFolderNumbering> now;
    try {
      now = ScanImageFolderNumbering(s.InputPath());
    } catch (const InputError&) {
    }
    if (now) CheckSessionNumbering(s, s.InputPath(), *now);
  }

  std::string layout_name = kLayoutFile;
  GetField(j, "layout", &layout_name, ctx);
  s.layout = LoadLayout(dir / layout_name);
  if (j.contains("rig") && !j["rig"].is_null()) {
    Require(j["rig"].is_string(), ctx, "field 'rig' must be a file name or null");
    s.rig = LoadRig(dir / j["rig"].get<std::string>());
    CheckRigMatchesLayout(*s.rig, s.layout, (dir / j["rig"].get<std::string>()).string());
  }

  // Base + history, checked against each other; tracks2d.csv is derived from them.
  std::vector<std::string> base_labels;
  if (j.contains("labels")) {
    Require(j["labels"].is_array(), ctx, "field 'labels' must be an array");
    for (const json& l : j["labels"]) {
      Require(l.is_string(), ctx, "field 'labels' must hold strings");
      base_labels.push_back(l.get<std::string>());
    }
  }
  const fs::path bp = dir / kBaseFile, hp = dir / kHistoryFile, tp = dir / kTracksFile;
  if (!fs::exists(bp)) {
    // A session written by hand or by another tool: tracks2d.csv alone, no history.
    if (fs::exists(tp)) s.tracks = LoadTracks2D(tp);
    s.labels = base_labels;
  } else {
    const std::string base_text = ReadText(bp);
    const std::string base_digest = Digest(base_text);
    Tracks2D tracks = Tracks2DFromCsv(base_text, bp.string());
    std::vector<std::string> labels = base_labels;
    int journal_seq = 0;
    bool history_current = false;
    if (fs::exists(hp)) {
      const json h = ReadJsonFile(hp);
      const std::string hctx = hp.string();
      Require(h.is_object() && h.contains("base_digest") && h["base_digest"].is_string(), hctx,
              "field 'base_digest' missing");
      // A digest for another base: the process stopped between writing a new base and its
      // (empty) history; the base is the newer state.
      if (h["base_digest"].get<std::string>() == base_digest) {
        history_current = true;
        Require(h.contains("base_labels") && h["base_labels"].is_array(), hctx,
                "field 'base_labels' missing");
        labels.clear();
        for (const json& l : h["base_labels"]) {
          Require(l.is_string(), hctx, "field 'base_labels' must hold strings");
          labels.push_back(l.get<std::string>());
        }
        if (h.contains("journal_seq")) {
          Require(h["journal_seq"].is_number_integer() && h["journal_seq"].get<int64_t>() >= 0,
                  hctx, "field 'journal_seq' must be a non-negative integer");
          journal_seq = h["journal_seq"].get<int>();
        }
        for (const char* stack : {"undo", "redo"}) {
          Require(h.contains(stack) && h[stack].is_array(), hctx,
                  std::string("field '") + stack + "' missing or not an array");
          auto& out = std::string(stack) == "undo" ? s.undo : s.redo;
          int n = 0;
          for (const json& e : h[stack])
            out.push_back(EditFromJson(e, hctx + ": " + stack + "[" + std::to_string(n++) + "]"));
        }
        // Each undo edit must start from the rows the edits before it left, or the history
        // belongs to other tracks: refuse it rather than apply it blindly.
        for (size_t i = 0; i < s.undo.size(); ++i) {
          std::string why;
          Require(EditMatches(s.undo[i], true, tracks, &why),
                  hctx + ": undo[" + std::to_string(i) + "]", why);
          ApplyEditRows(s.undo[i], true, &tracks, &labels);
        }
      } else {
        labels.clear();  // the new base's markers (CorrectionModel adds them in order)
      }
    }
    const fs::path jp = dir / kJournalFile;
    if (history_current && fs::exists(jp))
      journal_seq = ReplayJournal(jp, base_digest, journal_seq, &tracks, &labels, &s.undo, &s.redo);
    s.journal_seq = journal_seq;
    s.tracks = std::move(tracks);
    s.labels = std::move(labels);
    s.recovered = !fs::exists(tp) || ReadText(tp) != Tracks2DToCsv(s.tracks);
  }
  for (const Observation& o : s.tracks.All())
    Require(s.layout.ViewIndex(o.view) >= 0, (dir / kTracksFile).string(),
            "view '" + o.view + "' (frame " + std::to_string(o.frame) + ") is not in the layout");
  return s;
}

namespace {

// Renames `from` to `to` where `to` is an existing folder, atomically exchanging the two
// (Linux renameat2 RENAME_EXCHANGE); false if the file system cannot.
bool ExchangeFolders(const fs::path& a, const fs::path& b) {
#ifdef RENAME_EXCHANGE
  return ::renameat2(AT_FDCWD, a.c_str(), AT_FDCWD, b.c_str(), RENAME_EXCHANGE) == 0;
#else
  (void)a;
  (void)b;
  return false;
#endif
}

std::string TimeStamp() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y%m%dT%H%M%SZ", &tm);
  return buf;
}

json HistoryJson(const std::string& base_digest, const std::vector<std::string>& base_labels,
                 const std::vector<Edit>& undo, const std::vector<Edit>& redo, int journal_seq) {
  json u = json::array(), r = json::array();
  for (const Edit& e : undo) u.push_back(EditToJson(e));
  for (const Edit& e : redo) r.push_back(EditToJson(e));
  return json{{"version", kVersion},   {"base_digest", base_digest},
              {"base_labels", base_labels}, {"journal_seq", journal_seq},
              {"undo", u},             {"redo", r}};
}

// The base's labels: `labels` with the undo stack rolled back.
std::vector<std::string> BaseLabels(std::vector<std::string> labels,
                                    const std::vector<Edit>& undo) {
  for (auto it = undo.rbegin(); it != undo.rend(); ++it)
    if (it->labels_after) labels = *it->labels_before;
  return labels;
}

}  // namespace

void WriteNewSession(const fs::path& dir, const SessionConfig& config, const ViewLayout& layout,
                     const Rig* rig, const Tracks2D& tracks,
                     const std::vector<std::string>& labels) {
  std::string why;
  Require(config.Check(&why), "session " + dir.string(), why);
  Require(ValidateLayout(layout, &why), "session " + dir.string() + ": layout", why);
  const fs::path target = fs::absolute(dir).lexically_normal();
  const bool exists = fs::exists(target);
  bool was_session = false;
  if (exists) {
    Require(fs::is_directory(target), target.string(), "exists and is not a folder");
    was_session = fs::exists(target / kSessionFile);
    Require(was_session || fs::is_empty(target), target.string(),
            "is neither empty nor a session folder; choose a new folder for the session");
  }
  const fs::path parent = target.parent_path();
  std::error_code ec;
  fs::create_directories(parent, ec);
  Require(fs::is_directory(parent), parent.string(), "cannot create the folder");
  const fs::path build =
      parent / ("." + target.filename().string() + ".new-" + std::to_string(::getpid()));
  fs::remove_all(build, ec);
  Require(fs::create_directory(build, ec), build.string(),
          "cannot create the session folder: " + ec.message());
  try {
    SessionConfig c = config;
    c.tracker.detector.color = ParseMarkerColor(config.marker_color, "marker_color");
    SaveLayout(build / kLayoutFile, layout);
    if (rig) WriteJsonAtomic(build / kRigFile, RigToJson(*rig));
    CorrectionModel model(tracks, labels);  // quantized to the csv's resolution, labels merged
    const std::string text = Tracks2DToCsv(model.tracks());
    WriteFileAtomic(build / kBaseFile, text);
    WriteJsonAtomic(build / kHistoryFile,
                    HistoryJson(Digest(text), model.labels(), {}, {}, 0));
    WriteFileAtomic(build / kTracksFile, text);
    WriteJsonAtomic(build / kSessionFile, ConfigToJson(c, rig != nullptr, model.labels()));
  } catch (...) {
    fs::remove_all(build, ec);
    throw;
  }
  if (!exists) {
    if (::rename(build.c_str(), target.c_str()) != 0) {
      fs::remove_all(build, ec);
      throw InputError(target.string() + ": cannot create the session folder");
    }
    return;
  }
  // Swap the finished folder in; the old one ends up at `build`.
  if (!ExchangeFolders(build, target)) {
    const fs::path aside = parent / ("." + target.filename().string() + ".old-" +
                                     std::to_string(::getpid()));
    fs::remove_all(aside, ec);
    if (::rename(target.c_str(), aside.c_str()) != 0 ||
        ::rename(build.c_str(), target.c_str()) != 0) {
      fs::remove_all(build, ec);
      throw InputError(target.string() + ": cannot replace the session folder");
    }
    fs::rename(aside, build, ec);
  }
  // `build` now holds the old folder: keep a session under previous/ (its own previous/
  // dropped), remove an empty one.
  if (was_session) {
    fs::remove_all(build / kPreviousDir, ec);
    fs::remove_all(target / kPreviousDir, ec);
    fs::rename(build, target / kPreviousDir, ec);
    if (ec) {
      // Keep it beside, named by time, rather than lose it.
      fs::rename(build, parent / (target.filename().string() + ".replaced-" + TimeStamp()), ec);
    }
  } else {
    fs::remove_all(build, ec);
  }
}

// Keeps the derived files (tracks2d.csv, session.json, history.json) in step with a kJournal
// session without holding its owner thread: the owner hands over every history operation
// and, when the writer is not busy writing, a copy-on-write snapshot of the tracks (one
// pointer per frame); the writer keeps its own copy of the undo and redo stacks and writes
// once the edits have settled (kQuiet without a change, or kMaxDelay after the first).
class Session::BackgroundWriter {
 public:
  struct Op {
    enum class Kind { kApply, kUndo, kRedo } kind;
    Edit edit;  // kApply only
  };
  BackgroundWriter(fs::path dir, json config_base, std::string base_digest,
                   std::vector<Edit> undo, std::vector<Edit> redo)
      : dir_(std::move(dir)), config_base_(std::move(config_base)),
        base_digest_(std::move(base_digest)), undo_(std::move(undo)), redo_(std::move(redo)) {
    thread_ = std::thread([this] { Loop(); });
  }
  ~BackgroundWriter() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      stop_ = true;
    }
    cv_.notify_all();
    thread_.join();
  }
  // Owner thread: whether a snapshot would be used now (the writer is not writing); while it
  // writes, the owner saves itself the copy and hands over the operations alone.
  bool WantsSnapshot() const { return !writing_.load(); }
  // Owner thread: one change (journal line `seq`), with the state after it if `tracks`.
  void Push(Op op, int seq, const Tracks2D* tracks, const std::vector<std::string>* labels) {
    Tracks2D copy;
    if (tracks) copy = *tracks;  // outside the lock: the writer may be reading tracks_
    {
      std::lock_guard<std::mutex> lock(mu_);
      ops_.emplace_back(seq, std::move(op));
      if (tracks) {
        std::swap(tracks_, copy);
        labels_ = *labels;
        snapshot_seq_ = seq;
        if (!dirty_) first_push_ = std::chrono::steady_clock::now();
        dirty_ = true;
      }
      last_push_ = std::chrono::steady_clock::now();
    }
    cv_.notify_all();
  }  // the replaced snapshot is freed here, outside the lock
  // The journal seq the files on disk (history.json) include; -1 before the first write.
  int written_seq() const { return written_seq_.load(); }
  // Owner thread: writes a pending snapshot now and waits until nothing is being written;
  // returns the last write error, if any.
  std::string Drain() {
    std::unique_lock<std::mutex> lock(mu_);
    drain_ = true;
    cv_.notify_all();
    idle_cv_.wait(lock, [&] { return !dirty_ && !writing_; });
    drain_ = false;
    std::string e = error_;
    error_.clear();
    return e;
  }

 private:
  static constexpr std::chrono::milliseconds kQuiet{1000}, kMaxDelay{10000};

  void Loop() {
    std::unique_lock<std::mutex> lock(mu_);
    while (true) {
      cv_.wait(lock, [&] { return stop_ || dirty_; });
      if (!dirty_ && stop_) return;
      // Let a burst of edits settle before writing a whole take.
      while (!drain_ && !stop_) {
        const auto due = std::min(last_push_ + kQuiet, first_push_ + kMaxDelay);
        if (std::chrono::steady_clock::now() >= due) break;
        cv_.wait_until(lock, due);
      }
      const int seq = snapshot_seq_;
      std::vector<Op> ops;
      while (!ops_.empty() && ops_.front().first <= seq) {
        ops.push_back(std::move(ops_.front().second));
        ops_.pop_front();
      }
      Tracks2D tracks;
      std::swap(tracks, tracks_);
      std::vector<std::string> labels = labels_;
      dirty_ = false;
      writing_ = true;
      lock.unlock();
      std::string error;
      try {
        for (Op& op : ops) Fold(std::move(op));
        WriteFileAtomic(dir_ / kTracksFile, Tracks2DToCsv(tracks));
        json cfg = config_base_;
        cfg["labels"] = labels;
        WriteJsonAtomic(dir_ / kSessionFile, cfg);
        WriteJsonAtomic(dir_ / kHistoryFile,
                        HistoryJson(base_digest_, BaseLabels(labels, undo_), undo_, redo_, seq));
      } catch (const std::exception& e) {
        error = e.what();  // the journal still has every edit
      }
      tracks = Tracks2D();
      lock.lock();
      writing_ = false;
      if (!error.empty()) error_ = error;
      else written_seq_.store(seq);
      idle_cv_.notify_all();
    }
  }
  void Fold(Op op) {
    switch (op.kind) {
      case Op::Kind::kApply:
        undo_.push_back(std::move(op.edit));
        redo_.clear();
        break;
      case Op::Kind::kUndo:
        if (!undo_.empty()) {
          redo_.push_back(std::move(undo_.back()));
          undo_.pop_back();
        }
        break;
      case Op::Kind::kRedo:
        if (!redo_.empty()) {
          undo_.push_back(std::move(redo_.back()));
          redo_.pop_back();
        }
        break;
    }
  }

  const fs::path dir_;
  const json config_base_;
  const std::string base_digest_;
  std::vector<Edit> undo_, redo_;  // the writer's own copy, folded from the ops
  std::mutex mu_;
  std::condition_variable cv_, idle_cv_;
  std::deque<std::pair<int, Op>> ops_;  // (journal seq, op), oldest first
  Tracks2D tracks_;                     // the newest snapshot, after op `snapshot_seq_`
  std::vector<std::string> labels_;
  int snapshot_seq_ = 0;
  std::chrono::steady_clock::time_point first_push_, last_push_;
  bool dirty_ = false, stop_ = false, drain_ = false;
  std::atomic<bool> writing_{false};
  std::atomic<int> written_seq_{-1};
  std::string error_;
  std::thread thread_;
};

Session::~Session() {
  model_.Unsubscribe(listener_);
  if (mode_ == SessionSaveMode::kJournal) {
    try {
      Flush();
    } catch (const std::exception&) {
      // The journal holds every acknowledged edit; the next Open folds it in.
    }
  }
  writer_.reset();
  if (journal_fd_ >= 0) ::close(journal_fd_);
}

std::unique_ptr<Session> Session::Create(const fs::path& dir, const SessionConfig& config,
                                         const ViewLayout& layout, const Rig* rig,
                                         SessionSaveMode mode) {
  WriteNewSession(dir, config, layout, rig, Tracks2D(), {});
  return Open(dir, mode);
}

std::unique_ptr<Session> Session::Open(const fs::path& dir, SessionSaveMode mode) {
  std::unique_ptr<Session> s(new Session());
  s->data_ = LoadSession(dir);
  s->mode_ = mode;
  s->model_.Reset(s->data_.tracks, s->data_.labels);
  s->model_.SetHistory(s->data_.undo, s->data_.redo);
  const fs::path bp = dir / kBaseFile;
  if (fs::exists(bp)) {
    s->base_digest_ = Digest(ReadText(bp));
  } else {
    // No base yet (tracks2d.csv alone): the current tracks become the base.
    const std::string text = Tracks2DToCsv(s->model_.tracks());
    WriteFileAtomic(bp, text);
    s->base_digest_ = Digest(text);
  }
  s->data_.labels = s->model_.labels();
  // Fold a journal left by an earlier process into history.json (up to the seq it reached,
  // so a stop right here replays nothing twice), then start afresh.
  const bool had_journal = fs::exists(dir / kJournalFile);
  s->journal_seq_ = s->data_.journal_seq;
  s->SaveHistory(s->journal_seq_);
  if (s->data_.recovered || had_journal || !fs::exists(dir / kHistoryFile)) s->SaveCurrent();
  std::error_code ec;
  fs::remove(dir / kJournalFile, ec);
  if (mode == SessionSaveMode::kJournal) {
    s->writer_ = std::make_unique<BackgroundWriter>(
        s->data_.dir, ConfigToJson(s->data_.config, s->data_.rig.has_value(), {}),
        s->base_digest_, s->model_.undo_stack(), s->model_.redo_stack());
  }
  s->listener_ = s->model_.Subscribe([p = s.get()](const TracksChange& ch) { p->OnChange(ch); });
  return s;
}

void Session::OnChange(const TracksChange& ch) {
  if (ch.cause == TracksChange::Cause::kReset) return;
  if (mode_ == SessionSaveMode::kRewrite) {
    SaveHistory(journal_seq_);
    SaveCurrent();
    return;
  }
  BackgroundWriter::Op op;
  json line{{"seq", journal_seq_ + 1}};
  switch (ch.cause) {
    case TracksChange::Cause::kApply:
      op.kind = BackgroundWriter::Op::Kind::kApply;
      op.edit = *ch.edit;
      line["op"] = "apply";
      line["edit"] = EditToJson(*ch.edit);
      break;
    case TracksChange::Cause::kUndo:
      op.kind = BackgroundWriter::Op::Kind::kUndo;
      line["op"] = "undo";
      break;
    case TracksChange::Cause::kRedo:
      op.kind = BackgroundWriter::Op::Kind::kRedo;
      line["op"] = "redo";
      break;
    case TracksChange::Cause::kReset: return;
  }
  if (journal_fd_ >= 0) {
    const off_t bytes = ::lseek(journal_fd_, 0, SEEK_END);
    // Everything in the journal is in history.json already: start a new one.
    if (bytes > kJournalRotateBytes && writer_->written_seq() == journal_seq_) ResetJournal();
  }
  AppendJournal(line.dump() + "\n");
  const bool snapshot = writer_->WantsSnapshot();
  writer_->Push(std::move(op), journal_seq_, snapshot ? &model_.tracks() : nullptr,
                snapshot ? &model_.labels() : nullptr);
  if (::lseek(journal_fd_, 0, SEEK_END) > kJournalFlushBytes) Flush();
}

void Session::AppendJournal(const std::string& line) {
  const fs::path jp = data_.dir / kJournalFile;
  if (journal_fd_ < 0) {
    // Made at the first edit: a session opened and closed without an edit is left as it was.
    // The header names the base (and seq) the lines extend.
    const std::string header = json{{"journal", 1},
                                    {"base_digest", base_digest_},
                                    {"after_seq", journal_seq_}}
                                   .dump() +
                               "\n";
    WriteFileAtomic(jp, header);
    journal_fd_ = ::open(jp.c_str(), O_WRONLY | O_APPEND | O_CLOEXEC);
    Require(journal_fd_ >= 0, jp.string(), "cannot open the edit journal");
  }
  const char* p = line.data();
  size_t left = line.size();
  while (left > 0) {
    const ssize_t n = ::write(journal_fd_, p, left);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw InputError(jp.string() + ": cannot write the edit journal");
    }
    p += n;
    left -= static_cast<size_t>(n);
  }
  // The edit is acknowledged only once it is on disk.
  if (::fdatasync(journal_fd_) != 0)
    throw InputError(jp.string() + ": cannot sync the edit journal");
  ++journal_seq_;
  ++journal_entries_;
}

// Every journal line is in history.json now: the journal goes.
void Session::ResetJournal() {
  if (journal_fd_ >= 0) ::close(journal_fd_);
  journal_fd_ = -1;
  std::error_code ec;
  fs::remove(data_.dir / kJournalFile, ec);
  journal_entries_ = 0;
}

void Session::Flush() {
  if (mode_ != SessionSaveMode::kJournal) return;
  const std::string error = writer_ ? writer_->Drain() : std::string();
  (void)error;  // written again below, synchronously, so a failure surfaces here
  if (journal_entries_ == 0) return;  // nothing since the last flush
  SaveHistory(journal_seq_);
  SaveCurrent();
  ResetJournal();
}

void Session::SaveHistory(int journal_seq) {
  WriteJsonAtomic(data_.dir / kHistoryFile,
                  HistoryJson(base_digest_, BaseLabels(model_.labels(), model_.undo_stack()),
                              model_.undo_stack(), model_.redo_stack(), journal_seq));
}

void Session::SaveCurrent() {
  SaveTracks2D(data_.dir / kTracksFile, model_.tracks());
  data_.labels = model_.labels();
  WriteJsonAtomic(data_.dir / kSessionFile,
                  ConfigToJson(data_.config, data_.rig.has_value(), model_.labels()));
}

void Session::SetAutomaticResult(const Tracks2D& tracks, const std::vector<std::string>& labels) {
  if (writer_) writer_->Drain();
  model_.Reset(tracks, labels);
  const std::string text = Tracks2DToCsv(model_.tracks());
  // Order: base, then its (empty) history, then the derived files. A stop between the first
  // two leaves a history whose digest does not match, which LoadSession ignores (and with it
  // the journal, which names the old base).
  WriteFileAtomic(data_.dir / kBaseFile, text);
  base_digest_ = Digest(text);
  SaveHistory(journal_seq_);
  SaveCurrent();
  if (mode_ == SessionSaveMode::kJournal) {
    ResetJournal();
    writer_ = std::make_unique<BackgroundWriter>(
        data_.dir, ConfigToJson(data_.config, data_.rig.has_value(), {}), base_digest_,
        std::vector<Edit>{}, std::vector<Edit>{});
  }
}

void Session::SetConfig(const SessionConfig& config) {
  std::string why;
  Require(config.Check(&why), "session " + data_.dir.string(), why);
  if (writer_) writer_->Drain();
  data_.config = config;
  data_.config.tracker.detector.color = ParseMarkerColor(config.marker_color, "marker_color");
  SaveCurrent();
  if (mode_ == SessionSaveMode::kJournal) {
    writer_ = std::make_unique<BackgroundWriter>(
        data_.dir, ConfigToJson(data_.config, data_.rig.has_value(), {}), base_digest_,
        model_.undo_stack(), model_.redo_stack());
  }
}

void Session::SaveAll() {
  if (writer_) writer_->Drain();
  SaveLayout(data_.dir / kLayoutFile, data_.layout);
  if (data_.rig) WriteJsonAtomic(data_.dir / kRigFile, RigToJson(*data_.rig));
  SaveHistory(journal_seq_);
  SaveCurrent();
  if (mode_ == SessionSaveMode::kJournal) ResetJournal();
}

}  // namespace mirrorcap
