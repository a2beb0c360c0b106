#include "libav_video_source.h"

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/dict.h>
#include <libavutil/pixdesc.h>
#include <libswscale/swscale.h>
}

#include <algorithm>
#include <cstdarg>
#include <atomic>
#include <climits>
#include <cstdio>
#include <cmath>
#include <condition_variable>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <mutex>
#include <set>
#include <thread>
#include <unordered_map>
#include <vector>

#include "mirrorcap/capture/frame_cache.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/common/image_size_limit.h"

namespace mirrorcap {
namespace fs = std::filesystem;

namespace {

// Forward jumps of at most this many packets are read through (intra-only: skipped without
// decoding; long-GOP: decoded) rather than sought.
constexpr int kReadThroughPackets = 4;
// Frames decoded ahead of the reader in its direction of motion.
constexpr int kPrefetchFrames = 8;
// Steps of at most this many frames count as motion in one direction (scrubbing, playback).
constexpr int kMotionStep = 4;

std::string AvError(int code) {
  char buf[AV_ERROR_MAX_STRING_SIZE] = {};
  av_strerror(code, buf, sizeof buf);
  return buf;
}

// FFmpeg logs damaged packets itself; MirrorCap reports them once, as InputError. Quiet unless
// MIRRORCAP_FFMPEG_LOG is set.
void QuietLibav() {
  static const bool keep = std::getenv("MIRRORCAP_FFMPEG_LOG") != nullptr;
  if (!keep) av_log_set_level(AV_LOG_FATAL);
}

// Some decoders (FFV1 among them) conceal a damaged slice without flagging the frame; they log
// an error. Decoders register here, and errors libavcodec logs for a registered context (or a
// frame-thread copy of it: the copy keeps `opaque`) are counted, then passed on to FFmpeg's
// default logger (quiet unless MIRRORCAP_FFMPEG_LOG).
struct DamageLog {
  std::atomic<int> errors{0};
};
std::mutex damage_mu;
std::set<const DamageLog*> damage_logs;

void CountingLogCallback(void* avcl, int level, const char* fmt, va_list vl) {
  // Errors about metadata (JPEG APPn segments some cameras fill oddly) leave the pixels alone.
  if (avcl && level <= AV_LOG_ERROR && fmt && !std::strstr(fmt, "APP") &&
      *static_cast<const AVClass* const*>(avcl) == avcodec_get_class()) {
    auto* log = static_cast<DamageLog*>(static_cast<AVCodecContext*>(avcl)->opaque);
    std::lock_guard lock(damage_mu);
    if (damage_logs.count(log)) ++log->errors;
  }
  av_log_default_callback(avcl, level, fmt, vl);
}

struct FormatCloser {
  void operator()(AVFormatContext* f) const { avformat_close_input(&f); }
};
struct CodecCloser {
  void operator()(AVCodecContext* c) const { avcodec_free_context(&c); }
};
struct PacketFree {
  void operator()(AVPacket* p) const { av_packet_free(&p); }
};
struct FrameFree {
  void operator()(AVFrame* f) const { av_frame_free(&f); }
};
using FormatPtr = std::unique_ptr<AVFormatContext, FormatCloser>;
using CodecPtr = std::unique_ptr<AVCodecContext, CodecCloser>;
using PacketPtr = std::unique_ptr<AVPacket, PacketFree>;
using FramePtr = std::unique_ptr<AVFrame, FrameFree>;

FormatPtr OpenFormat(const fs::path& file) {
  AVFormatContext* raw = nullptr;
  if (avformat_open_input(&raw, file.c_str(), nullptr, nullptr) < 0 || !raw) {
    throw InputError(file.string() + ": cannot open video (unknown format or corrupt header)");
  }
  return FormatPtr(raw);
}

int64_t SeekTimestamp(int64_t pts, int64_t dts) {
  if (pts == AV_NOPTS_VALUE) return dts;
  if (dts == AV_NOPTS_VALUE) return pts;
  return std::min(pts, dts);
}

// "HH:MM:SS.nnnnnnnnn" (the DURATION tag FFmpeg's Matroska muxer writes per track), seconds.
double ParseDurationTag(const char* s) {
  int h = 0, m = 0;
  double sec = 0;
  if (s && std::sscanf(s, "%d:%d:%lf", &h, &m, &sec) == 3) return h * 3600.0 + m * 60.0 + sec;
  return -1;
}

struct PacketInfo {
  int64_t pts, dts, pos;
  int size;
  bool key, discard;
};

// Everything Open learns; immutable afterwards and shared with the decoder.
struct StreamIndex {
  fs::path file;
  int stream = -1;
  AVRational time_base{1, 1};
  std::vector<PacketInfo> packets;          // decode order
  std::vector<int64_t> frame_pts;           // presentation order (ascending)
  std::vector<int> frame_packet;            // packet of frame i
  std::vector<int> frame_key;               // packet to start decoding frame i from
  std::unordered_map<int64_t, int> pts_to_frame, pts_to_packet;
  bool intra_only = false;
  cv::Size size;

