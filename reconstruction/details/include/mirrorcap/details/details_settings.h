#pragma once
// The option table of the expression-detail settings (common/option_table.h): every field of
// DetailOptions (rbf.*, ratio.*, refine.*) and NormalMapOptions (normal.*) defined once, with
// its unit, range and help. details_summary.json's "settings", the Check() functions,
// `mirrorcap ratio --set` / `transfer --set` and `mirrorcap settings` come from it.
// Thread-safety: built once, then immutable.

#include <string>

#include "mirrorcap/common/option_table.h"
#include "mirrorcap/details/details_job.h"

namespace mirrorcap {

// Over RatioJobOptions: its `details` (rbf., ratio., refine.) and `normal` (normal.) fields.
const OptionTable<RatioJobOptions>& DetailSettings();

// The RBF kernel the warp really uses: the refined path (refine.mode flow with
// refine.smooth_kernel) uses the Matern 3/2 kernel of the same k; otherwise rbf.kernel
// (the paper's exp(-r/k) by default). Every output names it.
RbfKernel EffectiveKernel(const DetailOptions& options);
const char* RbfKernelName(RbfKernel kernel);  // "exp", "matern32"

}  // namespace mirrorcap
