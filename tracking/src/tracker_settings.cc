#include "mirrorcap/tracking/tracker_settings.h"

#include "mirrorcap/tracking/marker_color.h"
#include "mirrorcap/tracking/session.h"

namespace mirrorcap {

namespace {
using R = OptionRange;
template <class F>
bool Fail(std::string* why, F&& message) {
  if (why) *why = message();
  return false;
}
}  // namespace

const OptionTable<DetectorOptions>& DetectorSettings() {
  static const OptionTable<DetectorOptions> table = [] {
    OptionTable<DetectorOptions> t;
    t.Text(
        "color", [](const DetectorOptions& o) { return o.color.ToString(); },
        [](DetectorOptions& o, const std::string& s) -> std::string {
          try {
            o.color = ParseMarkerColor(s, "color");
          } catch (const InputError& e) {
            return e.what();
          }
          return "";
        },
        "marker colour range, hsv:H1-H2,S1-S2,V1-V2 (session.json's marker_color decides)");
    t.Number("min_area_px", [](auto& o) -> auto& { return o.min_area_px; }, "px^2", R::AtLeast(1),
             "smallest blob core");
    t.Number("max_area_px", [](auto& o) -> auto& { return o.max_area_px; }, "px^2", R::Positive(),
             "largest blob core");
    t.Number("min_roundness", [](auto& o) -> auto& { return o.min_roundness; }, "",
             R::Between(0, 1), "minor / major axis of the blob's moment ellipse");
    t.Number("min_fill", [](auto& o) -> auto& { return o.min_fill; }, "", R::Between(0, 1),
             "core area / moment-ellipse area");
    t.Integer("scan_step_px", [](auto& o) -> auto& { return o.scan_step_px; }, "px",
              R::Between(0, 4), "coarse scan stride; 0: auto");
    t.Integer("border_margin_px", [](auto& o) -> auto& { return o.border_margin_px; }, "px",
              R::Between(0, 20), "blobs this close to a view's border are partial");
    t.Number("trusted_roundness", [](auto& o) -> auto& { return o.trusted_roundness; }, "",
             R::Between(0, 1), "flatter blobs are detected but marked partial");
    t.Text(
        "centroid",
        [](const DetectorOptions& o) {
          return std::string(o.centroid == CentroidMethod::kCoverage ? "coverage" : "intensity");
        },
        [](DetectorOptions& o, const std::string& s) -> std::string {
          if (s == "coverage") o.centroid = CentroidMethod::kCoverage;
          else if (s == "intensity") o.centroid = CentroidMethod::kIntensity;
          else return "must be 'coverage' or 'intensity'";
          return "";
        },
        "centre estimate: coverage or intensity");
    t.Number("max_background_scatter", [](auto& o) -> auto& { return o.max_background_scatter; },
             "", R::Positive(),
             "skin scatter (RMS / dot contrast) above which the intensity centroid is used");
    t.Number("min_marker_contrast", [](auto& o) -> auto& { return o.min_marker_contrast; }, "",
             R::Between(0, 1),
             "a blob must stand out from its ring by this share of the take's marker contrast");
    return t;
  }();
  return table;
}

const OptionTable<AssociationOptions>& AssociationSettings() {
  static const OptionTable<AssociationOptions> table = [] {
    OptionTable<AssociationOptions> t;
    t.Number("epipolar_tol_px", [](auto& o) -> auto& { return o.epipolar_tol_px; }, "px",
             R::Positive(), "largest reprojection error of a front/mirror pair");
    t.Number("near_mm", [](auto& o) -> auto& { return o.near_mm; }, "mm", R::Positive(),
             "nearest plausible marker depth");
    t.Number("far_mm", [](auto& o) -> auto& { return o.far_mm; }, "mm", R::Positive(),
             "farthest plausible marker depth");
    t.Number("ambiguity_margin_px", [](auto& o) -> auto& { return o.ambiguity_margin_px; }, "px",
             R::AtLeast(0), "a rival pair this close in error makes the pair ambiguous");
    t.Number("surface_tol_mm", [](auto& o) -> auto& { return o.surface_tol_mm; }, "mm",
             R::Positive(), "pairs farther than this from the neighbours' surface are refused");
    return t;
  }();
  return table;
}

const OptionTable<TrackerOptions>& TrackerSettings() {
  static const OptionTable<TrackerOptions> table = [] {
    OptionTable<TrackerOptions> t;
    t.Include("detector", DetectorSettings(), [](auto& o) -> auto& { return o.detector; });
    t.Include("association", AssociationSettings(),
              [](auto& o) -> auto& { return o.association; });
    t.Number("gate_px", [](auto& o) -> auto& { return o.gate_px; }, "px", R::Positive(),
             "search radius around the prediction at rest");
    t.Number("gate_speed_factor", [](auto& o) -> auto& { return o.gate_speed_factor; },
             "px per px/frame", R::AtLeast(0), "the radius grows by this times the speed");
    t.Number("max_gate_px", [](auto& o) -> auto& { return o.max_gate_px; }, "px", R::Positive(),
             "largest search radius");
    t.Number("jump_px", [](auto& o) -> auto& { return o.jump_px; }, "px", R::Positive(),
             "accepted this far from both predictions: jumped");
    t.Number("ambiguity_margin_px", [](auto& o) -> auto& { return o.ambiguity_margin_px; }, "px",
             R::AtLeast(0), "a swap or a second candidate within this: ambiguous");
    t.Integer("max_predicted_frames", [](auto& o) -> auto& { return o.max_predicted_frames; },
              "frames", R::AtLeast(0), "frames a missing marker stays predicted before lost");
    t.Bool("optical_flow", [](auto& o) -> auto& { return o.optical_flow; },
           "pyramidal Lucas-Kanade as the second predictor");
    t.Integer("flow_window_px", [](auto& o) -> auto& { return o.flow_window_px; }, "px",
              R::AtLeast(5), "LK window side");
    t.Integer("flow_levels", [](auto& o) -> auto& { return o.flow_levels; }, "",
              R::Between(0, 6), "LK pyramid levels above the base");
    t.Number("reacquire_px", [](auto& o) -> auto& { return o.reacquire_px; }, "px", R::AtLeast(0),
             "no rig: radius where a lost marker may be picked up again; 0: never");
    t.Number("reacquire_rig_px", [](auto& o) -> auto& { return o.reacquire_rig_px; }, "px",
             R::AtLeast(0), "rig: radius around the projected 3D position");
    t.Number("consistency_tol_px", [](auto& o) -> auto& { return o.consistency_tol_px; }, "px",
             R::Positive(), "rig: front/mirror pair reprojection error limit");
    t.Number("max_lost_fraction", [](auto& o) -> auto& { return o.max_lost_fraction; }, "",
             R{0, 1, true, false}, "the pass stops where more of the tracks are lost/ambiguous");
    t.Number("sudden_fraction", [](auto& o) -> auto& { return o.sudden_fraction; }, "",
             R::Positive(), "share of a view's tracks far from prediction: sudden motion");
    t.Integer("sudden_min_tracks", [](auto& o) -> auto& { return o.sudden_min_tracks; }, "",
              R::AtLeast(1), "tracks a view needs for the sudden-motion test");
    t.Number("entering_depth_tol_mm", [](auto& o) -> auto& { return o.entering_depth_tol_mm; },
             "mm", R::Positive(), "rig: an entering marker's pair must lie this near the face");
    t.Number("review_surface_tol_mm", [](auto& o) -> auto& { return o.review_surface_tol_mm; },
             "mm", R::AtLeast(0),
             "rig: a pairing no third view vouches for must lie this near its neighbours' surface"
             " (or its trajectory); 0: no review");
    t.Number("review_trajectory_tol_mm",
             [](auto& o) -> auto& { return o.review_trajectory_tol_mm; }, "mm", R::AtLeast(0),
             "rig: or this near its own constant-velocity 3D prediction; 0: not used");
    t.Number("review_offset_tol_mm", [](auto& o) -> auto& { return o.review_offset_tol_mm; },
             "mm", R::AtLeast(0),
             "rig: a two-view point off its neighbours' surface by more than its usual offset"
             " plus this is flagged; 0: not used");
    t.Number("review_three_view_tol_px",
             [](auto& o) -> auto& { return o.review_three_view_tol_px; }, "px", R::Positive(),
             "rig: three views vouch for each other within this reprojection error");
    t.Number("path_review_tol_px", [](auto& o) -> auto& { return o.path_review_tol_px; }, "px",
             R::AtLeast(0),
             "a row bending its path by more than its neighbours' bend plus this is flagged;"
             " 0: no review");
    t.Integer("path_review_neighbours",
              [](auto& o) -> auto& { return o.path_review_neighbours; }, "", R::AtLeast(1),
              "neighbouring tracks whose median bend the path review subtracts");
    return t;
  }();
  return table;
}

bool DetectorOptions::Check(std::string* why) const {
  std::string cwhy;
  if (!color.Check(&cwhy)) return Fail(why, [&] { return "color: " + cwhy; });
  if (!DetectorSettings().CheckRanges(*this, why)) return false;
  if (!(max_area_px > min_area_px))
    return Fail(why, [] { return std::string("max_area_px must be above min_area_px"); });
  if (!(trusted_roundness >= min_roundness))
    return Fail(why, [] { return std::string("trusted_roundness must be >= min_roundness"); });
  return true;
}

bool AssociationOptions::Check(std::string* why) const {
  if (!AssociationSettings().CheckRanges(*this, why)) return false;
  if (!(far_mm > near_mm)) return Fail(why, [] { return std::string("need near_mm < far_mm"); });
  return true;
}

bool TrackerOptions::Check(std::string* why) const {
  std::string sub;
  if (!detector.Check(&sub)) return Fail(why, [&] { return "detector." + sub; });
  if (!association.Check(&sub)) return Fail(why, [&] { return "association." + sub; });
  if (!TrackerSettings().CheckRanges(*this, why)) return false;
  if (!(max_gate_px >= gate_px))
    return Fail(why, [] { return std::string("need gate_px <= max_gate_px"); });
  return true;
}

nlohmann::json TrackerOptionsToJson(const TrackerOptions& options) {
  return TrackerSettings().ToJson(options);
}

TrackerOptions TrackerOptionsFromJson(const nlohmann::json& j, const std::string& context) {
  TrackerOptions o;
  TrackerSettings().FromJson(j, &o, context);
  std::string why;
  if (!o.Check(&why)) throw InputError(context + ": " + why);
  return o;
}

}  // namespace mirrorcap
