#pragma once
// Conversion of camera buffers (YUYV, MJPEG, NV12, GREY) to BGR.
//
// The raw formats are converted exactly as MirrorCap's lossless recordings are decoded on
// replay (repacked to planar YUV, then FFmpeg's swscale to BGR24 with the flags OpenCV's
// FFmpeg backend uses), so a frame seen live and the same frame replayed from the recording are
// pixel-identical. MJPEG is decoded by libjpeg-turbo through OpenCV's imdecode, as a JPEG
// image sequence is on replay.
// Thread-safety: reentrant (each thread keeps its own swscale context).

#include <cstddef>
#include <cstdint>
#include <string>

#include <opencv2/core/mat.hpp>

namespace mirrorcap {

// Converts one buffer to CV_8UC3 BGR of `size`. Returns false and says why for a corrupt or
// short buffer or an unsupported format (no exception: this runs on hot paths).
bool ConvertToBgr(const uint8_t* data, size_t bytes, uint32_t fourcc, cv::Size size,
                  int bytes_per_line, cv::Mat* bgr, std::string* why);

// Bytes a buffer of this format needs at least (0 for compressed formats).
size_t MinimumImageBytes(uint32_t fourcc, cv::Size size, int bytes_per_line);

}  // namespace mirrorcap
