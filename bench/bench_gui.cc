// Scrubbing in the operator application (docs/gui.md): the time from the timeline slider's
// value change to the frame painted in all three view panes, at 1280x720, for a PNG folder,
// an FFV1 video (as the recorder writes it) and an H.264 video (30-frame GOP, B-frames).
//   Uncached/<take>: a freshly opened session (empty frame cache) scrubbed to every frame in a
//     shuffled order (no frame the loader's prefetch of the next 8 could have made ready)
//   Cached/<take>:   the same order again: every frame is in the cache (256 MiB)
// Each iteration is one slider move; the reported time is its median (counter median_ms, with
// p90_ms), from manual timing. Targets (issue 13): cached <= 33 ms, uncached <= 100 ms median.
// Run: QT_QPA_PLATFORM=offscreen build/bench/bench_gui
// The takes are made once with the ffmpeg CLI under $TMPDIR/mirrorcap_bench_gui.

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <random>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <QApplication>
#include <QSlider>

#include "mirrorcap/tracking/session.h"
#include "mirrorcap/ui/main_window.h"
#include "mirrorcap/ui/presenter.h"
#include "mirrorcap/ui/widgets.h"
#include "synthetic_frame.h"

namespace fs = std::filesystem;
using namespace mirrorcap;

namespace {

constexpr int kFrames = 60;
constexpr int kMarkersPerView = 40;  // rings drawn per pane, as on a marked face
const cv::Size kSize(1280, 720);


const fs::path& Dir() {
  static const fs::path dir = fs::temp_directory_path() / "mirrorcap_bench_gui";
  return dir;
}

ViewLayout Layout() {
  ViewLayout l;
  l.image_size = kSize;
  auto box = [](double x0, double x1) {
    return std::vector<cv::Point2d>{{x0, 0}, {x1, 0}, {x1, 719}, {x0, 719}};
  };
  l.views = {{"left", true, box(0, 319)}, {"front", false, box(320, 959)}, {"right", true, box(960, 1279)}};
  return l;
}

// A session over `input` with kMarkersPerView tracked markers per view and frame.
fs::path MakeSession(const fs::path& input, const std::string& name) {
  const fs::path dir = Dir() / ("session_" + name);
  fs::remove_all(dir);
  SessionConfig config;
  config.input = fs::absolute(input).string();
  config.to_frame = kFrames - 1;
  const ViewLayout layout = Layout();
  Tracks2D tracks;
  std::vector<std::string> labels;
  for (int m = 0; m < kMarkersPerView; ++m) {
    char label[8];
    std::snprintf(label, sizeof label, "M%02d", m);
    labels.push_back(label);
  }
  for (int f = 0; f < kFrames; ++f)
    for (size_t v = 0; v < layout.views.size(); ++v)
      for (int m = 0; m < kMarkersPerView; ++m) {
        Observation o;
        o.frame = f;
        o.view = layout.views[v].name;
        o.marker = labels[m];
        o.u_px = layout.views[v].polygon[0].x + 40 + (m % 8) * 30 + f * 0.2;
        o.v_px = 120 + (m / 8) * 90;
        o.status = TrackStatus::kTracked;
        tracks.Set(o);
      }
  WriteNewSession(dir, config, layout, nullptr, tracks, labels);
  return dir;
}

void Run(const std::string& cmd) {
  if (std::system(cmd.c_str()) != 0) {
    std::fprintf(stderr, "failed: %s\n", cmd.c_str());
    std::exit(1);
  }
}

// The PNG folder, FFV1 and H.264 takes (made once), and a session over each.
struct Take {
  std::string name;
  fs::path input, session;
};
std::vector<Take> MakeTakes() {
  const fs::path d = Dir();
  const fs::path raw = bench_util::WriteSyntheticTake(d, kFrames, kSize);
  const std::pair<const char*, const char*> videos[] = {
      {"ffv1.mkv", "-c:v ffv1 -level 3 -slices 16 -slicecrc 1 -g 1 -pix_fmt yuv422p"},
      {"h264.mp4", "-c:v libx264 -g 30 -bf 2 -crf 18 -pix_fmt yuv420p"}};
  for (const auto& [file, options] : videos) {
    if (fs::exists(d / file)) continue;
    std::fprintf(stderr, "making %s ...\n", file);
    Run("ffmpeg -nostdin -v error -y -f rawvideo -pix_fmt bgr24 -s 1280x720 -r 30 -i '" +
        raw.string() + "' " + options + " '" + (d / (std::string("tmp_") + file)).string() + "'");
    fs::rename(d / (std::string("tmp_") + file), d / file);
  }
  std::vector<Take> takes = {{"png", d / "png", {}}, {"ffv1", d / "ffv1.mkv", {}}, {"h264", d / "h264.mp4", {}}};
  for (Take& t : takes) t.session = MakeSession(t.input, t.name);
  return takes;
}

// Frames in a shuffled order where consecutive frames are more than 8 apart (the prefetch
// depth), so an uncached pass never finds a frame the previous step prefetched.
std::vector<int> ScrubOrder() {
  std::mt19937 rng(7);
  std::vector<int> order(kFrames);
  for (int attempt = 0; attempt < 10000; ++attempt) {
    std::iota(order.begin(), order.end(), 0);
    std::shuffle(order.begin(), order.end(), rng);
    bool ok = true;
    for (int i = 1; i < kFrames && ok; ++i) ok = std::abs(order[i] - order[i - 1]) > 8;
    if (ok) return order;
  }
  return order;  // never reached for 60 frames in practice; still a valid order
}

ui::MainWindow* Window() {
  static ui::MainWindow* w = [] {
    auto* window = new ui::MainWindow;
    window->resize(1920, 1080);
    window->show();
    return window;
  }();
  return w;
}

bool AllPainted(ui::MainWindow* w, int frame) {
  for (ui::ViewPane* p : w->panes())
    if (p->painted_frame() != frame) return false;
  return !w->panes().empty();
}

// One slider move: set the value, pump events until every pane painted that frame.
double ScrubTo(ui::MainWindow* w, int frame) {
  const auto t0 = std::chrono::steady_clock::now();
  w->timeline()->slider()->setValue(frame);
  while (!AllPainted(w, frame)) QApplication::processEvents(QEventLoop::AllEvents, 1);
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void Report(benchmark::State& state, std::vector<double> s) {
  std::sort(s.begin(), s.end());
  state.counters["median_ms"] = s[s.size() / 2] * 1e3;
  state.counters["p90_ms"] = s[s.size() * 9 / 10] * 1e3;
}

void Scrub(benchmark::State& state, Take take, bool cached) {
  ui::MainWindow* w = Window();
  const std::vector<int> order = ScrubOrder();
  std::vector<double> seconds;
  // Reopening empties the frame cache (one per loader); the cached pass first visits every
  // frame once, untimed.
  if (!w->OpenSession(QString::fromStdString(take.session.string()), true)) {
    state.SkipWithError("cannot open the session");
    return;
  }
  // The first image on screen; order.back() is not visited by the timed pass (59 steps).
  ScrubTo(w, order.back());
  if (cached) {
    for (int f : order) ScrubTo(w, f);
    ScrubTo(w, order.back() == 0 ? 1 : 0);
  }
  size_t k = 0;
  for (auto _ : state) {
    const int f = order[k++ % order.size()];
    const double s = ScrubTo(w, f == w->presenter()->frame() ? (f + 1) % kFrames : f);
    state.SetIterationTime(s);
    seconds.push_back(s);
  }
  Report(state, seconds);
}

}  // namespace

int main(int argc, char** argv) {
  if (!qEnvironmentVariableIsSet("QT_QPA_PLATFORM")) qputenv("QT_QPA_PLATFORM", "offscreen");
  qputenv("MIRRORCAP_GUI_CACHE_MB", "256");
  QApplication app(argc, argv);
  QApplication::setOrganizationName("MirrorCapBench");
  ui::ApplyTheme();
  benchmark::Initialize(&argc, argv);
  const std::vector<Take> takes = MakeTakes();
  for (const Take& t : takes)
    for (bool cached : {false, true})
      benchmark::RegisterBenchmark(((cached ? "Cached/" : "Uncached/") + t.name).c_str(), Scrub, t, cached)
          ->Unit(benchmark::kMillisecond)
          ->UseManualTime()
          ->Iterations(kFrames - 1);  // one pass: each frame first seen in the uncached case
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  delete Window();
  return 0;
}
