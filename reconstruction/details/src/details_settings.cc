#include "mirrorcap/details/details_settings.h"

namespace mirrorcap {

namespace {
using R = OptionRange;
const R kPositive = R::Positive();
const R kNonNegative = R::AtLeast(0);

bool Fail(std::string* why, const std::string& m) {
  if (why) *why = m;
  return false;
}
}  // namespace

const char* RbfKernelName(RbfKernel k) { return k == RbfKernel::kMatern32 ? "matern32" : "exp"; }

RbfKernel EffectiveKernel(const DetailOptions& o) {
  if (o.refine.mode == RefineMode::kFlow && o.refine.smooth_kernel) return RbfKernel::kMatern32;
  return o.rbf.kernel;
}

const OptionTable<RatioJobOptions>& DetailSettings() {
  static const OptionTable<RatioJobOptions> table = [] {
    OptionTable<RatioJobOptions> t;
    // rbf.
    t.Number("rbf.k_px", [](auto& o) -> auto& { return o.details.rbf.k_px; }, "px", R::AtLeast(0.5),
             "RBF kernel scale k (exp(-r/k), or the Matern 3/2 kernel of the same scale)");
    t.Text(
        "rbf.kernel", [](const RatioJobOptions& o) { return std::string(RbfKernelName(o.details.rbf.kernel)); },
        [](RatioJobOptions& o, const std::string& s) -> std::string {
          if (s == "exp") o.details.rbf.kernel = RbfKernel::kExp;
          else if (s == "matern32") o.details.rbf.kernel = RbfKernel::kMatern32;
          else return "must be 'exp' or 'matern32'";
          return "";
        },
        "kernel of the plain warp (the refined path uses matern32: refine.smooth_kernel)");
    t.Number("rbf.min_separation_px", [](auto& o) -> auto& { return o.details.rbf.min_separation_px; },
             "px", kNonNegative, "two centres closer than this are refused");
    t.Number("rbf.max_condition", [](auto& o) -> auto& { return o.details.rbf.max_condition; }, "",
             R{1, std::numeric_limits<double>::infinity(), true, false},
             "refuse a system whose condition estimate exceeds this");
    t.Integer("rbf.grid_step_px", [](auto& o) -> auto& { return o.details.rbf.grid_step_px; }, "px",
              R::Between(1, 64), "dense maps: coarse grid spacing (1: exact everywhere)");
    // ratio.
    t.Number("ratio.dark_level", [](auto& o) -> auto& { return o.details.ratio.dark_level; },
             "8-bit levels", kNonNegative, "neutral luminance below this is not divided");
    t.Number("ratio.marker_radius_px", [](auto& o) -> auto& { return o.details.ratio.marker_radius_px; },
             "px", R::Between(0, 100), "disc masked and filled per marker (0: estimate)");
    t.Number("ratio.marker_margin_px", [](auto& o) -> auto& { return o.details.ratio.marker_margin_px; },
             "px", kNonNegative, "added to an estimated radius (the dot's anti-aliased edge)");
    t.Bool("ratio.dot_footprint", [](auto& o) -> auto& { return o.details.ratio.dot_footprint; },
           "also mask each dot's measured footprint in the neutral (estimated radius only)");
    t.Number("ratio.footprint_margin", [](auto& o) -> auto& { return o.details.ratio.footprint_margin; },
             "", R::Between(0, 2), "that footprint grown by this fraction of the dot radius");
    t.Number("ratio.noise_sigma", [](auto& o) -> auto& { return o.details.ratio.noise_sigma; },
             "8-bit levels", R::AtLeast(-1), "luminance noise sd (-1: estimate from the neutral)");
    t.Number("ratio.mask_margin_px", [](auto& o) -> auto& { return o.details.ratio.mask_margin_px; },
             "px", R::AtLeast(-1), "face mask = marker hull grown by this (-1: half the spacing)");
    t.Number("ratio.denoise_sigma_px", [](auto& o) -> auto& { return o.details.ratio.denoise_sigma_px; },
             "px", R::Between(0, 20), "Lee filter window on the ratio, noise from the neutral (0: off)");
    t.Number("ratio.smooth_sigma_px", [](auto& o) -> auto& { return o.details.ratio.smooth_sigma_px; },
             "px", R::Between(0, 50), "Gaussian smoothing of the ratio (0: off)");
    t.Number("ratio.max_ratio", [](auto& o) -> auto& { return o.details.ratio.max_ratio; }, "",
             R{1, std::numeric_limits<double>::infinity(), true, false},
             "ratios are clamped to [0, max_ratio]");
    // refine.
    t.Text(
        "refine.mode",
        [](const RatioJobOptions& o) {
          return std::string(o.details.refine.mode == RefineMode::kFlow ? "flow" : "none");
        },
        [](RatioJobOptions& o, const std::string& s) -> std::string {
          if (s == "flow") o.details.refine.mode = RefineMode::kFlow;
          else if (s == "none") o.details.refine.mode = RefineMode::kNone;
          else return "must be 'flow' or 'none'";
          return "";
        },
        "dense refinement after the RBF warp: flow, or none (the paper's plain warp)");
    t.Bool("refine.smooth_kernel", [](auto& o) -> auto& { return o.details.refine.smooth_kernel; },
           "with flow: the RBF uses the Matern 3/2 kernel (same k, grid step <= 4)");
    t.Number("refine.highpass_sigma_px", [](auto& o) -> auto& { return o.details.refine.highpass_sigma_px; },
             "px", kPositive, "log-intensity high-pass before the flow");
    t.Number("refine.smooth_sigma_px", [](auto& o) -> auto& { return o.details.refine.smooth_sigma_px; },
             "px", kPositive, "weighted Gaussian regularising the raw flow");
    t.Number("refine.max_residual_px", [](auto& o) -> auto& { return o.details.refine.max_residual_px; },
             "px", kPositive, "refined residual clamped to this length");
    t.Number("refine.prior_weight", [](auto& o) -> auto& { return o.details.refine.prior_weight; }, "",
             kNonNegative, "pull of the residual toward 0, relative to mean texture");
    t.Number("refine.robust_px", [](auto& o) -> auto& { return o.details.refine.robust_px; }, "px",
             kPositive, "IRLS (Huber) scale: raw flow this far off the smooth field");
    t.Bool("refine.reject_new_structure",
           [](auto& o) -> auto& { return o.details.refine.reject_new_structure; },
           "downweight where the frame has detail the neutral lacks");
    t.Number("refine.evidence_sigma_px", [](auto& o) -> auto& { return o.details.refine.evidence_sigma_px; },
             "px", kNonNegative, "raw flow weighted by the residual share it explains (0: off)");
    t.Number("refine.evidence_noise", [](auto& o) -> auto& { return o.details.refine.evidence_noise; },
             "ln units", kPositive, "high-pass noise level in that share");
    t.Bool("refine.validate_flow", [](auto& o) -> auto& { return o.details.refine.validate_flow; },
           "the smoothed field, too, is scaled by the share it explains");
    t.Bool("refine.confidence", [](auto& o) -> auto& { return o.details.refine.confidence; },
           "drop and refill untrusted pixels");
    t.Number("refine.base_uncertainty_px", [](auto& o) -> auto& { return o.details.refine.base_uncertainty_px; },
             "px", kNonNegative, "alignment uncertainty assumed everywhere (without measured)");
    t.Bool("refine.measured_uncertainty",
           [](auto& o) -> auto& { return o.details.refine.measured_uncertainty; },
           "estimate the misregistration per pixel from the local residual");
    t.Number("refine.residual_sigma_px", [](auto& o) -> auto& { return o.details.refine.residual_sigma_px; },
             "px", kPositive, "window of that estimate");
    t.Number("refine.residual_highpass_px", [](auto& o) -> auto& { return o.details.refine.residual_highpass_px; },
             "px", kPositive, "residual = log ratio minus its low-pass of this sigma");
    t.Number("refine.edge_floor", [](auto& o) -> auto& { return o.details.refine.edge_floor; }, "1/px",
             kPositive, "|grad ln F0| below this explains no residual");
    t.Bool("refine.shift_projection", [](auto& o) -> auto& { return o.details.refine.shift_projection; },
           "misregistration = the residual's least-squares shift along the neutral's gradients");
    t.Number("refine.residual_noise_margin",
             [](auto& o) -> auto& { return o.details.refine.residual_noise_margin; }, "", R::Between(0, 10),
             "residual energy up to this times the noise's is not misregistration (0: off)");
    t.Number("refine.max_false_ratio", [](auto& o) -> auto& { return o.details.refine.max_false_ratio; }, "",
             kPositive, "drop where |grad ln F0| * uncertainty exceeds this");
    t.Number("refine.fill_sigma_px", [](auto& o) -> auto& { return o.details.refine.fill_sigma_px; }, "px",
             kPositive, "refill of dropped pixels: Gaussian of trusted ratios");
    t.Integer("refine.flow_scale", [](auto& o) -> auto& { return o.details.refine.flow_scale; }, "",
              R::Between(1, 2), "flow computed at 1 / flow_scale resolution");
    t.Integer("refine.flow_preset", [](auto& o) -> auto& { return o.details.refine.flow_preset; }, "",
              R::Between(0, 2), "DIS preset: 0 ultrafast, 1 fast, 2 medium");
    // normal.
    t.Number("normal.strength", [](auto& o) -> auto& { return o.normal.strength; }, "px per ln R",
             kPositive, "relief height per unit of ln(ratio)");
    t.Number("normal.presmooth_sigma_px", [](auto& o) -> auto& { return o.normal.presmooth_sigma_px; },
             "px", R::Between(0, 20), "Gaussian on ln R before differentiation (0: off)");
    t.Bool("normal.directx", [](auto& o) -> auto& { return o.normal.directx; },
           "DirectX convention (+y down) instead of OpenGL (+y up)");
    return t;
  }();
  return table;
}

// The structs' Check() functions: the ranges come from the table, only cross-field rules here.
bool RbfOptions::Check(std::string* why) const {
  RatioJobOptions o;
  o.details.rbf = *this;
  if (!DetailSettings().CheckRanges(o, why)) return false;
  if (kernel != RbfKernel::kExp && kernel != RbfKernel::kMatern32)
    return Fail(why, "unknown RBF kernel");
  return true;
}

bool RatioOptions::Check(std::string* why) const {
  RatioJobOptions o;
  o.details.ratio = *this;
  return DetailSettings().CheckRanges(o, why);
}

bool RefineOptions::Check(std::string* why) const {
  RatioJobOptions o;
  o.details.refine = *this;
  return DetailSettings().CheckRanges(o, why);
}

bool DetailOptions::Check(std::string* why) const {
  RatioJobOptions o;
  o.details = *this;
  return DetailSettings().CheckRanges(o, why);
}

bool NormalMapOptions::Check(std::string* why) const {
  RatioJobOptions o;
  o.normal = *this;
  return DetailSettings().CheckRanges(o, why);
}

}  // namespace mirrorcap
