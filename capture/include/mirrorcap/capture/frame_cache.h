#pragma once
// A cache of decoded frames with a byte budget, least-recently-used first out. One cache can be
// shared by every reader in a process (the GUI and the jobs): video replay sources put every
// frame they decode into it (the demanded frame, the rest of a decoded GOP, and frames their
// prefetch worker decodes ahead in the direction of motion) and look frames up there first.
//
// Entries are keyed by (source id, frame index); a source id names a file's content (path, size,
// modification time), so two readers of one file share frames. Stored images are never handed
// out for writing: readers copy them (FrameSource::Read returns an image of its own).
// Thread-safety: every member function may be called from any thread.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include <opencv2/core/mat.hpp>

namespace mirrorcap {

struct FrameCacheStats {
  uint64_t hits = 0;          // Get() found the frame
  uint64_t misses = 0;        // Get() did not
  uint64_t inserted = 0;      // frames put in
  uint64_t prefetched = 0;    // of those, decoded ahead by a prefetch worker
  uint64_t evicted = 0;       // frames dropped to stay within the budget
  size_t bytes = 0;           // pixel bytes held now
  size_t frames = 0;          // frames held now
  size_t budget_bytes = 0;
};

class FrameCache {
 public:
  explicit FrameCache(size_t budget_bytes);
  ~FrameCache();
  FrameCache(const FrameCache&) = delete;
  FrameCache& operator=(const FrameCache&) = delete;

  // The process-wide cache replay uses unless told otherwise: 512 MiB, or
  // MIRRORCAP_FRAME_CACHE_MB (0 disables caching).
  static std::shared_ptr<FrameCache> Shared();
  // A stable id for a source's content (e.g. "path|size|mtime").
  static uint64_t SourceId(const std::string& identity);

  // Looks a frame up (counts a hit or a miss; a hit becomes most recently used). The image
  // returned shares the cached pixels: do not write to it.
  bool Get(uint64_t source, int index, cv::Mat* image);
  // Get() without counting or reordering.
  bool Peek(uint64_t source, int index, cv::Mat* image) const;
  // Whether a frame is held, without counting or reordering.
  bool Contains(uint64_t source, int index) const;
  // Stores a frame (replacing one under the same key); an image larger than the whole budget
  // is not stored. Evicts least-recently-used frames to stay within the budget.
  void Put(uint64_t source, int index, const cv::Mat& image, bool prefetched = false);
  void EraseSource(uint64_t source);
  void Clear();

  void SetBudget(size_t budget_bytes);
  FrameCacheStats Stats() const;
  void ResetCounters();  // hits, misses, inserted, prefetched, evicted back to 0

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace mirrorcap