  int FrameOfPts(int64_t pts) const {
    auto it = pts_to_frame.find(pts);
    return it == pts_to_frame.end() ? -1 : it->second;
  }
  std::string FrameError(int index, const std::string& why) const {
    return file.string() + ": frame " + std::to_string(index) + " " + why;
  }
};

// One demuxer and decoder; used by one thread at a time (the source's worker).
class Decoder {
 public:
  using Sink = std::function<void(int index, cv::Mat image)>;

  Decoder(std::shared_ptr<const StreamIndex> index, FormatPtr format)
      : ix_(std::move(index)), fmt_(std::move(format)), pkt_(av_packet_alloc()),
        frame_(av_frame_alloc()) {
    const AVCodecParameters* par = fmt_->streams[ix_->stream]->codecpar;
    const AVCodec* codec = avcodec_find_decoder(par->codec_id);
    if (!codec) {
      throw InputError(ix_->file.string() + ": codec '" + avcodec_get_name(par->codec_id) +
                       "' cannot be decoded by this FFmpeg build");
    }
    codec_.reset(avcodec_alloc_context3(codec));
    if (!codec_ || avcodec_parameters_to_context(codec_.get(), par) < 0) {
      throw InputError(ix_->file.string() + ": cannot set up the '" + codec->name + "' decoder");
    }
    codec_->pkt_timebase = ix_->time_base;
    // The bitstream may claim another size than the container did: the decoder refuses
    // pictures beyond the same limit before allocating them (Read() then names the frame).
    codec_->max_pixels = static_cast<int64_t>(kMaxImagePixels);
    codec_->thread_count = 0;  // one per core
    // A single intra packet gains nothing from frame threads (they only delay output), and
    // intra codecs (FFV1 even with a GOP) report damage only in the log, which a synchronous
    // decode ties to its packet. Frame threads for the long-GOP codecs, which flag damage.
    const AVCodecDescriptor* desc = avcodec_descriptor_get(par->codec_id);
    frame_threads_ = !ix_->intra_only && !(desc && (desc->props & AV_CODEC_PROP_INTRA_ONLY));
    codec_->thread_type = frame_threads_ ? FF_THREAD_FRAME | FF_THREAD_SLICE : FF_THREAD_SLICE;
    codec_->opaque = &damage_;
    {
      std::lock_guard lock(damage_mu);
      damage_logs.insert(&damage_);
    }
    av_log_set_callback(CountingLogCallback);
    const int r = avcodec_open2(codec_.get(), codec, nullptr);
    if (r < 0) {
      throw InputError(ix_->file.string() + ": codec '" + codec->name +
                       "' cannot be opened (" + AvError(r) + ")");
    }
  }
  ~Decoder() {
    sws_freeContext(sws_);
    codec_.reset();
    std::lock_guard lock(damage_mu);
    damage_logs.erase(&damage_);
  }

