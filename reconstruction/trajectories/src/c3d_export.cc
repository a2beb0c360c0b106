// C3D writer, written against the published format (c3d.org, "The C3D File Format User
// Guide"): no C3D library is packaged in Debian. Intel byte order (processor type 84), float
// point data (negative POINT:SCALE), no analog data. Layout: block 1 header, blocks 2..
// parameters, then the data section; every section a whole number of 512-byte blocks.

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "mirrorcap/common/errors.h"
#include "mirrorcap/trajectories/export.h"

namespace mirrorcap {

static_assert(std::endian::native == std::endian::little,
              "the C3D writer emits Intel (little-endian) files from host-order values");

namespace {

constexpr int kBlock = 512;
constexpr int kMaxArray = 255;  // a parameter dimension is one byte

void PutI16(std::string* out, std::int16_t v) {
  char b[2];
  std::memcpy(b, &v, 2);
  out->append(b, 2);
}
void PutF32(std::string* out, float v) {
  char b[4];
  std::memcpy(b, &v, 4);
  out->append(b, 4);
}

// Builds the parameter section: groups and parameters, each record's "offset to next" patched
// when the next record starts; the last record's offset is 0 (end of parameters).
class ParameterWriter {
 public:
  void Group(int id, const std::string& name, const std::string& description) {
    StartRecord();
    bytes_ += static_cast<char>(name.size());
    bytes_ += static_cast<char>(-id);
    bytes_ += name;
    OffsetPlaceholder();
    Description(description);
  }

  void Chars(int group, const std::string& name, const std::string& value,
             const std::string& description) {
    Header(group, name, -1, {static_cast<int>(value.size())});
    bytes_ += value;
    Description(description);
  }

  // A 2D character array: `values` padded with spaces to a common width.
  void CharArray(int group, const std::string& name, const std::vector<std::string>& values,
                 const std::string& description) {
    size_t width = 1;
    for (const std::string& v : values) {
      Require(v.size() <= kMaxArray, "C3D", "label '" + v.substr(0, 16) + "...' is too long");
      width = std::max(width, v.size());
    }
    Header(group, name, -1, {static_cast<int>(width), static_cast<int>(values.size())});
    for (const std::string& v : values) bytes_ += v + std::string(width - v.size(), ' ');
    Description(description);
  }

  void Int16(int group, const std::string& name, const std::vector<std::int16_t>& values,
             bool scalar, const std::string& description) {
    Header(group, name, 2,
           scalar ? std::vector<int>{} : std::vector<int>{static_cast<int>(values.size())});
    for (std::int16_t v : values) PutI16(&bytes_, v);
    Description(description);
  }

  void Float(int group, const std::string& name, float value, const std::string& description) {
    Header(group, name, 4, {});
    PutF32(&bytes_, value);
    Description(description);
  }

  // The finished section: 4-byte header, records, zero padding to whole blocks.
  std::string Finish(int* blocks) {
    if (last_offset_ >= 0) {  // the last record points nowhere
      bytes_[last_offset_] = 0;
      bytes_[last_offset_ + 1] = 0;
    }
    const size_t total = 4 + bytes_.size();
    *blocks = static_cast<int>((total + kBlock - 1) / kBlock);
    Require(*blocks <= 255, "C3D", "too many markers: the parameter section exceeds 255 blocks");
    std::string out;
    out += static_cast<char>(0x01);
    out += static_cast<char>(0x50);
    out += static_cast<char>(*blocks);
    out += static_cast<char>(84);  // processor type: Intel
    out += bytes_;
    out.resize(static_cast<size_t>(*blocks) * kBlock, '\0');
    return out;
  }

 private:
  void StartRecord() {
    if (last_offset_ >= 0) {
      const std::int16_t offset = static_cast<std::int16_t>(bytes_.size() - last_offset_);
      std::memcpy(&bytes_[last_offset_], &offset, 2);
    }
  }
  void OffsetPlaceholder() {
    last_offset_ = static_cast<long>(bytes_.size());
    PutI16(&bytes_, 0);
  }
  void Header(int group, const std::string& name, int type, const std::vector<int>& dims) {
    StartRecord();
    bytes_ += static_cast<char>(name.size());
    bytes_ += static_cast<char>(group);
    bytes_ += name;
    OffsetPlaceholder();
    bytes_ += static_cast<char>(type);
    bytes_ += static_cast<char>(dims.size());
    for (int d : dims) {
      Require(d >= 0 && d <= kMaxArray, "C3D", "parameter " + name + " is too long");
      bytes_ += static_cast<char>(d);
    }
  }
  void Description(const std::string& d) {
    bytes_ += static_cast<char>(d.size());
    bytes_ += d;
  }

