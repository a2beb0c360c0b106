#include "mirrorcap/details/details_job.h"

#include "mirrorcap/details/details_settings.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/common/input_limits.h"
#include "mirrorcap/details/transfer.h"

namespace mirrorcap {
namespace fs = std::filesystem;

namespace {

std::string Indexed(const char* pattern, int i) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), pattern, i);
  return buf;
}

void WriteImage(const fs::path& path, const cv::Mat& image, const std::vector<int>& params = {}) {
  WriteFileAtomicWith(path, [&](const fs::path& tmp) {
    if (!cv::imwrite(tmp.string(), image, params)) {
      throw InputError(path.string() + ": cannot write image");
    }
  });
}

void MakeDir(const fs::path& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  Require(!ec, dir.string(), "cannot create folder: " + ec.message());
}

// A folder beside a job's outputs that the job writes into; Commit() moves everything into
// the output folder (same file system, one rename per file). Without Commit() (the job threw)
// the folder is removed, and so is the output folder if this job created it and it is empty:
// a failing job leaves what was there before untouched and adds nothing.
class StagingDir {
 public:
  explicit StagingDir(const fs::path& out_dir)
      : out_(out_dir), created_out_(!fs::exists(out_dir)),
        dir_(out_dir / (".staging-" + std::to_string(::getpid()))) {
    std::error_code ec;
    fs::remove_all(dir_, ec);
    MakeDir(dir_);
  }
  StagingDir(const StagingDir&) = delete;
  StagingDir& operator=(const StagingDir&) = delete;
  ~StagingDir() {
    if (committed_) return;
    std::error_code ec;
    fs::remove_all(dir_, ec);
    if (created_out_ && fs::is_empty(out_, ec)) fs::remove(out_, ec);
  }
  const fs::path& path() const { return dir_; }
  void Commit() {
    std::vector<fs::path> files;
    for (const auto& e : fs::recursive_directory_iterator(dir_))
      if (e.is_regular_file()) files.push_back(e.path());
    for (const fs::path& f : files) {
      const fs::path target = out_ / fs::relative(f, dir_);
      MakeDir(target.parent_path());
      std::error_code ec;
      fs::rename(f, target, ec);
      Require(!ec, target.string(), "cannot move the finished file into place: " + ec.message());
    }
    std::error_code ec;
    fs::remove_all(dir_, ec);
    committed_ = true;
  }

 private:
  fs::path out_;
  bool created_out_;
  fs::path dir_;
  bool committed_ = false;
};

struct RatioFrame {
  int frame = 0;
  cv::Mat ratio, luma, confidence;
};

// Walks the frames in order: computes the keyframes, cosine-interpolates in between, and hands
// every frame to `emit`. A keyframe whose warp fails is replaced by the last good keyframe
// (ones if there is none yet) and listed in the summary.
class KeyframeSequencer {
 public:
  KeyframeSequencer(const DetailsInput& input, const RatioJobOptions& o, RatioJobSummary* summary)
      : input_(input), o_(o), s_(summary) {
    const int n = input.source->FrameCount();
    last_ = o.last_frame < 0 ? n - 1 : o.last_frame;
    Require(o.neutral_frame < n, "neutral_frame",
            "frame " + std::to_string(o.neutral_frame) + " is past the take's " + std::to_string(n) + " frames");
    Require(o.first_frame < n && last_ < n && o.first_frame <= last_, "frames",
            "first/last frame outside the take's " + std::to_string(n) + " frames");
    Require(static_cast<int>(input.markers.size()) >= n, "markers",
            "marker positions cover " + std::to_string(input.markers.size()) + " of " + std::to_string(n) + " frames");
    const cv::Mat neutral = input.source->Read(o.neutral_frame).image;
    extractor_ = std::make_unique<RatioExtractor>(
        neutral, input.markers[o.neutral_frame], input.front_mask, o.face_polygon, o.details,
        "neutral frame " + std::to_string(o.neutral_frame));
    s_->marker_radius_px = extractor_->marker_radius_px();
    s_->mask_fraction = cv::countNonZero(extractor_->mask()) / static_cast<double>(neutral.total());
  }
  int first() const { return o_.first_frame; }
  int last() const { return last_; }
  const RatioExtractor& extractor() const { return *extractor_; }

  // Returns false when `emit` asked to stop.
  bool Run(const std::function<bool(const RatioFrame&)>& emit) {
    std::vector<int> keys;
    for (int f = o_.first_frame; f <= last_; f += o_.every) keys.push_back(f);
    if (keys.back() != last_) keys.push_back(last_);
    RatioFrame prev;
    double dropped = 0, rms = 0;
    int good = 0;
    for (size_t k = 0; k < keys.size(); ++k) {
      RatioFrame cur = Compute(keys[k], &dropped, &rms, &good);
      ++s_->keyframes;
      if (k == 0) {
        if (!emit(cur)) return false;
      } else {
        for (int f = prev.frame + 1; f < cur.frame; ++f) {
          const double t = static_cast<double>(f - prev.frame) / (cur.frame - prev.frame);
          RatioFrame mid{f, CosineBlend(prev.ratio, cur.ratio, t), CosineBlend(prev.luma, cur.luma, t),
                         o_.confidence_maps ? CosineBlend(prev.confidence, cur.confidence, t) : cv::Mat()};
          if (!emit(mid)) return false;
        }
        if (!emit(cur)) return false;
      }
      prev = cur;
    }
    if (good > 0) {
      s_->mean_dropped_fraction = dropped / good;
      s_->mean_refine_rms_px = rms / good;
    }
    return true;
  }

