#pragma once
// The one test of a claimed image size against the pixel limits of input_limits.h
// (kMaxImagePixels, kMaxImageSide), for readers that learn a size before allocating for it:
// image file headers (CheckImageHeaderSize) and video streams (the libav reader).
// Thread-safety: reentrant.

#include <string>

#include "mirrorcap/common/input_limits.h"

namespace mirrorcap {

// Throws InputError("<where>: <what> is WxH pixels (<source>), more than the limit of ...")
// when width x height exceeds kMaxImagePixels or a side exceeds kMaxImageSide. `source` says
// where the size was read ("header", "stream parameters").
void CheckImageSizeLimit(long long width, long long height, const std::string& where,
                         const std::string& what, const std::string& source);

}  // namespace mirrorcap
