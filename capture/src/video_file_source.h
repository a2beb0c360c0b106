#pragma once
// Replay of a video file through OpenCV's FFmpeg backend. Private to the capture library.
//
// Opening decodes the whole file once (grab only) to learn the exact frame count and every
// frame's timestamp, and to find truncation or corruption up front rather than mid-session.
// Random access then reads sequentially when it can and otherwise seeks and verifies the
// landing frame by its timestamp, falling back to decoding from the start: exact for every
// codec, fast for intra-only ones (FFV1, MJPEG).

#include <filesystem>
#include <vector>

#include <opencv2/videoio.hpp>

#include "mirrorcap/capture/frame_source.h"

namespace mirrorcap {

class VideoFileSource : public FrameSource {
 public:
  explicit VideoFileSource(const std::filesystem::path& file);
  int FrameCount() const override { return static_cast<int>(timestamps_s_.size()); }
  double Fps() const override { return fps_; }
  cv::Size FrameSize() const override { return size_; }
  double TimestampS(int index) const override { return timestamps_s_.at(index); }
  std::string Describe() const override;
  Frame Read(int index) override;

 private:
  void Reopen();
  bool SeekTo(int index);  // leaves next_index_ == index on success
  void Advance(int index);  // grabs until next_index_ == index
  cv::Mat DecodeNext();     // reads frame next_index_

  std::filesystem::path file_;
  cv::VideoCapture capture_;
  std::vector<double> raw_ms_;        // container timestamps, for verifying seeks
  std::vector<double> timestamps_s_;  // from the first frame
  bool seek_verifiable_ = false;
  double fps_ = 0;
  cv::Size size_;
  int next_index_ = 0;  // index of the frame the next read() returns
};

}  // namespace mirrorcap
