#include "mirrorcap/tracking/tracks.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <set>
#include <sstream>

#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/common/errors.h"

namespace mirrorcap {

namespace {
constexpr const char* kHeader = "frame,view,marker,u_px,v_px,status";
struct StatusName {
  TrackStatus status;
  const char* name;
};
constexpr StatusName kStatusNames[] = {
    {TrackStatus::kTracked, "tracked"},     {TrackStatus::kManual, "manual"},
    {TrackStatus::kInterpolated, "interpolated"}, {TrackStatus::kPredicted, "predicted"},
    {TrackStatus::kOccluded, "occluded"},   {TrackStatus::kLost, "lost"},
    {TrackStatus::kAmbiguous, "ambiguous"}, {TrackStatus::kJumped, "jumped"},
    {TrackStatus::kPartial, "partial"},
};

bool ValidName(const std::string& s) {
  if (s.empty()) return false;
  for (char c : s)
    if (c == ',' || c == '"' || c == '\n' || c == '\r' || c == ' ' || c == '\t') return false;
  return true;
}
}  // namespace

const char* TrackStatusName(TrackStatus status) {
  for (const auto& s : kStatusNames)
    if (s.status == status) return s.name;
  return "unknown";
}

std::optional<TrackStatus> ParseTrackStatus(const std::string& name) {
  for (const auto& s : kStatusNames)
    if (name == s.name) return s.status;
  return std::nullopt;
}

bool IsObserved(TrackStatus s) { return s == TrackStatus::kTracked || s == TrackStatus::kManual; }

bool NeedsReview(TrackStatus s) {
  return s == TrackStatus::kPredicted || s == TrackStatus::kLost ||
         s == TrackStatus::kAmbiguous || s == TrackStatus::kJumped || s == TrackStatus::kPartial;
}

bool HasPosition(TrackStatus s) { return s != TrackStatus::kOccluded && s != TrackStatus::kLost; }

void Tracks2D::Set(const Observation& obs) { rows_[Key{obs.frame, obs.view, obs.marker}] = obs; }

void Tracks2D::Erase(int frame, const std::string& view, const std::string& marker) {
  rows_.erase(Key{frame, view, marker});
}

const Observation* Tracks2D::Find(int frame, const std::string& view,
                                  const std::string& marker) const {
  auto it = rows_.find(Key{frame, view, marker});
  return it == rows_.end() ? nullptr : &it->second;
}

std::vector<Observation> Tracks2D::All() const {
  std::vector<Observation> out;
  out.reserve(rows_.size());
  for (const auto& [k, o] : rows_) out.push_back(o);
  return out;
}

std::vector<Observation> Tracks2D::AtFrame(int frame) const {
  std::vector<Observation> out;
  for (auto it = rows_.lower_bound(Key{frame, "", ""}); it != rows_.end() && it->first.frame == frame;
       ++it)
    out.push_back(it->second);
  return out;
}

std::vector<std::string> Tracks2D::Markers() const {
  std::set<std::string> s;
  for (const auto& [k, o] : rows_) s.insert(k.marker);
  return {s.begin(), s.end()};
}

std::vector<std::string> Tracks2D::Views() const {
  std::set<std::string> s;
  for (const auto& [k, o] : rows_) s.insert(k.view);
  return {s.begin(), s.end()};
}

int Tracks2D::FrameCount() const { return rows_.empty() ? 0 : rows_.rbegin()->first.frame + 1; }

bool Tracks2D::operator==(const Tracks2D& other) const {
  if (rows_.size() != other.rows_.size()) return false;
  auto a = rows_.begin();
  auto b = other.rows_.begin();
  for (; a != rows_.end(); ++a, ++b) {
    if (!(a->first == b->first) || a->second.status != b->second.status ||
        a->second.u_px != b->second.u_px || a->second.v_px != b->second.v_px)
      return false;
  }
  return true;
}

std::string Tracks2DToCsv(const Tracks2D& tracks) {
  std::string out = std::string(kHeader) + "\n";
  char buf[64];
  for (const Observation& o : tracks.All()) {
    out += std::to_string(o.frame);
    out += ',';
    out += o.view;
    out += ',';
    out += o.marker;
    const double u = std::isfinite(o.u_px) ? o.u_px : -1.0;
    const double v = std::isfinite(o.v_px) ? o.v_px : -1.0;
    std::snprintf(buf, sizeof(buf), ",%.4f,%.4f,", u, v);
    out += buf;
    out += TrackStatusName(o.status);
    out += '\n';
  }
  return out;
}

Tracks2D Tracks2DFromCsv(const std::string& text, const std::string& ctx) {
  std::istringstream in(text);
  std::string line;
  int line_no = 0;
  Tracks2D tracks;
  auto fail = [&](const std::string& m) {
    throw InputError(ctx + ": line " + std::to_string(line_no) + ": " + m);
  };
  bool header = false;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (!header) {
      if (line != kHeader) fail("header must be '" + std::string(kHeader) + "'");
      header = true;
      continue;
    }
    if (line.empty()) continue;
    std::vector<std::string> f;
    std::string cell;
    std::istringstream ls(line);
    while (std::getline(ls, cell, ',')) f.push_back(cell);
    if (!line.empty() && line.back() == ',') f.push_back("");
    if (f.size() != 6) fail("expected 6 fields, got " + std::to_string(f.size()));
    Observation o;
    try {
      size_t pos = 0;
      o.frame = std::stoi(f[0], &pos);
      if (pos != f[0].size() || o.frame < 0) fail("bad frame '" + f[0] + "'");
      o.u_px = std::stod(f[3], &pos);
      if (pos != f[3].size()) fail("bad u_px '" + f[3] + "'");
      o.v_px = std::stod(f[4], &pos);
      if (pos != f[4].size()) fail("bad v_px '" + f[4] + "'");
    } catch (const std::logic_error&) {
      fail("bad number in '" + line + "'");
    }
    if (!std::isfinite(o.u_px) || !std::isfinite(o.v_px)) fail("non-finite position");
    if (!ValidName(f[1])) fail("bad view name '" + f[1] + "'");
    if (!ValidName(f[2])) fail("bad marker label '" + f[2] + "'");
    o.view = f[1];
    o.marker = f[2];
    auto status = ParseTrackStatus(f[5]);
    if (!status) fail("unknown status '" + f[5] + "'");
    o.status = *status;
    if (tracks.Find(o.frame, o.view, o.marker))
      fail("duplicate row for frame " + f[0] + ", view " + o.view + ", marker " + o.marker);
    tracks.Set(o);
  }
  if (!header) throw InputError(ctx + ": empty file (no header)");
  return tracks;
}

Tracks2D LoadTracks2D(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path.string() + ": cannot open (missing or unreadable)");
  std::stringstream buffer;
  buffer << in.rdbuf();
  return Tracks2DFromCsv(buffer.str(), path.string());
}

void SaveTracks2D(const std::filesystem::path& path, const Tracks2D& tracks) {
  WriteFileAtomic(path, Tracks2DToCsv(tracks));
}

std::vector<DifferenceVector> DifferenceVectors(const Tracks2D& tracks, const std::string& view,
                                                int neutral_frame, bool use_interpolated) {
  auto usable = [&](const Observation* o) {
    return o && (IsObserved(o->status) ||
                 (use_interpolated && o->status == TrackStatus::kInterpolated));
  };
  std::vector<DifferenceVector> out;
  for (const Observation& o : tracks.All()) {
    if (o.view != view || !usable(&o)) continue;
    const Observation* n = tracks.Find(neutral_frame, view, o.marker);
    if (!usable(n)) continue;
    out.push_back({o.frame, o.marker, o.u_px - n->u_px, o.v_px - n->v_px});
  }
  return out;
}

}  // namespace mirrorcap
