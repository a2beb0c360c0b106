// `mirrorcap devices` and `mirrorcap record` against the emulated device.

#include <sys/wait.h>

#include <array>
#include <cstdio>

#include <nlohmann/json.hpp>

#include "live_test_util.h"
#include "mirrorcap/capture/frame_source.h"
#include "mirrorcap/common/atomic_file.h"

namespace fs = std::filesystem;
using namespace live_test;

namespace {

using test_util::Shell;
using Result = test_util::ShellResult;

// Shell snippet: waits (up to 20 s) until the take has started (its metadata exists).
std::string WaitFor(const fs::path& file) {
  return "for i in $(seq 200); do [ -f " + file.string() + " ] && break; sleep 0.1; done; ";
}

std::string Cli() { return test_util::MirrorcapBinary(); }

}  // namespace

TEST(LiveCli, DevicesListsTheEmulatedCamera) {
  FakeEnv env({});
  Result r = Shell(Cli() + " devices --no-libcamera --probe " + kFakeDevice);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("/dev/fake-video0  (v4l2)  \"MirrorCap emulated camera\""), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("format MJPG"), std::string::npos);
  EXPECT_NE(r.out.find("1920x1080 @ 30, 15 fps"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("auto_exposure (menu 0..3, default 3) = 3 [1: Manual Mode, 3: Aperture Priority Mode]"),
            std::string::npos) << r.out;

  Result j = Shell("MIRRORCAP_V4L2_DEVICES=" + std::string(kFakeDevice) + " " + Cli() + " devices --json --no-libcamera");
  ASSERT_EQ(j.code, 0) << j.out;
  const auto all = nlohmann::json::parse(j.out);
  bool found = false;
  for (const auto& c : all)
    if (c["id"] == kFakeDevice) {
      found = true;
      EXPECT_EQ(c["formats"].size(), 4u);
      EXPECT_EQ(c["formats"][1]["fourcc"], "YUYV");
    }
  EXPECT_TRUE(found) << j.out;
  EXPECT_EQ(Shell(Cli() + " devices --bogus").code, 2);
}

TEST(LiveCli, RecordWritesALockedTakeThatReplays) {
  FakeEnv env({});
  const fs::path dir = TempDir("cli_record");
  Result r = Shell(Cli() + " record --device " + kFakeDevice + " --out " + (dir / "take.mkv").string() +
                   " --size 640x480 --fps 30 --format mjpeg --lock-exposure --frames 20 --set brightness=90");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("frames: 20"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("complete: yes"), std::string::npos) << r.out;
  const auto meta = mirrorcap::ReadJsonFile(dir / "take.json");
  EXPECT_EQ(meta["frames"], 20);
  EXPECT_TRUE(meta["lock"]["requested"].get<bool>());
  EXPECT_TRUE(meta["lock"]["ok"].get<bool>()) << meta["lock"].dump();
  EXPECT_EQ(meta["controls"]["auto_exposure"], 1);
  EXPECT_EQ(meta["controls"]["white_balance_automatic"], 0);
  EXPECT_EQ(mirrorcap::OpenReplay(dir / "take.mkv")->FrameCount(), 20);

  Result s = Shell(Cli() + " record --device " + kFakeDevice + " --out " + (dir / "seconds").string() +
                   " --size 320x240 --format yuyv --seconds 1 --quiet");
  ASSERT_EQ(s.code, 0) << s.out;
  EXPECT_NE(s.out.find("frames: 30"), std::string::npos) << s.out;
  EXPECT_EQ(mirrorcap::OpenReplay(dir / "seconds")->FrameCount(), 30);
  fs::remove_all(dir);
}

