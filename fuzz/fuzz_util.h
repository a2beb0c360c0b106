#pragma once
// Helpers for the libFuzzer targets: a scratch folder per process and writing the input there.
// A target catches InputError (the promised answer to bad input); anything else escaping, a
// crash, a sanitizer report or a timeout is a finding.

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>
#include <vector>

namespace fuzz_util {

inline const std::filesystem::path& Scratch() {
  static const std::filesystem::path dir = [] {
    const auto d = std::filesystem::temp_directory_path() /
                   ("mirrorcap-fuzz-" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    return d;
  }();
  return dir;
}

inline void WriteFile(const std::filesystem::path& p, std::string_view text) {
  std::ofstream(p, std::ios::binary | std::ios::trunc).write(text.data(), static_cast<std::streamsize>(text.size()));
}

inline std::string_view AsText(const uint8_t* data, size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

// Splits `text` at each "\n====\n" (seed files are made that way from several files).
inline std::vector<std::string_view> Split(std::string_view text) {
  std::vector<std::string_view> parts;
  const std::string_view sep = "\n====\n";
  for (;;) {
    const size_t at = text.find(sep);
    parts.push_back(text.substr(0, at));
    if (at == std::string_view::npos) break;
    text.remove_prefix(at + sep.size());
  }
  return parts;
}

}  // namespace fuzz_util
