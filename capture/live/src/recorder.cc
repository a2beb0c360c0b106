#include "mirrorcap/live/recorder.h"

#include <sys/statvfs.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <ctime>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <spdlog/spdlog.h>

#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/common/errors.h"
#include "planar.h"

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/opt.h>
#include <libavutil/pixdesc.h>
}

namespace mirrorcap {
namespace fs = std::filesystem;

namespace {

std::string AvError(int code) {
  char buf[AV_ERROR_MAX_STRING_SIZE] = {0};
  av_strerror(code, buf, sizeof buf);
  return buf;
}

int64_t FreeBytes(const fs::path& folder) {
  struct statvfs s {};
  if (::statvfs(folder.c_str(), &s) != 0) return -1;
  return static_cast<int64_t>(s.f_bavail) * static_cast<int64_t>(s.f_frsize);
}

std::string UtcString(int64_t unix_ns) {
  const time_t secs = static_cast<time_t>(unix_ns / 1000000000);
  tm t{};
  gmtime_r(&secs, &t);
  char buf[64];
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", t.tm_year + 1900,
                t.tm_mon + 1, t.tm_mday, t.tm_hour, t.tm_min, t.tm_sec,
                static_cast<int>((unix_ns / 1000000) % 1000));
  return buf;
}

}  // namespace

// Matroska through libavformat: MJPEG packets as received, or raw frames through libavcodec.
class Recorder::Writer {
 public:
  Writer(const fs::path& file, const StreamInfo& info, const RecorderOptions& options) {
    const StreamConfig& cfg = info.config;
    if (int r = avformat_alloc_output_context2(&format_, nullptr, "matroska", file.c_str()); r < 0)
      throw InputError(file.string() + ": cannot create a Matroska muxer: " + AvError(r));
    stream_ = avformat_new_stream(format_, nullptr);
    stream_->time_base = {1, 1000};
    const AVRational rate = {static_cast<int>(cfg.interval.denominator),
                             static_cast<int>(std::max(1u, cfg.interval.numerator))};
    stream_->avg_frame_rate = stream_->r_frame_rate = rate;
    if (cfg.fourcc == kFourccMjpeg) {
      AVCodecParameters* par = stream_->codecpar;
      par->codec_type = AVMEDIA_TYPE_VIDEO;
      par->codec_id = AV_CODEC_ID_MJPEG;
      par->width = cfg.size.width;
      par->height = cfg.size.height;
      codec_name_ = "mjpeg (camera bitstream, not re-encoded)";
    } else {
      planar_format_ = live_internal::PlanarFormatFor(cfg.fourcc);
      const bool ffv1 = options.raw_codec == "ffv1";
      const AVCodec* codec = avcodec_find_encoder(ffv1 ? AV_CODEC_ID_FFV1 : AV_CODEC_ID_FFVHUFF);
      if (!codec) throw InputError(file.string() + ": encoder " + options.raw_codec + " missing");
      encoder_ = avcodec_alloc_context3(codec);
      encoder_->width = cfg.size.width;
      encoder_->height = cfg.size.height;
      encoder_->pix_fmt = planar_format_;
      encoder_->time_base = {1, 1000};
      encoder_->framerate = rate;
      encoder_->gop_size = 1;
      encoder_->thread_count = options.encoder_threads;
      if (format_->oformat->flags & AVFMT_GLOBALHEADER)
        encoder_->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
      AVDictionary* opts = nullptr;
      if (ffv1) {
        encoder_->level = 3;
        av_dict_set_int(&opts, "slices", options.ffv1_slices, 0);
        av_dict_set_int(&opts, "slicecrc", 1, 0);
      }
      const int r = avcodec_open2(encoder_, codec, &opts);
      av_dict_free(&opts);
      if (r < 0)
        throw InputError(file.string() + ": cannot open encoder " + options.raw_codec + ": " +
                         AvError(r));
      avcodec_parameters_from_context(stream_->codecpar, encoder_);
      codec_name_ = std::string(codec->name) + " " + av_get_pix_fmt_name(planar_format_);
      av_frame_ = av_frame_alloc();
    }
    if (int r = avio_open(&format_->pb, file.c_str(), AVIO_FLAG_WRITE); r < 0)
      throw InputError(file.string() + ": cannot open for writing: " + AvError(r));
    if (int r = avformat_write_header(format_, nullptr); r < 0)
      throw InputError(file.string() + ": cannot write the Matroska header: " + AvError(r));
    packet_ = av_packet_alloc();
  }

