#pragma once
// Replay of a folder of numbered still images. Private to the capture library.

#include <filesystem>
#include <vector>

#include "mirrorcap/capture/frame_source.h"
#include "mirrorcap/capture/image_numbering.h"

namespace mirrorcap {

class ImageSequenceSource : public FrameSource {
 public:
  ImageSequenceSource(const std::filesystem::path& folder, const ReplayOptions& options);
  int FrameCount() const override { return static_cast<int>(files_.size()); }
  double Fps() const override { return fps_; }
  cv::Size FrameSize() const override { return size_; }
  double TimestampS(int index) const override { return index / fps_; }
  std::string Describe() const override;
  Frame Read(int index) override;
  ImageFolderNumbering Numbering() const;

 private:
  cv::Mat Load(int index) const;

  std::filesystem::path folder_;
  std::vector<std::filesystem::path> files_;
  long long first_number_ = 0;  // file number of frame 0
  bool has_gaps_ = false;        // numbering with gaps (allowed only for a set of photos)
  double fps_;
  cv::Size size_;
  int depth_ = -1;
};

}  // namespace mirrorcap
