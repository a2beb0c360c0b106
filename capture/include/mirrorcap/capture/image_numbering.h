#pragma once
// How an image folder's frames are numbered: frame index = file number - the first file's
// number (docs/layout.md). A session records the first number and the file count when it is
// tracked (session.json's "input_numbering"), so that a folder which later loses its first
// file, which would shift every frame index by one, is refused instead of replayed.
// Thread-safety: reentrant.

#include <filesystem>
#include <optional>
#include <string>

namespace mirrorcap {

class FrameSource;

struct ImageFolderNumbering {
  long long first_number = 0;  // file number of frame 0
  int file_count = 0;          // number of frame files
  std::string first_file;      // the first file's name (for messages; not recorded)
};

// Lists `folder` by OpenReplay's rules (one numbered prefix and extension, unnumbered images
// ignored, contiguous numbers unless allow_numbering_gaps) without decoding any image. Throws
// InputError as OpenReplay does (the folder or file named).
ImageFolderNumbering ScanImageFolderNumbering(const std::filesystem::path& folder,
                                              bool allow_numbering_gaps = false);

// The numbering of a source OpenReplay opened on an image folder; nullopt for a video (or any
// other kind of source).
std::optional<ImageFolderNumbering> ImageFolderNumberingOf(const FrameSource& source);

}  // namespace mirrorcap
