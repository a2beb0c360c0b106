#include "mirrorcap/capture/frame_source.h"

#include "image_sequence_source.h"
#include "libav_video_source.h"
#include "mirrorcap/common/errors.h"
#include "video_file_source.h"

namespace mirrorcap {
namespace fs = std::filesystem;

std::unique_ptr<FrameSource> OpenReplay(const fs::path& path, const ReplayOptions& options) {
  std::error_code ec;
  Require(fs::exists(path, ec), path.string(), "does not exist");
  if (fs::is_directory(path, ec)) return std::make_unique<ImageSequenceSource>(path, options);
  Require(fs::is_regular_file(path, ec), path.string(), "is neither a folder nor a file");
  Require(fs::file_size(path, ec) > 0, path.string(), "file is empty");
  if (options.video_backend == VideoBackend::kLibav) {
    if (auto source = OpenLibavVideo(path, options)) return source;
  }
  // cv::VideoCapture: asked for, or a stream without timestamps (it counts by decoding).
  return std::make_unique<VideoFileSource>(path);
}

}  // namespace mirrorcap