  // Decodes frame t; `sink` receives every good frame decoded on the way (t among them, the
  // others only if their timestamps say they are frames of this take). `abort` is polled
  // between packets (prefetch gives way to a demand). Returns "" or why t cannot be decoded.
  std::string Produce(int t, const Sink& sink, const std::function<bool()>& abort, bool* aborted) {
    *aborted = false;
    av_log_set_callback(CountingLogCallback);  // again: OpenCV's FFmpeg backend sets its own
    const bool resumed = CanContinue(t);
    std::string why = Attempt(t, !resumed, sink, abort, aborted);
    if (*aborted || why.empty() || why == kDamaged) {
      if (why == kDamaged) why = "cannot be decoded (damaged data)";
      return why.empty() ? "" : ix_->FrameError(t, why);
    }
    if (resumed) {  // a continued run can have passed t (evicted meanwhile): start afresh
      why = Attempt(t, true, sink, abort, aborted);
      if (*aborted || why.empty()) return "";
      if (why == kDamaged) why = "cannot be decoded (damaged data)";
    }
    return ix_->FrameError(t, why);
  }

 private:
  static constexpr const char* kDamaged = "damaged";

  bool CanContinue(int t) const {
    if (!run_active_ || next_packet_ < 0) return false;
    const int d = ix_->frame_packet[t], k = ix_->frame_key[t];
    if (last_out_pts_ >= ix_->frame_pts[t]) return false;  // already passed (output is in order)
    if (ix_->intra_only) return next_packet_ <= d && d - next_packet_ <= kReadThroughPackets;
    return run_start_ <= k && next_packet_ + kReadThroughPackets >= k;
  }

  std::string Attempt(int t, bool fresh, const Sink& sink, const std::function<bool()>& abort,
                      bool* aborted) {
    const int d = ix_->frame_packet[t];
    const int64_t want = ix_->frame_pts[t];
    if (fresh) {
      const int start = ix_->intra_only ? d : ix_->frame_key[t];
      if (!Seek(start)) return "cannot be reached (seeking in the file failed)";
      avcodec_flush_buffers(codec_.get());
      run_active_ = true;
      run_start_ = start;
      run_min_pts_ = ix_->packets[start].pts;
      last_out_pts_ = INT64_MIN;
      eof_sent_ = false;
    }
    std::string failure;
    bool got = false;
    while (true) {
      // Collect what the decoder has.
      while (true) {
        const int r = avcodec_receive_frame(codec_.get(), frame_.get());
        if (r == AVERROR(EAGAIN)) break;
        if (r == AVERROR_EOF) {
          run_active_ = false;
          break;
        }
        if (r < 0) {
          failure = kDamaged;  // a packet failed; which one the timestamps tell below
          continue;
        }
        int64_t pts = frame_->pts != AV_NOPTS_VALUE ? frame_->pts : frame_->best_effort_timestamp;
        const bool damaged = (frame_->flags & AV_FRAME_FLAG_CORRUPT) ||
                             frame_->decode_error_flags || damaged_pts_.count(pts);
        const int index = ix_->FrameOfPts(pts);
        if (pts != AV_NOPTS_VALUE) last_out_pts_ = std::max(last_out_pts_, pts);
        if (index >= 0 && pts >= run_min_pts_) {
          if (damaged) {
            if (index == t) {
              av_frame_unref(frame_.get());
              return kDamaged;
            }
          } else {
            std::string why;
            cv::Mat image = Convert(frame_.get(), &why);
            if (image.empty()) {
              if (index == t) {
                av_frame_unref(frame_.get());
                return why;
              }
            } else {
              if (index == t) got = true;
              sink(index, std::move(image));
            }
          }
        }
        av_frame_unref(frame_.get());
      }
      if (got) return "";
      if (!run_active_) return failure.empty() ? "was not produced by the decoder" : failure;
      if (last_out_pts_ > want) return failure.empty() ? kDamaged : failure;  // passed t
      if (abort && abort()) {
        *aborted = true;
        return "";
      }
      if (eof_sent_) return failure.empty() ? "was not produced by the decoder" : failure;
      // Feed the next packet (intra-only: skip up to the frame's own packet).
      const int ord = NextPacket();
      if (ord == -1) {
        avcodec_send_packet(codec_.get(), nullptr);
        eof_sent_ = true;
        continue;
      }
      if (ord < 0) {
        run_active_ = false;
        return "cannot be reached (the file reads differently than when opened)";
      }
      if (ix_->intra_only && ord < d) {
        av_packet_unref(pkt_.get());
        continue;
      }
      const int errors_before = damage_.errors;
      const int r = avcodec_send_packet(codec_.get(), pkt_.get());
      av_packet_unref(pkt_.get());
      if (!frame_threads_ && damage_.errors != errors_before)
        damaged_pts_.insert(ix_->packets[ord].pts);
      if (r < 0 && r != AVERROR(EAGAIN)) {
        if (ord == d) return kDamaged;
        failure.clear();  // another frame's packet; it is reported when asked for
      }
    }
  }

