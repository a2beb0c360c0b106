// LoadSession over a scratch folder. The input is the session's files joined by "\n====\n":
// session.json, layout.json, tracks2d.csv, tracks2d.base.csv, history.json, rig.json (missing
// parts are absent files; an empty part an empty file).
#include <nlohmann/json.hpp>

#include "fuzz_util.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/tracking/session.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  namespace fs = std::filesystem;
  static const char* kFiles[] = {"session.json",      "layout.json",  "tracks2d.csv",
                                 "tracks2d.base.csv", "history.json", "rig.json"};
  const fs::path dir = fuzz_util::Scratch() / "session";
  std::error_code ec;
  fs::remove_all(dir, ec);
  fs::create_directories(dir);
  const auto parts = fuzz_util::Split(fuzz_util::AsText(data, size));
  for (size_t i = 0; i < parts.size() && i < 6; ++i) fuzz_util::WriteFile(dir / kFiles[i], parts[i]);
  try {
    const mirrorcap::SessionData s = mirrorcap::LoadSession(dir);
    (void)s.tracks.All();
  } catch (const mirrorcap::InputError&) {
  }
  return 0;
}
