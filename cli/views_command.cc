// `mirrorcap views`: cut one frame into its views (crops, masks, and an overlay), for checking
// a layout by eye.

#include <cstdio>
#include <filesystem>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "commands.h"
#include "mirrorcap/capture/frame_source.h"
#include "mirrorcap/capture/view_layout.h"
#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/common/errors.h"

namespace mirrorcap::cli {
namespace fs = std::filesystem;

namespace {

void WriteImage(const fs::path& path, const cv::Mat& image) {
  WriteFileAtomicWith(path, [&](const fs::path& tmp) {
    if (!cv::imwrite(tmp.string(), image)) throw InputError(path.string() + ": cannot write image");
  });
}

cv::Mat Overlay(const cv::Mat& frame, const ViewLayout& layout) {
  cv::Mat out;
  if (frame.depth() == CV_16U) frame.convertTo(out, CV_8U, 1.0 / 257); else out = frame.clone();
  static const cv::Scalar kColours[] = {{0, 255, 255}, {255, 128, 0}, {0, 128, 255}, {255, 0, 255}};
  for (size_t i = 0; i < layout.views.size(); ++i) {
    std::vector<cv::Point> pts;
    for (const auto& p : layout.views[i].polygon) pts.emplace_back(cvRound(p.x), cvRound(p.y));
    const cv::Scalar colour = kColours[i % 4];
    cv::polylines(out, std::vector<std::vector<cv::Point>>{pts}, true, colour, 2, cv::LINE_AA);
    cv::putText(out, layout.views[i].name, pts[0] + cv::Point(6, 22), cv::FONT_HERSHEY_SIMPLEX,
                0.7, colour, 2, cv::LINE_AA);
  }
  return out;
}

}  // namespace

namespace {

void AddViewsCommand(CLI::App& app, Runner& run) {
  struct Options {
    std::string input, layout, out;
    int frame = 0;
    bool unmirror = false;
  };
  auto opts = std::make_shared<Options>();
  CLI::App* cmd = app.add_subcommand("views", "Split a frame into its views (crops and masks)");
  cmd->add_option("--input", opts->input, "Image folder or video file")->required();
  cmd->add_option("--layout", opts->layout, "layout.json")->required();
  cmd->add_option("--frame", opts->frame, "Frame index")->default_val(0);
  cmd->add_option("--out", opts->out, "Output folder (created)")->required();
  cmd->add_flag("--unmirror", opts->unmirror, "Flip mirror views so they read unmirrored");
  cmd->callback([opts, &run] {
    run = [opts] {
      auto source = OpenReplay(opts->input);
      ViewLayout layout = LoadLayout(opts->layout);
      CheckLayoutMatchesFrame(layout, source->FrameSize(), opts->layout);
      Frame frame = source->Read(opts->frame);
      std::error_code ec;
      fs::create_directories(opts->out, ec);
      Require(!ec, opts->out, "cannot create folder: " + ec.message());
      const fs::path out(opts->out);
      for (size_t v = 0; v < layout.views.size(); ++v) {
        ViewCrop crop = ExtractView(frame.image, layout, static_cast<int>(v), opts->unmirror);
        const std::string name = layout.views[v].name;
        WriteImage(out / (name + ".png"), crop.image);
        WriteImage(out / (name + "_mask.png"), crop.mask);
        std::printf("%s: roi %dx%d at (%d, %d)%s\n", name.c_str(), crop.roi.width,
                    crop.roi.height, crop.roi.x, crop.roi.y, crop.unmirrored ? ", unmirrored" : "");
      }
      WriteImage(out / "overlay.png", Overlay(frame.image, layout));
      std::printf("wrote %zu views and overlay.png to %s\n", layout.views.size(), opts->out.c_str());
    };
  });
}

}  // namespace

MIRRORCAP_REGISTER_COMMAND(20, AddViewsCommand);

}  // namespace mirrorcap::cli