  // Reads the next packet of the video stream into pkt_; its ordinal in the index, -1 at the
  // end of the file, -2 for a packet the index does not know.
  int ReadPacket() {
    while (true) {
      const int r = av_read_frame(fmt_.get(), pkt_.get());
      if (r < 0) return -1;
      if (pkt_->stream_index != ix_->stream) {
        av_packet_unref(pkt_.get());
        continue;
      }
      if (pkt_->size == 0) {  // an AVI "repeat" chunk: not a frame, never indexed
        av_packet_unref(pkt_.get());
        continue;
      }
      auto it = ix_->pts_to_packet.find(pkt_->pts);
      if (it == ix_->pts_to_packet.end()) return -2;
      const PacketInfo& info = ix_->packets[it->second];
      if (info.pos >= 0 && pkt_->pos >= 0 && info.pos != pkt_->pos) return -2;
      return it->second;
    }
  }

  // The packet after the last one fed, in pkt_.
  int NextPacket() {
    if (pending_) {
      pending_ = false;
      return next_packet_++;
    }
    const int ord = ReadPacket();
    if (ord == -1) return -1;
    if (ord != next_packet_) {
      av_packet_unref(pkt_.get());
      next_packet_ = -1;
      return -2;
    }
    return next_packet_++;
  }

  // Positions the demuxer so that pkt_ holds packet k (pending_).
  bool Seek(int k) {
    av_packet_unref(pkt_.get());
    pending_ = false;
    next_packet_ = -1;
    run_active_ = false;
    // Seek by the key's timestamp; if the demuxer lands past it, by earlier keys; last, from
    // the start of the file.
    int key = k;
    for (int attempt = 0; attempt < 4; ++attempt) {
      const PacketInfo& p = ix_->packets[key];
      if (av_seek_frame(fmt_.get(), ix_->stream, SeekTimestamp(p.pts, p.dts),
                        AVSEEK_FLAG_BACKWARD) >= 0 && ReadUpTo(k))
        return true;
      do --key; while (key > 0 && !ix_->packets[key].key);
      if (key < 0) break;
    }
    // From the start: reopen (always possible) and read forward without decoding.
    try {
      fmt_ = OpenFormat(ix_->file);
    } catch (const InputError&) {
      return false;
    }
    for (unsigned i = 0; i < fmt_->nb_streams; ++i)
      if (static_cast<int>(i) != ix_->stream) fmt_->streams[i]->discard = AVDISCARD_ALL;
    return ReadUpTo(k);
  }

  bool ReadUpTo(int k) {
    while (true) {
      const int ord = ReadPacket();
      if (ord == k) {
        pending_ = true;
        next_packet_ = k;
        return true;
      }
      av_packet_unref(pkt_.get());
      if (ord == -1 || ord == -2 || ord > k) return false;
    }
  }

