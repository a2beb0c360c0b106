// The image-folder scanner: ScanImageFolderNumbering (the listing a session's numbering check
// runs) and OpenReplay on a folder. Input: file names, one per line, up to the first
// "\n====\n"; what follows is the content of the first file (the rest get a copy too), so
// numbering, grouping, header checks and decoding are all reached.
#include <string>

#include "fuzz_util.h"
#include "mirrorcap/capture/frame_source.h"
#include "mirrorcap/capture/image_numbering.h"
#include "mirrorcap/common/errors.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  namespace fs = std::filesystem;
  const fs::path dir = fuzz_util::Scratch() / "frames";
  std::error_code ec;
  fs::remove_all(dir, ec);
  fs::create_directories(dir);
  const auto parts = fuzz_util::Split(fuzz_util::AsText(data, size));
  const std::string_view content = parts.size() > 1 ? parts[1] : std::string_view();
  std::string_view names = parts[0];
  int files = 0;
  while (!names.empty() && files < 64) {
    const size_t nl = names.find('\n');
    std::string name(names.substr(0, nl));
    names.remove_prefix(nl == std::string_view::npos ? names.size() : nl + 1);
    for (char& c : name)
      if (c == '/' || c == '\0') c = '_';
    if (name.empty() || name == "." || name == ".." || name.size() > 200) continue;
    fuzz_util::WriteFile(dir / name, files == 0 ? content : content.substr(0, 64));
    ++files;
  }
  try {
    // The listing alone (what a session's numbering check runs), then the full source.
    (void)mirrorcap::ScanImageFolderNumbering(dir);
  } catch (const mirrorcap::InputError&) {
  }
  try {
    auto source = mirrorcap::OpenReplay(dir);
    (void)source->Describe();
    const int n = source->FrameCount();
    if (n > 1) (void)source->Read(n - 1);
  } catch (const mirrorcap::InputError&) {
  }
  return 0;
}
