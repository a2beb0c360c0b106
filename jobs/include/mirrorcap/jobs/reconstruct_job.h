#pragma once
// 3D trajectories of a tracked session, exported (`mirrorcap reconstruct`;
// docs/trajectories.md).

#include <filesystem>
#include <string>

#include "mirrorcap/jobs/job.h"
#include "mirrorcap/trajectories/reconstruct.h"

namespace mirrorcap {

struct ReconstructJobOptions {
  std::filesystem::path session;  // session folder
  std::filesystem::path out;      // .csv, .c3d or .trc; never one of the session's own files
  std::filesystem::path input;    // frames if not recorded in the session; empty: recorded
  std::string frame = "camera";   // camera, or head:<m1,m2,m3> (3+ stable markers)
  double smooth_hz = 0;           // zero-phase low-pass cut-off, Hz; 0: none
  int fill_gaps_max_frames = 0;   // fill gaps up to this many frames (interpolated); 0: none
  bool Check(std::string* why) const;
};

struct ReconstructJobSummary : JobResult {
  ReconstructResult result;
  std::string report;  // DescribeReconstruction: one line per marker and a total
};

// Stages: "load", "reconstruct", "export". Writes `out` atomically, only when usable.
ReconstructJobSummary RunReconstructJob(const ReconstructJobOptions& options,
                                        JobContext& context);
// The same reconstruction with nothing written (the GUI's 3D review): `out` is ignored.
// Stages: "load", "reconstruct"; failed (with the reason) when no point could be measured.
ReconstructJobSummary RunReconstructReviewJob(const ReconstructJobOptions& options,
                                              JobContext& context);

// Throws InputError when `out` is a file the session reads (tracks2d.csv, session.json, ...)
// or its input, so that no export overwrites its own input.
void RequireNotSessionInput(const std::filesystem::path& out,
                            const std::filesystem::path& session_dir, const std::string& option);

}  // namespace mirrorcap