  cv::Mat Convert(const AVFrame* f, std::string* why) {
    if (f->width != ix_->size.width || f->height != ix_->size.height) {
      *why = "is " + std::to_string(f->width) + "x" + std::to_string(f->height) + ", not " +
             std::to_string(ix_->size.width) + "x" + std::to_string(ix_->size.height);
      return {};
    }
    const AVPixFmtDescriptor* desc = av_pix_fmt_desc_get(static_cast<AVPixelFormat>(f->format));
    const bool deep = desc && desc->comp[0].depth > 8;
    // The settings of OpenCV's FFmpeg backend (and of the live recorder's conversion):
    // swscale, SWS_BICUBIC, to BGR24 (BGR48 for more than 8 bits).
    sws_ = sws_getCachedContext(sws_, f->width, f->height, static_cast<AVPixelFormat>(f->format),
                                f->width, f->height, deep ? AV_PIX_FMT_BGR48 : AV_PIX_FMT_BGR24,
                                SWS_BICUBIC, nullptr, nullptr, nullptr);
    if (!sws_) {
      *why = std::string("has pixel format '") + (desc ? desc->name : "?") +
             "', which cannot be converted to BGR";
      return {};
    }
    cv::Mat out(f->height, f->width, deep ? CV_16UC3 : CV_8UC3);
    uint8_t* dst[4] = {out.data, nullptr, nullptr, nullptr};
    int dst_step[4] = {static_cast<int>(out.step[0]), 0, 0, 0};
    sws_scale(sws_, f->data, f->linesize, 0, f->height, dst, dst_step);
    return out;
  }

  std::shared_ptr<const StreamIndex> ix_;
  FormatPtr fmt_;
  CodecPtr codec_;
  PacketPtr pkt_;
  FramePtr frame_;
  SwsContext* sws_ = nullptr;
  bool frame_threads_ = false;
  DamageLog damage_;
  std::set<int64_t> damaged_pts_;  // packets the decoder logged errors for
  bool pending_ = false;    // pkt_ holds packet next_packet_, not yet fed
  int next_packet_ = -1;    // ordinal of the next packet to feed; -1 unknown
  bool run_active_ = false;  // the decoder has been fed continuously since run_start_
  int run_start_ = -1;
  int64_t run_min_pts_ = INT64_MIN;  // frames presented before the run's keyframe are not kept
  int64_t last_out_pts_ = INT64_MIN;
  bool eof_sent_ = false;
};

class LibavVideoSource : public FrameSource {
 public:
  LibavVideoSource(std::shared_ptr<const StreamIndex> index, FormatPtr format, double fps,
                   const ReplayOptions& options, uint64_t cache_id)
      : ix_(std::move(index)), fps_(fps),
        cache_(options.cache ? options.cache : FrameCache::Shared()), cache_id_(cache_id),
        prefetch_(options.prefetch) {
    const int64_t t0 = ix_->frame_pts.front();
    for (int64_t pts : ix_->frame_pts)
      timestamps_s_.push_back((pts - t0) * av_q2d(ix_->time_base));
    decoder_ = std::make_unique<Decoder>(ix_, std::move(format));
    const size_t frame_bytes = static_cast<size_t>(ix_->size.area()) * 3;
    prefetch_window_ = frame_bytes ? static_cast<int>(std::min<size_t>(
                                         kPrefetchFrames, cache_->Stats().budget_bytes / 4 / frame_bytes))
                                   : 0;
    worker_ = std::thread([this] { Work(); });
  }

  ~LibavVideoSource() override {
    {
      std::lock_guard lock(mu_);
      stop_ = true;
    }
    cv_.notify_all();
    worker_.join();
  }

  int FrameCount() const override { return static_cast<int>(timestamps_s_.size()); }
  double Fps() const override { return fps_; }
  cv::Size FrameSize() const override { return ix_->size; }
  double TimestampS(int index) const override { return timestamps_s_.at(index); }
  std::string Describe() const override {
    return ix_->file.string() + " (video, " + std::to_string(FrameCount()) + " frames)";
  }

