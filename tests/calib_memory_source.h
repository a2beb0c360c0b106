#pragma once
// A FrameSource over frames held in memory, for tests.

#include <vector>

#include "mirrorcap/capture/frame_source.h"

namespace mirrorcap::testutil {

class MemorySource : public FrameSource {
 public:
  explicit MemorySource(std::vector<cv::Mat> frames, double fps = 30) : frames_(std::move(frames)), fps_(fps) {}
  int FrameCount() const override { return static_cast<int>(frames_.size()); }
  double Fps() const override { return fps_; }
  cv::Size FrameSize() const override { return frames_.at(0).size(); }
  double TimestampS(int i) const override { return i / fps_; }
  std::string Describe() const override { return "memory"; }
  Frame Read(int i) override { return {frames_.at(i), i, TimestampS(i)}; }

 private:
  std::vector<cv::Mat> frames_;
  double fps_;
};

}  // namespace mirrorcap::testutil
