// One history.json edit through ReadJsonFile and EditFromJson (and back to JSON).
#include <nlohmann/json.hpp>

#include "fuzz_util.h"
#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/tracking/corrections.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto path = fuzz_util::Scratch() / "edit.json";
  fuzz_util::WriteFile(path, fuzz_util::AsText(data, size));
  try {
    const nlohmann::json j = mirrorcap::ReadJsonFile(path);
    const mirrorcap::Edit e = mirrorcap::EditFromJson(j, "history.json: undo[0]");
    (void)mirrorcap::EditToJson(e).dump();
  } catch (const mirrorcap::InputError&) {
  }
  return 0;
}
