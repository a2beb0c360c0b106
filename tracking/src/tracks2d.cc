// Tracks2D's storage: rows per frame, frames per chunk, each level shared between copies
// until one of them changes it (tracks.h says why).

#include <set>

#include "mirrorcap/common/errors.h"
#include "mirrorcap/tracking/tracks.h"

namespace mirrorcap {

namespace {
// The level below `p`, made private to this copy: a new one if missing, a clone if shared.
// use_count() == 1 means no other Tracks2D holds it, and only this (owner) thread can make
// one, so changing it in place is safe.
template <class T>
T& Own(std::shared_ptr<T>& p) {
  if (!p)
    p = std::make_shared<T>();
  else if (p.use_count() > 1)
    p = std::make_shared<T>(*p);
  return *p;
}
}  // namespace

template <class Fn>
void Tracks2D::ForEachFrame(Fn&& fn) const {
  if (!chunks_) return;
  for (const auto& [c, chunk] : *chunks_)
    for (const auto& [frame, rows] : *chunk) fn(frame, *rows);
}

const Tracks2D::FrameRows* Tracks2D::FindFrame(int frame) const {
  if (!chunks_ || frame < 0) return nullptr;
  auto c = chunks_->find(frame / kChunkFrames);
  if (c == chunks_->end()) return nullptr;
  auto f = c->second->find(frame);
  return f == c->second->end() ? nullptr : f->second.get();
}

Tracks2D::FrameRows& Tracks2D::MutableFrame(int frame) {
  Chunks& chunks = Own(chunks_);
  Chunk& chunk = Own(chunks[frame / kChunkFrames]);
  return Own(chunk[frame]);
}

void Tracks2D::Set(const Observation& obs) {
  if (obs.frame < 0)
    throw InputError("frame " + std::to_string(obs.frame) + ": negative frame index");
  FrameRows& rows = MutableFrame(obs.frame);
  auto [it, inserted] = rows.insert_or_assign({obs.view, obs.marker}, obs);
  if (inserted) ++size_;
}

void Tracks2D::Erase(int frame, const std::string& view, const std::string& marker) {
  const FrameRows* existing = FindFrame(frame);
  if (!existing || !existing->count({view, marker})) return;
  FrameRows& rows = MutableFrame(frame);
  rows.erase({view, marker});
  --size_;
  if (!rows.empty()) return;
  Chunk& chunk = *(*chunks_)[frame / kChunkFrames];  // both owned by MutableFrame
  chunk.erase(frame);
  if (chunk.empty()) chunks_->erase(frame / kChunkFrames);
  if (chunks_->empty()) chunks_.reset();
}

const Observation* Tracks2D::Find(int frame, const std::string& view,
                                  const std::string& marker) const {
  const FrameRows* rows = FindFrame(frame);
  if (!rows) return nullptr;
  auto it = rows->find({view, marker});
  return it == rows->end() ? nullptr : &it->second;
}

std::vector<Observation> Tracks2D::All() const {
  std::vector<Observation> out;
  out.reserve(size_);
  ForEachFrame([&](int, const FrameRows& rows) {
    for (const auto& [key, o] : rows) out.push_back(o);
  });
  return out;
}

std::vector<Observation> Tracks2D::AtFrame(int frame) const {
  std::vector<Observation> out;
  const FrameRows* rows = FindFrame(frame);
  if (!rows) return out;
  out.reserve(rows->size());
  for (const auto& [key, o] : *rows) out.push_back(o);
  return out;
}

std::vector<int> Tracks2D::Frames() const {
  std::vector<int> out;
  ForEachFrame([&](int frame, const FrameRows&) { out.push_back(frame); });
  return out;
}

std::vector<std::string> Tracks2D::Markers() const {
  std::set<std::string> s;
  ForEachFrame([&](int, const FrameRows& rows) {
    for (const auto& [key, o] : rows) s.insert(key.second);
  });
  return {s.begin(), s.end()};
}

std::vector<std::string> Tracks2D::Views() const {
  std::set<std::string> s;
  ForEachFrame([&](int, const FrameRows& rows) {
    for (const auto& [key, o] : rows) s.insert(key.first);
  });
  return {s.begin(), s.end()};
}

int Tracks2D::FrameCount() const {
  if (!chunks_) return 0;
  return chunks_->rbegin()->second->rbegin()->first + 1;
}

bool Tracks2D::SharesFrame(const Tracks2D& other, int frame) const {
  const FrameRows *a = FindFrame(frame), *b = other.FindFrame(frame);
  return a == b;  // both absent, or the very same rows
}

bool Tracks2D::operator==(const Tracks2D& other) const {
  if (size_ != other.size_) return false;
  if (chunks_ == other.chunks_) return true;
  const std::vector<int> fa = Frames(), fb = other.Frames();
  if (fa != fb) return false;
  for (int frame : fa) {
    const FrameRows &ra = *FindFrame(frame), &rb = *other.FindFrame(frame);
    if (&ra == &rb) continue;
    if (ra.size() != rb.size()) return false;
    for (auto x = ra.begin(), y = rb.begin(); x != ra.end(); ++x, ++y) {
      if (x->first != y->first || x->second.status != y->second.status ||
          x->second.u_px != y->second.u_px || x->second.v_px != y->second.v_px)
        return false;
    }
  }
  return true;
}

}  // namespace mirrorcap