  std::string bytes_;
  long last_offset_ = -1;
};

// Writes labels in chunks of 255: NAME, NAME2, NAME3, ...
void LabelArrays(ParameterWriter* w, int group, const std::string& name,
                 const std::vector<std::string>& values, const std::string& description) {
  if (values.empty()) w->CharArray(group, name, {}, description);
  for (size_t start = 0, chunk = 1; start < values.size(); start += kMaxArray, ++chunk) {
    const size_t end = std::min(values.size(), start + kMaxArray);
    w->CharArray(group, chunk == 1 ? name : name + std::to_string(chunk),
                 std::vector<std::string>(values.begin() + start, values.begin() + end),
                 description);
  }
}

std::vector<std::int16_t> Split32(int value) {
  const std::uint32_t u = static_cast<std::uint32_t>(value);
  return {static_cast<std::int16_t>(u & 0xffff), static_cast<std::int16_t>(u >> 16)};
}

}  // namespace

C3dPoints TrajectoriesToC3d(const Trajectories& t) {
  CheckExportLabels(t.markers);
  Require(t.rate_hz > 0, "C3D", "the frame rate must be known (positive)");
  Require(t.views.size() <= static_cast<size_t>(kMaxTrajectoryViews), "C3D",
          "the camera mask holds at most 7 views");
  C3dPoints c;
  c.labels = t.markers;
  c.views = t.views;
  c.frame_name = t.frame_name;
  c.rate_hz = static_cast<float>(t.rate_hz);
  c.first_frame = 1;
  c.frame_count = t.frame_count;
  // |SCALE| = largest coordinate / 32000, as the format asks (it sets the residual's step).
  double max_abs = 0;
  for (const Point3D& p : t.points)
    if (p.valid()) max_abs = std::max(max_abs, p.position_mm.cwiseAbs().maxCoeff());
  c.scale = -static_cast<float>(std::max(max_abs, 32.0) / 32000.0);
  const double step_mm = std::abs(c.scale);
  c.data.resize(t.points.size());
  for (size_t i = 0; i < t.points.size(); ++i) {
    const Point3D& p = t.points[i];
    std::array<float, 4>& d = c.data[i];
    if (!p.valid()) {
      d = {0.f, 0.f, 0.f, -1.f};
      continue;
    }
    for (int k = 0; k < 3; ++k) d[k] = static_cast<float>(p.position_mm[k]);
    if (p.status == PointStatus::kInterpolated || p.smoothed) {
      d[3] = 0.f;  // the format's convention for interpolated or filtered points
      continue;
    }
    // A measured point keeps at least one residual step so it never reads as interpolated.
    const double steps = std::isfinite(p.rms_mm) ? std::round(p.rms_mm / step_mm) : 1.0;
    const int residual = static_cast<int>(std::clamp(steps, 1.0, 255.0));
    const int mask = p.views_used & 0x7f;
    d[3] = static_cast<float>((mask << 8) | residual);
  }
  return c;
}

std::string EncodeC3d(const C3dPoints& c) {
  const int n_points = static_cast<int>(c.labels.size());
  Require(n_points <= 32767, "C3D", "too many markers for POINT:USED");
  Require(c.frame_count >= 0 && c.data.size() == static_cast<size_t>(c.frame_count) * n_points,
          "C3D", "data size does not match frames x markers");
  Require(c.scale < 0, "C3D", "POINT:SCALE must be negative (float data)");
  const int last_frame = c.first_frame + c.frame_count - 1;
  // POINT:FRAMES and header frame words are 16-bit (read unsigned); TRIAL holds 32-bit frames.
  const std::int16_t frames16 = static_cast<std::int16_t>(std::min(c.frame_count, 65535));

  // The parameter section's size fixes DATA_START, which is itself a parameter: the value
  // is a fixed-width int16, so build once with a placeholder and once more with the value.
  std::string params;
  int param_blocks = 0;
  for (int pass = 0; pass < 2; ++pass) {
    const std::int16_t data_start = static_cast<std::int16_t>(2 + param_blocks);
    ParameterWriter w;
    w.Group(1, "POINT", "3D point parameters");
    w.Int16(1, "USED", {static_cast<std::int16_t>(n_points)}, true, "Number of 3D points");
    w.Float(1, "SCALE", c.scale, "Negative: float data; magnitude: mm per residual step");
    w.Float(1, "RATE", c.rate_hz, "3D frame rate, Hz");
    w.Int16(1, "DATA_START", {data_start}, true, "First block of the data section");
    w.Int16(1, "FRAMES", {frames16}, true, "Number of frames (see TRIAL for > 65535)");
    w.Chars(1, "UNITS", "mm", "Units of the 3D points");
    LabelArrays(&w, 1, "LABELS", c.labels, "Marker labels");
    LabelArrays(&w, 1, "DESCRIPTIONS", std::vector<std::string>(c.labels.size(), ""),
                "Marker descriptions");
    w.Chars(1, "X_SCREEN", "+X", "Axis pointing right on screen");
    w.Chars(1, "Y_SCREEN", "-Y", "Axis pointing up on screen (camera y is down)");
    w.Group(2, "ANALOG", "Analog data parameters");
    w.Int16(2, "USED", {0}, true, "Number of analog channels");
    w.Float(2, "RATE", c.rate_hz, "Analog sample rate, Hz");
    w.Group(3, "TRIAL", "Trial parameters");
    w.Int16(3, "ACTUAL_START_FIELD", Split32(c.first_frame), false,
            "First frame (low word, high word)");
    w.Int16(3, "ACTUAL_END_FIELD", Split32(std::max(last_frame, c.first_frame)), false,
            "Last frame (low word, high word)");
    w.Float(3, "CAMERA_RATE", c.rate_hz, "Camera frame rate, Hz");
    w.Group(4, "MIRRORCAP", "MirrorCap reconstruction");
    LabelArrays(&w, 4, "VIEWS", c.views, "Rig views; camera mask bit i is view i");
    w.Chars(4, "FRAME", c.frame_name, "Coordinate frame: camera, or head:<markers>");
    w.Chars(4, "RESIDUAL_UNITS", "mm",
            "Residual: reprojection RMS scaled to mm at the point's depth");
    int blocks = 0;
    params = w.Finish(&blocks);
    if (pass == 1) Require(blocks == param_blocks, "C3D", "parameter section size changed");
    param_blocks = blocks;
  }
  const int data_start = 2 + param_blocks;
  Require(data_start <= 32767, "C3D", "parameter section too large");

  std::string out;
  out.reserve(static_cast<size_t>(data_start - 1) * kBlock + c.data.size() * 16 + kBlock);
  // Header block (16-bit words, 1-based numbering as in the specification).
  std::string header(kBlock, '\0');
  auto word = [&header](int w, std::int16_t v) { std::memcpy(&header[2 * (w - 1)], &v, 2); };
  auto real = [&header](int w, float v) { std::memcpy(&header[2 * (w - 1)], &v, 4); };
  header[0] = 2;     // word 1, byte 1: first block of the parameter section
  header[1] = 0x50;  // word 1, byte 2: C3D key
  word(2, static_cast<std::int16_t>(n_points));
  word(3, 0);  // analog measurements per frame
  word(4, static_cast<std::int16_t>(std::min(c.first_frame, 65535)));
  word(5, static_cast<std::int16_t>(std::min(std::max(last_frame, c.first_frame), 65535)));
  word(6, 0);  // maximum interpolation gap
  real(7, c.scale);
  word(9, static_cast<std::int16_t>(data_start));
  word(10, 0);  // analog samples per 3D frame
  real(11, c.rate_hz);
  out += header;
  out += params;
  for (const std::array<float, 4>& d : c.data)
    for (float v : d) PutF32(&out, v);
  out.resize((out.size() + kBlock - 1) / kBlock * kBlock, '\0');
  return out;
}

}  // namespace mirrorcap
