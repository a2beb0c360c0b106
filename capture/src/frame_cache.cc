#include "mirrorcap/capture/frame_cache.h"

#include <cstdlib>
#include <list>
#include <mutex>
#include <unordered_map>

namespace mirrorcap {

namespace {

struct Key {
  uint64_t source;
  int index;
  bool operator==(const Key&) const = default;
};

struct KeyHash {
  size_t operator()(const Key& k) const {
    return std::hash<uint64_t>()(k.source * 0x9E3779B97F4A7C15ull ^ static_cast<uint32_t>(k.index));
  }
};

size_t ImageBytes(const cv::Mat& m) { return m.total() * m.elemSize(); }

}  // namespace

struct FrameCache::Impl {
  struct Entry {
    Key key;
    cv::Mat image;
    size_t bytes;
  };
  mutable std::mutex mu;
  size_t budget;
  std::list<Entry> lru;  // front: most recently used
  std::unordered_map<Key, std::list<Entry>::iterator, KeyHash> map;
  FrameCacheStats stats;

  void EvictTo(size_t limit) {
    while (stats.bytes > limit && !lru.empty()) {
      Entry& e = lru.back();
      stats.bytes -= e.bytes;
      map.erase(e.key);
      lru.pop_back();
      ++stats.evicted;
    }
    stats.frames = lru.size();
  }
};

FrameCache::FrameCache(size_t budget_bytes) : impl_(std::make_unique<Impl>()) {
  impl_->budget = budget_bytes;
}

FrameCache::~FrameCache() = default;

std::shared_ptr<FrameCache> FrameCache::Shared() {
  static const std::shared_ptr<FrameCache> cache = [] {
    size_t mb = 512;
    if (const char* env = std::getenv("MIRRORCAP_FRAME_CACHE_MB")) {
      char* end = nullptr;
      const long long v = std::strtoll(env, &end, 10);
      if (end != env && v >= 0) mb = static_cast<size_t>(v);
    }
    return std::make_shared<FrameCache>(mb << 20);
  }();
  return cache;
}

uint64_t FrameCache::SourceId(const std::string& identity) {
  uint64_t h = 0xcbf29ce484222325ull;  // FNV-1a
  for (unsigned char c : identity) {
    h ^= c;
    h *= 0x100000001b3ull;
  }
  return h;
}

bool FrameCache::Get(uint64_t source, int index, cv::Mat* image) {
  std::lock_guard lock(impl_->mu);
  auto it = impl_->map.find({source, index});
  if (it == impl_->map.end()) {
    ++impl_->stats.misses;
    return false;
  }
  ++impl_->stats.hits;
  impl_->lru.splice(impl_->lru.begin(), impl_->lru, it->second);
  *image = it->second->image;
  return true;
}

bool FrameCache::Peek(uint64_t source, int index, cv::Mat* image) const {
  std::lock_guard lock(impl_->mu);
  auto it = impl_->map.find({source, index});
  if (it == impl_->map.end()) return false;
  *image = it->second->image;
  return true;
}

bool FrameCache::Contains(uint64_t source, int index) const {
  std::lock_guard lock(impl_->mu);
  return impl_->map.count({source, index}) > 0;
}

void FrameCache::Put(uint64_t source, int index, const cv::Mat& image, bool prefetched) {
  const size_t bytes = ImageBytes(image);
  std::lock_guard lock(impl_->mu);
  if (bytes > impl_->budget || image.empty()) return;
  const Key key{source, index};
  if (auto it = impl_->map.find(key); it != impl_->map.end()) {
    impl_->stats.bytes -= it->second->bytes;
    impl_->lru.erase(it->second);
    impl_->map.erase(it);
  }
  impl_->EvictTo(impl_->budget - bytes);
  impl_->lru.push_front({key, image, bytes});
  impl_->map[key] = impl_->lru.begin();
  impl_->stats.bytes += bytes;
  impl_->stats.frames = impl_->lru.size();
  ++impl_->stats.inserted;
  if (prefetched) ++impl_->stats.prefetched;
}

void FrameCache::EraseSource(uint64_t source) {
  std::lock_guard lock(impl_->mu);
  for (auto it = impl_->lru.begin(); it != impl_->lru.end();) {
    if (it->key.source == source) {
      impl_->stats.bytes -= it->bytes;
      impl_->map.erase(it->key);
      it = impl_->lru.erase(it);
    } else {
      ++it;
    }
  }
  impl_->stats.frames = impl_->lru.size();
}

void FrameCache::Clear() {
  std::lock_guard lock(impl_->mu);
  impl_->lru.clear();
  impl_->map.clear();
  impl_->stats.bytes = 0;
  impl_->stats.frames = 0;
}

void FrameCache::SetBudget(size_t budget_bytes) {
  std::lock_guard lock(impl_->mu);
  impl_->budget = budget_bytes;
  impl_->EvictTo(budget_bytes);
}

FrameCacheStats FrameCache::Stats() const {
  std::lock_guard lock(impl_->mu);
  FrameCacheStats s = impl_->stats;
  s.budget_bytes = impl_->budget;
  return s;
}

void FrameCache::ResetCounters() {
  std::lock_guard lock(impl_->mu);
  FrameCacheStats& s = impl_->stats;
  s.hits = s.misses = s.inserted = s.prefetched = s.evicted = 0;
}

}  // namespace mirrorcap
