#include "take_inputs.h"

#include "mirrorcap/calib/rig_layout_check.h"

namespace mirrorcap::jobs_internal {

TakeInputs OpenTake(const std::filesystem::path& input, const std::filesystem::path& layout,
                    const std::filesystem::path& rig) {
  TakeInputs t;
  t.source = OpenReplay(input);
  t.layout = LoadLayout(layout);
  CheckLayoutMatchesFrame(t.layout, t.source->FrameSize(), layout.string());
  if (!rig.empty()) {
    t.rig = LoadRig(rig);
    CheckRigMatchesLayout(*t.rig, t.layout, rig.string());
    CheckRigMatchesFrames(*t.rig, t.source->FrameSize(), rig.string(), t.source->Describe());
  }
  return t;
}

}  // namespace mirrorcap::jobs_internal