  ~Writer() {
    if (format_ && format_->pb) avio_closep(&format_->pb);
    avformat_free_context(format_);
    avcodec_free_context(&encoder_);
    av_frame_free(&av_frame_);
    av_packet_free(&packet_);
  }

  const std::string& CodecName() const { return codec_name_; }
  uint64_t Bytes() const { return format_->pb ? static_cast<uint64_t>(avio_tell(format_->pb)) : 0; }

  // False (and *why) when the frame could not be written (disk full, I/O error).
  bool Write(const LiveFrame& frame, int64_t pts_ms, std::string* why) {
    if (!encoder_) {
      av_packet_unref(packet_);
      packet_->data = const_cast<uint8_t*>(frame.data.data());
      packet_->size = static_cast<int>(frame.data.size());
      packet_->pts = packet_->dts = pts_ms;
      packet_->stream_index = 0;
      packet_->flags = AV_PKT_FLAG_KEY;
      const int r = av_write_frame(format_, packet_);
      packet_->data = nullptr;
      packet_->size = 0;
      return Check(r, why);
    }
    if (!live_internal::RepackToPlanar(frame.data.data(), frame.data.size(), frame.fourcc,
                                       frame.size, frame.bytes_per_line, &planar_, why))
      return false;
    av_frame_->format = planar_format_;
    av_frame_->width = frame.size.width;
    av_frame_->height = frame.size.height;
    for (int i = 0; i < 4; ++i) {
      av_frame_->data[i] = planar_.planes[i];
      av_frame_->linesize[i] = planar_.linesize[i];
    }
    av_frame_->pts = pts_ms;
    int r = avcodec_send_frame(encoder_, av_frame_);  // copies: our planes are not refcounted
    if (r < 0) {
      *why = "encoder: " + AvError(r);
      return false;
    }
    return Drain(why);
  }

  void Flush() {
    if (format_->pb) avio_flush(format_->pb);
  }

  // Flushes the encoder and writes the trailer (cues); the file is then complete.
  bool Finish(std::string* why) {
    bool ok = true;
    if (encoder_) {
      avcodec_send_frame(encoder_, nullptr);
      ok = Drain(why);
    }
    const int r = av_write_trailer(format_);
    if (r < 0 && ok) {
      *why = "cannot finalise the Matroska file: " + AvError(r);
      ok = false;
    }
    if (format_->pb) {
      avio_flush(format_->pb);
      if (format_->pb->error < 0 && ok) {
        *why = "write failed: " + AvError(format_->pb->error);
        ok = false;
      }
      avio_closep(&format_->pb);
    }
    return ok;
  }

 private:
  bool Check(int r, std::string* why) {
    if (r < 0) {
      *why = "write failed: " + AvError(r);
      return false;
    }
    if (format_->pb->error < 0) {
      *why = "write failed: " + AvError(format_->pb->error);
      return false;
    }
    return true;
  }

  bool Drain(std::string* why) {
    while (true) {
      const int r = avcodec_receive_packet(encoder_, packet_);
      if (r == AVERROR(EAGAIN) || r == AVERROR_EOF) return true;
      if (r < 0) {
        *why = "encoder: " + AvError(r);
        return false;
      }
      av_packet_rescale_ts(packet_, encoder_->time_base, stream_->time_base);
      packet_->stream_index = 0;
      const int w = av_write_frame(format_, packet_);
      av_packet_unref(packet_);
      if (!Check(w, why)) return false;
    }
  }

