// Issue 18 through the CLI: hostile and careless input (JSON beyond the parser's bounds, view
// names that would write outside --out, absurd rigs, megabyte labels, image headers claiming
// gigapixels, a folder without its first file, a failing ratio job) gives exit 2 with one short
// line naming the file and field, fast, and leaves nothing behind. Each test failed before its
// fix (the issue lists what happened instead).

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/tracking/tracks.h"
#include "test_util.h"

namespace mirrorcap {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using test_util::CliRun;

const fs::path kData = fs::path(MIRRORCAP_SOURCE_DIR) / "fixtures" / "data";

const fs::path& Root() {
  static const fs::path root = test_util::ScratchDir("robustness_cli");
  return root;
}
CliRun Cli(const std::string& args) { return test_util::RunMirrorcap(args, Root()); }

fs::path Fresh(const std::string& name) {
  const fs::path p = Root() / name;
  fs::remove_all(p);
  fs::create_directories(p);
  return p;
}

void Write(const fs::path& p, const std::string& text) {
  std::ofstream(p, std::ios::binary | std::ios::trunc) << text;
}

int Lines(const std::string& s) {
  int n = 0;
  std::istringstream in(s);
  std::string line;
  while (std::getline(in, line)) n += !line.empty();
  return n;
}

// Exit 2, one line on stderr holding every needle, and a sane length.
void ExpectOneLineError(const CliRun& r, std::initializer_list<std::string> needles) {
  EXPECT_EQ(r.code, 2) << r.err.substr(0, 2000);
  EXPECT_EQ(Lines(r.err), 1) << r.err.substr(0, 2000);
  EXPECT_LT(r.err.size(), 700u) << r.err.substr(0, 2000);
  for (const std::string& n : needles)
    EXPECT_NE(r.err.find(n), std::string::npos) << "missing '" << n << "' in: " << r.err.substr(0, 2000);
}

int FileCount(const fs::path& dir) {
  if (!fs::exists(dir)) return 0;
  int n = 0;
  for (const auto& e : fs::recursive_directory_iterator(dir)) n += e.is_regular_file();
  return n;
}

double Seconds(const std::chrono::steady_clock::time_point& t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

const std::string kCalib = (kData / "calib").string();

// A time bound for refusing a huge input that holds on a slow machine (sanitizers, load) and
// still catches the superlinear costs these tests guard against (23 s and 196 s before the
// fixes, against well under a second now): a few times what this machine takes, right now, to
// start the CLI on the plain calibration take and to read `input` into memory and parse it
// as JSON where it is JSON.
double RefusalBudgetSeconds(const fs::path& input) {
  auto t0 = std::chrono::steady_clock::now();
  const CliRun plain = Cli("info --input " + kCalib);
  EXPECT_EQ(plain.code, 0) << plain.err;
  const double startup_s = Seconds(t0);
  t0 = std::chrono::steady_clock::now();
  const std::string text = test_util::ReadFile(input);
  if (input.extension() == ".json") {
    EXPECT_FALSE(json::parse(text).is_null());
  }
  const double read_s = Seconds(t0);
  return 3 * (startup_s + read_s) + 2.0;
}

// --- JSON bounds -------------------------------------------------------------------------

TEST(RobustnessCli, JsonNumberBeyondDoubleRangeNamesTheFileAndField) {
  const fs::path dir = Fresh("json_number");
  Write(dir / "layout.json",
        R"({"image_size":[640,360],"views":[{"name":"front","mirror":false,)"
        R"("polygon":[[0,0],[1e400,0],[0,100]]}]})");
  const CliRun r = Cli("info --input " + kCalib + " --layout " + (dir / "layout.json").string());
  ExpectOneLineError(r, {"layout.json", "views[0].polygon[1][0]", "1e400"});
}

TEST(RobustnessCli, JsonNestedTooDeepIsRefusedNotACrash) {
  const fs::path dir = Fresh("json_deep");
  Write(dir / "layout.json", R"({"image_size":[640,360],"views":)" + std::string(100000, '[') +
                                 std::string(100000, ']') + "}");
  const CliRun r = Cli("info --input " + kCalib + " --layout " + (dir / "layout.json").string());
  ExpectOneLineError(r, {"layout.json", "deeper than 64"});
}

// --- layout.json: view names and polygon size --------------------------------------------

TEST(RobustnessCli, ViewNamesCannotWriteOutsideTheOutputFolder) {
  const json good = ReadJsonFile(kData / "calib" / "layout.json");
  const std::string bad_names[] = {"../escaped", "/tmp/mirrorcap_abs_escaped", std::string("fr\0nt", 5),
                                   "..", "a/b", std::string(300, 'v')};
  int k = 0;
  for (const std::string& name : bad_names) {
    const fs::path dir = Fresh("view_name_" + std::to_string(k++));
    json l = good;
    l["views"][0]["name"] = name;
    WriteJsonAtomic(dir / "layout.json", l);
    const fs::path out = dir / "out";
    const CliRun r = Cli("views --input " + kCalib + " --layout " + (dir / "layout.json").string() +
                         " --frame 0 --out " + out.string());
    ExpectOneLineError(r, {"layout.json", "views[0]", "'name'"});
    EXPECT_FALSE(fs::exists(dir / "escaped.png"));
    EXPECT_FALSE(fs::exists("/tmp/mirrorcap_abs_escaped.png"));
    EXPECT_EQ(FileCount(out), 0);
  }
}

TEST(RobustnessCli, PolygonWithTenToTheFiveVerticesIsRefusedFast) {
  const fs::path dir = Fresh("big_polygon");
  json l = ReadJsonFile(kData / "calib" / "layout.json");
  json poly = json::array();
  const int n = 100000;
  for (int i = 0; i < n; ++i) {
    const double a = 2 * M_PI * i / n;
    poly.push_back({320 + 100 * std::cos(a), 180 + 100 * std::sin(a)});
  }
  l["views"] = json::array({{{"name", "front"}, {"mirror", false}, {"polygon", poly}}});
  WriteJsonAtomic(dir / "layout.json", l);
  const double budget_s = RefusalBudgetSeconds(dir / "layout.json");
  const auto t0 = std::chrono::steady_clock::now();
  const CliRun r = Cli("info --input " + kCalib + " --layout " + (dir / "layout.json").string());
  EXPECT_LT(Seconds(t0), budget_s);
  ExpectOneLineError(r, {"layout.json", "views[0]", "100000 vertices", "4096"});
}

// --- rig.json ----------------------------------------------------------------------------

// A bare session folder (rig.json, tracks2d.csv, frames through --input) for `reconstruct`.
fs::path BareSession(const std::string& name, const json& rig, const std::string& tracks) {
  const fs::path dir = Fresh(name);
  WriteJsonAtomic(dir / "rig.json", rig);
  Write(dir / "tracks2d.csv", tracks);
  return dir;
}

const std::string kHeader = "frame,view,marker,u_px,v_px,status\n";

CliRun Reconstruct(const fs::path& session) {
  return Cli("reconstruct --session " + session.string() + " --input " + (kData / "face").string() +
             " --out " + (session / "out.csv").string());
}

TEST(RobustnessCli, AbsurdRigIsRefusedNamingTheField) {
  const json good = ReadJsonFile(kData / "face" / "rig_truth.json");
  struct Case {
    std::string what;
    std::function<void(json&)> spoil;
    std::string field;
  };
  const Case cases[] = {
      {"d = 0", [](json& j) { j["views"][1]["plane"]["d"] = 0.0; }, "plane.d"},
      {"d < 0", [](json& j) { j["views"][1]["plane"]["d"] = -372.0; }, "plane.d"},
      {"cx = 1e9", [](json& j) { j["camera"]["cx"] = 1e9; }, "'cx'"},
      {"k1 = 1e6", [](json& j) { j["camera"]["dist"][0] = 1e6; }, "k1"},
      {"bad view name", [](json& j) { j["views"][0]["name"] = "../front"; }, "'name'"},
  };
  for (const Case& c : cases) {
    json rig = good;
    c.spoil(rig);
    const fs::path s = BareSession("rig_" + std::to_string(&c - cases), rig, kHeader);
    const CliRun r = Reconstruct(s);
    SCOPED_TRACE(c.what);
    ExpectOneLineError(r, {"rig.json", c.field});
    EXPECT_FALSE(fs::exists(s / "out.csv"));
  }
}

// --- tracks2d.csv: long labels -----------------------------------------------------------

TEST(RobustnessCli, MegabyteLabelIsRefusedFastWithAShortMessage) {
  const json rig = ReadJsonFile(kData / "face" / "rig_truth.json");
  const std::string label(2000000, 'M');
  const fs::path s =
      BareSession("long_label", rig, kHeader + "0,front," + label + ",10.0,10.0,tracked\n");
  const double budget_s = RefusalBudgetSeconds(s / "tracks2d.csv");
  auto t0 = std::chrono::steady_clock::now();
  CliRun r = Reconstruct(s);
  EXPECT_LT(Seconds(t0), budget_s);
  ExpectOneLineError(r, {"tracks2d.csv", "line 2", "marker label", "2000000 bytes"});

  // A long bad number is not echoed whole either.
  const fs::path s2 = BareSession("long_number", rig,
                                  kHeader + "0,front,M1," + std::string(1000000, '9') + "x,10.0,tracked\n");
  t0 = std::chrono::steady_clock::now();
  r = Reconstruct(s2);
  EXPECT_LT(Seconds(t0), budget_s);
  ExpectOneLineError(r, {"tracks2d.csv", "line 2", "u_px"});
}

// --- images: headers claiming gigapixels -------------------------------------------------

// A PNG signature and an IHDR chunk claiming w x h, no image data.
void WriteClaimedPng(const fs::path& p, uint32_t w, uint32_t h) {
  unsigned char png[33] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n', 0, 0, 0, 13, 'I', 'H', 'D', 'R'};
  for (int i = 0; i < 4; ++i) {
    png[16 + i] = static_cast<unsigned char>(w >> (24 - 8 * i));
    png[20 + i] = static_cast<unsigned char>(h >> (24 - 8 * i));
  }
  png[24] = 8;
  png[25] = 2;
  std::ofstream(p, std::ios::binary).write(reinterpret_cast<const char*>(png), sizeof png);
}

TEST(RobustnessCli, PngClaimingSixtyThousandSquaredIsAnInputErrorNamingTheFile) {
  // As the first frame (read when the folder is opened) ...
  const fs::path a = Fresh("huge_png_first");
  WriteClaimedPng(a / "frame_0000.png", 60000, 60000);
  CliRun r = Cli("info --input " + a.string());
  ExpectOneLineError(r, {"frame_0000.png", "60000x60000"});
  // ... and as a later one, in every command that reads frames (info, views, calibrate).
  const fs::path b = Fresh("huge_png_later");
  for (int i = 0; i < 3; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "frame_%04d.png", i);
    fs::copy_file(kData / "calib" / name, b / name);
  }
  WriteClaimedPng(b / "frame_0003.png", 60000, 60000);
  r = Cli("info --check-all --input " + b.string());
  ExpectOneLineError(r, {"frame_0003.png", "60000x60000"});
  r = Cli("views --input " + b.string() + " --layout " + kCalib + "/layout.json --frame 3 --out " +
          (b / "views").string());
  ExpectOneLineError(r, {"frame_0003.png", "60000x60000"});
  r = Cli("calibrate --input " + b.string() + " --layout " + kCalib + "/layout.json --out " +
          (b / "rig.json").string());
  EXPECT_EQ(r.code, 2) << r.err.substr(0, 2000);
  EXPECT_NE(r.err.find("60000x60000"), std::string::npos) << r.err.substr(0, 2000);
  EXPECT_FALSE(fs::exists(b / "rig.json"));
}

// --- videos: stream parameters claiming more pixels than an image may have ------------------

// A 5-frame 160x96 MJPEG AVI whose headers (avih and the stream's BITMAPINFOHEADER) claim
// `w` x `h`: what libavformat reports as the stream's size.
void WriteClaimedAvi(const fs::path& p, uint32_t w, uint32_t h) {
  {
    cv::VideoWriter writer(p.string(), cv::CAP_FFMPEG, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 30,
                           cv::Size(160, 96));
    ASSERT_TRUE(writer.isOpened());
    for (int i = 0; i < 5; ++i) writer.write(cv::Mat(96, 160, CV_8UC3, cv::Scalar(20 * i, 90, 160)));
  }
  std::string avi = test_util::ReadFile(p);
  const auto put32 = [&](size_t at, uint32_t v) {
    for (int k = 0; k < 4; ++k) avi[at + k] = static_cast<char>(v >> (8 * k));
  };
  const size_t avih = avi.find("avih"), strf = avi.find("strf");
  ASSERT_NE(avih, std::string::npos);
  ASSERT_NE(strf, std::string::npos);
  put32(avih + 8 + 32, w);  // dwWidth, dwHeight
  put32(avih + 8 + 36, h);
  put32(strf + 12, w);  // biWidth, biHeight
  put32(strf + 16, h);
  Write(p, avi);
}

// Before the fix `info` reported the claimed 16000x16000 (256 Mpx) and exited 0; reading a
// frame then sized the scaler and a 768 MB BGR image from it.
TEST(RobustnessCli, VideoClaimingMoreThanTheImagePixelLimitIsRefusedAtOpen) {
  const fs::path dir = Fresh("huge_video");
  const fs::path avi = dir / "take.avi";
  WriteClaimedAvi(avi, 16000, 16000);
  CliRun r = Cli("info --input " + avi.string());
  ExpectOneLineError(r, {"take.avi", "video stream", "16000x16000", "134217728"});
  r = Cli("views --input " + avi.string() + " --layout " + kCalib + "/layout.json --frame 0 --out " +
          (dir / "views").string());
  ExpectOneLineError(r, {"take.avi", "16000x16000"});
  EXPECT_FALSE(fs::exists(dir / "views"));
  // A side beyond 32768 alone is refused too; a size within the limits opens.
  WriteClaimedAvi(avi, 40000, 8);
  ExpectOneLineError(Cli("info --input " + avi.string()), {"take.avi", "40000x8"});
  WriteClaimedAvi(avi, 160, 96);
  r = Cli("info --input " + avi.string());
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("160x96"), std::string::npos) << r.out;
}

