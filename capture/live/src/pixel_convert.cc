#include "mirrorcap/live/pixel_convert.h"

#include <cstring>

#include <opencv2/imgcodecs.hpp>

#include "mirrorcap/live/live_camera.h"
#include "planar.h"

extern "C" {
#include <libswscale/swscale.h>
}

namespace mirrorcap {
namespace live_internal {

AVPixelFormat PlanarFormatFor(uint32_t fourcc) {
  if (fourcc == kFourccYuyv) return AV_PIX_FMT_YUV422P;
  if (fourcc == kFourccNv12) return AV_PIX_FMT_YUV420P;
  if (fourcc == kFourccGrey) return AV_PIX_FMT_GRAY8;
  return AV_PIX_FMT_NONE;
}

bool RepackToPlanar(const uint8_t* data, size_t bytes, uint32_t fourcc, cv::Size size,
                    int bytes_per_line, PlanarImage* out, std::string* why) {
  const int w = size.width, h = size.height;
  const size_t need = MinimumImageBytes(fourcc, size, bytes_per_line);
  if (need == 0 || PlanarFormatFor(fourcc) == AV_PIX_FMT_NONE) {
    *why = "format " + FourccToString(fourcc) + " is not a raw format MirrorCap repacks";
    return false;
  }
  if (bytes < need) {
    *why = "short buffer: " + std::to_string(bytes) + " bytes, " + std::to_string(need) +
           " needed for " + FourccToString(fourcc) + " " + std::to_string(w) + "x" +
           std::to_string(h);
    return false;
  }
  out->format = PlanarFormatFor(fourcc);
  out->size = size;
  const int cw = (fourcc == kFourccGrey) ? 0 : w / 2;
  const int ch = (fourcc == kFourccNv12) ? h / 2 : (fourcc == kFourccGrey ? 0 : h);
  out->storage.resize(static_cast<size_t>(w) * h + 2 * static_cast<size_t>(cw) * ch);
  out->planes[0] = out->storage.data();
  out->linesize[0] = w;
  out->planes[1] = cw ? out->planes[0] + static_cast<size_t>(w) * h : nullptr;
  out->planes[2] = cw ? out->planes[1] + static_cast<size_t>(cw) * ch : nullptr;
  out->linesize[1] = out->linesize[2] = cw;
  const int stride = bytes_per_line;
  if (fourcc == kFourccGrey) {
    for (int y = 0; y < h; ++y) std::memcpy(out->planes[0] + y * w, data + y * stride, w);
  } else if (fourcc == kFourccYuyv) {
    // Deinterleave Y0 U Y1 V; no library call does exactly this split without converting.
    for (int y = 0; y < h; ++y) {
      const uint8_t* s = data + static_cast<size_t>(y) * stride;
      uint8_t* py = out->planes[0] + static_cast<size_t>(y) * w;
      uint8_t* pu = out->planes[1] + static_cast<size_t>(y) * cw;
      uint8_t* pv = out->planes[2] + static_cast<size_t>(y) * cw;
      for (int x = 0; x < cw; ++x) {
        py[2 * x] = s[4 * x];
        pu[x] = s[4 * x + 1];
        py[2 * x + 1] = s[4 * x + 2];
        pv[x] = s[4 * x + 3];
      }
    }
  } else {  // NV12: Y plane, then interleaved UV at half resolution
    for (int y = 0; y < h; ++y) std::memcpy(out->planes[0] + y * w, data + y * stride, w);
    const uint8_t* uv = data + static_cast<size_t>(stride) * h;
    for (int y = 0; y < ch; ++y) {
      const uint8_t* s = uv + static_cast<size_t>(y) * stride;
      uint8_t* pu = out->planes[1] + static_cast<size_t>(y) * cw;
      uint8_t* pv = out->planes[2] + static_cast<size_t>(y) * cw;
      for (int x = 0; x < cw; ++x) {
        pu[x] = s[2 * x];
        pv[x] = s[2 * x + 1];
      }
    }
  }
  return true;
}

}  // namespace live_internal

size_t MinimumImageBytes(uint32_t fourcc, cv::Size size, int bytes_per_line) {
  const size_t h = size.height;
  if (fourcc == kFourccYuyv) return bytes_per_line * (h - 1) + 2 * size.width;
  if (fourcc == kFourccGrey) return bytes_per_line * (h - 1) + size.width;
  if (fourcc == kFourccNv12) return bytes_per_line * (h + h / 2 - 1) + size.width;
  return 0;
}

namespace {

// swscale with the settings of OpenCV's FFmpeg backend (BGR24, SWS_BICUBIC), so that live
// conversion and replay of a lossless recording give the same pixels.
struct SwsHolder {
  SwsContext* context = nullptr;
  ~SwsHolder() { sws_freeContext(context); }
};

bool PlanarToBgr(const live_internal::PlanarImage& planar, cv::Mat* bgr, std::string* why) {
  thread_local SwsHolder sws;
  const int w = planar.size.width, h = planar.size.height;
  sws.context = sws_getCachedContext(sws.context, w, h, planar.format, w, h, AV_PIX_FMT_BGR24,
                                     SWS_BICUBIC, nullptr, nullptr, nullptr);
  if (!sws.context) {
    *why = "swscale cannot convert this format";
    return false;
  }
  bgr->create(planar.size, CV_8UC3);
  uint8_t* dst[4] = {bgr->data, nullptr, nullptr, nullptr};
  int dst_linesize[4] = {static_cast<int>(bgr->step[0]), 0, 0, 0};
  sws_scale(sws.context, planar.planes, planar.linesize, 0, h, dst, dst_linesize);
  return true;
}

}  // namespace

bool ConvertToBgr(const uint8_t* data, size_t bytes, uint32_t fourcc, cv::Size size,
                  int bytes_per_line, cv::Mat* bgr, std::string* why) {
  if (size.width <= 0 || size.height <= 0) {
    *why = "empty frame size";
    return false;
  }
  if (fourcc == kFourccMjpeg) {
    if (bytes < 4 || data[0] != 0xFF || data[1] != 0xD8) {
      *why = "MJPEG buffer does not start with a JPEG SOI marker";
      return false;
    }
    const cv::Mat encoded(1, static_cast<int>(bytes), CV_8U, const_cast<uint8_t*>(data));
    cv::Mat decoded = cv::imdecode(encoded, cv::IMREAD_COLOR);
    if (decoded.empty()) {
      *why = "corrupt JPEG (" + std::to_string(bytes) + " bytes)";
      return false;
    }
    if (decoded.size() != size) {
      *why = "JPEG is " + std::to_string(decoded.cols) + "x" + std::to_string(decoded.rows) +
             ", stream is " + std::to_string(size.width) + "x" + std::to_string(size.height);
      return false;
    }
    *bgr = decoded;
    return true;
  }
  if ((fourcc == kFourccYuyv || fourcc == kFourccNv12) &&
      (size.width % 2 || (fourcc == kFourccNv12 && size.height % 2))) {
    *why = FourccToString(fourcc) + " needs an even frame size";
    return false;
  }
  thread_local live_internal::PlanarImage planar;
  if (!live_internal::RepackToPlanar(data, bytes, fourcc, size, bytes_per_line, &planar, why))
    return false;
  return PlanarToBgr(planar, bgr, why);
}

}  // namespace mirrorcap