  AVFormatContext* format_ = nullptr;
  AVStream* stream_ = nullptr;
  AVCodecContext* encoder_ = nullptr;
  AVFrame* av_frame_ = nullptr;
  AVPacket* packet_ = nullptr;
  AVPixelFormat planar_format_ = AV_PIX_FMT_NONE;
  live_internal::PlanarImage planar_;
  std::string codec_name_;
};

bool RecorderOptions::Check(std::string* why) const {
  if (out.empty()) {
    *why = "no output path";
    return false;
  }
  if (raw_codec != "ffvhuff" && raw_codec != "ffv1") {
    *why = "raw codec '" + raw_codec + "' is not ffvhuff or ffv1";
    return false;
  }
  if (ffv1_slices < 1 || ffv1_slices > 64 || encoder_threads < 1 || encoder_threads > 64) {
    *why = "ffv1_slices and encoder_threads must be between 1 and 64";
    return false;
  }
  if (queue_mib < 16 || queue_frames < 8) {
    *why = "the recording queue must hold at least 16 MiB and 8 frames";
    return false;
  }
  if (flush_interval_s <= 0 || png_compression < 0 || png_compression > 9) {
    *why = "flush_interval_s must be positive and png_compression 0..9";
    return false;
  }
  return true;
}

bool Recorder::IsVideoPath(const fs::path& out) { return out.extension() == ".mkv"; }

fs::path Recorder::MetadataPathFor(const fs::path& out) {
  if (IsVideoPath(out)) return fs::path(out).replace_extension(".json");
  return out / "take.json";
}

Recorder::Recorder(const RecorderOptions& options) : options_(options) {
  std::string why;
  Require(options.Check(&why), options.out.string(), why);
  const fs::path& out = options_.out;
  std::error_code ec;
  if (IsVideoPath(out)) {
    const fs::path folder = out.has_parent_path() ? out.parent_path() : fs::path(".");
    Require(fs::is_directory(folder, ec), out.string(), "folder " + folder.string() + " does not exist");
    Require(!fs::exists(out, ec), out.string(), "already exists (a take is never overwritten)");
    Require(::access(folder.c_str(), W_OK) == 0, out.string(), "folder is not writable");
  } else {
    Require(!out.has_extension() || fs::is_directory(out, ec), out.string(),
            "output must be a .mkv file or a folder");
    if (fs::exists(out, ec)) {
      Require(fs::is_directory(out, ec) && fs::is_empty(out, ec), out.string(),
              "exists and is not an empty folder (a take is never overwritten)");
    } else {
      const fs::path parent = out.has_parent_path() ? out.parent_path() : fs::path(".");
      Require(fs::is_directory(parent, ec), out.string(), "folder " + parent.string() + " does not exist");
    }
  }
  summary_.video = out;
  summary_.metadata = MetadataPathFor(out);
}

Recorder::~Recorder() = default;

ConsumerOptions Recorder::QueueOptions() const {
  ConsumerOptions o;
  o.name = "recording";
  o.may_drop = false;
  o.max_frames = options_.queue_frames;
  o.max_bytes = options_.queue_mib << 20;
  return o;
}

