#include "mirrorcap/common/input_limits.h"
#include "mirrorcap/common/image_size_limit.h"

#include <algorithm>
#include <array>
#include <cstdio>
#include <fstream>

#include "mirrorcap/common/errors.h"

namespace mirrorcap {
namespace fs = std::filesystem;

std::string QuoteInput(std::string_view text, std::size_t max_chars) {
  std::string out = "'";
  const std::size_t n = std::min(text.size(), max_chars);
  for (std::size_t i = 0; i < n; ++i) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    if (c < 0x20 || c >= 0x7f || c == '\\') {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      out += buf;
    } else {
      out += static_cast<char>(c);
    }
  }
  out += '\'';
  if (text.size() > max_chars) {
    out.insert(out.size() - 1, "...");
    out += " (" + std::to_string(text.size()) + " bytes)";
  }
  return out;
}

namespace {

uint32_t Be(const unsigned char* p, int n) {
  uint32_t v = 0;
  for (int i = 0; i < n; ++i) v = (v << 8) | p[i];
  return v;
}
uint32_t Le(const unsigned char* p, int n) {
  uint32_t v = 0;
  for (int i = n - 1; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}

bool ReadAt(std::ifstream& in, std::uint64_t offset, unsigned char* buf, std::size_t n) {
  in.clear();
  in.seekg(static_cast<std::streamoff>(offset));
  if (!in) return false;
  in.read(reinterpret_cast<char*>(buf), static_cast<std::streamsize>(n));
  return static_cast<std::size_t>(in.gcount()) == n;
}

bool JpegSize(std::ifstream& in, uint32_t* w, uint32_t* h) {
  std::uint64_t pos = 2;
  for (int segments = 0; segments < 4096; ++segments) {
    unsigned char m[4];
    if (!ReadAt(in, pos, m, 2)) return false;
    if (m[0] != 0xFF) return false;
    const unsigned char marker = m[1];
    if (marker == 0xFF) {  // fill byte
      ++pos;
      continue;
    }
    if (marker == 0xD8 || (marker >= 0xD0 && marker <= 0xD7) || marker == 0x01) {
      pos += 2;
      continue;
    }
    if (marker == 0xD9 || marker == 0xDA) return false;  // end or scan before any frame header
    if (!ReadAt(in, pos + 2, m, 2)) return false;
    const uint32_t len = Be(m, 2);
    if (len < 2) return false;
    const bool sof = marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 &&
                     marker != 0xCC;
    if (sof) {
      unsigned char f[5];
      if (!ReadAt(in, pos + 4, f, 5)) return false;
      *h = Be(f + 1, 2);
      *w = Be(f + 3, 2);
      return true;
    }
    pos += 2 + len;
  }
  return false;
}

bool TiffSize(std::ifstream& in, bool little, uint32_t* w, uint32_t* h) {
  auto num = [&](const unsigned char* p, int n) { return little ? Le(p, n) : Be(p, n); };
  unsigned char b[12];
  if (!ReadAt(in, 4, b, 4)) return false;
  const uint32_t ifd = num(b, 4);
  if (!ReadAt(in, ifd, b, 2)) return false;
  const uint32_t count = std::min<uint32_t>(num(b, 2), 4096);
  bool have_w = false, have_h = false;
  for (uint32_t i = 0; i < count && !(have_w && have_h); ++i) {
    if (!ReadAt(in, static_cast<std::uint64_t>(ifd) + 2 + 12ull * i, b, 12)) return false;
    const uint32_t tag = num(b, 2), type = num(b + 2, 2);
    if (tag != 256 && tag != 257) continue;
    const uint32_t v = type == 3 ? num(b + 8, 2) : type == 4 ? num(b + 8, 4) : 0;
    if (tag == 256) *w = v, have_w = true;
    else *h = v, have_h = true;
  }
  return have_w && have_h;
}

}  // namespace

bool ReadImageHeaderSize(const fs::path& path, int* width, int* height) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  unsigned char head[24] = {};
  in.read(reinterpret_cast<char*>(head), sizeof head);
  const std::size_t got = static_cast<std::size_t>(in.gcount());
  uint32_t w = 0, h = 0;
  bool ok = false;
  static constexpr unsigned char kPng[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (got >= 24 && std::equal(kPng, kPng + 8, head) && std::equal(head + 12, head + 16, "IHDR")) {
    w = Be(head + 16, 4);
    h = Be(head + 20, 4);
    ok = true;
  } else if (got >= 4 && head[0] == 0xFF && head[1] == 0xD8) {
    ok = JpegSize(in, &w, &h);
  } else if (got >= 8 && ((head[0] == 'I' && head[1] == 'I' && head[2] == 42 && head[3] == 0) ||
                          (head[0] == 'M' && head[1] == 'M' && head[2] == 0 && head[3] == 42))) {
    ok = TiffSize(in, head[0] == 'I', &w, &h);
  }
  if (!ok) return false;
  // Report sizes beyond int as INT_MAX-ish sentinels rather than wrapping.
  *width = w > 0x7fffffffu ? 0x7fffffff : static_cast<int>(w);
  *height = h > 0x7fffffffu ? 0x7fffffff : static_cast<int>(h);
  return true;
}

void CheckImageSizeLimit(long long width, long long height, const std::string& where,
                         const std::string& what, const std::string& source) {
  // Sides are checked first, so the product of two bounded sides cannot overflow.
  if (width > kMaxImageSide || height > kMaxImageSide ||
      static_cast<std::uint64_t>(std::max(width, 0LL)) * static_cast<std::uint64_t>(std::max(height, 0LL)) >
          kMaxImagePixels) {
    throw InputError(where + ": " + what + " is " + std::to_string(width) + "x" +
                     std::to_string(height) + " pixels (" + source + "), more than the limit of " +
                     std::to_string(kMaxImagePixels) + " pixels or " +
                     std::to_string(kMaxImageSide) + " per side");
  }
}

void CheckImageHeaderSize(const fs::path& path, const std::string& what) {
  int w = 0, h = 0;
  if (!ReadImageHeaderSize(path, &w, &h)) return;
  CheckImageSizeLimit(w, h, path.string(), what, "header");
}

}  // namespace mirrorcap

namespace mirrorcap {

bool IsSafeName(std::string_view name, std::string* why) {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (name.empty()) return fail("is empty");
  if (name.size() > kMaxNameLength)
    return fail("is longer than " + std::to_string(kMaxNameLength) + " characters");
  for (char c : name) {
    const bool ok = (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') ||
                    c == '_' || c == '-' || c == '.';
    if (!ok) return fail("may hold only letters, digits, '_', '-' and '.'");
  }
  if (name.front() == '.') return fail("must not start with '.'");
  return true;
}

}  // namespace mirrorcap
