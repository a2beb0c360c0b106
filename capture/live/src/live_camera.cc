#include "mirrorcap/live/live_camera.h"

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <filesystem>
#include <set>

#include <spdlog/spdlog.h>

#include "libcamera_camera.h"
#include "mirrorcap/common/errors.h"
#include "v4l2_camera.h"

namespace mirrorcap {
namespace fs = std::filesystem;

std::string FourccToString(uint32_t fourcc) {
  std::string s(4, '.');
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((fourcc >> (8 * i)) & 0xFF);
    if (std::isprint(static_cast<unsigned char>(c))) s[i] = c;
  }
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

uint32_t ParseFourcc(const std::string& name, const std::string& context) {
  std::string lower = name;
  std::transform(lower.begin(), lower.end(), lower.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  if (lower == "yuyv" || lower == "yuy2") return kFourccYuyv;
  if (lower == "mjpeg" || lower == "mjpg") return kFourccMjpeg;
  if (lower == "nv12") return kFourccNv12;
  if (lower == "grey" || lower == "gray" || lower == "y8") return kFourccGrey;
  if (name.size() == 4) return MakeFourcc(name[0], name[1], name[2], name[3]);
  throw InputError(context + ": unknown pixel format '" + name +
                   "' (yuyv, mjpeg, nv12, grey or a 4-character fourcc)");
}

bool IsConvertibleFourcc(uint32_t fourcc) {
  return fourcc == kFourccYuyv || fourcc == kFourccMjpeg || fourcc == kFourccNv12 ||
         fourcc == kFourccGrey;
}

bool StreamRequest::Check(std::string* why) const {
  if (size.width < 0 || size.height < 0 || (size.area() == 0 && (size.width || size.height))) {
    *why = "frame size must be WxH with both positive, or 0x0 for the camera's own";
    return false;
  }
  if (fps < 0 || fps > 1000) {
    *why = "fps must be between 0 (the camera's own) and 1000";
    return false;
  }
  if (buffer_count < 4 || buffer_count > 32) {
    *why = "buffer_count must be between 4 and 32";
    return false;
  }
  return true;
}

std::vector<CameraDescription> EnumerateCameras(const EnumerateOptions& options) {
  std::vector<CameraDescription> out;
  if (options.v4l2) {
    std::vector<std::string> paths;
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator("/dev", ec)) {
      const std::string name = entry.path().filename().string();
      if (name.rfind("video", 0) == 0) paths.push_back(entry.path().string());
    }
    // Natural order: /dev/video2 before /dev/video10.
    std::sort(paths.begin(), paths.end(), [](const std::string& a, const std::string& b) {
      return a.size() != b.size() ? a.size() < b.size() : a < b;
    });
    std::vector<std::string> extra = options.extra_v4l2_paths;
    if (const char* env = std::getenv("MIRRORCAP_V4L2_DEVICES")) {
      std::string list = env;
      size_t start = 0;
      while (start <= list.size()) {
        const size_t end = std::min(list.find(':', start), list.size());
        if (end > start) extra.push_back(list.substr(start, end - start));
        start = end + 1;
      }
    }
    paths.insert(paths.end(), extra.begin(), extra.end());
    std::set<std::string> seen;
    for (const std::string& p : paths) {
      if (!seen.insert(p).second) continue;
      try {
        live_internal::V4l2Camera camera(p);
        out.push_back(camera.Description());
      } catch (const InputError& e) {
        spdlog::debug("skipping {}", e.what());
      }
    }
  }
  if (options.libcamera) {
    for (CameraDescription& d : live_internal::EnumerateLibcameraCameras()) out.push_back(d);
  }
  return out;
}

std::unique_ptr<LiveCamera> OpenCamera(const std::string& device) {
  Require(!device.empty(), "--device", "empty device name");
  if (device.front() == '/') return std::make_unique<live_internal::V4l2Camera>(device);
  return live_internal::OpenLibcameraCamera(device);
}

}  // namespace mirrorcap
