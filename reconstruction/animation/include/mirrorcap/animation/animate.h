#pragma once
// The animation job (`mirrorcap animate`, docs/animation.md): a 3D face driven by a session's
// trajectories and rendered with its normal maps (the paper's section 5).
//
// Outputs under `out` (every file written atomically; nothing is written when the input is
// bad, which is checked before any work):
//   render/detail_%05d.png   the deformed face bump-mapped with the frame's normal map
//   render/plain_%05d.png    the same without the detail mapping
//   face.glb                 glTF 2.0: neutral mesh, morph targets, weights animation, UVs,
//                            TANGENT, the normal maps as textures
//   marker_map.json          the marker map used (given or found)
//   personalized.obj         with --scan: the generic model fitted to the scan
//   details/ratio, details/normal  without --normals: the ratio job's output it computed
//   animate_summary.json     what was done and the figures below
// Thread-safety: reentrant; the renderer's GL context lives inside the call.

#include <filesystem>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

#include "mirrorcap/animation/deform.h"
#include "mirrorcap/animation/render.h"
#include "mirrorcap/trajectories/trajectories.h"

namespace mirrorcap {

struct AnimateOptions {
  std::filesystem::path session;        // trajectories.csv, or rig.json + tracks2d.csv
  std::filesystem::path out;
  std::filesystem::path model;          // .obj / .ply with UVs; empty: the generic face
  std::filesystem::path marker_map;     // empty: found automatically
  std::filesystem::path scan, scan_features;  // personalisation (both or neither)
  std::filesystem::path normals;        // a `mirrorcap ratio --normals` output folder (or
                                        // its normal/ folder); empty: computed here
  int every = 1;                        // keyframe spacing (normal maps, morph targets)
  int width = 720, height = 480;        // render size
  int neutral_frame = 0;
  int texture_size = 1024;              // normal-map textures in the model's UV space
  double k = 0;                         // retargeting RBF scale, model units (0: automatic)
  ShadingOptions shading;               // light_dir: towards the light, camera frame
  bool renders = true;                  // write render/*.png
  bool Check(std::string* why) const;
};

struct AnimateSummary {
  int frames = 0;
  int keyframes = 0;
  int morph_targets = 0;
  double duration_s = 0;                // animation length in face.glb
  int model_vertices = 0, model_triangles = 0;
  std::vector<std::string> mapped;      // markers driving the model
  bool map_found_automatically = false;
  std::map<std::string, double> map_residual;  // automatic map: per marker, model units
  double map_rms = 0;
  double fit_rms = 0;                   // similarity performer -> model over the map
  double scale = 1;                     // of that similarity
  std::vector<int> failed_frames;       // too few markers: left neutral
  bool personalized = false;
  PersonalizeReport personalize;
  std::string renderer;                 // GL renderer and version
  double render_fps = 0;                // both renders of a frame count as one
  std::vector<std::string> notes;       // warnings for the operator
};

// Called with (stage, done, total); stage is "render" or "ratio". Returns false to cancel.
using AnimateProgress = std::function<bool(const std::string& stage, int done, int total)>;

// Throws InputError (one line naming the file, frame or field) for bad input; a rendering
// context that cannot be created is a std::runtime_error.
AnimateSummary RunAnimate(const AnimateOptions& options, const AnimateProgress& progress = {});

// The paper's table T (5.2.2) for a 3D model: texel (x, y) of a size x size texture in the
// model's UV space (row 0 = v 1) -> neutral front-view pixel, by the RBF warp (Matern 3/2)
// through the mapped vertices' UVs and their markers' neutral front-view pixels; and per texel
// the rotation R (2x2, row-major, both sides in (right, up) axes) of that map's Jacobian, which
// turns a front-view tangent-space normal into the UV space's: n_uv.xy = R^T n_img.xy.
struct UvPlacement {
  cv::Mat map;       // CV_32FC2, for cv::remap
  cv::Mat rotation;  // CV_32FC4
};
UvPlacement PlaceInUv(const Mesh& model, const std::vector<int>& vertices,
                      const std::vector<cv::Point2d>& image_px, int size);
// A front-view normal map (8-bit BGR, docs/details.md) resampled into the UV texture; flat
// (0, 0, 1) outside the image.
cv::Mat NormalMapToUv(const cv::Mat& normal_bgr, const UvPlacement& placement);

// The shipped generic face (docs/animation.md) and its marker map.
std::filesystem::path GenericFaceModelPath();
std::filesystem::path GenericFaceMarkerMapPath();

// trajectories.csv (docs/trajectories.md) back into Trajectories: frame count = last frame + 1,
// rate from the time column (30 Hz if it cannot tell). InputError naming file and line.
Trajectories ReadTrajectoriesCsv(const std::filesystem::path& path);

// Keyframes 0, every, 2 every, ..., and the last frame; for frame f the two keyframes around
// it and the cosine weight w = (1 - cos(pi t)) / 2 of the second.
std::vector<int> Keyframes(int frame_count, int every);
void KeyframeBlend(const std::vector<int>& keys, int frame, int* a, int* b, double* w);

}  // namespace mirrorcap
