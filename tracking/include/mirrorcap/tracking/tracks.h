#pragma once
// 2D marker tracks: per marker, per view, per frame, a position in full-image pixels and a
// status saying how far it can be trusted. tracks2d.csv (a contract, docs/tracking.md) is the
// stored form: header `frame,view,marker,u_px,v_px,status`, one row per observation.
// Thread-safety: value types, reentrant.

#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace mirrorcap {

enum class TrackStatus {
  kTracked,       // detected and assigned with confidence
  kManual,        // placed or confirmed by the operator (a keyframe)
  kInterpolated,  // filled in a gap (linear or spline), not observed
  kPredicted,     // predicted only (no detection accepted); position is a guess
  kOccluded,      // not visible in this view (no position)
  kLost,          // tracker gave up; needs a person
  kAmbiguous,     // two or more candidates; needs a person
  kJumped,        // accepted but moved implausibly far; needs a check
  kPartial,       // detected but partly hidden or clipped (area/shape off): centre biased;
                  // needs a check (added by the tracking work; csv name "partial")
};

// Stable lower-case names used in tracks2d.csv: tracked, manual, interpolated, predicted,
// occluded, lost, ambiguous, jumped, partial.
const char* TrackStatusName(TrackStatus status);
std::optional<TrackStatus> ParseTrackStatus(const std::string& name);
// True for statuses whose position is an observation good enough to reconstruct from
// (tracked, manual). Interpolated points are usable only when the caller asks for them.
bool IsObserved(TrackStatus status);
// True for statuses that need a person (predicted, lost, ambiguous, jumped, partial).
bool NeedsReview(TrackStatus status);
// True for statuses whose (u_px, v_px) is meaningful (everything except occluded and lost).
bool HasPosition(TrackStatus status);

struct Observation {
  int frame = 0;
  std::string view;    // layout view name: front, left, right
  std::string marker;  // marker label, unique per session
  double u_px = 0, v_px = 0;  // full-image pixels (meaningless when occluded/lost)
  TrackStatus status = TrackStatus::kTracked;
};

// All observations of a take, with lookup by (frame, view, marker).
// Stored copy-on-write in three levels (chunks of kChunkFrames frames, frames, rows): copying
// a Tracks2D copies one pointer, so a snapshot for a worker thread (a re-track, a background
// save) costs nothing whatever the take's length; the first change after a copy copies the
// chunk list, the one chunk and the one frame it touches. A copy may be read on another
// thread while the original is changed on its owner thread.
class Tracks2D {
 public:
  void Set(const Observation& obs);  // inserts or replaces; InputError for a negative frame
  void Erase(int frame, const std::string& view, const std::string& marker);
  const Observation* Find(int frame, const std::string& view, const std::string& marker) const;
  std::vector<Observation> All() const;  // sorted by frame, view, marker
  std::vector<std::string> Markers() const;
  std::vector<std::string> Views() const;
  int FrameCount() const;  // 1 + the largest frame index, 0 if empty
  std::vector<Observation> AtFrame(int frame) const;  // sorted by view, marker
  std::vector<int> Frames() const;  // frames that hold at least one row, ascending
  size_t size() const { return size_; }
  bool operator==(const Tracks2D& other) const;  // same keys, positions and statuses
  bool empty() const { return size_ == 0; }
  // True when `other` shares this frame's rows unchanged (a cheap "nothing changed here").
  bool SharesFrame(const Tracks2D& other, int frame) const;

 private:
  static constexpr int kChunkFrames = 256;
  using FrameRows = std::map<std::pair<std::string, std::string>, Observation>;  // (view, marker)
  using Chunk = std::map<int, std::shared_ptr<FrameRows>>;                        // frame -> rows
  using Chunks = std::map<int, std::shared_ptr<Chunk>>;                           // chunk -> frames
  const FrameRows* FindFrame(int frame) const;
  FrameRows& MutableFrame(int frame);
  template <class Fn>
  void ForEachFrame(Fn&& fn) const;  // fn(frame, rows) in frame order
  std::shared_ptr<Chunks> chunks_;   // null when empty
  size_t size_ = 0;
};

// A view name or marker label as tracks2d.csv holds it: 1 to kMaxNameLength (64) bytes of
// valid UTF-8 without comma, quote, space or control characters. Sets *why ("is ...").
bool IsValidTrackName(std::string_view name, std::string* why = nullptr);

// The one check, shared by every job reading a session (reconstruct, ratio, transfer), that no
// row lies past the last of the `frame_count` frames of `source` (a description for the
// message); throws InputError("<tracks_context>: frame N is past the last frame ...").
void CheckTracksWithinFrames(const Tracks2D& tracks, int frame_count,
                             const std::string& tracks_context, const std::string& source);

// tracks2d.csv; Load throws InputError naming the file and line.
Tracks2D LoadTracks2D(const std::filesystem::path& path);
void SaveTracks2D(const std::filesystem::path& path, const Tracks2D& tracks);  // atomic
// The csv text SaveTracks2D writes (header and rows, '\n' line ends, %.4f positions).
std::string Tracks2DToCsv(const Tracks2D& tracks);
Tracks2D Tracks2DFromCsv(const std::string& text, const std::string& context);

// The paper's 2D case: per frame, the difference vector of each marker to its position in
// the neutral frame, in one view. Only frames where both positions are observed (or
// interpolated, if `use_interpolated`) give a vector.
struct DifferenceVector {
  int frame = 0;
  std::string marker;
  double du_px = 0, dv_px = 0;  // position(frame) - position(neutral), full-image px
};
std::vector<DifferenceVector> DifferenceVectors(const Tracks2D& tracks, const std::string& view,
                                                int neutral_frame, bool use_interpolated = true);

}  // namespace mirrorcap
