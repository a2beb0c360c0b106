// The option tables (common/option_table.h) of the tracker and detail settings: one
// definition per field gives the JSON a session records, the range checks, `--set` and the
// listing; the green preset and the detector's default colour are one range.

#include <gtest/gtest.h>

#include <set>
#include <string>

#include <nlohmann/json.hpp>

#include "mirrorcap/common/errors.h"
#include "mirrorcap/details/details_settings.h"
#include "mirrorcap/tracking/marker_color.h"
#include "mirrorcap/tracking/session.h"
#include "mirrorcap/tracking/tracker_settings.h"

namespace mirrorcap {
namespace {

std::set<std::string> Keys(const nlohmann::json& j, const std::string& prefix = "") {
  std::set<std::string> out;
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (it->is_object())
      for (const std::string& k : Keys(*it, prefix + it.key() + ".")) out.insert(k);
    else
      out.insert(prefix + it.key());
  }
  return out;
}

TEST(TrackerSettings, SessionJsonKeysAreTheContractsAndRoundTrip) {
  // session.json's "settings" object (docs/tracking.md): exactly these keys.
  const std::set<std::string> contract = {
      "detector.color", "detector.min_area_px", "detector.max_area_px", "detector.min_roundness",
      "detector.min_fill", "detector.scan_step_px", "detector.border_margin_px",
      "detector.trusted_roundness", "detector.centroid", "detector.max_background_scatter",
      "detector.min_marker_contrast",
      "association.epipolar_tol_px", "association.near_mm", "association.far_mm",
      "association.ambiguity_margin_px", "association.surface_tol_mm", "gate_px",
      "gate_speed_factor", "max_gate_px", "jump_px", "ambiguity_margin_px",
      "max_predicted_frames", "optical_flow", "flow_window_px", "flow_levels", "reacquire_px",
      "reacquire_rig_px", "consistency_tol_px", "max_lost_fraction", "sudden_fraction",
      "sudden_min_tracks", "entering_depth_tol_mm", "review_surface_tol_mm",
      "review_trajectory_tol_mm", "review_offset_tol_mm",
      "review_three_view_tol_px", "path_review_tol_px", "path_review_neighbours"};
  const TrackerOptions defaults;
  EXPECT_EQ(Keys(TrackerOptionsToJson(defaults)), contract);

  TrackerOptions o;
  o.gate_px = 9.5;
  o.detector.min_area_px = 4;
  o.detector.centroid = CentroidMethod::kIntensity;
  o.association.surface_tol_mm = 7;
  o.optical_flow = false;
  o.flow_levels = 2;
  const TrackerOptions back = TrackerOptionsFromJson(TrackerOptionsToJson(o), "test");
  EXPECT_EQ(TrackerOptionsToJson(back), TrackerOptionsToJson(o));
  EXPECT_DOUBLE_EQ(back.gate_px, 9.5);
  EXPECT_EQ(back.detector.centroid, CentroidMethod::kIntensity);
}

TEST(TrackerSettings, RangesCheckSetAndListFromOneDefinition) {
  TrackerOptions o;
  EXPECT_TRUE(o.Check(nullptr));
  o.gate_px = 0;
  std::string why;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("gate_px"), std::string::npos) << why;
  EXPECT_NE(why.find("px"), std::string::npos) << why;
  o = TrackerOptions{};
  o.detector.min_roundness = 1.5;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("detector.min_roundness"), std::string::npos) << why;
  o = TrackerOptions{};
  o.max_gate_px = 4;  // below gate_px: the cross-field rule
  EXPECT_FALSE(o.Check(&why));

  TrackerOptions s;
  TrackerSettings().SetFromText(&s, "gate_px=11", "--set");
  TrackerSettings().SetFromText(&s, "detector.centroid=intensity", "--set");
  TrackerSettings().SetFromText(&s, "optical_flow=false", "--set");
  TrackerSettings().SetFromText(&s, "flow_levels=4", "--set");
  EXPECT_DOUBLE_EQ(s.gate_px, 11);
  EXPECT_EQ(s.detector.centroid, CentroidMethod::kIntensity);
  EXPECT_FALSE(s.optical_flow);
  EXPECT_EQ(s.flow_levels, 4);
  for (const char* bad : {"gate_px=-1", "gate_px=abc", "nope=1", "flow_levels=2.5",
                          "detector.centroid=median", "optical_flow=1", "gate_px"}) {
    TrackerOptions t;
    EXPECT_THROW(TrackerSettings().SetFromText(&t, bad, "--set"), InputError) << bad;
  }
  // JSON with a value of the wrong type names the field.
  nlohmann::json j = TrackerOptionsToJson(TrackerOptions{});
  j["detector"]["min_fill"] = "half";
  try {
    TrackerOptionsFromJson(j, "session.json: settings");
    ADD_FAILURE() << "accepted a string min_fill";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("detector.min_fill"), std::string::npos) << e.what();
  }
  const std::string listing = TrackerSettings().Describe();
  for (const auto& f : TrackerSettings().fields())
    EXPECT_NE(listing.find(f.name + " = "), std::string::npos) << f.name;
  EXPECT_NE(listing.find("gate_px = 8.0 px  (0, inf)"), std::string::npos) << listing;
}

TEST(MarkerColor, TheGreenPresetIsTheDetectorsDefault) {
  const HsvRange green = ParseMarkerColor(kDefaultMarkerColor, "test");
  const HsvRange defaults;
  EXPECT_EQ(green.ToString(), defaults.ToString());
  EXPECT_EQ(DetectorOptions{}.color.ToString(), green.ToString());
}

TEST(DetailSettings, EveryFieldRoundTripsAndTheKernelUsedIsNamed) {
  RatioJobOptions o;
  o.details.rbf.k_px = 40;
  o.details.refine.mode = RefineMode::kNone;
  o.normal.strength = 3;
  const nlohmann::json j = DetailSettings().ToJson(o);
  RatioJobOptions back;
  DetailSettings().FromJson(j, &back, "test");
  EXPECT_EQ(DetailSettings().ToJson(back), j);
  EXPECT_EQ(j["rbf"]["kernel"], "exp");
  EXPECT_EQ(j["refine"]["mode"], "none");
  // The refined path's kernel is Matern 3/2, the plain one the paper's exp: named, not silent.
  EXPECT_EQ(EffectiveKernel(back.details), RbfKernel::kExp);
  EXPECT_EQ(EffectiveKernel(RatioJobOptions{}.details), RbfKernel::kMatern32);
  std::string why;
  RatioJobOptions bad;
  bad.details.rbf.k_px = 0.1;
  EXPECT_FALSE(bad.details.Check(&why));
  EXPECT_NE(why.find("rbf.k_px"), std::string::npos) << why;
  bad = RatioJobOptions{};
  bad.normal.presmooth_sigma_px = 30;
  EXPECT_FALSE(bad.normal.Check(&why));
  EXPECT_NE(why.find("normal.presmooth_sigma_px"), std::string::npos) << why;
  RatioJobOptions s;
  DetailSettings().SetFromText(&s, "rbf.kernel=matern32", "--set");
  DetailSettings().SetFromText(&s, "refine.flow_scale=1", "--set");
  EXPECT_EQ(s.details.rbf.kernel, RbfKernel::kMatern32);
  EXPECT_EQ(s.details.refine.flow_scale, 1);
  EXPECT_THROW(DetailSettings().SetFromText(&s, "refine.flow_scale=3", "--set"), InputError);
}

}  // namespace
}  // namespace mirrorcap
