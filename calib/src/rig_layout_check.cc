#include "mirrorcap/calib/rig_layout_check.h"

#include "mirrorcap/common/errors.h"

namespace mirrorcap {

namespace {
std::string SizeText(cv::Size s) {
  return std::to_string(s.width) + "x" + std::to_string(s.height);
}
}  // namespace

void CheckRigMatchesLayout(const Rig& rig, const ViewLayout& layout,
                           const std::string& rig_context) {
  for (const ViewRegion& v : layout.views) {
    const int i = rig.ViewIndex(v.name);
    Require(i >= 0, rig_context, "has no view '" + v.name + "' of the layout");
    Require(rig.views[i].mirror == v.mirror, rig_context,
            "view '" + v.name + "' is a mirror in one of rig/layout but not the other");
  }
  Require(rig.image_size == layout.image_size, rig_context,
          "image size " + SizeText(rig.image_size) + " differs from the layout's " +
              SizeText(layout.image_size));
}

void CheckRigMatchesFrames(const Rig& rig, cv::Size frame_size, const std::string& rig_context,
                           const std::string& frames) {
  Require(rig.image_size == frame_size, rig_context,
          "image size " + SizeText(rig.image_size) + " differs from the frames of " + frames +
              " (" + SizeText(frame_size) + ")");
}

}  // namespace mirrorcap