// --- image folders: numbering that does not start at 0 -----------------------------------

TEST(RobustnessCli, FolderWithoutItsFirstFileSaysHowFramesAreNumbered) {
  const fs::path dir = Fresh("no_first_file");
  for (int i = 1; i < 12; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "frame_%04d.png", i);
    fs::copy_file(kData / "calib" / name, dir / name);
  }
  CliRun r = Cli("info --input " + dir.string());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("frames: 11"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("frame_0001.png .. frame_0011.png as frames 0..10"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("frame index = file number - 1"), std::string::npos) << r.out;
  // A folder numbered from 0 says nothing extra.
  r = Cli("info --input " + kCalib);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.out.find("frame index ="), std::string::npos) << r.out;
  // A number too long for a frame index is an input error, not an internal one.
  fs::copy_file(kData / "calib" / "frame_0001.png", dir / "frame_123456789012345678901234.png");
  r = Cli("info --input " + dir.string());
  ExpectOneLineError(r, {"frame_123456789012345678901234.png", "too long"});
}


// --- session files ------------------------------------------------------------------------

TEST(RobustnessCli, DeeplyNestedSessionFileIsAnInputErrorInRatioAndReconstruct) {
  const fs::path dir = Fresh("deep_session");
  Write(dir / "session.json", "{\"format\":\"mirrorcap-session\",\"labels\":" +
                                  std::string(100000, '[') + std::string(100000, ']') + "}");
  CliRun r = Cli("ratio --session " + dir.string() + " --out " + (dir / "out").string());
  ExpectOneLineError(r, {"session.json", "deeper than 64"});
  EXPECT_FALSE(fs::exists(dir / "out"));
  r = Cli("reconstruct --session " + dir.string() + " --out " + (dir / "out.csv").string());
  ExpectOneLineError(r, {"session.json", "deeper than 64"});
}

