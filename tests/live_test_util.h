#pragma once
// Helpers shared by the live capture tests.

#include <dlfcn.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <initializer_list>
#include <map>
#include <string>

#include <gtest/gtest.h>

#include "mirrorcap/common/errors.h"
#include "test_util.h"

namespace live_test {

inline constexpr const char* kFakeDevice = "/dev/fake-video0";

inline bool EmulationLoaded() { return dlsym(RTLD_DEFAULT, "mirrorcap_fake_v4l2_loaded") != nullptr; }

// For a test program's main: re-executes the program with the V4L2 emulation (`library`) in
// LD_PRELOAD unless it is loaded already, so the tests run the same from ctest and by hand.
// Returns only if no re-execution was needed (or one already happened); exits 1 if execv fails.
inline void PreloadEmulationOrReexec(const char* library, char** argv) {
  if (EmulationLoaded() || std::getenv("MIRRORCAP_LIVE_REEXEC")) return;
  std::string preload = library;
  if (const char* old = std::getenv("LD_PRELOAD")) preload += std::string(":") + old;
  setenv("LD_PRELOAD", preload.c_str(), 1);
  setenv("MIRRORCAP_LIVE_REEXEC", "1", 1);
  execv("/proc/self/exe", argv);
  std::perror("cannot re-execute with the V4L2 emulation");
  std::exit(1);
}

// Sets FAKE_V4L2_* variables for one test and restores them afterwards. The emulated device
// reads them when it is opened.
class FakeEnv {
 public:
  explicit FakeEnv(std::initializer_list<std::pair<std::string, std::string>> list) {
    std::map<std::string, std::string> vars(list.begin(), list.end());
    static const char* kAll[] = {"FAKE_V4L2_FORMATS", "FAKE_V4L2_SIZES", "FAKE_V4L2_FPS",
                                 "FAKE_V4L2_MIN_BUFFERS", "FAKE_V4L2_MAX_BUFFERS",
                                 "FAKE_V4L2_PAD_BYTES", "FAKE_V4L2_SOURCE",
                                 "FAKE_V4L2_PATTERN_FRAMES", "FAKE_V4L2_SKIP_SEQ",
                                 "FAKE_V4L2_VANISH_AFTER", "FAKE_V4L2_NO_AUTO"};
    for (const char* k : kAll) unsetenv(k);
    for (const auto& [k, v] : vars) setenv(k.c_str(), v.c_str(), 1);
    vars_ = std::move(vars);
  }
  FakeEnv(const FakeEnv&) = delete;
  FakeEnv& operator=(const FakeEnv&) = delete;
  ~FakeEnv() {
    for (const auto& [k, v] : vars_) unsetenv(k.c_str());
  }

 private:
  std::map<std::string, std::string> vars_;
};

inline std::filesystem::path TempDir(const std::string& name) {
  return test_util::ScratchDir("live_" + name);
}

inline void ExpectInputError(const std::function<void()>& f, const std::string& needle) {
  try {
    f();
    ADD_FAILURE() << "expected an InputError mentioning '" << needle << "'";
  } catch (const mirrorcap::InputError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

}  // namespace live_test
