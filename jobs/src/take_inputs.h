#pragma once
// Opening a take's inputs the one way every job does: frames, layout checked against them,
// rig checked against both (calib/rig_layout_check.h). Internal to the job layer.

#include <filesystem>
#include <memory>
#include <optional>

#include "mirrorcap/calib/rig.h"
#include "mirrorcap/capture/frame_source.h"
#include "mirrorcap/capture/view_layout.h"

namespace mirrorcap::jobs_internal {

struct TakeInputs {
  std::unique_ptr<FrameSource> source;
  ViewLayout layout;
  std::optional<Rig> rig;
};

// `rig` empty: no rig. Throws InputError naming the file.
TakeInputs OpenTake(const std::filesystem::path& input, const std::filesystem::path& layout,
                    const std::filesystem::path& rig);

}  // namespace mirrorcap::jobs_internal