 private:
  RatioFrame Compute(int f, double* dropped, double* rms, int* good) {
    const Frame frame = input_.source->Read(f);
    FrameDetails d = extractor_->Process(frame.image, input_.markers[f],
                                         o_.confidence_maps ? kKeepConfidence : kKeepNothing);
    RatioFrame r;
    r.frame = f;
    if (d.ok) {
      r.ratio = d.ratio;
      r.luma = d.ratio_luma;
      r.confidence = d.confidence;
      last_good_ = r;
      *dropped += d.dropped_fraction;
      *rms += d.refine_rms_px;
      ++*good;
    } else {
      s_->failed_keyframes.push_back(f);
      if (!last_good_.ratio.empty()) {
        r.ratio = last_good_.ratio;
        r.luma = last_good_.luma;
      } else {
        r.ratio = cv::Mat(frame.image.size(), CV_32FC3, cv::Scalar::all(1));
        r.luma = cv::Mat(frame.image.size(), CV_32F, cv::Scalar(1));
      }
      r.confidence = cv::Mat::zeros(frame.image.size(), CV_32F);
    }
    return r;
  }

  const DetailsInput& input_;
  const RatioJobOptions& o_;
  RatioJobSummary* s_;
  int last_ = 0;
  std::unique_ptr<RatioExtractor> extractor_;
  RatioFrame last_good_;
};

void CheckInput(const DetailsInput& input) {
  Require(input.source != nullptr, "details", "no frame source");
  Require(input.source->FrameCount() > 0, input.source->Describe(), "no frames");
}

}  // namespace

bool RatioJobOptions::Check(std::string* why) const {
  if (!details.Check(why)) return false;
  if (!normal.Check(why)) return false;
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (neutral_frame < 0) return fail("neutral_frame must be >= 0");
  if (every < 1) return fail("every must be >= 1");
  if (first_frame < 0) return fail("first_frame must be >= 0");
  if (last_frame < -1) return fail("last_frame must be >= 0 (or -1 for the last)");
  if (!face_polygon.empty() && face_polygon.size() < 3) return fail("face_polygon needs >= 3 vertices");
  return true;
}

bool TransferJobOptions::Check(std::string* why) const {
  if (!ratio.Check(why)) return false;
  if (!(fps > 0)) {
    if (why) *why = "fps must be > 0";
    return false;
  }
  return true;
}

RatioJobSummary RunRatioJob(const DetailsInput& input, const RatioJobOptions& options,
                            const fs::path& out_dir, const DetailsProgress& progress) {
  std::string why;
  Require(options.Check(&why), "ratio options", why);
  CheckInput(input);
  RatioJobSummary s;
  KeyframeSequencer seq(input, options, &s);
  // Written into a staging folder and moved in at the end: a frame that fails half-way leaves
  // no EXRs of the frames before it (and no previous run's files replaced).
  StagingDir staging(out_dir);
  const fs::path stage = staging.path();
  MakeDir(stage / "ratio");
  if (options.normals) MakeDir(stage / "normal");
  WriteImage(stage / "ratio" / "mask.png", seq.extractor().mask());
  const int total = seq.last() - seq.first() + 1;
  const cv::Mat& mask = seq.extractor().mask();
  const bool finished = seq.Run([&](const RatioFrame& r) {
    WriteImage(stage / "ratio" / Indexed("ratio_%05d.exr", r.frame), r.ratio,
               {cv::IMWRITE_EXR_TYPE, cv::IMWRITE_EXR_TYPE_FLOAT});
    if (options.previews) {
      cv::Mat p;
      r.ratio.convertTo(p, CV_16U, 32768.0);
      WriteImage(stage / "ratio" / Indexed("preview_%05d.png", r.frame), p);
    }
    if (options.confidence_maps) {
      cv::Mat c;
      r.confidence.convertTo(c, CV_8U, 255.0);
      WriteImage(stage / "ratio" / Indexed("confidence_%05d.png", r.frame), c);
    }
    if (options.normals) {
      WriteImage(stage / "normal" / Indexed("normal_%05d.png", r.frame),
                 NormalMapImage(r.luma, mask, options.normal));
    }
    ++s.frames_written;
    return !progress || progress(s.frames_written, total);
  });
  // A cancelled job keeps the frames it finished (the summary says "cancelled").
  staging.Commit();
  s.ok = finished;
  s.termination = finished ? "completed" : "cancelled";
  nlohmann::json j = {{"termination", s.termination},
                      {"frames_written", s.frames_written},
                      {"keyframes", s.keyframes},
                      {"every", options.every},
                      {"neutral_frame", options.neutral_frame},
                      {"failed_keyframes", s.failed_keyframes},
                      {"marker_radius_px", s.marker_radius_px},
                      {"mask_fraction", s.mask_fraction},
                      {"mean_dropped_fraction", s.mean_dropped_fraction},
                      {"mean_refine_rms_px", s.mean_refine_rms_px},
                      {"k_px", options.details.rbf.k_px},
                      {"kernel", RbfKernelName(EffectiveKernel(options.details))},
                      {"first_frame", seq.first()},
                      {"last_frame", seq.last()},
                      {"refine", options.details.refine.mode == RefineMode::kFlow ? "flow" : "none"},
                      {"settings", DetailSettings().ToJson(options)}};
  WriteJsonAtomic(out_dir / "details_summary.json", j);
  return s;
}