void Recorder::WriteMetadata(const StreamInfo& info, const std::string& status) {
  using nlohmann::json;
  const StreamConfig& c = info.config;
  json controls = json::object();
  for (const auto& [name, value] : info.exposure_controls) controls[name] = value;
  json j = {
      {"format", "mirrorcap-take"},
      {"version", 1},
      {"status", status},
      {"complete", summary_.complete},
      {"end_reason", summary_.end_reason},
      {"message", summary_.message},
      {"video", IsVideoPath(options_.out) ? options_.out.filename().string() : "."},
      {"container", IsVideoPath(options_.out) ? "matroska" : "image_sequence"},
      {"codec", codec_name_},
      {"container_timestamps", "nominal: frame number x 1/fps (driver timestamps below)"},
      {"device",
       {{"backend", info.camera.backend},
        {"id", info.camera.id},
        {"name", info.camera.name},
        {"driver", info.camera.driver}}},
      {"stream",
       {{"format", FourccToString(c.fourcc)},
        {"width", c.size.width},
        {"height", c.size.height},
        {"fps", c.fps},
        {"interval", {c.interval.numerator, c.interval.denominator}},
        {"bytes_per_line", c.bytes_per_line},
        {"buffers", c.buffer_count}}},
      {"adjustments", c.adjustments},
      {"lock",
       {{"requested", info.lock_requested},
        {"ok", info.lock.ok},
        {"held", info.lock.held},
        {"problems", info.lock.problems}}},
      {"controls", controls},
      {"start_time_utc", UtcString(info.start_unix_ns)},
      {"start_unix_ns", info.start_unix_ns},
      {"frames", summary_.frames_written},
      {"dropped",
       {{"camera", summary_.dropped_by_camera},
        {"queue", summary_.lost_in_queue},
        {"writing", summary_.lost_writing}}},
      {"bytes", summary_.bytes_written},
      {"frame_sequence", sequences_},
      {"frame_timestamp_ns", timestamps_ns_},
  };
  WriteJsonAtomic(summary_.metadata, j);
}

