#include "mirrorcap/common/atomic_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <string_view>
#include <vector>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "mirrorcap/common/errors.h"
#include "mirrorcap/common/input_limits.h"

namespace mirrorcap {
namespace fs = std::filesystem;

namespace {

fs::path TempPathFor(const fs::path& path) {
  fs::path tmp = path;
  // Keep the extension last so writers that pick a format from it (cv::imwrite) still work.
  tmp.replace_filename(".tmp-" + std::to_string(::getpid()) + "-" +
                       path.filename().string());
  return tmp;
}

// fsync the file so the rename cannot expose an empty file after a power cut.
void SyncFile(const fs::path& path) {
  int fd = ::open(path.c_str(), O_RDONLY);
  if (fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
}

}  // namespace

void WriteFileAtomicWith(const fs::path& path,
                         const std::function<void(const fs::path& tmp)>& write) {
  if (path.has_parent_path() && !fs::exists(path.parent_path())) {
    throw InputError(path.string() + ": folder " + path.parent_path().string() +
                     " does not exist");
  }
  const fs::path tmp = TempPathFor(path);
  try {
    write(tmp);
    if (!fs::exists(tmp)) throw InputError(path.string() + ": writer produced no file");
    SyncFile(tmp);
    std::error_code ec;
    fs::rename(tmp, path, ec);
    if (ec) throw InputError(path.string() + ": cannot rename temporary file: " + ec.message());
  } catch (...) {
    std::error_code ignored;
    fs::remove(tmp, ignored);
    throw;
  }
}

void WriteFileAtomic(const fs::path& path, const std::string& contents) {
  WriteFileAtomicWith(path, [&](const fs::path& tmp) {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw InputError(path.string() + ": cannot open for writing: " + std::strerror(errno));
    out.write(contents.data(), static_cast<std::streamsize>(contents.size()));
    out.flush();
    if (!out) throw InputError(path.string() + ": write failed (disk full?)");
  });
}

void WriteJsonAtomic(const fs::path& path, const nlohmann::json& value) {
  WriteFileAtomic(path, value.dump(2) + "\n");
}

namespace {

// One pass over the text before nlohmann parses it: refuses nesting deeper than kMaxJsonDepth
// (nlohmann's dump, used in messages, recurses) and numbers beyond double range (nlohmann
// throws out_of_range naming no field), naming the field path and line. Text that is not
// JSON passes through to the parser, which reports it.
std::string ScanJson(std::string_view s) {
  struct Level {
    bool array;
    std::size_t index;
    std::string key;
  };
  std::vector<Level> stack;
  int line = 1;
  bool expect_key = false;
  auto path = [&] {
    std::string p;
    for (const Level& l : stack) {
      if (l.array) {
        p += "[" + std::to_string(l.index) + "]";
      } else if (!l.key.empty()) {
        if (!p.empty()) p += '.';
        p += l.key;
      }
    }
    return p.empty() ? std::string("top level") : "field " + QuoteInput(p, 96);
  };
  for (std::size_t i = 0; i < s.size();) {
    const char c = s[i];
    if (c == '\n') {
      ++line;
      ++i;
    } else if (c == '{' || c == '[') {
      if (static_cast<int>(stack.size()) >= kMaxJsonDepth)
        return "line " + std::to_string(line) + ": " + path() + " nests deeper than " +
               std::to_string(kMaxJsonDepth) + " levels";
      stack.push_back({c == '[', 0, {}});
      expect_key = c == '{';
      ++i;
    } else if (c == '}' || c == ']') {
      if (!stack.empty()) stack.pop_back();
      expect_key = false;
      ++i;
    } else if (c == ',') {
      if (!stack.empty()) {
        if (stack.back().array) ++stack.back().index;
        else expect_key = true;
      }
      ++i;
    } else if (c == '"') {
      std::size_t j = i + 1;
      while (j < s.size() && s[j] != '"') j += s[j] == '\\' ? 2 : 1;
      if (expect_key && !stack.empty() && !stack.back().array) {
        stack.back().key.assign(s.substr(i + 1, std::min<std::size_t>(j - i - 1, 64)));
        expect_key = false;
      }
      i = j + 1;
    } else if (c == '-' || (c >= '0' && c <= '9')) {
      std::size_t j = i;
      bool exponent = false;
      while (j < s.size() && std::strchr("+-0123456789.eE", s[j]) != nullptr && s[j] != '\0') {
        exponent |= s[j] == 'e' || s[j] == 'E';
        ++j;
      }
      if (exponent || j - i > 300) {
        const std::string number(s.substr(i, j - i));
        if (!std::isfinite(std::strtod(number.c_str(), nullptr)))
          return "line " + std::to_string(line) + ": " + path() + ": number " +
                 QuoteInput(number) + " is beyond the range of a double";
      }
      i = j;
    } else {
      ++i;
    }
  }
  return {};
}

}  // namespace

nlohmann::json ReadJsonFile(const fs::path& path) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) throw InputError(path.string() + ": is a folder, not a JSON file");
  const std::uintmax_t size = fs::file_size(path, ec);
  if (!ec && size > kMaxJsonFileBytes)
    throw InputError(path.string() + ": " + std::to_string(size) +
                     " bytes, more than the limit of " + std::to_string(kMaxJsonFileBytes) +
                     " for a JSON file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path.string() + ": cannot open (missing or unreadable)");
  std::stringstream buffer;
  buffer << in.rdbuf();
  const std::string text = buffer.str();
  if (const std::string why = ScanJson(text); !why.empty())
    throw InputError(path.string() + ": " + why);
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    // nlohmann's message quotes the last token read; keep it one short line.
    std::string what = e.what();
    if (what.size() > 240) what = what.substr(0, 240) + "...";
    for (char& ch : what)
      if (static_cast<unsigned char>(ch) < 0x20) ch = ' ';
    throw InputError(path.string() + ": invalid JSON: " + what);
  }
}

}  // namespace mirrorcap
