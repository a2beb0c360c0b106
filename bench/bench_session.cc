// One move edit plus its save on a big session: 100 markers (front; 50 in each mirror view)
// over 18,000 frames (10 minutes at 30 fps), 3.6 million observations. Goal: under 5 ms median
// for the journal save the GUI and `mirrorcap correct` use (SessionSaveMode::kJournal),
// against the whole-file rewrite every edit used to cost (kRewrite, the "before").
// Run: build/bench/bench_session --benchmark_repetitions=3 --benchmark_report_aggregates_only=true
// The session is written under $TMPDIR (or /tmp) once, about 180 MB.

#include <benchmark/benchmark.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "mirrorcap/capture/view_layout.h"
#include "mirrorcap/tracking/session.h"

using namespace mirrorcap;
namespace fs = std::filesystem;

namespace {

constexpr int kFrames = 18000, kMarkers = 100;

ViewLayout BigLayout() {
  ViewLayout l;
  l.image_size = {1280, 720};
  l.views.push_back({"front", false, {{430, 0}, {850, 0}, {850, 719}, {430, 719}}});
  l.views.push_back({"left", true, {{0, 0}, {430, 0}, {430, 719}, {0, 719}}});
  l.views.push_back({"right", true, {{850, 0}, {1279, 0}, {1279, 719}, {850, 719}}});
  return l;
}

std::string Label(int m) {
  char buf[8];
  std::snprintf(buf, sizeof(buf), "M%02d", m);
  return buf;
}

// The session folder, made once per process.
const fs::path& BigSession() {
  static const fs::path dir = [] {
    const char* tmp = std::getenv("TMPDIR");
    const fs::path d = fs::path(tmp ? tmp : "/tmp") /
                       ("mirrorcap_bench_session_" + std::to_string(::getpid()));
    fs::remove_all(d);
    Tracks2D t;
    std::vector<std::string> labels;
    for (int m = 0; m < kMarkers; ++m) labels.push_back(Label(m));
    for (int f = 0; f < kFrames; ++f)
      for (int m = 0; m < kMarkers; ++m) {
        const double u = 450 + 3.9 * m + 0.01 * (f % 100), v = 100 + 5.0 * m;
        t.Set({f, "front", labels[m], u, v, TrackStatus::kTracked});
        if (m < 50) t.Set({f, "left", labels[m], u - 400, v, TrackStatus::kTracked});
        else t.Set({f, "right", labels[m], u + 400, v, TrackStatus::kTracked});
      }
    SessionConfig c;
    c.input = "/nonexistent/take.mkv";  // the edits need no frames
    c.to_frame = kFrames - 1;
    WriteNewSession(d, c, BigLayout(), nullptr, t, labels);
    return d;
  }();
  return dir;
}

void MoveAndSave(benchmark::State& state, SessionSaveMode mode) {
  auto session = Session::Open(BigSession(), mode);
  int i = 0;
  for (auto _ : state) {
    const int frame = (i * 7919) % kFrames;
    const Observation* o = session->model().tracks().Find(frame, "front", Label(i % kMarkers));
    session->model().Move(frame, "front", o->marker, {o->u_px + 0.25, o->v_px});  // and its save
    ++i;
  }
  state.counters["observations"] = static_cast<double>(session->model().tracks().size());
  session.reset();  // after the timed loop: folds the journal in; not part of an edit's cost
}

// Where the journal save's time goes: the copy-on-write snapshot handed to the background
// writer (one pointer per frame), and an fdatasync'd append of one line on this disk.
void BM_TracksSnapshot(benchmark::State& state) {
  const SessionData d = LoadSession(BigSession());
  for (auto _ : state) {
    Tracks2D copy = d.tracks;
    benchmark::DoNotOptimize(copy);
  }
}

void BM_SyncedAppend(benchmark::State& state) {
  const fs::path p = BigSession() / "append_probe";
  FILE* f = std::fopen(p.c_str(), "a");
  const std::string line(200, 'x');
  for (auto _ : state) {
    std::fwrite(line.data(), 1, line.size(), f);
    std::fflush(f);
    ::fdatasync(::fileno(f));
  }
  std::fclose(f);
  fs::remove(p);
}

void BM_MoveEditJournal(benchmark::State& state) { MoveAndSave(state, SessionSaveMode::kJournal); }
void BM_MoveEditRewrite(benchmark::State& state) { MoveAndSave(state, SessionSaveMode::kRewrite); }

}  // namespace

BENCHMARK(BM_TracksSnapshot)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SyncedAppend)->Unit(benchmark::kMillisecond)->Iterations(200);
BENCHMARK(BM_MoveEditJournal)->Unit(benchmark::kMillisecond)->Iterations(200);
BENCHMARK(BM_MoveEditRewrite)->Unit(benchmark::kMillisecond)->Iterations(3);

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  fs::remove_all(BigSession());
  return 0;
}
