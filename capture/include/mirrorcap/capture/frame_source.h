#pragma once
// Frame sources: one interface for everything that yields frames (file replay here; live
// cameras implement the same interface).
//
// Replay gives exact random access by frame index (the GUI scrubs), the frame count, the
// frame rate and a timestamp per frame. Bad input never crashes and never skips a frame
// silently: it throws InputError naming the file and the frame.
// Thread-safety: a FrameSource is thread-bound (use one per thread); OpenReplay is reentrant.

#include <filesystem>
#include <memory>
#include <string>

#include <opencv2/core/mat.hpp>

namespace mirrorcap {

struct Frame {
  cv::Mat image;           // BGR, CV_8UC3 or CV_16UC3 as stored
  int index = -1;          // 0-based frame index in the source
  double timestamp_s = 0;  // seconds from the first frame
};

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  virtual int FrameCount() const = 0;       // exact number of frames
  virtual double Fps() const = 0;           // nominal frames per second
  virtual cv::Size FrameSize() const = 0;   // size of every frame
  virtual double TimestampS(int index) const = 0;
  virtual std::string Describe() const = 0;  // path and kind, for messages and summaries
  // Reads frame `index` (0 <= index < FrameCount()). Throws InputError naming the file/frame.
  virtual Frame Read(int index) = 0;
};

class FrameCache;  // frame_cache.h

enum class VideoBackend {
  kLibav,   // FFmpeg's libavformat/libavcodec directly: packet index at open, cache, prefetch
  kOpenCv,  // cv::VideoCapture (decodes the whole file at open; no cache); for comparison
};

struct ReplayOptions {
  double sequence_fps = 30.0;  // frame rate assumed for image sequences, Hz
  // Image folders only: a set of photos (calibration boards) rather than a take: gaps in the
  // numbering are allowed and the frames are the files in number order (frame index = rank).
  // For a take a gap is a dropped frame and stays an error.
  bool allow_numbering_gaps = false;
  // Video files only. The frame cache decoded frames go to; null: FrameCache::Shared().
  std::shared_ptr<FrameCache> cache = nullptr;
  bool prefetch = true;  // decode ahead on a worker thread in the direction of reading
  VideoBackend video_backend = VideoBackend::kLibav;
};

// Opens a folder of numbered images (frame_0000.png, img_000001.tif, ...: one prefix, one
// extension, contiguous zero-padded numbers; PNG, JPEG, TIFF; 8 or 16 bit) or a video file
// (anything Debian's FFmpeg decodes: FFV1/MKV, ffvhuff, MJPEG, H.264, H.265, VP9, MPEG-4, ...;
// see docs/replay.md). Video frames are BGR CV_8UC3, or CV_16UC3 where the stream stores more
// than 8 bits per sample.
// Throws InputError for a missing path, an empty or mixed folder, a gap in the numbering, or a
// video that cannot be opened, has no video stream, a codec FFmpeg cannot decode, or ends
// before its declared length. Read() throws InputError naming the file and frame for a frame
// that cannot be decoded (a damaged packet); the other frames still play.
std::unique_ptr<FrameSource> OpenReplay(const std::filesystem::path& path,
                                        const ReplayOptions& options = {});

}  // namespace mirrorcap
