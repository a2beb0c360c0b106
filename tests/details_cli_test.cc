// `mirrorcap ratio` and `mirrorcap transfer` end to end on a small synthetic session folder,
// and their error paths: exit 2 with one line naming the file or field, nothing half-written.

#include <unistd.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "mirrorcap/capture/view_layout.h"
#include "mirrorcap/tracking/session.h"
#include "mirrorcap/tracking/tracks.h"
#include "test_util.h"

namespace mirrorcap {
namespace {

namespace fs = std::filesystem;

fs::path TmpRoot() { return fs::path(MIRRORCAP_BINARY_DIR) / "test_tmp" / ("details_cli_" + std::to_string(::getpid())); }

using test_util::CliRun;
CliRun Cli(const std::string& args) { return test_util::RunMirrorcap(args, TmpRoot()); }

// The last non-empty line of stderr (the progress bar uses '\r' lines before it).
std::string LastLine(const std::string& s) {
  std::string line, last;
  std::istringstream in(s);
  while (std::getline(in, line))
    if (!line.empty()) last = line;
  return last;
}

int Lines(const std::string& s) {
  int n = 0;
  std::istringstream in(s);
  std::string line;
  while (std::getline(in, line)) n += !line.empty();
  return n;
}

const cv::Size kSize(240, 180);
constexpr int kFrames = 3;

std::string Label(int i) {
  char b[8];
  std::snprintf(b, sizeof(b), "M%02d", i);
  return b;
}

cv::Point2d MarkerAt(int i, int frame) {
  const int gx = i % 5, gy = i / 5;
  return {40.0 + 40 * gx + 1.5 * frame, 30.0 + 40 * gy + 0.8 * frame * std::sin(gx)};
}

// A session: frames/ (a textured face-like image with green dots moving a little), tracks2d.csv.
fs::path MakeSession(const std::string& name) {
  const fs::path dir = TmpRoot() / name;
  fs::remove_all(dir);
  fs::create_directories(dir / "frames");
  Tracks2D tracks;
  for (int f = 0; f < kFrames; ++f) {
    cv::Mat img(kSize, CV_8UC3);
    for (int y = 0; y < kSize.height; ++y)
      for (int x = 0; x < kSize.width; ++x) {
        const double v = 140 + 30 * std::sin((x - 1.5 * f) / 17.0) * std::cos(y / 13.0);
        img.at<cv::Vec3b>(y, x) = cv::Vec3b(cv::saturate_cast<uchar>(0.8 * v), cv::saturate_cast<uchar>(0.9 * v),
                                            cv::saturate_cast<uchar>(v));
      }
    for (int m = 0; m < 20; ++m) {
      const cv::Point2d p = MarkerAt(m, f);
      cv::circle(img, cv::Point(cvRound(p.x * 16), cvRound(p.y * 16)), 48, {40, 190, 35}, -1, cv::LINE_AA, 4);
      Observation o;
      o.frame = f;
      o.view = "front";
      o.marker = Label(m);
      o.u_px = p.x;
      o.v_px = p.y;
      tracks.Set(o);
    }
    char file[32];
    std::snprintf(file, sizeof(file), "frame_%04d.png", f);
    cv::imwrite((dir / "frames" / file).string(), img);
  }
  SaveTracks2D(dir / "tracks2d.csv", tracks);
  return dir;
}

void WritePoints(const fs::path& p, const std::string& text) {
  std::ofstream(p) << text;
}

std::string GoodPoints() {
  std::string s = "{\"points\": {";
  for (int m = 0; m < 20; ++m) {
    const cv::Point2d p = MarkerAt(m, 0);
    s += (m ? ", " : "") + std::string("\"") + Label(m) + "\": [" + std::to_string(0.9 * p.x + 8) + ", " +
         std::to_string(0.95 * p.y + 4) + "]";
  }
  return s + "}}";
}

// No file or folder left behind under `dir` except those listed, and no temporary files.
void ExpectNothingWritten(const fs::path& dir) {
  if (!fs::exists(dir)) return;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    ADD_FAILURE() << "left behind: " << e.path();
  }
}

TEST(DetailsCli, RatioWritesTheContractFiles) {
  const fs::path s = MakeSession("ok");
  const fs::path out = TmpRoot() / "ok_out";
  fs::remove_all(out);
  const CliRun r = Cli("ratio --session " + s.string() + " --out " + out.string() + " --normals --every 2");
  ASSERT_EQ(r.code, 0) << r.err;
  for (int f = 0; f < kFrames; ++f) {
    char name[32];
    std::snprintf(name, sizeof(name), "ratio/ratio_%05d.exr", f);
    const cv::Mat ratio = cv::imread((out / name).string(), cv::IMREAD_UNCHANGED);
    ASSERT_EQ(ratio.type(), CV_32FC3) << name;
    EXPECT_EQ(ratio.size(), kSize);
    std::snprintf(name, sizeof(name), "normal/normal_%05d.png", f);
    EXPECT_EQ(cv::imread((out / name).string(), cv::IMREAD_UNCHANGED).type(), CV_8UC3) << name;
  }
  EXPECT_EQ(cv::imread((out / "ratio" / "mask.png").string(), cv::IMREAD_UNCHANGED).type(), CV_8UC1);
  EXPECT_TRUE(fs::exists(out / "details_summary.json"));
  EXPECT_NE(r.err.find("ratio ["), std::string::npos) << "no progress bar";

  const fs::path points = TmpRoot() / "points.json";
  WritePoints(points, GoodPoints());
  const cv::Mat b(150, 200, CV_8UC3, cv::Scalar(90, 120, 170));
  const fs::path bpath = TmpRoot() / "b.png";
  cv::imwrite(bpath.string(), b);
  const fs::path tout = TmpRoot() / "ok_transfer";
  fs::remove_all(tout);
  const CliRun t = Cli("transfer --session " + s.string() + " --target-image " + bpath.string() +
                       " --target-points " + points.string() + " --out " + tout.string());
  ASSERT_EQ(t.code, 0) << t.err;
  const cv::Mat t0 = cv::imread((tout / "transfer_00000.png").string());
  ASSERT_FALSE(t0.empty());
  EXPECT_EQ(cv::norm(t0, b, cv::NORM_INF), 0);  // neutral ratio is exactly 1
  EXPECT_TRUE(fs::exists(tout / "transfer_00002.png"));
}

// A tracking session (session.json, written by the tracking module's Session) over the same
// frames, with neutral frame 1: ratio reads it through LoadSession and uses its neutral frame.
TEST(DetailsCli, RatioReadsATrackingSession) {
  const fs::path bare = MakeSession("for_session");
  const fs::path dir = TmpRoot() / "tracking_session";
  fs::remove_all(dir);
  SessionConfig config;
  config.input = fs::absolute(bare / "frames").string();
  config.neutral_frame = 1;
  auto session = Session::Create(dir, config, WholeImageLayout(kSize), nullptr);
  const Tracks2D tracks = LoadTracks2D(bare / "tracks2d.csv");
  session->SetAutomaticResult(tracks, tracks.Markers());
  session.reset();
  ASSERT_TRUE(fs::exists(dir / "session.json"));
  const fs::path out = TmpRoot() / "tracking_session_out";
  fs::remove_all(out);
  const CliRun r = Cli("ratio --session " + dir.string() + " --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.err;
  const cv::Mat r1 = cv::imread((out / "ratio" / "ratio_00001.exr").string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(r1.type(), CV_32FC3);
  cv::Mat ne = r1 != 1.0f;
  EXPECT_EQ(cv::countNonZero(ne.reshape(1)), 0) << "frame 1 is the session's neutral frame";
  const cv::Mat r0 = cv::imread((out / "ratio" / "ratio_00000.exr").string(), cv::IMREAD_UNCHANGED);
  ne = r0 != 1.0f;
  EXPECT_GT(cv::countNonZero(ne.reshape(1)), 0);
  // A broken session.json is named in the one-line error.
  std::ofstream(dir / "session.json") << "{\"format\": \"something else\"}";
  fs::remove_all(out);
  const CliRun e = Cli("ratio --session " + dir.string() + " --out " + out.string());
  EXPECT_EQ(e.code, 2);
  EXPECT_NE(LastLine(e.err).find("session.json"), std::string::npos) << e.err;
  ExpectNothingWritten(out);
}

struct ErrorCase {
  std::string what, args, expect;  // expect: a piece of the one-line message
};

TEST(DetailsCli, RatioErrorPaths) {
  const fs::path s = MakeSession("err");
  const fs::path out = TmpRoot() / "err_out";
  // A session whose tracks file is broken, and one without frames.
  const fs::path broken = MakeSession("broken");
  std::ofstream(broken / "tracks2d.csv") << "frame,view,marker\n1,front\n";
  const fs::path noframes = MakeSession("noframes");
  fs::remove_all(noframes / "frames");
  const fs::path notracks = MakeSession("notracks");
  fs::remove(notracks / "tracks2d.csv");
  const std::vector<ErrorCase> cases = {
      {"missing session", "--session " + (TmpRoot() / "nope").string(), "nope"},
      {"no tracks", "--session " + notracks.string(), "tracks2d.csv"},
      {"broken tracks", "--session " + broken.string(), "tracks2d.csv"},
      {"no frames", "--session " + noframes.string(), "frames"},
      {"bad every", "--session " + s.string() + " --every 0", "every"},
      {"bad k", "--session " + s.string() + " --k -3", "k_px"},
      {"bad strength", "--session " + s.string() + " --normals --strength 0", "strength"},
      {"neutral past the take", "--session " + s.string() + " --neutral 7", "neutral_frame"},
  };
  for (const ErrorCase& c : cases) {
    fs::remove_all(out);
    const CliRun r = Cli("ratio " + c.args + " --out " + out.string());
    EXPECT_EQ(r.code, 2) << c.what << ": " << r.err;
    EXPECT_EQ(Lines(r.err), 1) << c.what << ": " << r.err;
    EXPECT_NE(LastLine(r.err).find(c.expect), std::string::npos) << c.what << ": " << r.err;
    ExpectNothingWritten(out);
  }
}

TEST(DetailsCli, TransferErrorPaths) {
  const fs::path s = MakeSession("terr");
  const fs::path out = TmpRoot() / "terr_out";
  const fs::path bpath = TmpRoot() / "tb.png";
  cv::imwrite(bpath.string(), cv::Mat(150, 200, CV_8UC3, cv::Scalar(90, 120, 170)));
  const fs::path good = TmpRoot() / "tgood.json", notjson = TmpRoot() / "tnotjson.json",
                 nopoints = TmpRoot() / "tnopoints.json", badpoint = TmpRoot() / "tbadpoint.json",
                 nomatch = TmpRoot() / "tnomatch.json";
  WritePoints(good, GoodPoints());
  WritePoints(notjson, "{\"points\": [1, 2");
  WritePoints(nopoints, "{\"pts\": {}}");
  WritePoints(badpoint, "{\"points\": {\"M00\": [1, \"x\"], \"M01\": [3, 4], \"M02\": [5, 9]}}");
  WritePoints(nomatch, "{\"points\": {\"Q1\": [10, 10], \"Q2\": [50, 12], \"Q3\": [30, 60]}}");
  const fs::path notimage = TmpRoot() / "notimage.png";
  std::ofstream(notimage) << "not a png";
  const std::string sess = "--session " + s.string();
  const std::vector<ErrorCase> cases = {
      {"missing image", sess + " --target-image " + (TmpRoot() / "none.png").string() + " --target-points " + good.string(), "none.png: target image not found"},
      {"unreadable image", sess + " --target-image " + notimage.string() + " --target-points " + good.string(), "notimage.png"},
      {"missing points", sess + " --target-image " + bpath.string() + " --target-points " + (TmpRoot() / "none.json").string(), "none.json"},
      {"points not json", sess + " --target-image " + bpath.string() + " --target-points " + notjson.string(), "tnotjson.json"},
      {"no points field", sess + " --target-image " + bpath.string() + " --target-points " + nopoints.string(), "points"},
      {"bad point", sess + " --target-image " + bpath.string() + " --target-points " + badpoint.string(), "points.M00"},
      {"no shared labels", sess + " --target-image " + bpath.string() + " --target-points " + nomatch.string(), "label"},
      {"missing session", "--session " + (TmpRoot() / "nope").string() + " --target-image " + bpath.string() + " --target-points " + good.string(), "nope"},
      {"bad fps", sess + " --target-image " + bpath.string() + " --target-points " + good.string() + " --fps 0", "fps"},
  };
  for (const ErrorCase& c : cases) {
    fs::remove_all(out);
    const CliRun r = Cli("transfer " + c.args + " --out " + out.string());
    EXPECT_EQ(r.code, 2) << c.what << ": " << r.err;
    EXPECT_EQ(Lines(r.err), 1) << c.what << ": " << r.err;
    EXPECT_NE(LastLine(r.err).find(c.expect), std::string::npos) << c.what << ": " << r.err;
    ExpectNothingWritten(out);
  }
  // A video target that cannot be written leaves no partial file.
  fs::remove_all(out);
  fs::create_directories(out);
  const CliRun v = Cli("transfer " + sess + " --target-image " + bpath.string() + " --target-points " +
                       good.string() + " --out " + (out / "missing_dir" / "clip.avi").string());
  EXPECT_NE(v.code, 0);
  EXPECT_FALSE(fs::exists(out / "missing_dir" / "clip.avi"));
}

}  // namespace
}  // namespace mirrorcap