// --- track over an existing session: nothing changes unless it succeeds ------------------

// Every file under `dir` (recursively) with its bytes.
std::map<std::string, std::string> FilesWithBytes(const fs::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) out[fs::relative(e.path(), dir).string()] = test_util::ReadFile(e.path());
  return out;
}

std::string FaceTrackArgs(const fs::path& session, const std::string& extra = "") {
  return "track --quiet --input " + (kData / "face").string() + " --layout " +
         (kData / "face" / "layout.json").string() + " --rig " + (kData / "face" / "rig_truth.json").string() +
         " --session " + session.string() + extra;
}

// Before the fix a failing track had already replaced tracks2d.csv, its base and history.json
// (the whole undo history) with empty files; reconstruct could overwrite its own input.
TEST(RobustnessCli, FailingTrackLeavesTheExistingSessionByteIdentical) {
  const fs::path dir = Fresh("track_over_session");
  const fs::path s = dir / "s";
  CliRun r = Cli(FaceTrackArgs(s));
  ASSERT_EQ(r.code, 0) << r.err;
  // One edit, so that history.json holds an undo step worth losing.
  r = Cli("correct --session " + s.string() + " move --frame 3 --view front --marker M07 --to 100,100");
  ASSERT_EQ(r.code, 0) << r.err;
  const std::map<std::string, std::string> before = FilesWithBytes(s);
  for (const char* f : {"tracks2d.csv", "tracks2d.base.csv", "history.json", "session.json"}) {
    ASSERT_TRUE(before.count(f)) << f;
    ASSERT_FALSE(before.at(f).empty()) << f;
  }
  ASSERT_NE(before.at("history.json").find("M07"), std::string::npos);

  // A take whose frame 5 is cut short (read halfway through tracking).
  const fs::path frames = dir / "frames";
  fs::create_directories(frames);
  for (int i = 0; i < 12; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "frame_%04d.png", i);
    fs::copy_file(kData / "face" / name, frames / name);
  }
  const std::string png = test_util::ReadFile(frames / "frame_0005.png");
  Write(frames / "frame_0005.png", png.substr(0, png.size() / 3));
  // A layout that calls a view the rig calibrated as a mirror a plain one.
  json layout = ReadJsonFile(kData / "face" / "layout.json");
  layout["views"][1]["mirror"] = false;
  WriteJsonAtomic(dir / "mirror_mismatch.json", layout);

  struct Case {
    std::string what, args, needle;
  };
  const Case cases[] = {
      {"a bad frame",
       "track --quiet --input " + frames.string() + " --layout " + (kData / "face" / "layout.json").string() +
           " --rig " + (kData / "face" / "rig_truth.json").string() + " --session " + s.string(),
       "frame_0005.png"},
      {"rig and layout disagree on mirrors",
       "track --quiet --input " + (kData / "face").string() + " --layout " + (dir / "mirror_mismatch.json").string() +
           " --rig " + (kData / "face" / "rig_truth.json").string() + " --session " + s.string(),
       "is a mirror in one of rig/layout"},
      {"no markers in the neutral frame", FaceTrackArgs(s, " --marker-color hsv:300-301,90-100,90-100"),
       "no markers detected in the neutral frame"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.what);
    r = Cli(c.args);
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find(c.needle), std::string::npos) << r.err;
    // The error on a line of its own (libpng may print its own line before it).
    const size_t at = r.err.find("mirrorcap: error: ");
    EXPECT_TRUE(at != std::string::npos && (at == 0 || r.err[at - 1] == '\n')) << r.err;
    const std::map<std::string, std::string> after = FilesWithBytes(s);
    for (const auto& [name, bytes] : before) {
      ASSERT_TRUE(after.count(name)) << name << " is gone";
      EXPECT_TRUE(after.at(name) == bytes) << name << " changed (" << bytes.size() << " -> "
                                           << after.at(name).size() << " bytes)";
    }
    EXPECT_EQ(after.size(), before.size()) << "files added to the session";
    // Nothing left beside it either (no staging folder).
    for (const auto& e : fs::directory_iterator(dir))
      EXPECT_TRUE(e.path() == s || e.path() == frames || e.path() == dir / "mirror_mismatch.json") << e.path();
  }

  // reconstruct refuses to write over the session's own tracks (any spelling of the path).
  for (const std::string& out : {(s / "tracks2d.csv").string(), (s / "." / "tracks2d.csv").string(),
                                (s / "tracks2d.base.csv").string()}) {
    r = Cli("reconstruct --session " + s.string() + " --out " + out);
    ExpectOneLineError(r, {"--out", "choose another output file"});
  }
  EXPECT_TRUE(FilesWithBytes(s) == before) << "reconstruct changed the session";

  // The comparison can fail: a successful track does replace the files (old ones in previous/).
  r = Cli(FaceTrackArgs(s, " --from 1"));
  ASSERT_EQ(r.code, 0) << r.err;
  const std::map<std::string, std::string> replaced = FilesWithBytes(s);
  EXPECT_NE(replaced.at("tracks2d.csv"), before.at("tracks2d.csv"));
  EXPECT_NE(replaced.at("history.json"), before.at("history.json"));
  EXPECT_EQ(replaced.at("previous/history.json"), before.at("history.json"));
}

