// `mirrorcap animate`: a 3D face driven by a session's trajectories, rendered with its normal
// maps, exported as glTF (docs/animation.md). Flag binding and printing over RunAnimate.

#include <cstdio>
#include <memory>
#include <sstream>
#include <string>

#include "commands.h"
#include "mirrorcap/animation/animate.h"
#include "mirrorcap/common/errors.h"

namespace mirrorcap::cli {

namespace {

void AddAnimateCommand(CLI::App& app, Runner& run) {
  struct Options {
    AnimateOptions job;
    std::string session, out, model, marker_map, scan, scan_features, normals;
    std::string size = "720x480", light;
  };
  auto o = std::make_shared<Options>();
  CLI::App* cmd = app.add_subcommand("animate", "A 3D face driven by the trajectories, rendered with the wrinkles; glTF export");
  cmd->add_option("--session", o->session, "Session folder (trajectories.csv, or rig.json + tracks2d.csv; rig.json places the normal maps)")->required();
  cmd->add_option("--out", o->out, "Output folder (render/, face.glb, marker_map.json, ...)")->required();
  cmd->add_option("--model", o->model, "Face mesh, .obj or .ply with UVs (default: the generic face)");
  cmd->add_option("--marker-map", o->marker_map, "Marker label -> model vertex JSON (default: found by a similarity fit)");
  cmd->add_option("--scan", o->scan, "Scanned face mesh to personalise the model to (.obj or .ply)");
  cmd->add_option("--scan-features", o->scan_features, "Feature correspondences model vertex -> scan point (JSON)");
  cmd->add_option("--normals", o->normals, "Output folder of `mirrorcap ratio --normals` (default: computed from the session)");
  cmd->add_option("--every", o->job.every, "Keyframe spacing: normal maps and morph targets, cosine in-betweens")->capture_default_str();
  cmd->add_option("--size", o->size, "Render size WxH")->capture_default_str();
  cmd->add_option("--light", o->light, "Light direction X,Y,Z towards the light, camera frame (x right, y down, z forward)");
  cmd->add_option("--texture-size", o->job.texture_size, "Normal-map texture size in the model's UV space, texels")->capture_default_str();
  cmd->callback([o, &run] {
    run = [o] {
      AnimateOptions& j = o->job;
      j.session = o->session;
      j.out = o->out;
      j.model = o->model;
      j.marker_map = o->marker_map;
      j.scan = o->scan;
      j.scan_features = o->scan_features;
      j.normals = o->normals;
      char x = 0;
      int w = 0, h = 0;
      std::istringstream size(o->size);
      Require(static_cast<bool>(size >> w >> x >> h) && x == 'x' && size.peek() == EOF, "--size",
              "expected WxH, e.g. 720x480");
      j.width = w;
      j.height = h;
      if (!o->light.empty()) {
        std::istringstream in(o->light);
        double lx, ly, lz;
        char c1 = 0, c2 = 0;
        Require(static_cast<bool>(in >> lx >> c1 >> ly >> c2 >> lz) && c1 == ',' && c2 == ',', "--light",
                "expected X,Y,Z");
        j.shading.light_dir = Eigen::Vector3d(lx, ly, lz);
      }
      std::string last_stage;
      const AnimateSummary s = RunAnimate(j, [&](const std::string& stage, int done, int total) {
        const int width = 30, filled = total > 0 ? done * width / total : width;
        std::fprintf(stderr, "\r%-6s [%s%s] %d/%d", stage.c_str(), std::string(filled, '#').c_str(),
                     std::string(width - filled, '.').c_str(), done, total);
        if (done >= total) std::fprintf(stderr, "\n");
        std::fflush(stderr);
        return true;
      });
      std::printf("animate: %d frames, %d keyframes, %d morph targets (%.3f s); model %d vertices, %d triangles\n",
                  s.frames, s.keyframes, s.morph_targets, s.duration_s, s.model_vertices, s.model_triangles);
      std::printf("markers: %zu drive the model; performer -> model scale %.4f, fit RMS %.3f (model units)%s\n",
                  s.mapped.size(), s.scale, s.fit_rms, s.map_found_automatically ? ", map found automatically" : "");
      if (s.map_found_automatically) {
        std::string worst;
        double wr = -1;
        for (const auto& [label, r] : s.map_residual)
          if (r > wr) wr = r, worst = label;
        std::printf("automatic map: residual RMS %.3f, worst %s %.3f (per marker in animate_summary.json)\n",
                    s.map_rms, worst.c_str(), wr);
      }
      if (s.personalized)
        std::printf("personalised: %d features, %d of %d vertices projected; distance to the scan median %.3f "
                    "(after RBF %.3f, similarity only %.3f), p90 %.3f, max %.3f\n",
                    s.personalize.features, s.personalize.projected, s.personalize.vertices,
                    s.personalize.final_median, s.personalize.rbf_median, s.personalize.similarity_median,
                    s.personalize.final_p90, s.personalize.final_max);
      if (!s.failed_frames.empty())
        std::printf("warning: %zu frames had fewer than 4 usable markers and were left neutral\n", s.failed_frames.size());
      for (const std::string& n : s.notes) std::printf("note: %s\n", n.c_str());
      if (!s.renderer.empty()) std::printf("rendered with %s, %.1f frames/s\n", s.renderer.c_str(), s.render_fps);
      std::printf("wrote %s\n", (std::filesystem::path(o->out) / "face.glb").c_str());
    };
  });
}

}  // namespace

MIRRORCAP_REGISTER_COMMAND(75, AddAnimateCommand);

}  // namespace mirrorcap::cli
