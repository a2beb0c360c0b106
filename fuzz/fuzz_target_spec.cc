// The calibration target spec (--target chessboard:9x6:20, charuco:...).
#include <string>

#include "fuzz_util.h"
#include "mirrorcap/calib/target.h"
#include "mirrorcap/common/errors.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const mirrorcap::TargetSpec spec = mirrorcap::ParseTargetSpec(std::string(fuzz_util::AsText(data, size)));
    (void)spec.ToString();
  } catch (const mirrorcap::InputError&) {
  }
  return 0;
}
