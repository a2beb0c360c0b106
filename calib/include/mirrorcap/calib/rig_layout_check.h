#pragma once
// The one check that a rig fits a layout (and the frames), shared by every job and by
// LoadSession, so that track, reconstruct, ratio and the GUI accept and refuse the same rigs.
// Thread-safety: reentrant.

#include <string>

#include <opencv2/core/types.hpp>

#include "mirrorcap/calib/rig.h"
#include "mirrorcap/capture/view_layout.h"

namespace mirrorcap {

// Throws InputError("<rig_context>: ...") unless the rig names every view of the layout with
// the same mirror flag and has the layout's image size.
void CheckRigMatchesLayout(const Rig& rig, const ViewLayout& layout,
                           const std::string& rig_context);

// Throws InputError unless the rig was calibrated at `frame_size` (`frames` names the
// frames in the message, e.g. FrameSource::Describe()).
void CheckRigMatchesFrames(const Rig& rig, cv::Size frame_size, const std::string& rig_context,
                           const std::string& frames);

}  // namespace mirrorcap
