// Test main for live_test: makes sure the V4L2 emulation is loaded (LD_PRELOAD), re-executing
// the program with it when it is not, so the tests run the same from ctest and by hand.

#include <dlfcn.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <string>

#include <gtest/gtest.h>

int main(int argc, char** argv) {
  if (!dlsym(RTLD_DEFAULT, "mirrorcap_fake_v4l2_loaded") && !std::getenv("MIRRORCAP_LIVE_REEXEC")) {
    std::string preload = MIRRORCAP_FAKE_V4L2_LIB;
    if (const char* old = std::getenv("LD_PRELOAD")) preload += std::string(":") + old;
    setenv("LD_PRELOAD", preload.c_str(), 1);
    setenv("MIRRORCAP_LIVE_REEXEC", "1", 1);
    execv("/proc/self/exe", argv);
    std::perror("live_test: cannot re-execute with the V4L2 emulation");
    return 1;
  }
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