void Recorder::Consume(ConsumerQueue& queue) {
  const bool video = IsVideoPath(options_.out);
  if (!queue.WaitStart()) {
    summary_.end_reason = CaptureEndName(queue.Summary().end);
    summary_.message = "no frame was captured: " + queue.Summary().message;
    return;
  }
  const StreamInfo& info = queue.Info();
  const fs::path folder = video ? (options_.out.has_parent_path() ? options_.out.parent_path()
                                                                  : fs::path("."))
                                : options_.out;
  if (!video) fs::create_directories(options_.out);
  const bool mjpeg = info.config.fourcc == kFourccMjpeg;
  if (!video) codec_name_ = mjpeg ? "jpeg (camera bitstream, not re-encoded)" : "png (bgr)";
  summary_.end_reason = "recording";
  WriteMetadata(info, "recording");

  const double fps = info.config.fps > 0 ? info.config.fps : 30;
  const int check_every = std::max(1, static_cast<int>(fps / 2));
  int64_t reserve = options_.reserve_mib >= 0 ? options_.reserve_mib << 20 : int64_t{512} << 20;
  bool disk_low = false, write_failed = false;
  std::string failure;
  int64_t last_pts = -1;
  auto last_flush = std::chrono::steady_clock::now();

  // One frame: false once writing has failed for good.
  auto frame_loop = [&](const std::function<bool(const LiveFrame&, int64_t, std::string*)>& write,
                        const std::function<void()>& flush) {
    LiveFramePtr frame;
    uint64_t lost = 0;
    while (queue.Pop(&frame, &lost)) {
      summary_.lost_in_queue += static_cast<int64_t>(lost);
      summary_.dropped_by_camera += frame->dropped_before;
      if (write_failed) {
        ++summary_.lost_writing;
        continue;
      }
      if (frame->index % check_every == 0 || disk_low) {
        const int64_t free_bytes = FreeBytes(folder);
        if (free_bytes >= 0 && free_bytes < reserve && !disk_low) {
          disk_low = true;
          char line[160];
          std::snprintf(line, sizeof line,
                        "disk nearly full: %lld MiB free in %s (reserve %lld MiB); take ended",
                        static_cast<long long>(free_bytes >> 20), folder.c_str(),
                        static_cast<long long>(reserve >> 20));
          failure = line;
          spdlog::error("{}", failure);
          queue.EndCapture(failure);
        }
        // Frames already queued are still written while half the reserve is left.
        if (disk_low && free_bytes >= 0 && free_bytes < reserve / 2) {
          write_failed = true;
          ++summary_.lost_writing;
          continue;
        }
      }
      // Container timestamps are the nominal frame grid (frame number x period): replay
      // readers that count frames from the duration (OpenCV, OpenReplay) then see exactly
      // the frames stored even when the camera dropped some. The driver's own timestamps and
      // sequence numbers, gaps included, are in the metadata.
      int64_t pts = std::llround(summary_.frames_written * 1000.0 / fps);
      if (pts <= last_pts) pts = last_pts + 1;
      std::string why;
      if (!write(*frame, pts, &why)) {
        write_failed = true;
        failure = why;
        spdlog::error("{}: frame {}: {}", options_.out.string(), frame->index, why);
        queue.EndCapture(options_.out.string() + ": " + why);
        ++summary_.lost_writing;
        continue;
      }
      last_pts = pts;
      ++summary_.frames_written;
      sequences_.push_back(frame->sequence);
      timestamps_ns_.push_back(frame->timestamp_ns);
      const auto now = std::chrono::steady_clock::now();
      if (std::chrono::duration<double>(now - last_flush).count() >= options_.flush_interval_s) {
        flush();
        last_flush = now;
      }
    }
  };

  try {
    if (video) {
      WriteFileAtomicWith(options_.out, [&](const fs::path& tmp) {
        Writer writer(tmp, info, options_);
        codec_name_ = writer.CodecName();
        frame_loop([&](const LiveFrame& f, int64_t pts, std::string* why) {
                     return writer.Write(f, pts, why);
                   },
                   [&] { writer.Flush(); });
        std::string why;
        if (!writer.Finish(&why) && !write_failed) {
          write_failed = true;
          failure = why;
        }
        summary_.bytes_written = fs::file_size(tmp);
      });
    } else {
      std::vector<int> png_params = {cv::IMWRITE_PNG_COMPRESSION, options_.png_compression};
      frame_loop(
          [&](const LiveFrame& f, int64_t, std::string* why) {
            char name[32];
            std::snprintf(name, sizeof name, mjpeg ? "frame_%06lld.jpg" : "frame_%06lld.png",
                          static_cast<long long>(summary_.frames_written));
            const fs::path file = options_.out / name;
            try {
              if (mjpeg) {
                WriteFileAtomic(file, std::string(f.data.begin(), f.data.end()));
                summary_.bytes_written += f.data.size();
              } else {
                const cv::Mat& bgr = f.Bgr();
                if (bgr.empty()) {
                  *why = "frame cannot be converted: " + f.BgrError();
                  return false;
                }
                WriteFileAtomicWith(file, [&](const fs::path& tmp) {
                  if (!cv::imwrite(tmp.string(), bgr, png_params))
                    throw InputError(file.string() + ": PNG write failed (disk full?)");
                });
                summary_.bytes_written += fs::file_size(file);
              }
            } catch (const InputError& e) {
              *why = e.what();
              return false;
            }
            return true;
          },
          [] {});
    }
  } catch (const InputError& e) {
    // The muxer could not even start (nothing was written): drain so the capture ends.
    write_failed = true;
    failure = e.what();
    queue.EndCapture(failure);
    LiveFramePtr frame;
    uint64_t lost = 0;
    while (queue.Pop(&frame, &lost)) ++summary_.lost_writing;
  }

  const CaptureSummary& capture = queue.Summary();
  summary_.end_reason = disk_low ? "disk_full" : write_failed ? "write_failed" : CaptureEndName(capture.end);
  summary_.message = (disk_low || write_failed) ? failure : capture.message;
  const bool ended_as_asked = capture.end == CaptureEnd::kStopRequested ||
                              capture.end == CaptureEnd::kFrameLimit ||
                              capture.end == CaptureEnd::kDurationLimit;
  summary_.complete = ended_as_asked && !disk_low && !write_failed &&
                      summary_.dropped_by_camera == 0 && summary_.lost_in_queue == 0 &&
                      summary_.lost_writing == 0 && summary_.frames_written > 0;
  WriteMetadata(info, summary_.complete ? "complete" : "incomplete");
}

}  // namespace mirrorcap
