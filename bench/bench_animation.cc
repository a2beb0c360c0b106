// Headless rendering of the animated face (docs/animation.md): frames per second at 720x480 for
// a 10k-triangle mesh (a 71 x 71 cell head-like grid with UVs), bump-mapped with a 1024^2
// normal map or plain, and the parts of a frame: per-vertex normals and tangent frames (CPU),
// the GL draw with vertex upload and read-back.

#include <cmath>
#include <memory>
#include <vector>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>

#include "mirrorcap/animation/mesh.h"
#include "mirrorcap/animation/render.h"

using namespace mirrorcap;
using Eigen::Vector3d;

namespace {

Mesh GridFace(int cells) {
  Mesh m;
  for (int j = 0; j <= cells; ++j)
    for (int i = 0; i <= cells; ++i) {
      const double lon = (-90 + 180.0 * i / cells) * M_PI / 180, lat = (-70 + 145.0 * j / cells) * M_PI / 180;
      const double bump = 6 * std::exp(-(lon * lon + (lat - 0.1) * (lat - 0.1)) / 0.02);  // a nose
      const double r = 1 + bump / 90;
      m.positions.emplace_back(72 * r * std::sin(lon) * std::cos(lat), 100 * r * std::sin(lat),
                               -92 * r * std::cos(lon) * std::cos(lat));
      m.uvs.emplace_back(double(i) / cells, 1 - double(j) / cells);
      m.source_index.push_back(static_cast<int>(m.source_index.size()));
    }
  m.source_vertex_count = m.vertex_count();
  auto v = [&](int i, int j) { return j * (cells + 1) + i; };
  for (int j = 0; j < cells; ++j)
    for (int i = 0; i < cells; ++i) {
      m.triangles.push_back({v(i, j), v(i + 1, j + 1), v(i + 1, j)});
      m.triangles.push_back({v(i, j), v(i, j + 1), v(i + 1, j + 1)});
    }
  return m;
}

cv::Mat StripedNormalMap(int size) {
  cv::Mat img(size, size, CV_8UC3);
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x) {
      const double ny = 0.3 * std::sin(y * 0.2), nz = std::sqrt(1 - ny * ny);
      img.at<cv::Vec3b>(y, x) = cv::Vec3b(cv::saturate_cast<uchar>((nz + 1) * 127.5),
                                          cv::saturate_cast<uchar>((ny + 1) * 127.5), 128);
    }
  return img;
}

struct Scene {
  Mesh mesh = GridFace(71);  // 10 082 triangles
  std::vector<Vector3d> normals, positions;
  std::vector<Eigen::Vector4d> tangents;
  RenderView view;
  std::unique_ptr<FaceRenderer> renderer;
  Scene() {
    positions = mesh.positions;
    normals = VertexNormals(mesh, positions);
    tangents = VertexTangents(mesh, positions, normals);
    view = FrameMesh(positions, Eigen::Matrix3d::Identity(), 30, 1.5);
    renderer = std::make_unique<FaceRenderer>(720, 480);
    renderer->SetMesh(mesh);
    const cv::Mat n = StripedNormalMap(1024);
    renderer->SetNormalMaps(n, n);
  }
  // A frame's deformation: every vertex moves a little.
  void Move(int frame) {
    for (size_t v = 0; v < positions.size(); ++v)
      positions[v] = mesh.positions[v] + 0.5 * std::sin(0.1 * frame + v * 0.01) * Vector3d(0, 1, 0);
  }
};

Scene& TheScene() {
  static Scene s;
  return s;
}

void BM_RenderFrame(benchmark::State& state) {
  Scene& s = TheScene();
  const bool detail = state.range(0) != 0;
  int frame = 0;
  for (auto _ : state) {
    s.Move(frame++);
    const auto n = VertexNormals(s.mesh, s.positions);
    const auto t = VertexTangents(s.mesh, s.positions, n);
    cv::Mat img = s.renderer->Render(s.positions, n, t, s.view, ShadingOptions{}, detail, 0.5);
    benchmark::DoNotOptimize(img.data);
  }
  state.counters["fps"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["triangles"] = static_cast<double>(s.mesh.triangles.size());
}
BENCHMARK(BM_RenderFrame)->Arg(1)->Arg(0)->ArgName("detail")->Unit(benchmark::kMillisecond)->UseRealTime();

// The GL part alone: vertex upload, draw, glReadPixels and the row flip.
void BM_DrawAndReadBack(benchmark::State& state) {
  Scene& s = TheScene();
  for (auto _ : state) {
    cv::Mat img = s.renderer->Render(s.positions, s.normals, s.tangents, s.view, ShadingOptions{}, true, 0.5);
    benchmark::DoNotOptimize(img.data);
  }
  state.counters["fps"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_DrawAndReadBack)->Unit(benchmark::kMillisecond)->UseRealTime();

// The CPU part alone: per-vertex normals and tangent frames of the deformed mesh.
void BM_NormalsAndTangents(benchmark::State& state) {
  Scene& s = TheScene();
  for (auto _ : state) {
    const auto n = VertexNormals(s.mesh, s.positions);
    const auto t = VertexTangents(s.mesh, s.positions, n);
    benchmark::DoNotOptimize(t.data());
  }
}
BENCHMARK(BM_NormalsAndTangents)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
