#pragma once
// Bounds on what MirrorCap reads from files, and quoting of input text in error messages.
//
// Every parser refuses input beyond these bounds with a one-line InputError naming the file
// (and the field where it can), instead of crashing, hanging or echoing megabytes back.
// Thread-safety: constants and pure functions, reentrant.

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

namespace mirrorcap {

// JSON files (layout.json, rig.json, session.json, history.json, take.json, ...).
inline constexpr std::uintmax_t kMaxJsonFileBytes = 256u << 20;  // 256 MiB
inline constexpr int kMaxJsonDepth = 64;                          // nested arrays/objects

// Text tables (tracks2d.csv and its base).
inline constexpr std::uintmax_t kMaxCsvFileBytes = 1024ull << 20;  // 1 GiB

// Names and labels (view names, marker labels).
inline constexpr std::size_t kMaxNameLength = 64;

// Images: width x height at most this many pixels, each side at most kMaxImageSide.
inline constexpr std::uint64_t kMaxImagePixels = 1ull << 27;  // 134 Mpx (e.g. 16384 x 8192)
inline constexpr int kMaxImageSide = 32768;

// Input text for an error message: single-quoted, control and non-ASCII bytes written as
// \xNN, cut to `max_chars` characters with the full length given ('abc...' (2000000 bytes)).
std::string QuoteInput(std::string_view text, std::size_t max_chars = 48);

// Reads the width and height from a PNG, JPEG or TIFF header (the first KiB or so; nothing is
// decoded). Returns false when the format is not recognised or the header is cut short.
bool ReadImageHeaderSize(const std::filesystem::path& path, int* width, int* height);

// Throws InputError("<path>: <what> is WxH, more than ... pixels") when the header of the
// image at `path` claims more than kMaxImagePixels pixels or a side over kMaxImageSide. Call
// before decoding (cv::imread would otherwise allocate or assert). Unrecognised headers pass;
// the decoder judges them.
void CheckImageHeaderSize(const std::filesystem::path& path, const std::string& what = "image");

}  // namespace mirrorcap

namespace mirrorcap {

// A name output files may be made from (view names in layout.json and rig.json): 1 to
// kMaxNameLength characters from [A-Za-z0-9_.-], not starting with '.' (so never '.', '..' or
// a hidden file), hence no path separator, NUL or control character. Returns false and sets
// *why ("must be ...") otherwise.
bool IsSafeName(std::string_view name, std::string* why = nullptr);

}  // namespace mirrorcap
