// layout.json through LoadLayout (ReadJsonFile's bounds, then field and polygon checks).
#include <nlohmann/json.hpp>

#include "fuzz_util.h"
#include "mirrorcap/capture/view_layout.h"
#include "mirrorcap/common/errors.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto path = fuzz_util::Scratch() / "layout.json";
  fuzz_util::WriteFile(path, fuzz_util::AsText(data, size));
  try {
    const mirrorcap::ViewLayout layout = mirrorcap::LoadLayout(path);
    // A valid layout must survive what every command does with it.
    for (size_t v = 0; v < layout.views.size(); ++v) (void)mirrorcap::ViewMask(layout, static_cast<int>(v));
    (void)mirrorcap::LayoutToJson(layout).dump();
  } catch (const mirrorcap::InputError&) {
  }
  return 0;
}