TEST(LiveCli, RecordReportsAdjustmentsUnplugAndInterruption) {
  const fs::path dir = TempDir("cli_unplug");
  {
    FakeEnv env({{"FAKE_V4L2_VANISH_AFTER", "15"}});
    Result r = Shell(Cli() + " record --device " + kFakeDevice + " --out " + (dir / "a.mkv").string() +
                     " --size 1000x700 --fps 50 --format yuyv --frames 100 --quiet");
    EXPECT_EQ(r.code, 2) << r.out;
    EXPECT_NE(r.out.find("note: the camera adjusted size 1000x700 -> 1280x720"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("note: the camera adjusted fps 50.000 -> 30.000"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("take incomplete (device_lost"), std::string::npos) << r.out;
    const auto meta = mirrorcap::ReadJsonFile(dir / "a.json");
    EXPECT_EQ(meta["frames"], 15);
    EXPECT_EQ(meta["status"], "incomplete");
    EXPECT_EQ(mirrorcap::OpenReplay(dir / "a.mkv")->FrameCount(), 15);
  }
  {
    FakeEnv env({});
    // SIGINT during a take with a limit: finalised, playable, marked interrupted.
    Result r = Shell(Cli() + " record --device " + kFakeDevice + " --out " + (dir / "b.mkv").string() +
                      " --size 320x240 --format mjpeg --seconds 30 --quiet & pid=$!; " + WaitFor(dir / "b.json") +
                     "sleep 0.7; kill -INT $pid; wait $pid");
    EXPECT_EQ(r.code, 2) << r.out;
    EXPECT_NE(r.out.find("take incomplete (interrupted"), std::string::npos) << r.out;
    const auto meta = mirrorcap::ReadJsonFile(dir / "b.json");
    EXPECT_EQ(meta["end_reason"], "interrupted");
    EXPECT_GT(meta["frames"].get<int>(), 5);
    EXPECT_EQ(mirrorcap::OpenReplay(dir / "b.mkv")->FrameCount(), meta["frames"].get<int>());
    // Without a limit Ctrl-C is the ordinary way to end a take.
    Result open = Shell(Cli() + " record --device " + kFakeDevice + " --out " + (dir / "c.mkv").string() +
                         " --size 320x240 --format mjpeg --quiet & pid=$!; " + WaitFor(dir / "c.json") +
                        "sleep 0.7; kill -INT $pid; wait $pid");
    EXPECT_EQ(open.code, 0) << open.out;
    EXPECT_EQ(mirrorcap::ReadJsonFile(dir / "c.json")["status"], "complete");
  }
  fs::remove_all(dir);
}

TEST(LiveCli, RecordRejectsBadArguments) {
  FakeEnv env({});
  const fs::path dir = TempDir("cli_bad");
  const std::string dev = std::string(" --device ") + kFakeDevice;
  const std::string out = " --out " + (dir / "t.mkv").string();
  struct Case {
    std::string args, needle;
  };
  for (const Case& c : {Case{" --out x.mkv", "--device"},
                        Case{dev, "--out"},
                        Case{dev + out + " --frames 10 --seconds 2", "excludes"},
                        Case{dev + out + " --size 12x", "--size: expected WxH"},
                        Case{dev + out + " --format bogus", "unknown pixel format 'bogus'"},
                        Case{dev + out + " --fps -3", "--fps"},
                        Case{dev + out + " --buffers 2", "buffer_count"},
                        Case{dev + out + " --set brightness", "--set: expected name=value"},
                        Case{dev + out + " --set nothing=1", "no control named 'nothing'"},
                        Case{dev + out + " --codec x264", "raw codec"},
                        Case{" --device /nonexistent/video3" + out, "cannot open video device"},
                        Case{dev + " --out " + (dir / "no" / "t.mkv").string(), "does not exist"}}) {
    Result r = Shell(Cli() + " record" + c.args);
    EXPECT_EQ(r.code, 2) << c.args << "\n" << r.out;
    EXPECT_NE(r.out.find(c.needle), std::string::npos) << c.args << "\n" << r.out;
  }
  mirrorcap::WriteFileAtomic(dir / "t.mkv", "x");
  Result r = Shell(Cli() + " record" + dev + out + " --frames 3");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("already exists"), std::string::npos) << r.out;
  fs::remove_all(dir);
}