// --- session over an image folder that lost its first file ---------------------------------

// Before the fix the session did not record where its folder's numbering started, so a folder
// that lost frame_0000.png replayed frame_0001.png as frame 0: every index shifted by one.
TEST(RobustnessCli, SessionRefusesAFolderThatNoLongerStartsAtItsFirstFileNumber) {
  const fs::path dir = Fresh("session_first_file");
  const fs::path frames = dir / "frames", s = dir / "s";
  fs::create_directories(frames);
  for (int i = 0; i < 12; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "frame_%04d.png", i);
    fs::copy_file(kData / "face" / name, frames / name);
  }
  const std::string track = "track --quiet --input " + frames.string() + " --layout " +
                            (kData / "face" / "layout.json").string() + " --rig " +
                            (kData / "face" / "rig_truth.json").string() + " --session " + s.string();
  CliRun r = Cli(track);
  ASSERT_EQ(r.code, 0) << r.err;
  const json recorded = ReadJsonFile(s / "session.json");
  ASSERT_TRUE(recorded.contains("input_numbering")) << recorded.dump();
  EXPECT_EQ(recorded["input_numbering"]["first_number"], 0);
  EXPECT_EQ(recorded["input_numbering"]["file_count"], 12);
  const std::string reconstruct = "reconstruct --session " + s.string() + " --out " + (dir / "t.csv").string();
  r = Cli(reconstruct);
  ASSERT_EQ(r.code, 0) << r.err;

  fs::rename(frames / "frame_0000.png", dir / "frame_0000.png");
  const std::initializer_list<std::string> needles = {frames.string(), "file number 1", "file number 0",
                                                      "11 files", "12 files"};
  // Every command that reads the session refuses it, the GUI's and correct's loader included.
  for (const std::string& args :
       {reconstruct, "ratio --session " + s.string() + " --out " + (dir / "ratio").string(),
        "correct --session " + s.string() + " history",
        "correct --session " + s.string() + " retrack --frame 3 --direction forward",
        // The same folder named through --input is checked too.
        "reconstruct --session " + s.string() + " --input " + frames.string() + " --out " + (dir / "u.csv").string()}) {
    SCOPED_TRACE(args);
    r = Cli(args);
    ExpectOneLineError(r, needles);
  }
  EXPECT_FALSE(fs::exists(dir / "ratio"));
  EXPECT_FALSE(fs::exists(dir / "u.csv"));

  // A session written before the field existed loads as it always did.
  json old = recorded;
  old.erase("input_numbering");
  WriteJsonAtomic(s / "session.json", old);
  fs::rename(dir / "frame_0000.png", frames / "frame_0000.png");
  r = Cli(reconstruct);
  EXPECT_EQ(r.code, 0) << r.err;
  // A bad recorded value is a one-line error naming the field.
  old["input_numbering"] = {{"first_number", -3}, {"file_count", 12}};
  WriteJsonAtomic(s / "session.json", old);
  r = Cli(reconstruct);
  ExpectOneLineError(r, {"session.json", "input_numbering.first_number"});

  // A take numbered from 100 is recorded as such and replays (its own first file is frame 0).
  const fs::path from100 = dir / "from100";
  fs::create_directories(from100);
  for (int i = 0; i < 12; ++i) {
    char src[32], dst[32];
    std::snprintf(src, sizeof src, "frame_%04d.png", i);
    std::snprintf(dst, sizeof dst, "take_%06d.png", 100 + i);
    fs::copy_file(kData / "face" / src, from100 / dst);
  }
  r = Cli("track --quiet --input " + from100.string() + " --layout " + (kData / "face" / "layout.json").string() +
          " --rig " + (kData / "face" / "rig_truth.json").string() + " --session " + (dir / "s100").string());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(ReadJsonFile(dir / "s100" / "session.json")["input_numbering"]["first_number"], 100);
  r = Cli("reconstruct --session " + (dir / "s100").string() + " --out " + (dir / "t100.csv").string());
  EXPECT_EQ(r.code, 0) << r.err;
  fs::remove(from100 / "take_000100.png");
  r = Cli("reconstruct --session " + (dir / "s100").string() + " --out " + (dir / "t100.csv").string());
  ExpectOneLineError(r, {from100.string(), "file number 101", "file number 100"});
}

