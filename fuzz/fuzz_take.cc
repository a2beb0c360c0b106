// take.json (the live recorder's metadata). The library only writes it; its one reader is
// ReadJsonFile (tools, tests, a GUI listing takes), fuzzed here with the fields a reader uses.
#include <nlohmann/json.hpp>

#include "fuzz_util.h"
#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/common/errors.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto path = fuzz_util::Scratch() / "take.json";
  fuzz_util::WriteFile(path, fuzz_util::AsText(data, size));
  try {
    const nlohmann::json j = mirrorcap::ReadJsonFile(path);
    (void)j.dump();  // bounded depth: never a stack overflow
    if (j.is_object() && j.contains("status") && j["status"].is_string()) (void)j["status"].get<std::string>();
  } catch (const mirrorcap::InputError&) {
  }
  return 0;
}
