#pragma once
// The expression-detail jobs (an options struct plus a runner, as `mirrorcap ratio`,
// `mirrorcap transfer`, `mirrorcap process` and the GUI use them). Outputs (docs/details.md):
//   <out>/ratio/ratio_%05d.exr     float32 BGR ratio, full-image size, neutral-frame pixel
//                                  coordinates, 1.0 outside the mask; index = frame index
//   <out>/ratio/mask.png           8-bit, 255 where ratios are valid
//   <out>/ratio/preview_%05d.png   optional 16-bit BGR preview, level = ratio * 32768
//   <out>/ratio/confidence_%05d.png optional 8-bit registration confidence * 255
//   <out>/normal/normal_%05d.png   optional 8-bit RGB tangent-space normal map
//   <out>/details_summary.json     the summary below
// Every file is written atomically. Thread-safety: the runners are reentrant (each call uses
// its own FrameSource, which is thread-bound).

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "mirrorcap/capture/frame_source.h"
#include "mirrorcap/details/normal_map.h"
#include "mirrorcap/details/ratio.h"

namespace mirrorcap {

// Everything the jobs read: frames, the front view's mask and per-frame front-view markers.
struct DetailsInput {
  FrameSource* source = nullptr;    // borrowed
  cv::Mat front_mask;               // CV_8U front-view polygon mask (empty = whole image)
  std::vector<MarkerSet> markers;   // [frame] label -> full-image px (observed markers only)
};

struct RatioJobOptions {
  DetailOptions details;
  int neutral_frame = 0;          // frame index of the neutral face
  int every = 1;                  // keyframe spacing, frames (the paper: 5); cosine in-betweens
  int first_frame = 0;            // first frame written
  int last_frame = -1;            // last frame written (-1 = the last of the take)
  bool normals = false;           // also write normal maps
  NormalMapOptions normal;
  bool previews = false;          // write 16-bit PNG previews
  bool confidence_maps = false;   // write per-frame confidence PNGs
  std::vector<cv::Point2d> face_polygon;  // edited face mask, full-image px (empty = hull)
  bool Check(std::string* why) const;
};

struct RatioJobSummary {
  bool ok = false;
  std::string termination;        // "completed", "cancelled", or why it stopped
  int frames_written = 0;
  int keyframes = 0;
  std::vector<int> failed_keyframes;  // keyframes that could not be warped (interpolated over)
  double marker_radius_px = 0;    // masked/filled disc radius used
  double mask_fraction = 0;       // fraction of the image inside the mask
  double mean_dropped_fraction = 0;  // mean over keyframes of untrusted mask pixels
  double mean_refine_rms_px = 0;  // mean over keyframes of the dense correction's RMS
  bool IsUsable() const { return ok && frames_written > 0; }
};

// Returns false to cancel. Called after every frame written.
using DetailsProgress = std::function<bool(int done, int total)>;

// Computes keyframe ratios (every `every` frames from first_frame, plus last_frame), cosine-
// interpolates the in-betweens, writes the outputs under out_dir. Throws InputError for bad
// options or input (naming the field or frame); per-frame warp failures are reported in the
// summary and bridged by interpolation.
RatioJobSummary RunRatioJob(const DetailsInput& input, const RatioJobOptions& options,
                            const std::filesystem::path& out_dir,
                            const DetailsProgress& progress = {});

struct TransferJobOptions {
  RatioJobOptions ratio;          // how the ratios are computed (normals/previews ignored)
  std::filesystem::path ratio_dir;  // reuse ratio_%05d.exr from here instead (empty = compute)
  double fps = 30.0;              // video output frame rate, Hz
  bool Check(std::string* why) const;
};

struct TransferJobSummary {
  bool ok = false;
  std::string termination;
  int frames_written = 0;
  int points_used = 0;            // target points matched to marker labels
  bool IsUsable() const { return ok && frames_written > 0; }
};

// B'_i = R_i(T) * B for every frame i in [first_frame, last_frame]. `out` ending in .mp4,
// .avi or .mkv is written as a video (written under a temporary name, then renamed), anything
// else as a folder of transfer_%05d.png.
TransferJobSummary RunTransferJob(const DetailsInput& input, const cv::Mat& target_image,
                                  const MarkerSet& target_points,
                                  const TransferJobOptions& options,
                                  const std::filesystem::path& out,
                                  const DetailsProgress& progress = {});

}  // namespace mirrorcap
