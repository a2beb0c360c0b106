#pragma once
// Helpers shared by the live capture tests.

#include <dlfcn.h>
#include <unistd.h>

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
