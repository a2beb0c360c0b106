#pragma once
// Take recording: a FrameConsumer that writes every frame it gets, on its own thread, behind
// a deep queue, and never loses a take.
//
// Output (the contract is in docs/live_capture.md):
//   <take>.mkv  Matroska. From an MJPEG camera each packet is the camera's JPEG bitstream
//               exactly as received (codec MJPEG, no re-encode). From YUYV/NV12/GREY the
//               samples are repacked losslessly to yuv422p/yuv420p/gray and encoded with
//               ffvhuff (default) or FFV1 (level 3, slices, CRCs) through libavcodec.
//               Container timestamps are frame number x 1/fps; driver timestamps and
//               sequence numbers (gaps included) are in the metadata.
//   <folder>/   an image sequence frame_000000.jpg (MJPEG bytes as received) or
//               frame_000000.png (raw formats, the BGR frame) that OpenReplay reads.
//   metadata    <take>.json next to a .mkv, <folder>/take.json in a folder: device, format,
//               size, fps, control values, per-frame sequence numbers and timestamps,
//               dropped-frame counts, start time, and whether the take is complete.
// The video is written under a temporary name and renamed when finalised (atomic_file.h);
// when the camera disappears or the capture is stopped the file is still finalised and
// playable up to the last frame, and the metadata says why and marks the take incomplete.
// Free disk space is checked while recording: below the reserve the recorder ends the
// capture and finalises the file before anything is lost silently.
// Thread-safety: thread-bound: Consume() runs on the pipeline's consumer thread; Summary()
// may be read once the pipeline's Wait() has returned.

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "mirrorcap/live/capture_pipeline.h"

namespace mirrorcap {

struct RecorderOptions {
  std::filesystem::path out;           // take.mkv, or a folder for an image sequence
  std::string raw_codec = "ffvhuff";   // raw formats into .mkv: "ffvhuff" or "ffv1"
  int ffv1_slices = 16;                // FFV1 slices per frame (its threads work on slices)
  int encoder_threads = 2;             // encoder threads for raw formats
  size_t queue_mib = 1024;             // frames waiting for the writer, MiB, before any is lost
  size_t queue_frames = 100000;        // and at most this many frames
  int64_t reserve_mib = -1;            // stop when free disk space falls below, MiB; -1: auto
  double flush_interval_s = 1.0;       // written data is pushed to the OS this often, s
  int png_compression = 1;             // PNG sequence: zlib level 0..9
  bool Check(std::string* why) const;
};

struct TakeSummary {
  bool complete = false;     // ended as asked, every frame the camera sent is in the file
  std::string end_reason;    // CaptureEndName, or "disk_full" / "write_failed"
  std::string message;
  int64_t frames_written = 0;
  int64_t dropped_by_camera = 0;  // sequence gaps and corrupt buffers
  int64_t lost_in_queue = 0;      // frames the writer could not keep up with
  int64_t lost_writing = 0;       // frames that reached the writer but could not be written
  uint64_t bytes_written = 0;
  std::filesystem::path video;    // final path of the .mkv or folder
  std::filesystem::path metadata;
};

class Recorder : public FrameConsumer {
 public:
  // Checks the options and that the output's folder exists and is writable; throws
  // InputError naming the path otherwise. Nothing is written yet.
  explicit Recorder(const RecorderOptions& options);
  ~Recorder() override;

  // The queue a recording needs: never drops while it has room, deep.
  ConsumerOptions QueueOptions() const;
  void Consume(ConsumerQueue& queue) override;
  const TakeSummary& Summary() const { return summary_; }

  // <take>.json for <take>.mkv; <folder>/take.json for a folder.
  static std::filesystem::path MetadataPathFor(const std::filesystem::path& out);
  static bool IsVideoPath(const std::filesystem::path& out);  // ends in .mkv

 private:
  class Writer;
  void WriteMetadata(const StreamInfo& info, const std::string& status);

  RecorderOptions options_;
  TakeSummary summary_;
  std::vector<uint32_t> sequences_;
  std::vector<int64_t> timestamps_ns_;
  std::string codec_name_;
};

}  // namespace mirrorcap
