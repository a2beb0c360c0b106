// `mirrorcap track` end to end on a small synthetic take written to disk, and its error paths
// (exit 2 with a one-line cause naming the file or flag; nothing written).

#include <unistd.h>
#include <cstdio>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/tracking/session.h"
#include "test_util.h"
#include "tracking_memory_source.h"
#include "tracking_synth.h"

using namespace mirrorcap;
namespace fs = std::filesystem;

namespace {

using test_util::Shell;
using Result = test_util::ShellResult;

std::string Cli() { return test_util::MirrorcapBinary(); }

// A take of 8 frames, 24 markers, three views; layout.json and rig.json beside it.
class TrackCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = test_util::ScratchDir("tracking_cli");
    fs::create_directories(root_ / "frames");
    synth::SynthScene scene(24, true);
    synth::MemorySource src(scene, 8, 1.0);
    for (int i = 0; i < 8; ++i) {
      char name[32];
      std::snprintf(name, sizeof(name), "frame_%04d.png", i);
      cv::imwrite((root_ / "frames" / name).string(), src.Read(i).image);
    }
    SaveLayout(root_ / "layout.json", scene.layout);
    WriteJsonAtomic(root_ / "rig.json", RigToJson(scene.rig));
  }
  static std::string Args() {
    return " --input " + (root_ / "frames").string() + " --layout " +
           (root_ / "layout.json").string() + " --rig " + (root_ / "rig.json").string();
  }
  // Runs a failing command: exit 2, one line naming `needle`, no session written.
  static void ExpectInputError(const std::string& args, const std::string& needle) {
    const fs::path session = root_ / "bad_session";
    fs::remove_all(session);
    const Result r = Shell(Cli() + " track " + args + " --session " + session.string());
    EXPECT_EQ(r.code, 2) << r.out;
    EXPECT_NE(r.out.find(needle), std::string::npos) << r.out;
    EXPECT_FALSE(fs::exists(session / "session.json")) << args;
  }
  static fs::path root_;
};
fs::path TrackCli::root_;

}  // namespace

TEST_F(TrackCli, TracksIntoASessionWithSummary) {
  const fs::path session = root_ / "session";
  const Result r = Shell(Cli() + " track" + Args() + " --session " + session.string() +
                         " --from 1 --to 7 --neutral 2 --marker-color green");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("tracking"), std::string::npos) << r.out;  // the progress lines
  EXPECT_NE(r.out.find("markers: "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("frames: 7 (1..7)"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("flagged for review: "), std::string::npos) << r.out;
  const SessionData d = LoadSession(session);
  EXPECT_EQ(d.config.from_frame, 1);
  EXPECT_EQ(d.config.to_frame, 7);
  EXPECT_EQ(d.config.neutral_frame, 2);
  EXPECT_TRUE(d.rig.has_value());
  EXPECT_EQ(d.tracks.Views().size(), 3u);
  EXPECT_GE(d.labels.size(), 20u);
  EXPECT_EQ(d.tracks.AtFrame(0).size(), 0u);  // outside --from
  EXPECT_FALSE(d.tracks.AtFrame(7).empty());
  EXPECT_TRUE(fs::exists(session / "tracks2d.csv"));
  EXPECT_TRUE(LoadTracks2D(session / "tracks2d.csv") == d.tracks);
  EXPECT_TRUE(fs::equivalent(d.InputPath(), root_ / "frames"));
}

TEST_F(TrackCli, ErrorPaths) {
  const std::string frames = (root_ / "frames").string();
  const std::string layout = (root_ / "layout.json").string();
  const std::string rig = (root_ / "rig.json").string();
  ExpectInputError(" --input /nonexistent/take --layout " + layout, "/nonexistent/take");
  ExpectInputError(" --input " + frames + " --layout /nonexistent/layout.json",
                   "/nonexistent/layout.json");
  ExpectInputError(Args() + " --marker-color octarine", "--marker-color");
  ExpectInputError(Args() + " --marker-color hsv:10-20,30", "--marker-color");
  ExpectInputError(Args() + " --from 5 --to 3", "--from/--to");
  ExpectInputError(Args() + " --to 99", "--to");
  ExpectInputError(Args() + " --from 2 --to 5 --neutral 7", "--neutral");
  // A layout for another frame size.
  nlohmann::json l = ReadJsonFile(layout);
  l["image_size"] = {640, 360};
  const fs::path small = root_ / "layout_small.json";
  WriteJsonAtomic(small, l);
  ExpectInputError(" --input " + frames + " --layout " + small.string(), small.string());
  // A rig without the layout's views.
  nlohmann::json rj = ReadJsonFile(rig);
  const fs::path other_rig = root_ / "rig_other.json";
  std::string dumped = rj.dump();
  for (size_t p = dumped.find("\"left\""); p != std::string::npos; p = dumped.find("\"left\""))
    dumped.replace(p, 6, "\"west\"");
  WriteFileAtomic(other_rig, dumped);
  ExpectInputError(" --input " + frames + " --layout " + layout + " --rig " + other_rig.string(),
                   other_rig.string());
  ExpectInputError(" --input " + frames + " --layout " + layout + " --rig " + layout, layout);
  // Markers of another colour: nothing detected in the neutral frame.
  {
    const fs::path session = root_ / "red_session";
    const Result r = Shell(Cli() + " track" + Args() + " --session " + session.string() +
                           " --marker-color red --quiet");
    EXPECT_EQ(r.code, 2) << r.out;
    EXPECT_NE(r.out.find("marker-color"), std::string::npos) << r.out;
  }
  // Missing required flags: CLI11's own error.
  const Result r = Shell(Cli() + " track --input " + frames);
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.out.find("--layout"), std::string::npos) << r.out;
}