// --- ratio: leftovers and rows past the last frame ----------------------------------------

const cv::Size kSize(240, 180);

cv::Point2d MarkerAt(int i, int frame) {
  const int gx = i % 5, gy = i / 5;
  return {40.0 + 40 * gx + 1.5 * frame, 30.0 + 40 * gy + 0.8 * frame * std::sin(gx)};
}

// A bare details session: frames/ (textured image, green dots moving a little), tracks2d.csv.
fs::path RatioSession(const std::string& name, int frames) {
  const fs::path dir = Fresh(name);
  fs::create_directories(dir / "frames");
  Tracks2D tracks;
  for (int f = 0; f < frames; ++f) {
    cv::Mat img(kSize, CV_8UC3);
    for (int y = 0; y < kSize.height; ++y)
      for (int x = 0; x < kSize.width; ++x) {
        const double v = 140 + 30 * std::sin((x - 1.5 * f) / 17.0) * std::cos(y / 13.0);
        img.at<cv::Vec3b>(y, x) = cv::Vec3b(cv::saturate_cast<uchar>(0.8 * v),
                                            cv::saturate_cast<uchar>(0.9 * v), cv::saturate_cast<uchar>(v));
      }
    for (int m = 0; m < 20; ++m) {
      const cv::Point2d p = MarkerAt(m, f);
      cv::circle(img, cv::Point(cvRound(p.x * 16), cvRound(p.y * 16)), 48, {40, 190, 35}, -1, cv::LINE_AA, 4);
      Observation o;
      o.frame = f;
      o.view = "front";
      o.marker = "M" + std::to_string(10 + m);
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

TEST(RobustnessCli, FailingRatioLeavesNoEXRsAndKeepsThePreviousOutput) {
  const fs::path s = RatioSession("ratio_leftovers", 4);
  // Frame 2 is cut short: frames 0 and 1 are done by the time it is read.
  const fs::path bad = s / "frames" / "frame_0002.png";
  const std::string png = test_util::ReadFile(bad);
  Write(bad, png.substr(0, png.size() / 3));
  const fs::path out = s / "out";
  CliRun r = Cli("ratio --session " + s.string() + " --out " + out.string() + " --every 1 --normals");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("frame_0002.png"), std::string::npos) << r.err;
  EXPECT_EQ(FileCount(out), 0) << "a failing ratio left files";
  EXPECT_FALSE(fs::exists(out));

  // A previous run's output stays as it was when a later run fails.
  Write(bad, png);
  r = Cli("ratio --session " + s.string() + " --out " + out.string() + " --every 1");
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string before = test_util::ReadFile(out / "ratio" / "ratio_00001.exr");
  const int files_before = FileCount(out);
  ASSERT_FALSE(before.empty());
  Write(bad, png.substr(0, png.size() / 3));
  r = Cli("ratio --session " + s.string() + " --out " + out.string() + " --every 1 --normals");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_EQ(test_util::ReadFile(out / "ratio" / "ratio_00001.exr"), before);
  EXPECT_EQ(FileCount(out), files_before);
  EXPECT_FALSE(fs::exists(out / "normal"));
}

TEST(RobustnessCli, TracksRowPastTheLastFrameIsRefusedByRatioAndReconstructAlike) {
  const fs::path s = RatioSession("ratio_past_end", 3);
  {
    std::ofstream(s / "tracks2d.csv", std::ios::app) << "7,front,M10,50.0,50.0,tracked\n";
  }
  CliRun r = Cli("ratio --session " + s.string() + " --out " + (s / "out").string());
  ExpectOneLineError(r, {"tracks2d.csv", "frame 7 is past the last frame (2)"});
  EXPECT_FALSE(fs::exists(s / "out"));

  const json rig = ReadJsonFile(kData / "face" / "rig_truth.json");
  const fs::path t = BareSession("reconstruct_past_end", rig, kHeader + "20,front,M10,50.0,50.0,tracked\n");
  r = Reconstruct(t);
  ExpectOneLineError(r, {"tracks2d.csv", "frame 20 is past the last frame (11)"});
}

// --- calibrate: intrinsics of another image size --------------------------------------------

TEST(RobustnessCli, CalibrateNeverWritesAPlaneFromZeroFrames) {
  // The fixture's rig, stamped for an image twice the size (fx, cx ... doubled).
  json rig = ReadJsonFile(kData / "calib" / "rig_truth.json");
  rig["image_size"] = {2 * rig["image_size"][0].get<int>(), 2 * rig["image_size"][1].get<int>()};
  for (const char* k : {"fx", "fy", "cx", "cy"}) rig["camera"][k] = 2 * rig["camera"][k].get<double>();
  const fs::path dir = Fresh("calib_other_size");
  WriteJsonAtomic(dir / "intrinsics.json", rig);
  const CliRun r = Cli("calibrate --input " + kCalib + " --layout " + kCalib + "/layout.json --intrinsics " +
                       (dir / "intrinsics.json").string() + " --out " + (dir / "rig.json").string());
  EXPECT_EQ(r.err.find("RMS nan"), std::string::npos) << r.err;
  EXPECT_EQ(r.out.find("RMS nan"), std::string::npos) << r.out;
  if (r.code == 0) {
    // If it calibrates, every view has frames behind it.
    const json out = ReadJsonFile(dir / "rig.json");
    for (const auto& [view, n] : out["frames_seen"].items()) EXPECT_GT(n.get<int>(), 0) << view;
  } else {
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_FALSE(fs::exists(dir / "rig.json"));
  }
}

TEST(RobustnessCli, FailingTransferToAFolderLeavesNoFrames) {
  const fs::path s = RatioSession("transfer_leftovers", 4);
  std::string points = "{\"points\": {";
  for (int m = 0; m < 20; ++m) {
    const cv::Point2d p = MarkerAt(m, 0);
    points += (m ? ", " : "") + std::string("\"M") + std::to_string(10 + m) + "\": [" +
              std::to_string(0.9 * p.x + 8) + ", " + std::to_string(0.95 * p.y + 4) + "]";
  }
  Write(s / "points.json", points + "}}");
  cv::imwrite((s / "b.png").string(), cv::Mat(150, 200, CV_8UC3, cv::Scalar(90, 120, 170)));
  const fs::path bad = s / "frames" / "frame_0002.png";
  const std::string png = test_util::ReadFile(bad);
  Write(bad, png.substr(0, png.size() / 3));
  const fs::path out = s / "transfer";
  const CliRun r = Cli("transfer --session " + s.string() + " --target-image " + (s / "b.png").string() +
                       " --target-points " + (s / "points.json").string() + " --every 1 --out " + out.string());
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("frame_0002.png"), std::string::npos) << r.err;
  EXPECT_EQ(FileCount(out), 0) << "a failing transfer left frames";
}

// --- fuzz findings (scripts/fuzz.sh), each through the CLI ----------------------------------

// fuzz_target_spec: a board dimension beyond int made std::stoi throw out_of_range (exit 1).
TEST(RobustnessCli, FuzzTargetSpecWithHugeCountIsAnInputError) {
  const fs::path dir = Fresh("fuzz_target_spec");
  for (const std::string& spec : {"charuco:" + std::string(38, '3') + "7x5:30:4:4_500",
                                 "chessboard:9x6:" + std::string(400, '9'),
                                 "chessboard:9x" + std::string(100000, '6') + ":20"}) {
    const CliRun r = Cli("calibrate --input " + kCalib + " --target " + spec + " --out " +
                         (dir / "rig.json").string());
    ExpectOneLineError(r, {"--target"});
    EXPECT_FALSE(fs::exists(dir / "rig.json"));
  }
}

}  // namespace
}  // namespace mirrorcap