  Frame Read(int index) override {
    Require(index >= 0 && index < FrameCount(), ix_->file.string(),
            "frame " + std::to_string(index) + " is out of range (0.." +
                std::to_string(FrameCount() - 1) + ")");
    cv::Mat cached;
    std::unique_lock lock(mu_);
    NoteMotion(index);
    if (cache_->Get(cache_id_, index, &cached)) {
      lock.unlock();
      cv_.notify_all();  // prefetch keeps ahead
      return {cached.clone(), index, timestamps_s_[index]};
    }
    demand_ = index;
    const uint64_t ticket = ++requests_;
    cv_.notify_all();
    cv_.wait(lock, [&] { return answered_ == ticket; });
    if (!answer_error_.empty()) throw InputError(answer_error_);
    cv::Mat image = answer_.clone();
    answer_.release();
    return {image, index, timestamps_s_[index]};
  }

 private:
  void NoteMotion(int index) {  // under mu_
    const int step = index - position_;
    direction_ = step != 0 && std::abs(step) <= kMotionStep ? (step > 0 ? 1 : -1) : 0;
    position_ = index;
    prefetch_stalled_ = false;
  }

  // Next frame to decode ahead, or -1. Under mu_.
  int PrefetchTarget() const {
    if (!prefetch_ || direction_ == 0 || prefetch_stalled_) return -1;
    for (int k = 1; k <= prefetch_window_; ++k) {
      const int f = position_ + direction_ * k;
      if (f < 0 || f >= FrameCount()) return -1;
      if (failed_.count(f)) return -1;
      if (!cache_->Contains(cache_id_, f)) return f;
    }
    return -1;
  }

  void Work() {
    std::unique_lock lock(mu_);
    while (true) {
      int prefetch = -1;
      cv_.wait(lock, [&] {
        return stop_ || demand_ >= 0 || (prefetch = PrefetchTarget()) >= 0;
      });
      if (stop_) return;
      if (demand_ >= 0) {
        const int t = demand_;
        demand_ = -1;
        const uint64_t ticket = requests_;
        lock.unlock();
        cv::Mat image;
        std::string error;
        if (!cache_->Peek(cache_id_, t, &image)) {  // a prefetch may just have decoded it
          error = Decode(t, false, [] { return false; }, &image);
          if (error.empty()) {
            try {
              cache_->Put(cache_id_, t, image);
            } catch (const std::exception&) {  // out of memory: answer without caching
            }
          }
        }
        lock.lock();
        if (!error.empty()) failed_.insert(t);
        answer_ = image;  // shared with the cache: Read() copies it
        answer_error_ = error;
        answered_ = ticket;
        cv_.notify_all();
        continue;
      }
      lock.unlock();
      cv::Mat unused;
      const std::string error =
          Decode(prefetch, true, [this] { return demand_.load() >= 0 || stop_.load(); }, &unused);
      lock.lock();
      if (!error.empty()) failed_.insert(prefetch);
      // Not kept (the budget is full of frames used more recently): stop until the reader moves.
      if (!cache_->Contains(cache_id_, prefetch)) prefetch_stalled_ = true;
    }
  }

  // Runs the decoder for frame t on the worker; `image` gets t (not put in the cache: the
  // caller does, after answering).
  std::string Decode(int t, bool prefetching, const std::function<bool()>& abort, cv::Mat* image) {
    bool aborted = false;
    try {
      return decoder_->Produce(
          t,
          [&](int index, cv::Mat decoded) {
            if (index == t && !prefetching) {
              *image = std::move(decoded);  // the caller caches it
              return;
            }
            cache_->Put(cache_id_, index, decoded, prefetching);
          },
          abort, &aborted);
    } catch (const std::exception& e) {
      return ix_->FrameError(t, std::string("cannot be decoded (") + e.what() + ")");
    }
  }

  std::shared_ptr<const StreamIndex> ix_;
  double fps_;
  std::vector<double> timestamps_s_;
  std::shared_ptr<FrameCache> cache_;
  uint64_t cache_id_;
  bool prefetch_;
  int prefetch_window_ = 0;
  std::unique_ptr<Decoder> decoder_;  // the worker's

