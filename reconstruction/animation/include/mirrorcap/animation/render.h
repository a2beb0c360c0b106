#pragma once
// Headless rendering of the animated face (OpenGL 4.5 core through an EGL surfaceless context,
// e.g. Mesa's llvmpipe, no display needed) and the glTF 2.0 export (docs/animation.md).
// Thread-safety: a FaceRenderer owns a GL context and must be used from one thread at a time;
// WriteFaceGlb is reentrant.

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "mirrorcap/animation/mesh.h"

namespace mirrorcap {

// A pinhole view of the model: camera frame x right, y down, z forward (MirrorCap's camera
// convention), X_cam = R (X_model - centre).
struct RenderView {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // model -> camera rotation
  Eigen::Vector3d centre = Eigen::Vector3d(0, 0, -500);  // camera centre, model units
  double vfov_deg = 30;
  double near_plane = 1, far_plane = 5000;
};

// A view like `capture_R` (model -> capture camera rotation) framing the whole mesh.
RenderView FrameMesh(const std::vector<Eigen::Vector3d>& positions, const Eigen::Matrix3d& capture_R,
                     double vfov_deg, double aspect);

struct ShadingOptions {
  Eigen::Vector3d light_dir{-0.45, -0.55, -0.7};  // towards the light, camera frame
  double ambient = 0.25;
  double diffuse = 0.8;
  Eigen::Vector3d albedo{0.80, 0.66, 0.58};       // RGB
  Eigen::Vector3d background{0.08, 0.08, 0.10};   // RGB
};

class FaceRenderer {
 public:
  // Creates the EGL context and the framebuffer. Throws std::runtime_error naming what is
  // missing (no EGL surfaceless platform, no OpenGL 4.5 core context).
  FaceRenderer(int width, int height);
  ~FaceRenderer();
  FaceRenderer(const FaceRenderer&) = delete;
  FaceRenderer& operator=(const FaceRenderer&) = delete;

  int width() const;
  int height() const;
  std::string Description() const;  // GL renderer and version

  // Topology and UVs (kept until the next SetMesh).
  void SetMesh(const Mesh& mesh);
  // Tangent-space normal maps (8-bit RGB as OpenCV's BGR Mat, row 0 = v 1, OpenGL convention
  // +y = increasing v) of two keyframes, blended per frame by `blend` in Render.
  void SetNormalMaps(const cv::Mat& a_bgr, const cv::Mat& b_bgr);

  // Renders the mesh with these vertex positions, normals and tangents (one per mesh vertex);
  // with `detail` the normals are bump-mapped by mix(a, b, blend). Returns CV_8UC3 BGR.
  cv::Mat Render(const std::vector<Eigen::Vector3d>& positions,
                 const std::vector<Eigen::Vector3d>& normals,
                 const std::vector<Eigen::Vector4d>& tangents, const RenderView& view,
                 const ShadingOptions& shading, bool detail, double blend);

  // The texture coordinates (u, v), OBJ convention, seen at each pixel: CV_32FC2, (-1, -1)
  // where no surface is seen. Ties render pixels to the normal maps' texels (tests, pickers).
  cv::Mat RenderUv(const std::vector<Eigen::Vector3d>& positions, const RenderView& view);

 private:
  void Draw(const std::vector<Eigen::Vector3d>& positions, const std::vector<Eigen::Vector3d>& normals,
            const std::vector<Eigen::Vector4d>& tangents, const RenderView& view,
            const ShadingOptions& shading, int mode, double blend);
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// --- glTF 2.0 --------------------------------------------------------------------------------

struct GlbContent {
  const Mesh* mesh = nullptr;                      // topology and UVs
  std::vector<Eigen::Vector3d> neutral;            // base positions (per mesh vertex)
  std::vector<Eigen::Vector3d> normals;            // base normals
  std::vector<Eigen::Vector4d> tangents;           // base tangents (TANGENT)
  std::vector<std::vector<Eigen::Vector3d>> targets;  // morph targets: absolute positions
  std::vector<std::string> target_names;           // e.g. "frame_00012"
  std::vector<double> times_s;                     // animation key times
  std::vector<std::vector<float>> weights;         // [key][target] weights
  std::vector<cv::Mat> normal_maps;                // BGR 8-bit, embedded as PNG textures
  std::vector<int> normal_map_frames;              // the frame of each normal map
  int material_normal_map = -1;                    // normal_maps index the material shows
  std::string generator = "MirrorCap";
};

// Writes a binary glTF (.glb) atomically: one mesh with POSITION, NORMAL, TANGENT,
// TEXCOORD_0, the morph targets (POSITION deltas) and a weights animation (LINEAR), a
// material whose normalTexture is material_normal_map and whose extras list every embedded
// normal map with its frame. InputError naming the path if it cannot be written.
void WriteFaceGlb(const std::filesystem::path& path, const GlbContent& content);

}  // namespace mirrorcap