TransferJobSummary RunTransferJob(const DetailsInput& input, const cv::Mat& target_image,
                                  const MarkerSet& target_points,
                                  const TransferJobOptions& options, const fs::path& out,
                                  const DetailsProgress& progress) {
  std::string why;
  Require(options.Check(&why), "transfer options", why);
  CheckInput(input);
  Require(!target_image.empty(), "target image", "empty image");
  const RatioJobOptions& ro = options.ratio;
  Require(ro.neutral_frame < static_cast<int>(input.markers.size()), "neutral_frame",
          "no markers for frame " + std::to_string(ro.neutral_frame));
  TransferTable table = BuildTransferTable(target_image.size(), target_points,
                                           input.markers[ro.neutral_frame], ro.details.rbf,
                                           "target points");
  TransferJobSummary s;
  s.points_used = table.points_used;
  std::string ext = out.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  const bool video = ext == ".mp4" || ext == ".avi" || ext == ".mkv";
  const int n = input.source->FrameCount();
  const int first = ro.first_frame, last = ro.last_frame < 0 ? n - 1 : ro.last_frame;
  Require(first <= last && last < n, "frames", "first/last frame outside the take");
  const int total = last - first + 1;
  cv::Mat target8;
  if (video && target_image.depth() != CV_8U) target_image.convertTo(target8, CV_8U, 1.0 / 257);
  else target8 = target_image;

  auto run = [&](const std::function<void(int, const cv::Mat&)>& sink) {
    auto emit = [&](int frame, const cv::Mat& ratio) {
      sink(frame, ApplyTransfer(target8, ratio, table));
      ++s.frames_written;
      return !progress || progress(s.frames_written, total);
    };
    if (!options.ratio_dir.empty()) {
      for (int f = first; f <= last; ++f) {
        const fs::path p = options.ratio_dir / Indexed("ratio_%05d.exr", f);
        CheckImageHeaderSize(p, "ratio image");
        cv::Mat r;
        try {
          r = cv::imread(p.string(), cv::IMREAD_UNCHANGED);
        } catch (const cv::Exception& e) {
          throw InputError(p.string() + ": ratio image cannot be decoded (" + QuoteInput(e.err, 120) + ")");
        }
        Require(!r.empty(), p.string(), "missing or unreadable ratio image");
        Require(r.type() == CV_32FC3 || r.type() == CV_32FC1, p.string(), "not a float32 ratio image");
        if (!emit(f, r)) return false;
      }
      return true;
    }
    RatioJobSummary rs;
    KeyframeSequencer seq(input, ro, &rs);
    return seq.Run([&](const RatioFrame& r) { return emit(r.frame, r.ratio); });
  };

  bool finished = false;
  if (video) {
    WriteFileAtomicWith(out, [&](const fs::path& tmp) {
      const int fourcc = ext == ".avi" ? cv::VideoWriter::fourcc('M', 'J', 'P', 'G')
                         : ext == ".mkv" ? cv::VideoWriter::fourcc('F', 'F', 'V', '1')
                                         : cv::VideoWriter::fourcc('m', 'p', '4', 'v');
      cv::VideoWriter writer(tmp.string(), cv::CAP_FFMPEG, fourcc, options.fps, target8.size(), true);
      if (!writer.isOpened()) throw InputError(out.string() + ": cannot open video writer");
      finished = run([&](int, const cv::Mat& img) { writer.write(img); });
      writer.release();
    });
  } else {
    // As for ratio: staged, moved in at the end; a failing frame leaves no earlier frames.
    StagingDir staging(out);
    finished = run([&](int f, const cv::Mat& img) {
      WriteImage(staging.path() / Indexed("transfer_%05d.png", f), img);
    });
    staging.Commit();
  }
  s.ok = finished;
  s.termination = finished ? "completed" : "cancelled";
  return s;
}

}  // namespace mirrorcap
