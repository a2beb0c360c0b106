#pragma once
// Helpers shared by the test programs: per-process scratch folders (ctest -j runs programs in
// parallel), reading a file whole, and running the mirrorcap CLI or a shell line. Needs the
// MIRRORCAP_BINARY_DIR definition every test program gets (tests/CMakeLists.txt).

#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace test_util {

// <build>/test_tmp/<name>_<pid>, emptied and created.
inline std::filesystem::path ScratchDir(const std::string& name) {
  const std::filesystem::path dir = std::filesystem::path(MIRRORCAP_BINARY_DIR) / "test_tmp" /
                                    (name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

inline std::string ReadFile(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

inline std::string MirrorcapBinary() { return std::string(MIRRORCAP_BINARY_DIR) + "/mirrorcap"; }

struct ShellResult {
  int code = -1;    // exit status; -1 if it did not exit normally
  std::string out;  // stdout and stderr together
};

// Runs a shell command line (environment inherited, e.g. LD_PRELOAD).
inline ShellResult Shell(const std::string& line) {
  ShellResult r;
  FILE* p = ::popen(("{ " + line + "; } 2>&1").c_str(), "r");
  if (!p) return r;
  char buf[4096];
  while (size_t n = std::fread(buf, 1, sizeof buf, p)) r.out.append(buf, n);
  const int status = ::pclose(p);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

struct CliRun {
  int code = -1;
  std::string out, err;  // stdout, stderr
};

// Runs `mirrorcap <args>` with stdout and stderr kept apart (in files under `dir`).
inline CliRun RunMirrorcap(const std::string& args, const std::filesystem::path& dir) {
  const std::filesystem::path out = dir / "stdout.txt", err = dir / "stderr.txt";
  const int status = std::system((MirrorcapBinary() + " " + args + " >" + out.string() + " 2>" +
                                  err.string()).c_str());
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, ReadFile(out), ReadFile(err)};
}

}  // namespace test_util
