#include "mirrorcap/common/atomic_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "mirrorcap/common/errors.h"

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

nlohmann::json ReadJsonFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path.string() + ": cannot open (missing or unreadable)");
  std::stringstream buffer;
  buffer << in.rdbuf();
  try {
    return nlohmann::json::parse(buffer.str());
  } catch (const nlohmann::json::parse_error& e) {
    throw InputError(path.string() + ": invalid JSON: " + e.what());
  }
}

}  // namespace mirrorcap
