#pragma once
// Expression-detail jobs over a session: ratio images and normal maps (`mirrorcap ratio`),
// and detail transfer onto another face (`mirrorcap transfer`); docs/details.md.

#include <filesystem>
#include <optional>
#include <string>

#include "mirrorcap/details/details_job.h"
#include "mirrorcap/jobs/job.h"

namespace mirrorcap {

struct RatioSessionJobOptions {
  std::filesystem::path session;  // session folder (or tracks2d.csv + frames/)
  std::filesystem::path out;      // output folder: ratio/, normal/, details_summary.json
  std::filesystem::path input;    // frames if not recorded in the session
  RatioJobOptions job;            // job.neutral_frame is set from `neutral_frame`
  int neutral_frame = -1;         // neutral frame index; -1: the session's
  bool plain = false;             // the paper's plain RBF warp: no refinement, no confidence
  bool use_interpolated = false;  // also use interpolated marker positions
  bool Check(std::string* why) const;
};

struct RatioSessionJobSummary : JobResult {
  RatioJobSummary ratio;
  int neutral_frame = 0;  // the neutral frame used
};

// Stages: "load", "ratio". Failed keyframes are warned about in the log and make the result
// partial (they were bridged by interpolation).
RatioSessionJobSummary RunRatioSessionJob(const RatioSessionJobOptions& options,
                                          JobContext& context);

struct TransferSessionJobOptions {
  std::filesystem::path session, input;
  std::filesystem::path target_image;   // face image B
  std::filesystem::path target_points;  // B's feature points (JSON, marker labels)
  std::filesystem::path out;            // folder, or .mp4/.avi/.mkv
  TransferJobOptions job;               // job.ratio.neutral_frame is set from `neutral_frame`
  int neutral_frame = -1;               // neutral frame index; -1: the session's
  bool plain = false;
  bool Check(std::string* why) const;
};

struct TransferSessionJobSummary : JobResult {
  TransferJobSummary transfer;
};

// Stages: "load", "transfer".
TransferSessionJobSummary RunTransferSessionJob(const TransferSessionJobOptions& options,
                                                JobContext& context);

}  // namespace mirrorcap
