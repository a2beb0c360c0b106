// rig.json through LoadRig, and the same file as an --intrinsics camera file.
#include <nlohmann/json.hpp>

#include "fuzz_util.h"
#include "mirrorcap/calib/rig.h"
#include "mirrorcap/common/errors.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto path = fuzz_util::Scratch() / "rig.json";
  fuzz_util::WriteFile(path, fuzz_util::AsText(data, size));
  try {
    const mirrorcap::Rig rig = mirrorcap::LoadRig(path);
    (void)mirrorcap::RigToJson(rig).dump();
    for (size_t v = 0; v < rig.views.size(); ++v) (void)rig.Project(static_cast<int>(v), {10, 20, 500});
  } catch (const mirrorcap::InputError&) {
  }
  try {
    (void)mirrorcap::LoadIntrinsicsFile(path);
  } catch (const mirrorcap::InputError&) {
  }
  return 0;
}
