// Tracks2D's storage: rows per frame, each frame's rows shared between copies until one of
// them changes it (tracks.h says why).

#include <set>

#include "mirrorcap/common/errors.h"
#include "mirrorcap/tracking/tracks.h"

namespace mirrorcap {

Tracks2D::FrameRows& Tracks2D::MutableFrame(int frame) {
  std::shared_ptr<FrameRows>& rows = frames_[frame];
  // use_count() == 1: no copy of this Tracks2D holds the frame, and only this (owner) thread
  // can make one, so changing it in place is safe.
  if (!rows)
    rows = std::make_shared<FrameRows>();
  else if (rows.use_count() > 1)
    rows = std::make_shared<FrameRows>(*rows);
  return *rows;
}

void Tracks2D::Set(const Observation& obs) {
  if (obs.frame < 0)
    throw InputError("frame " + std::to_string(obs.frame) + ": negative frame index");
  FrameRows& rows = MutableFrame(obs.frame);
  auto [it, inserted] = rows.insert_or_assign({obs.view, obs.marker}, obs);
  if (inserted) ++size_;
}

void Tracks2D::Erase(int frame, const std::string& view, const std::string& marker) {
  auto f = frames_.find(frame);
  if (f == frames_.end() || !f->second->count({view, marker})) return;
  FrameRows& rows = MutableFrame(frame);
  rows.erase({view, marker});
  --size_;
  if (rows.empty()) frames_.erase(frame);
}

const Observation* Tracks2D::Find(int frame, const std::string& view,
                                  const std::string& marker) const {
  auto f = frames_.find(frame);
  if (f == frames_.end()) return nullptr;
  auto it = f->second->find({view, marker});
  return it == f->second->end() ? nullptr : &it->second;
}

std::vector<Observation> Tracks2D::All() const {
  std::vector<Observation> out;
  out.reserve(size_);
  for (const auto& [frame, rows] : frames_)
    for (const auto& [key, o] : *rows) out.push_back(o);
  return out;
}

std::vector<Observation> Tracks2D::AtFrame(int frame) const {
  std::vector<Observation> out;
  auto f = frames_.find(frame);
  if (f == frames_.end()) return out;
  out.reserve(f->second->size());
  for (const auto& [key, o] : *f->second) out.push_back(o);
  return out;
}

std::vector<int> Tracks2D::Frames() const {
  std::vector<int> out;
  out.reserve(frames_.size());
  for (const auto& [frame, rows] : frames_) out.push_back(frame);
  return out;
}

std::vector<std::string> Tracks2D::Markers() const {
  std::set<std::string> s;
  for (const auto& [frame, rows] : frames_)
    for (const auto& [key, o] : *rows) s.insert(key.second);
  return {s.begin(), s.end()};
}

std::vector<std::string> Tracks2D::Views() const {
  std::set<std::string> s;
  for (const auto& [frame, rows] : frames_)
    for (const auto& [key, o] : *rows) s.insert(key.first);
  return {s.begin(), s.end()};
}

int Tracks2D::FrameCount() const { return frames_.empty() ? 0 : frames_.rbegin()->first + 1; }

bool Tracks2D::SharesFrame(const Tracks2D& other, int frame) const {
  auto a = frames_.find(frame), b = other.frames_.find(frame);
  if (a == frames_.end() || b == other.frames_.end())
    return a == frames_.end() && b == other.frames_.end();
  return a->second == b->second;
}

bool Tracks2D::operator==(const Tracks2D& other) const {
  if (size_ != other.size_ || frames_.size() != other.frames_.size()) return false;
  for (auto a = frames_.begin(), b = other.frames_.begin(); a != frames_.end(); ++a, ++b) {
    if (a->first != b->first) return false;
    if (a->second == b->second) continue;
    const FrameRows &ra = *a->second, &rb = *b->second;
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
