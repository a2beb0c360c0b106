// `mirrorcap reconstruct` end to end on a synthetic session folder, and its error paths.

#include <unistd.h>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/tracking/tracks.h"
#include "test_util.h"
#include "trajectories_readers.h"
#include "trajectories_synthetic.h"

namespace mirrorcap {
namespace {

namespace fs = std::filesystem;

using test_util::CliRun;
const auto& Cli = test_util::RunMirrorcap;

constexpr int kFrames = 8;
constexpr int kMarkers = 6;

// A session: rig.json, tracks2d.csv from projected truth (0.1 px noise), frames/.
fs::path MakeSession(const std::string& name, const Rig& rig, bool all_views = true) {
  const fs::path dir = test_util::ScratchDir("trajectories_cli_" + name);
  fs::create_directories(dir / "frames");
  WriteJsonAtomic(dir / "rig.json", RigToJson(rig));
  const cv::Mat black(rig.image_size, CV_8UC3, cv::Scalar::all(0));
  for (int f = 0; f < kFrames; ++f) {
    char file[32];
    std::snprintf(file, sizeof(file), "frame_%04d.png", f);
    cv::imwrite((dir / "frames" / file).string(), black);
  }
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0, 0.1);
  Tracks2D tracks;
  const auto pts = testing::FacePoints(kMarkers, 5);
  for (int f = 0; f < kFrames; ++f)
    for (int m = 0; m < kMarkers; ++m)
      for (int v = 0; v < (all_views ? 3 : 1); ++v) {
        const auto uv = rig.Project(v, pts[m] + Eigen::Vector3d(0.5 * f, 0, 0));
        Observation o;
        o.frame = f;
        o.view = rig.views[v].name;
        o.marker = testing::MarkerName(m);
        o.u_px = uv->x() + noise(rng);
        o.v_px = uv->y() + noise(rng);
        tracks.Set(o);
      }
  SaveTracks2D(dir / "tracks2d.csv", tracks);
  return dir;
}

TEST(TrajectoriesCli, ReconstructsToCsvC3dAndTrc) {
  const Rig rig = testing::MakeRig(640, 360);
  const fs::path dir = MakeSession("ok", rig);
  const auto pts = testing::FacePoints(kMarkers, 5);
  const CliRun csv = Cli("reconstruct --session " + dir.string() + " --out " +
                          (dir / "t.csv").string(), dir);
  ASSERT_EQ(csv.code, 0) << csv.err;
  EXPECT_NE(csv.out.find("measured: 48"), std::string::npos) << csv.out;
  std::istringstream in(test_util::ReadFile(dir / "t.csv"));
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "frame,time_s,marker,x_mm,y_mm,z_mm,rms_px,views");
  int rows = 0;
  while (std::getline(in, line)) {
    int frame, m;
    double t, x, y, z;
    ASSERT_EQ(std::sscanf(line.c_str(), "%d,%lf,m%d,%lf,%lf,%lf", &frame, &t, &m, &x, &y, &z), 6)
        << line;
    EXPECT_NEAR(t, frame / 30.0, 1e-6);
    const Eigen::Vector3d truth = pts[m] + Eigen::Vector3d(0.5 * frame, 0, 0);
    EXPECT_LT((Eigen::Vector3d(x, y, z) - truth).norm(), 0.5) << line;
    EXPECT_NE(line.find("front+left+right"), std::string::npos);
    ++rows;
  }
  EXPECT_EQ(rows, kFrames * kMarkers);

  const CliRun c3d = Cli("reconstruct --session " + dir.string() + " --out " +
                          (dir / "t.c3d").string() + " --smooth 5 --fill-gaps 3", dir);
  ASSERT_EQ(c3d.code, 0) << c3d.err;
  const testing::C3dFile f = testing::ReadC3d(test_util::ReadFile(dir / "t.c3d"));
  EXPECT_EQ(f.points.labels.size(), static_cast<size_t>(kMarkers));
  EXPECT_EQ(f.points.frame_count, kFrames);
  EXPECT_FLOAT_EQ(f.points.rate_hz, 30.f);

  const CliRun trc = Cli("reconstruct --session " + dir.string() + " --out " +
                          (dir / "t.trc").string() + " --frame head:m0,m1,m2,m3", dir);
  ASSERT_EQ(trc.code, 0) << trc.err;
  const testing::TrcFile r = testing::ReadTrc(test_util::ReadFile(dir / "t.trc"));
  EXPECT_EQ(r.header.at("Units"), "mm");
  EXPECT_EQ(r.markers.size(), static_cast<size_t>(kMarkers));
  // The head markers move rigidly (a translation): in the head frame they stand still.
  for (int fr = 1; fr < kFrames; ++fr)
    EXPECT_LT((*r.points[fr][0] - *r.points[0][0]).norm(), 0.3) << fr;
}

TEST(TrajectoriesCli, BadInputIsExitTwoWithOneLineAndNothingWritten) {
  const Rig rig = testing::MakeRig(640, 360);
  const fs::path dir = MakeSession("bad", rig);
  const std::string s = " --session " + dir.string();
  const std::string out = (dir / "out.csv").string();
  struct Case {
    std::string args, expect;
  };
  std::vector<Case> cases = {
      {"reconstruct" + s + " --out " + (dir / "out.txt").string(), ".csv, .c3d or .trc"},
      {"reconstruct" + s + " --out " + out + " --frame head:m0,m1", "--frame"},
      {"reconstruct" + s + " --out " + out + " --frame world", "--frame"},
      {"reconstruct" + s + " --out " + out + " --frame head:m0,m1,nope", "nope"},
      {"reconstruct" + s + " --out " + out + " --smooth 40", "half the frame rate"},
      {"reconstruct" + s + " --out " + out + " --fill-gaps -2", "gap"},
      {"reconstruct --session " + (dir / "none").string() + " --out " + out, "not found"},
      {"reconstruct" + s, "--out"},
  };
  for (const Case& c : cases) {
    const CliRun r = Cli(c.args, dir);
    EXPECT_EQ(r.code, 2) << c.args << "\n" << r.err;
    EXPECT_NE(r.err.find(c.expect), std::string::npos) << c.args << "\n" << r.err;
    EXPECT_FALSE(fs::exists(out)) << c.args;
  }

  // A session without a rig.
  fs::remove(dir / "rig.json");
  CliRun r = Cli("reconstruct" + s + " --out " + out, dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("no calibrated rig"), std::string::npos) << r.err;
  // A rig calibrated for another image size.
  WriteJsonAtomic(dir / "rig.json", RigToJson(testing::MakeRig(1280, 720)));
  r = Cli("reconstruct" + s + " --out " + out, dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("1280x720"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_FALSE(fs::exists(out));

  // Markers seen in the front view only.
  const fs::path front = MakeSession("front_only", rig, false);
  r = Cli("reconstruct --session " + front.string() + " --out " + (front / "o.csv").string(),
          front);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("two views"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(front / "o.csv"));
}

}  // namespace
}  // namespace mirrorcap
