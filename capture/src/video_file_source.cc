#include "video_file_source.h"

#include <cmath>

#include "mirrorcap/common/errors.h"
#include "mirrorcap/common/image_size_limit.h"

namespace mirrorcap {
namespace fs = std::filesystem;

namespace {
// A forward jump shorter than this is decoded through rather than sought: OpenCV's FFmpeg
// seek itself lands up to 16 frames early and decodes forward (even for intra-only codecs),
// so decoding through a shorter jump is never slower.
constexpr int kMaxForwardDecode = 16;
}  // namespace

VideoFileSource::VideoFileSource(const fs::path& file) : file_(file) {
  Reopen();
  fps_ = capture_.get(cv::CAP_PROP_FPS);
  const double declared = capture_.get(cv::CAP_PROP_FRAME_COUNT);
  size_ = {static_cast<int>(capture_.get(cv::CAP_PROP_FRAME_WIDTH)),
           static_cast<int>(capture_.get(cv::CAP_PROP_FRAME_HEIGHT))};
  // The image readers' limit, as the libav reader applies it, before any frame is decoded.
  CheckImageSizeLimit(size_.width, size_.height, file.string(), "video stream", "stream parameters");
  while (capture_.grab()) raw_ms_.push_back(capture_.get(cv::CAP_PROP_POS_MSEC));
  for (double ms : raw_ms_) timestamps_s_.push_back(ms / 1000.0);
  Require(!timestamps_s_.empty(), file.string(), "video holds no decodable frame");
  if (!(fps_ > 0) || !std::isfinite(fps_)) {
    fps_ = timestamps_s_.size() > 1
               ? (timestamps_s_.size() - 1) / (timestamps_s_.back() - timestamps_s_.front())
               : 30.0;
  }
  const int decoded = FrameCount();
  // Containers store the length as a duration; allow rounding, not a missing tail.
  if (declared > 0 && decoded + std::max(1.0, 0.01 * declared) < declared) {
    throw InputError(file.string() + ": video is truncated or corrupt: decoding stops at frame " +
                     std::to_string(decoded) + " of " +
                     std::to_string(static_cast<long long>(declared)) + " declared");
  }
  // Timestamps relative to the first frame; fill in from fps where the container has none.
  const double t0 = timestamps_s_.front();
  bool monotonic = true;
  for (size_t i = 1; i < timestamps_s_.size(); ++i)
    monotonic = monotonic && timestamps_s_[i] > timestamps_s_[i - 1];
  for (size_t i = 0; i < timestamps_s_.size(); ++i)
    timestamps_s_[i] = monotonic ? timestamps_s_[i] - t0 : i / fps_;
  seek_verifiable_ = monotonic;
  Reopen();
}

void VideoFileSource::Reopen() {
  capture_.release();
  Require(fs::exists(file_), file_.string(), "video file does not exist");
  if (!capture_.open(file_.string(), cv::CAP_FFMPEG)) {
    throw InputError(file_.string() + ": cannot open video (unknown format or corrupt header)");
  }
  next_index_ = 0;
}

std::string VideoFileSource::Describe() const {
  return file_.string() + " (video, " + std::to_string(FrameCount()) + " frames)";
}

void VideoFileSource::Advance(int index) {
  while (next_index_ < index) {
    if (!capture_.grab()) {
      throw InputError(file_.string() + ": frame " + std::to_string(next_index_) +
                       " cannot be decoded");
    }
    ++next_index_;
  }
}

bool VideoFileSource::SeekTo(int index) {
  if (!seek_verifiable_) return false;
  if (!capture_.set(cv::CAP_PROP_POS_FRAMES, index)) return false;
  next_index_ = index;
  return true;
}

cv::Mat VideoFileSource::DecodeNext() {
  cv::Mat image;
  if (!capture_.read(image) || image.empty()) {
    throw InputError(file_.string() + ": frame " + std::to_string(next_index_) +
                     " cannot be decoded");
  }
  ++next_index_;
  return image;
}

Frame VideoFileSource::Read(int index) {
  Require(index >= 0 && index < FrameCount(), file_.string(),
          "frame " + std::to_string(index) + " is out of range (0.." +
              std::to_string(FrameCount() - 1) + ")");
  bool sought = false;
  if (index < next_index_ || index > next_index_ + kMaxForwardDecode) {
    sought = SeekTo(index);
    if (!sought) Reopen();
  }
  Advance(index);
  cv::Mat image = DecodeNext();
  if (sought) {
    // Seeking in long-GOP codecs can land a frame off; the timestamp tells. Then decode from
    // the start, which is always exact.
    const double half_period_ms = 500.0 / fps_;
    if (std::abs(capture_.get(cv::CAP_PROP_POS_MSEC) - raw_ms_[index]) > half_period_ms) {
      Reopen();
      Advance(index);
      image = DecodeNext();
    }
  }
  return {image, index, TimestampS(index)};
}

}  // namespace mirrorcap
