#include "mirrorcap/tracking/tracks.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <set>
#include <sstream>
#include <string_view>

#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/common/input_limits.h"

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

namespace {

// Length of the valid UTF-8 sequence starting at s[i], 0 if there is none.
size_t Utf8Length(std::string_view s, size_t i) {
  const unsigned char c = static_cast<unsigned char>(s[i]);
  size_t n = c < 0x80 ? 1 : (c >> 5) == 0x6 ? 2 : (c >> 4) == 0xE ? 3 : (c >> 3) == 0x1E ? 4 : 0;
  if (n == 0 || i + n > s.size()) return 0;
  for (size_t k = 1; k < n; ++k)
    if ((static_cast<unsigned char>(s[i + k]) & 0xC0) != 0x80) return 0;
  if (n == 2 && c < 0xC2) return 0;  // overlong
  return n;
}

}  // namespace

bool IsValidTrackName(std::string_view name, std::string* why) {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (name.empty()) return fail("is empty");
  if (name.size() > kMaxNameLength)
    return fail("is longer than " + std::to_string(kMaxNameLength) + " bytes");
  for (size_t i = 0; i < name.size();) {
    const unsigned char c = static_cast<unsigned char>(name[i]);
    if (c == ',' || c == '"' || c == ' ' || c < 0x20 || c == 0x7f)
      return fail("holds a comma, quote, space or control character");
    const size_t n = Utf8Length(name, i);
    if (n == 0) return fail("is not valid UTF-8");
    i += n;
  }
  return true;
}

void CheckTracksWithinFrames(const Tracks2D& tracks, int frame_count,
                             const std::string& tracks_context, const std::string& source) {
  if (tracks.empty() || tracks.FrameCount() <= frame_count) return;
  Require(false, tracks_context,
          "frame " + std::to_string(tracks.FrameCount() - 1) + " is past the last frame (" +
              std::to_string(frame_count - 1) + ") of " + source);
}

Tracks2D Tracks2DFromCsv(const std::string& text, const std::string& ctx) {
  int line_no = 0;
  Tracks2D tracks;
  auto fail = [&](const std::string& m) {
    throw InputError(ctx + ": line " + std::to_string(line_no) + ": " + m);
  };
  // A number field as a short string (anything longer is not a number we wrote).
  auto number = [&](std::string_view field, const char* name) {
    if (field.size() > 64) fail(std::string("bad ") + name + " " + QuoteInput(field));
    return std::string(field);
  };
  bool header = false;
  size_t pos = 0;
  while (pos < text.size()) {
    size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    std::string_view line(text.data() + pos, end - pos);
    pos = end + 1;
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (!header) {
      if (line != kHeader) fail("header must be '" + std::string(kHeader) + "'");
      header = true;
      continue;
    }
    if (line.empty()) continue;
    std::string_view f[6];
    size_t fields = 0;
    for (size_t start = 0;;) {
      const size_t comma = line.find(',', start);
      if (fields < 6) f[fields] = line.substr(start, comma == std::string_view::npos ? comma : comma - start);
      ++fields;
      if (comma == std::string_view::npos) break;
      start = comma + 1;
    }
    if (fields != 6) fail("expected 6 fields, got " + std::to_string(fields));
    Observation o;
    const std::string frame = number(f[0], "frame"), u = number(f[3], "u_px"),
                      v = number(f[4], "v_px");
    try {
      size_t used = 0;
      o.frame = std::stoi(frame, &used);
      if (used != frame.size() || o.frame < 0) fail("bad frame " + QuoteInput(frame));
      o.u_px = std::stod(u, &used);
      if (used != u.size()) fail("bad u_px " + QuoteInput(u));
      o.v_px = std::stod(v, &used);
      if (used != v.size()) fail("bad v_px " + QuoteInput(v));
    } catch (const std::logic_error&) {
      fail("bad number in " + QuoteInput(line, 96));
    }
    if (!std::isfinite(o.u_px) || !std::isfinite(o.v_px)) fail("non-finite position");
    std::string why;
    if (!IsValidTrackName(f[1], &why)) fail("view name " + QuoteInput(f[1]) + " " + why);
    if (!IsValidTrackName(f[2], &why)) fail("marker label " + QuoteInput(f[2]) + " " + why);
    o.view = std::string(f[1]);
    o.marker = std::string(f[2]);
    auto status = ParseTrackStatus(std::string(f[5].substr(0, 32)));
    if (!status || f[5].size() > 32) fail("unknown status " + QuoteInput(f[5]));
    o.status = *status;
    if (tracks.Find(o.frame, o.view, o.marker))
      fail("duplicate row for frame " + frame + ", view " + o.view + ", marker " + o.marker);
    tracks.Set(o);
  }
  if (!header) throw InputError(ctx + ": empty file (no header)");
  return tracks;
}

Tracks2D LoadTracks2D(const std::filesystem::path& path) {
  std::error_code ec;
  const std::uintmax_t size = std::filesystem::file_size(path, ec);
  if (!ec && size > kMaxCsvFileBytes)
    throw InputError(path.string() + ": " + std::to_string(size) + " bytes, more than the limit of " +
                     std::to_string(kMaxCsvFileBytes));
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
