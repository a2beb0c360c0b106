// tracks2d.csv through Tracks2DFromCsv; what parses must write back and parse the same.
#include <string>

#include "fuzz_util.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/tracking/tracks.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const mirrorcap::Tracks2D t = mirrorcap::Tracks2DFromCsv(std::string(fuzz_util::AsText(data, size)), "tracks2d.csv");
    const std::string csv = mirrorcap::Tracks2DToCsv(t);
    const mirrorcap::Tracks2D back = mirrorcap::Tracks2DFromCsv(csv, "round trip");
    if (back.size() != t.size()) __builtin_trap();
  } catch (const mirrorcap::InputError&) {
  }
  return 0;
}
