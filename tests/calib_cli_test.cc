// The mirrorcap CLI's calibrate, info and views subcommands, end to end on the committed
// fixture take, and their error paths: exit 2, one line naming the file or field, no output.

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "mirrorcap/calib/rig.h"
#include "test_util.h"

namespace fs = std::filesystem;

namespace {

using Result = test_util::ShellResult;

Result RunCli(const std::string& args) {
  return test_util::Shell(test_util::MirrorcapBinary() + " " + args);
}

const fs::path kCalib = fs::path(MIRRORCAP_SOURCE_DIR) / "fixtures" / "data" / "calib";

fs::path Scratch() {
  const fs::path d = fs::path(MIRRORCAP_BINARY_DIR) / "test_tmp" / ("calib_cli_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

// Lines of the output that report an error.
int ErrorLines(const std::string& s) {
  int n = 0;
  for (size_t pos = 0; (pos = s.find("error:", pos)) != std::string::npos; ++pos) ++n;
  return n;
}

}  // namespace

TEST(CalibrateCli, WritesARigFromTheFixtureTake) {
  const fs::path out = Scratch() / "rig.json";
  const fs::path plot = Scratch() / "residuals.png";
  const Result r = RunCli("calibrate --input " + kCalib.string() + " --layout " +
                       (kCalib / "layout.json").string() +
                       " --target chessboard:9x6:15 --out " + out.string() + " --plot " + plot.string());
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("RMS all"), std::string::npos) << r.out;
  EXPECT_TRUE(fs::exists(plot));
  const mirrorcap::Rig est = mirrorcap::LoadRig(out);
  const mirrorcap::Rig truth = mirrorcap::LoadRig(kCalib / "rig_truth.json");
  EXPECT_LT(std::abs(est.camera.fx - truth.camera.fx) / truth.camera.fx, 0.005);
  ASSERT_EQ(est.views.size(), 3u);
  EXPECT_LT((est.views[1].plane->normal - truth.views[1].plane->normal).norm(), 0.005);
  fs::remove_all(Scratch());
}

// The operator's "drop this frame": the excluded frames take no part, and rig.json says which.
TEST(CalibrateCli, ExcludedFramesTakeNoPartAndAreRecorded) {
  const fs::path all = Scratch() / "rig_all.json", some = Scratch() / "rig_some.json";
  const std::string args = "calibrate --input " + kCalib.string() + " --layout " +
                           (kCalib / "layout.json").string() + " --target chessboard:9x6:15";
  ASSERT_EQ(RunCli(args + " --out " + all.string()).code, 0);
  const Result r = RunCli(args + " --exclude-frames 7,3,7 --out " + some.string());
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("frames excluded 2"), std::string::npos) << r.out;
  std::ifstream fa(all), fs_(some);
  const nlohmann::json ja = nlohmann::json::parse(fa), js = nlohmann::json::parse(fs_);
  EXPECT_EQ(js["frames_used"].get<int>(), ja["frames_used"].get<int>() - 2);
  EXPECT_EQ(js["settings"]["exclude_frames"], nlohmann::json::array({3, 7}));
  EXPECT_EQ(ja["settings"]["exclude_frames"], nlohmann::json::array());
  // A different set of frames gives a (slightly) different camera, still near the truth.
  EXPECT_NE(js["camera"]["fx"].get<double>(), ja["camera"]["fx"].get<double>());
  const mirrorcap::Rig truth = mirrorcap::LoadRig(kCalib / "rig_truth.json");
  EXPECT_LT(std::abs(js["camera"]["fx"].get<double>() - truth.camera.fx) / truth.camera.fx, 0.005);
  fs::remove_all(Scratch());
}

TEST(CalibrateCli, BadInputExitsTwoWithOneLineAndNoRig) {
  const fs::path out = Scratch() / "rig.json";
  const std::string layout = " --layout " + (kCalib / "layout.json").string();
  struct Case { std::string args, needle; };
  const Case cases[] = {
      {"--input /nonexistent/take" + layout + " --out " + out.string(), "/nonexistent/take"},
      {"--input " + kCalib.string() + layout + " --target chessboard:9x6 --out " + out.string(), "--target"},
      {"--input " + kCalib.string() + layout + " --target charuco:5x5:20:10:DICT_NOPE --out " + out.string(), "DICT_NOPE"},
      // The board is 9x6 inner corners; asking for 7x5 finds none in any view.
      {"--input " + kCalib.string() + layout + " --target chessboard:7x5:15 --out " + out.string(), "no chessboard:7x5:15 found"},
      {"--input " + kCalib.string() + " --layout " + (kCalib / "missing.json").string() + " --out " + out.string(), "missing.json"},
      {"--input " + kCalib.string() + layout + " --fix-intrinsics --out " + out.string(), "--fix-intrinsics"},
      {"--input " + kCalib.string() + layout + " --intrinsics " + (kCalib / "layout.json").string() + " --out " + out.string(), "camera"},
      {"--input " + kCalib.string() + layout + " --target chessboard:9x6:15 --exclude-frames 2,12 --out " + out.string(), "--exclude-frames: frame 12 is not in"},
      {"--input " + kCalib.string() + layout + " --target chessboard:9x6:15 --exclude-frames 2,x --out " + out.string(), "--exclude-frames"},
  };
  for (const Case& c : cases) {
    const Result r = RunCli("calibrate " + c.args);
    EXPECT_EQ(r.code, 2) << c.args << "\n" << r.out;
    EXPECT_NE(r.out.find(c.needle), std::string::npos) << c.args << "\n" << r.out;
    // One line of cause, and it is the last thing printed.
    EXPECT_EQ(ErrorLines(r.out), 1) << c.args << "\n" << r.out;
    EXPECT_EQ(r.out.find('\n', r.out.find("error:")), r.out.size() - 1) << r.out;
    EXPECT_FALSE(fs::exists(out)) << c.args;
  }
  fs::remove_all(Scratch());
}

TEST(InfoAndViewsCli, DescribeAndSplitTheFixture) {
  const std::string layout = (kCalib / "layout.json").string();
  Result r = RunCli("info --input " + kCalib.string() + " --layout " + layout);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("frames: 12"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("view: left (mirror)"), std::string::npos) << r.out;
  const fs::path dir = Scratch() / "views";
  r = RunCli("views --input " + kCalib.string() + " --layout " + layout + " --frame 3 --unmirror --out " + dir.string());
  ASSERT_EQ(r.code, 0) << r.out;
  for (const char* f : {"front.png", "left.png", "left_mask.png", "right.png", "overlay.png"})
    EXPECT_TRUE(fs::exists(dir / f)) << f;
  r = RunCli("views --input " + kCalib.string() + " --layout " + layout + " --frame 99 --out " + dir.string());
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("frame 99"), std::string::npos) << r.out;
  r = RunCli("info --input " + (kCalib / "no_such_take.mkv").string());
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("no_such_take.mkv"), std::string::npos) << r.out;
  r = RunCli("info");
  EXPECT_EQ(r.code, 2) << r.out;
  fs::remove_all(Scratch());
}
