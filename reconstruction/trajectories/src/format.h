#pragma once
// Internal: locale-independent number formatting for the text exports (a GUI may set a
// locale whose decimal mark is a comma; printf would follow it, std::to_chars does not).

#include <charconv>
#include <string>

namespace mirrorcap::internal {

inline void AppendFixed(std::string* out, double value, int decimals) {
  char buf[64];
  const auto res = std::to_chars(buf, buf + sizeof(buf), value, std::chars_format::fixed, decimals);
  out->append(buf, res.ptr);
}

inline void AppendInt(std::string* out, long long value) {
  char buf[32];
  const auto res = std::to_chars(buf, buf + sizeof(buf), value);
  out->append(buf, res.ptr);
}

}  // namespace mirrorcap::internal
