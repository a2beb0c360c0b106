// `mirrorcap devices`: the cameras found (V4L2 and libcamera), their formats, frame sizes,
// frame rates and controls.

#include <cstdio>

#include <nlohmann/json.hpp>

#include "commands.h"
#include "mirrorcap/live/live_camera.h"

namespace mirrorcap::cli {

namespace {

const char* TypeName(ControlType t) {
  switch (t) {
    case ControlType::kInteger: return "int";
    case ControlType::kBoolean: return "bool";
    case ControlType::kMenu: return "menu";
    case ControlType::kFloat: return "float";
    case ControlType::kButton: return "button";
    default: return "other";
  }
}

std::string Fps(double fps) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", fps);
  return buf;
}

nlohmann::json ToJson(const CameraDescription& c) {
  nlohmann::json formats = nlohmann::json::array();
  for (const FormatCaps& f : c.formats) {
    nlohmann::json sizes = nlohmann::json::array();
    for (const FrameSizeCaps& s : f.sizes) {
      nlohmann::json fps = nlohmann::json::array();
      for (const FrameInterval& i : s.intervals) fps.push_back(i.Fps());
      sizes.push_back({{"width", s.size.width}, {"height", s.size.height}, {"stepwise", s.stepwise},
                       {"min_width", s.min_size.width}, {"min_height", s.min_size.height},
                       {"fps", fps}, {"min_fps", s.min_fps}, {"max_fps", s.max_fps}});
    }
    formats.push_back({{"fourcc", FourccToString(f.fourcc)}, {"description", f.description},
                       {"compressed", f.compressed}, {"supported", f.convertible}, {"sizes", sizes}});
  }
  nlohmann::json controls = nlohmann::json::array();
  for (const ControlInfo& k : c.controls) {
    nlohmann::json menu = nlohmann::json::object();
    for (const auto& [v, name] : k.menu) menu[std::to_string(v)] = name;
    controls.push_back({{"name", k.name}, {"type", TypeName(k.type)}, {"min", k.min}, {"max", k.max},
                        {"step", k.step}, {"default", k.default_value},
                        {"value", k.readable ? nlohmann::json(k.value) : nlohmann::json()},
                        {"inactive", k.inactive}, {"read_only", k.read_only}, {"menu", menu}});
  }
  return {{"backend", c.backend}, {"id", c.id}, {"name", c.name}, {"driver", c.driver},
          {"formats", formats}, {"controls", controls}};
}

void PrintText(const CameraDescription& c) {
  std::printf("%s  (%s)  \"%s\"  %s\n", c.id.c_str(), c.backend.c_str(), c.name.c_str(), c.driver.c_str());
  for (const FormatCaps& f : c.formats) {
    std::printf("  format %s \"%s\"%s%s\n", FourccToString(f.fourcc).c_str(), f.description.c_str(),
                f.compressed ? " (compressed)" : "", f.convertible ? "" : " (not supported by MirrorCap)");
    for (const FrameSizeCaps& s : f.sizes) {
      std::string rates;
      for (const FrameInterval& i : s.intervals) rates += (rates.empty() ? "" : ", ") + Fps(i.Fps());
      if (rates.empty() && s.max_fps > 0) rates = Fps(s.min_fps) + "-" + Fps(s.max_fps);
      if (s.stepwise)
        std::printf("    %dx%d to %dx%d", s.min_size.width, s.min_size.height, s.size.width, s.size.height);
      else
        std::printf("    %dx%d", s.size.width, s.size.height);
      std::printf("%s%s%s\n", rates.empty() ? "" : " @ ", rates.c_str(), rates.empty() ? "" : " fps");
    }
  }
  if (!c.controls.empty()) std::printf("  controls:\n");
  for (const ControlInfo& k : c.controls) {
    std::printf("    %s (%s %g..%g, default %g)", k.name.c_str(), TypeName(k.type), k.min, k.max,
                k.default_value);
    if (k.readable) std::printf(" = %g", k.value);
    if (k.inactive) std::printf(" (inactive)");
    if (k.read_only) std::printf(" (read-only)");
    if (!k.menu.empty()) {
      std::printf(" [");
      for (size_t i = 0; i < k.menu.size(); ++i)
        std::printf("%s%lld: %s", i ? ", " : "", static_cast<long long>(k.menu[i].first), k.menu[i].second.c_str());
      std::printf("]");
    }
    std::printf("\n");
  }
}

void AddDevicesCommand(CLI::App& app, Runner& run) {
  struct Options {
    bool json = false, no_v4l2 = false, no_libcamera = false;
    std::vector<std::string> extra;
  };
  auto opts = std::make_shared<Options>();
  CLI::App* cmd = app.add_subcommand("devices", "List cameras with their formats and controls");
  cmd->add_flag("--json", opts->json, "Print JSON instead of text");
  cmd->add_flag("--no-v4l2", opts->no_v4l2, "Skip V4L2 devices");
  cmd->add_flag("--no-libcamera", opts->no_libcamera, "Skip libcamera cameras");
  cmd->add_option("--probe", opts->extra, "Extra V4L2 device node to probe (repeatable)");
  cmd->callback([opts, &run] {
    run = [opts] {
      EnumerateOptions e;
      e.v4l2 = !opts->no_v4l2;
      e.libcamera = !opts->no_libcamera;
      e.extra_v4l2_paths = opts->extra;
      const std::vector<CameraDescription> cams = EnumerateCameras(e);
      if (opts->json) {
        nlohmann::json all = nlohmann::json::array();
        for (const auto& c : cams) all.push_back(ToJson(c));
        std::printf("%s\n", all.dump(2).c_str());
        return;
      }
      if (cams.empty()) std::printf("no cameras found\n");
      for (const auto& c : cams) PrintText(c);
    };
  });
}

}  // namespace

MIRRORCAP_REGISTER_COMMAND(80, AddDevicesCommand);

}  // namespace mirrorcap::cli
