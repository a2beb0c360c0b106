// Test main for live_test: makes sure the V4L2 emulation is loaded (LD_PRELOAD), re-executing
// the program with it when it is not, so the tests run the same from ctest and by hand.

#include <gtest/gtest.h>

#include "live_test_util.h"

int main(int argc, char** argv) {
  live_test::PreloadEmulationOrReexec(MIRRORCAP_FAKE_V4L2_LIB, argv);
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