  std::mutex mu_;
  std::condition_variable cv_;
  std::atomic<int> demand_{-1};
  std::atomic<bool> stop_{false};
  uint64_t requests_ = 0, answered_ = 0;
  cv::Mat answer_;
  std::string answer_error_;
  int position_ = -1000, direction_ = 0;
  bool prefetch_stalled_ = false;
  std::set<int> failed_;
  std::thread worker_;
};

}  // namespace

std::unique_ptr<FrameSource> OpenLibavVideo(const fs::path& file, const ReplayOptions& options) {
  QuietLibav();
  const std::string name = file.string();
  FormatPtr fmt = OpenFormat(file);
  int stream = av_find_best_stream(fmt.get(), AVMEDIA_TYPE_VIDEO, -1, -1, nullptr, 0);
  const auto usable = [&] {
    if (stream < 0) return false;
    const AVCodecParameters* par = fmt->streams[stream]->codecpar;
    return par->width > 0 && par->height > 0;
  };
  if (!usable()) {  // streams or sizes only known after probing packets (MPEG-TS, raw streams)
    if (avformat_find_stream_info(fmt.get(), nullptr) < 0)
      throw InputError(name + ": cannot open video (unknown format or corrupt header)");
    stream = av_find_best_stream(fmt.get(), AVMEDIA_TYPE_VIDEO, -1, -1, nullptr, 0);
  }
  if (stream < 0) throw InputError(name + ": holds no video stream");
  if (!usable()) throw InputError(name + ": video stream has no frame size");
  AVStream* st = fmt->streams[stream];
  // Before anything is sized from it (decoder, scaler, frames, cache): the image readers' limit.
  CheckImageSizeLimit(st->codecpar->width, st->codecpar->height, name, "video stream",
                      "stream parameters");
  if (!avcodec_find_decoder(st->codecpar->codec_id)) {
    throw InputError(name + ": codec '" + avcodec_get_name(st->codecpar->codec_id) +
                     "' cannot be decoded by this FFmpeg build");
  }
  for (unsigned i = 0; i < fmt->nb_streams; ++i)
    if (static_cast<int>(i) != stream) fmt->streams[i]->discard = AVDISCARD_ALL;

  auto ix = std::make_shared<StreamIndex>();
  ix->file = file;
  ix->stream = stream;
  ix->time_base = st->time_base;
  ix->size = {st->codecpar->width, st->codecpar->height};

  // The packet index: one pass over the file, no decoding.
  PacketPtr pkt(av_packet_alloc());
  bool last_corrupt = false, timestamps = true;
  int64_t last_duration = 0;
  while (av_read_frame(fmt.get(), pkt.get()) >= 0) {
    if (pkt->stream_index == stream && pkt->size > 0) {
      ix->packets.push_back({pkt->pts, pkt->dts, pkt->pos, pkt->size,
                             (pkt->flags & AV_PKT_FLAG_KEY) != 0,
                             (pkt->flags & AV_PKT_FLAG_DISCARD) != 0});
      last_corrupt = (pkt->flags & AV_PKT_FLAG_CORRUPT) != 0;
      timestamps = timestamps && pkt->pts != AV_NOPTS_VALUE;
      if (pkt->duration > 0) last_duration = pkt->duration;
    }
    av_packet_unref(pkt.get());
  }
  if (!timestamps) return nullptr;
  for (int i = 0; i < static_cast<int>(ix->packets.size()); ++i) {
    const PacketInfo& p = ix->packets[i];
    if (!ix->pts_to_packet.emplace(p.pts, i).second) return nullptr;  // ambiguous timestamps
    if (!p.discard) ix->frame_pts.push_back(p.pts);
  }
  Require(!ix->frame_pts.empty(), name, "video holds no frames");
  std::sort(ix->frame_pts.begin(), ix->frame_pts.end());
  const int n = static_cast<int>(ix->frame_pts.size());
  for (int i = 0; i < n; ++i) {
    ix->pts_to_frame[ix->frame_pts[i]] = i;
    ix->frame_packet.push_back(ix->pts_to_packet[ix->frame_pts[i]]);
  }
  // Start of decoding for each frame: the last keyframe at or before its packet (decode order)
  // that is presented no later than the frame (leading pictures of an open GOP need the GOP
  // before); the first packet if there is none.
  std::vector<int> keys;
  for (int i = 0; i < static_cast<int>(ix->packets.size()); ++i)
    if (ix->packets[i].key) keys.push_back(i);
  bool in_order = true, discards = false, all_key = true;
  for (size_t i = 0; i < ix->packets.size(); ++i) {
    in_order = in_order && (i == 0 || ix->packets[i].pts > ix->packets[i - 1].pts);
    discards = discards || ix->packets[i].discard;
    all_key = all_key && ix->packets[i].key;
  }
  ix->intra_only = all_key && in_order && !discards;
  for (int i = 0; i < n; ++i) {
    const int d = ix->frame_packet[i];
    auto it = std::upper_bound(keys.begin(), keys.end(), d);
    int key = 0;
    while (it != keys.begin()) {
      --it;
      if (ix->packets[*it].pts <= ix->frame_pts[i]) {
        key = *it;
        break;
      }
    }
    ix->frame_key.push_back(key);
  }

  // Frame rate: the container's, else from the timestamps.
  const double tb = av_q2d(st->time_base);
  const double span_s = (ix->frame_pts.back() - ix->frame_pts.front()) * tb;
  double fps = av_q2d(st->avg_frame_rate);
  if (!(fps > 0) || !std::isfinite(fps) || fps > 1000) fps = av_q2d(st->r_frame_rate);
  if (!(fps > 0) || !std::isfinite(fps) || fps > 1000) fps = n > 1 && span_s > 0 ? (n - 1) / span_s : 30.0;

  // Truncation: the index against what the container declares (frame count, else duration).
  const double period_s = last_duration > 0 ? last_duration * tb : 1.0 / fps;
  const int packets = static_cast<int>(ix->packets.size());
  auto truncated = [&](const std::string& declared) {
    return InputError(name + ": video is truncated or corrupt: its packets stop at frame " +
                      std::to_string(n) + " of " + declared);
  };
  if (st->nb_frames > 0) {
    const double declared = static_cast<double>(st->nb_frames);
    if (packets + std::max(1.0, 0.01 * declared) < declared)
      throw truncated(std::to_string(st->nb_frames) + " declared");
  } else {
    double declared_s = -1;
    if (st->duration != AV_NOPTS_VALUE && st->duration > 0) {
      declared_s = st->duration * tb;
    } else if (const AVDictionaryEntry* tag = av_dict_get(st->metadata, "DURATION", nullptr, 0)) {
      declared_s = ParseDurationTag(tag->value);
    } else if (fmt->nb_streams == 1 && fmt->duration > 0) {
      declared_s = fmt->duration / static_cast<double>(AV_TIME_BASE);
    }
    const double indexed_s = span_s + period_s;
    if (declared_s > 0 && indexed_s + std::max(1.5 * period_s, 0.01 * declared_s) < declared_s) {
      char what[96];
      std::snprintf(what, sizeof what, "%ld declared (%.2f s of %.2f s)",
                    std::lround(declared_s / period_s), indexed_s, declared_s);
      throw truncated(what);
    }
  }
  if (last_corrupt) {
    throw InputError(name + ": video is truncated or corrupt: the file ends inside frame " +
                     std::to_string(ix->FrameOfPts(ix->packets.back().pts)));
  }

  std::error_code ec;
  const auto mtime = fs::last_write_time(file, ec).time_since_epoch().count();
  const uint64_t cache_id = FrameCache::SourceId(fs::absolute(file, ec).string() + "|" +
                                                 std::to_string(fs::file_size(file, ec)) + "|" +
                                                 std::to_string(mtime));
  return std::make_unique<LibavVideoSource>(std::move(ix), std::move(fmt), fps, options, cache_id);
}

}  // namespace mirrorcap
