#pragma once
// The whole take in one go, as a composition of the other jobs (`mirrorcap process`):
// track into <out>/session/, reconstruct to <out>/trajectories.{csv,c3d}, ratio images into
// <out>/ratio/ and <out>/normal/, and <out>/summary.json with the settings used.

#include <filesystem>
#include <string>

#include "mirrorcap/jobs/details_jobs.h"
#include "mirrorcap/jobs/reconstruct_job.h"
#include "mirrorcap/jobs/track_job.h"

namespace mirrorcap {

struct ProcessJobOptions {
  std::filesystem::path input, layout, rig;  // rig required
  std::filesystem::path out;                 // output folder (created)
  std::string marker_color = kDefaultMarkerColor;
  int neutral_frame = 0;   // tracking starts there, and so do the ratio images
  bool ratio = true;       // compute ratio images
  bool normals = true;     // and normal maps
  int every = 1;           // ratio keyframe spacing, frames
  bool Check(std::string* why) const;
};

struct ProcessJobSummary : JobResult {
  TrackJobSummary track;
  ReconstructJobSummary reconstruct;
  RatioSessionJobSummary ratio;  // termination kFailed and empty when not run
  bool ratio_run = false;
};

ProcessJobSummary RunProcessJob(const ProcessJobOptions& options, JobContext& context);

}  // namespace mirrorcap
