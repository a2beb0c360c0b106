// `mirrorcap info`: what a replay source holds, and whether a layout fits it.

#include <cstdio>

#include "commands.h"
#include "mirrorcap/capture/frame_source.h"
#include "mirrorcap/capture/view_layout.h"

namespace mirrorcap::cli {

namespace {

void AddInfoCommand(CLI::App& app, Runner& run) {
  struct Options {
    std::string input, layout;
    bool check_all = false;
  };
  auto opts = std::make_shared<Options>();
  CLI::App* cmd = app.add_subcommand("info", "Describe a replay source (folder or video)");
  cmd->add_option("--input", opts->input, "Image folder or video file")->required();
  cmd->add_option("--layout", opts->layout, "layout.json to check against the frames");
  cmd->add_flag("--check-all", opts->check_all, "Decode every frame to find bad ones");
  cmd->callback([opts, &run] {
    run = [opts] {
      auto source = OpenReplay(opts->input);
      const cv::Size size = source->FrameSize();
      std::printf("source: %s\nframes: %d\nfps: %.3f\nsize: %dx%d\nduration_s: %.3f\n",
                  source->Describe().c_str(), source->FrameCount(), source->Fps(), size.width,
                  size.height, source->TimestampS(source->FrameCount() - 1));
      if (!opts->layout.empty()) {
        ViewLayout layout = LoadLayout(opts->layout);
        CheckLayoutMatchesFrame(layout, size, opts->layout);
        for (const ViewRegion& v : layout.views) {
          std::printf("view: %s%s, %zu vertices\n", v.name.c_str(), v.mirror ? " (mirror)" : "",
                      v.polygon.size());
        }
      }
      if (opts->check_all) {
        for (int i = 0; i < source->FrameCount(); ++i) source->Read(i);
        std::printf("all %d frames decoded\n", source->FrameCount());
      }
    };
  });
}

}  // namespace

MIRRORCAP_REGISTER_COMMAND(10, AddInfoCommand);

}  // namespace mirrorcap::cli
