#pragma once
// Test-only readers for the C3D and TRC exports, written from the published formats
// (c3d.org user guide; OpenSim's TRC description) independently of the writers' code, so the
// round trip checks the files, not the writer against itself.

#include <cstdint>
#include <cstring>
#include <map>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "mirrorcap/trajectories/export.h"

namespace mirrorcap::testing {

struct C3dParameter {
  int type = 0;               // -1 char, 1 byte, 2 int16, 4 float
  std::vector<int> dims;
  std::string data;           // raw bytes
  std::string description;
  std::int16_t I16(size_t i = 0) const {
    std::int16_t v;
    std::memcpy(&v, data.data() + 2 * i, 2);
    return v;
  }
  float F32() const {
    float v;
    std::memcpy(&v, data.data(), 4);
    return v;
  }
  std::string Text() const { return data; }
  std::vector<std::string> Strings() const {  // 2D char array, trailing spaces trimmed
    std::vector<std::string> out;
    if (dims.size() != 2) throw std::runtime_error("not a 2D char array");
    for (int i = 0; i < dims[1]; ++i) {
      std::string s = data.substr(static_cast<size_t>(i) * dims[0], dims[0]);
      while (!s.empty() && s.back() == ' ') s.pop_back();
      out.push_back(s);
    }
    return out;
  }
};

struct C3dFile {
  std::vector<std::int16_t> header;  // 256 words
  int parameter_block = 0, processor = 0, parameter_blocks = 0;
  std::map<std::string, std::string> group_descriptions;
  std::map<std::string, C3dParameter> parameters;  // "GROUP:NAME"
  C3dPoints points;
  const C3dParameter& P(const std::string& key) const {
    auto it = parameters.find(key);
    if (it == parameters.end()) throw std::runtime_error("missing parameter " + key);
    return it->second;
  }
};

inline C3dFile ReadC3d(const std::string& bytes) {
  auto fail = [](const std::string& m) { throw std::runtime_error("C3D: " + m); };
  if (bytes.size() < 1024 || bytes.size() % 512 != 0) fail("size is not whole blocks");
  C3dFile f;
  f.header.resize(256);
  std::memcpy(f.header.data(), bytes.data(), 512);
  f.parameter_block = static_cast<unsigned char>(bytes[0]);
  if (static_cast<unsigned char>(bytes[1]) != 0x50) fail("key byte is not 0x50");
  const size_t ps = static_cast<size_t>(f.parameter_block - 1) * 512;
  f.parameter_blocks = static_cast<unsigned char>(bytes[ps + 2]);
  f.processor = static_cast<unsigned char>(bytes[ps + 3]);
  if (f.processor != 84) fail("not Intel format");
  std::map<int, std::string> groups;
  size_t pos = ps + 4;
  const size_t end = ps + static_cast<size_t>(f.parameter_blocks) * 512;
  while (pos < end) {
    const int nchars = std::abs(static_cast<signed char>(bytes[pos]));
    const int id = static_cast<signed char>(bytes[pos + 1]);
    if (nchars == 0) break;
    const std::string name = bytes.substr(pos + 2, nchars);
    const size_t off_at = pos + 2 + nchars;
    std::int16_t offset;
    std::memcpy(&offset, bytes.data() + off_at, 2);
    size_t p = off_at + 2;
    if (id < 0) {
      groups[-id] = name;
      const int dlen = static_cast<unsigned char>(bytes[p]);
      f.group_descriptions[name] = bytes.substr(p + 1, dlen);
    } else {
      C3dParameter par;
      par.type = static_cast<signed char>(bytes[p]);
      const int ndims = static_cast<unsigned char>(bytes[p + 1]);
      p += 2;
      size_t count = 1;
      for (int d = 0; d < ndims; ++d) {
        par.dims.push_back(static_cast<unsigned char>(bytes[p + d]));
        count *= par.dims.back();
      }
      p += ndims;
      const size_t size = count * static_cast<size_t>(std::abs(par.type));
      par.data = bytes.substr(p, size);
      p += size;
      const int dlen = static_cast<unsigned char>(bytes[p]);
      par.description = bytes.substr(p + 1, dlen);
      if (!groups.count(id)) fail("parameter " + name + " before its group");
      f.parameters[groups[id] + ":" + name] = par;
    }
    if (offset == 0) break;
    pos = off_at + offset;
  }
  C3dPoints& c = f.points;
  const int used = f.P("POINT:USED").I16();
  for (int chunk = 1;; ++chunk) {
    const std::string key = chunk == 1 ? "POINT:LABELS" : "POINT:LABELS" + std::to_string(chunk);
    if (!f.parameters.count(key)) break;
    for (const std::string& s : f.P(key).Strings()) c.labels.push_back(s);
  }
  if (static_cast<int>(c.labels.size()) != used) fail("label count differs from POINT:USED");
  c.views = f.P("MIRRORCAP:VIEWS").Strings();
  c.frame_name = f.P("MIRRORCAP:FRAME").Text();
  c.rate_hz = f.P("POINT:RATE").F32();
  c.scale = f.P("POINT:SCALE").F32();
  auto field = [&](const std::string& key) {
    const C3dParameter& p = f.P(key);
    return static_cast<int>(static_cast<std::uint16_t>(p.I16(0)) |
                            (static_cast<std::uint32_t>(static_cast<std::uint16_t>(p.I16(1))) << 16));
  };
  c.first_frame = field("TRIAL:ACTUAL_START_FIELD");
  c.frame_count = field("TRIAL:ACTUAL_END_FIELD") - c.first_frame + 1;
  if (c.frame_count == 1 && static_cast<std::uint16_t>(f.P("POINT:FRAMES").I16()) == 0)
    c.frame_count = 0;
  // Header consistency.
  if (f.header[1] != used) fail("header word 2 differs from POINT:USED");
  if (f.header[8] != f.P("POINT:DATA_START").I16()) fail("header word 9 differs from DATA_START");
  float hs, hr;
  std::memcpy(&hs, &f.header[6], 4);
  std::memcpy(&hr, &f.header[10], 4);
  if (hs != c.scale || hr != c.rate_hz) fail("header scale/rate differ from POINT:SCALE/RATE");
  if (f.P("POINT:DATA_START").I16() != 2 + f.parameter_blocks) fail("data does not follow params");
  const size_t data_at = static_cast<size_t>(f.P("POINT:DATA_START").I16() - 1) * 512;
  const size_t n = static_cast<size_t>(c.frame_count) * used;
  if (data_at + n * 16 > bytes.size()) fail("data section truncated");
  c.data.resize(n);
  std::memcpy(c.data.data(), bytes.data() + data_at, n * 16);
  return f;
}

struct TrcFile {
  std::string path_line_name;
  std::map<std::string, std::string> header;  // the 8 keys -> values
  std::vector<std::string> markers;
  std::vector<int> frame_numbers;
  std::vector<double> times;
  // [frame][marker] -> position or nullopt (empty fields)
  std::vector<std::vector<std::optional<Eigen::Vector3d>>> points;
};

inline std::vector<std::string> SplitTabs(const std::string& line) {
  std::vector<std::string> out;
  size_t start = 0;
  while (true) {
    const size_t tab = line.find('\t', start);
    out.push_back(line.substr(start, tab == std::string::npos ? std::string::npos : tab - start));
    if (tab == std::string::npos) break;
    start = tab + 1;
  }
  return out;
}

inline TrcFile ReadTrc(const std::string& text) {
  auto fail = [](const std::string& m) { throw std::runtime_error("TRC: " + m); };
  std::istringstream in(text);
  std::string line;
  TrcFile t;
  std::getline(in, line);
  auto f = SplitTabs(line);
  if (f.size() != 4 || f[0] != "PathFileType" || f[1] != "4" || f[2] != "(X/Y/Z)") fail("line 1");
  t.path_line_name = f[3];
  std::getline(in, line);
  const auto keys = SplitTabs(line);
  std::getline(in, line);
  const auto values = SplitTabs(line);
  if (keys.size() != 8 || values.size() != 8) fail("header keys/values");
  for (int i = 0; i < 8; ++i) t.header[keys[i]] = values[i];
  std::getline(in, line);
  f = SplitTabs(line);
  if (f.size() < 2 || f[0] != "Frame#" || f[1] != "Time") fail("marker line");
  for (size_t i = 2; i < f.size(); i += 3) {
    if (!f[i].empty()) t.markers.push_back(f[i]);
  }
  std::getline(in, line);  // X1 Y1 Z1 ...
  f = SplitTabs(line);
  if (f.size() != 2 + 3 * t.markers.size()) fail("coordinate line");
  std::getline(in, line);
  if (!line.empty()) fail("no blank line before the data");
  while (std::getline(in, line)) {
    f = SplitTabs(line);
    if (f.size() != 2 + 3 * t.markers.size()) fail("row width");
    t.frame_numbers.push_back(std::stoi(f[0]));
    t.times.push_back(std::stod(f[1]));
    std::vector<std::optional<Eigen::Vector3d>> row;
    for (size_t m = 0; m < t.markers.size(); ++m) {
      const std::string& x = f[2 + 3 * m];
      const std::string& y = f[3 + 3 * m];
      const std::string& z = f[4 + 3 * m];
      if (x.empty() && y.empty() && z.empty()) {
        row.push_back(std::nullopt);
      } else {
        if (x.empty() || y.empty() || z.empty()) fail("partly empty point");
        row.push_back(Eigen::Vector3d(std::stod(x), std::stod(y), std::stod(z)));
      }
    }
    t.points.push_back(row);
  }
  return t;
}

}  // namespace mirrorcap::testing
