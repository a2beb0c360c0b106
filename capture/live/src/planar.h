#pragma once
// Planar repacking of raw camera buffers, shared by the BGR converter and the lossless
// recorder so that both see the same samples. Private to mirrorcap_live.
// Thread-safety: reentrant.

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core/types.hpp>

extern "C" {
#include <libavutil/pixfmt.h>
}

namespace mirrorcap::live_internal {

// One image in an FFmpeg planar pixel format (yuv422p, yuv420p or gray), tightly packed.
struct PlanarImage {
  AVPixelFormat format = AV_PIX_FMT_NONE;
  cv::Size size;
  std::vector<uint8_t> storage;
  uint8_t* planes[4] = {nullptr, nullptr, nullptr, nullptr};
  int linesize[4] = {0, 0, 0, 0};
};

// The planar format a raw fourcc is stored in: YUYV -> yuv422p, NV12 -> yuv420p,
// GREY -> gray; AV_PIX_FMT_NONE for anything else.
AVPixelFormat PlanarFormatFor(uint32_t fourcc);

// Repacks `data` (a YUYV, NV12 or GREY buffer) losslessly. False and *why on a short buffer.
bool RepackToPlanar(const uint8_t* data, size_t bytes, uint32_t fourcc, cv::Size size,
                    int bytes_per_line, PlanarImage* out, std::string* why);

}  // namespace mirrorcap::live_internal
