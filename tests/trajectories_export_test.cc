// The CSV / C3D / TRC exports: contracts, round trips through the test readers, bad input.

#include <unistd.h>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include <gtest/gtest.h>

#include "mirrorcap/common/errors.h"
#include "mirrorcap/trajectories/export.h"
#include "test_util.h"
#include "trajectories_readers.h"

namespace mirrorcap {
namespace {

namespace fs = std::filesystem;

fs::path TempDir(const std::string& name) { return test_util::ScratchDir("trajectories_" + name); }

// A take with measured, interpolated, smoothed and missing points.
Trajectories Sample(int frames = 6, int markers = 3, unsigned seed = 1) {
  Trajectories t;
  for (int m = 0; m < markers; ++m) t.markers.push_back(std::string("mk_") + std::to_string(m));
  t.views = {"front", "left", "right"};
  t.frame_count = frames;
  t.rate_hz = 29.97;
  t.Resize();
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-80, 80);
  for (int f = 0; f < frames; ++f)
    for (int m = 0; m < markers; ++m) {
      Point3D& p = t.at(f, m);
      p.status = PointStatus::kMeasured;
      p.why_missing = MissingReason::kNone;
      p.position_mm = Eigen::Vector3d(u(rng), u(rng), 560 + u(rng));
      p.rms_px = 0.1 + 0.05 * m + 0.01 * f;
      p.rms_mm = p.rms_px * 0.55;
      p.views_used = static_cast<std::uint8_t>(m == 1 ? 0b101 : 0b111);
    }
  if (frames > 2 && markers > 1) {
    t.at(1, 1) = Point3D();  // missing
    t.at(2, 0).status = PointStatus::kInterpolated;
    t.at(2, 0).views_used = 0;
    t.at(2, 0).rms_px = Point3D::kNaN;
  }
  return t;
}

TEST(TrajectoriesCsv, ContractHeaderRowsAndMissingPoints) {
  const Trajectories t = Sample();
  const std::string csv = TrajectoriesToCsv(t);
  std::istringstream in(csv);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "frame,time_s,marker,x_mm,y_mm,z_mm,rms_px,views");
  int rows = 0;
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::stringstream ls(line);
    std::string cell;
    while (std::getline(ls, cell, ',')) f.push_back(cell);
    if (line.back() == ',') f.push_back("");
    ASSERT_EQ(f.size(), 8u) << line;
    const int frame = std::stoi(f[0]);
    const int m = t.MarkerIndex(f[2]);
    ASSERT_GE(m, 0);
    const Point3D& p = t.at(frame, m);
    ASSERT_TRUE(p.valid()) << "a missing point has a row: " << line;
    EXPECT_NEAR(std::stod(f[1]), frame / 29.97, 5e-7);
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(std::stod(f[3 + k]), p.position_mm[k], 5e-5);
    if (p.status == PointStatus::kInterpolated) {
      EXPECT_EQ(f[6], "0.0000");
      EXPECT_EQ(f[7], "");
    } else {
      EXPECT_NEAR(std::stod(f[6]), p.rms_px, 5e-5);
      EXPECT_EQ(f[7], m == 1 ? "front+right" : "front+left+right");
    }
    ++rows;
  }
  EXPECT_EQ(rows, 6 * 3 - 1);
}

TEST(TrajectoriesC3d, ConformingLayoutAndParameters) {
  const Trajectories t = Sample();
  const std::string bytes = EncodeC3d(TrajectoriesToC3d(t));
  const testing::C3dFile f = testing::ReadC3d(bytes);
  EXPECT_EQ(bytes.size() % 512, 0u);
  EXPECT_EQ(f.parameter_block, 2);
  EXPECT_EQ(f.processor, 84);
  EXPECT_EQ(f.header[1], 3);  // points
  EXPECT_EQ(f.header[2], 0);  // analog
  EXPECT_EQ(f.header[3], 1);  // first frame
  EXPECT_EQ(f.header[4], 6);  // last frame
  EXPECT_EQ(f.P("POINT:USED").I16(), 3);
  EXPECT_EQ(f.P("POINT:FRAMES").I16(), 6);
  EXPECT_EQ(f.P("POINT:UNITS").Text(), "mm");
  EXPECT_FLOAT_EQ(f.P("POINT:RATE").F32(), 29.97f);
  const float scale = f.P("POINT:SCALE").F32();
  EXPECT_LT(scale, 0.f);
  double max_abs = 0;
  for (const Point3D& p : t.points)
    if (p.valid()) max_abs = std::max(max_abs, p.position_mm.cwiseAbs().maxCoeff());
  EXPECT_NEAR(-scale, max_abs / 32000, 1e-6);  // the format's "max coordinate / 32000"
  EXPECT_EQ(f.P("POINT:LABELS").Strings(), t.markers);
  EXPECT_EQ(f.P("ANALOG:USED").I16(), 0);
  EXPECT_EQ(f.P("TRIAL:ACTUAL_START_FIELD").I16(0), 1);
  EXPECT_EQ(f.P("TRIAL:ACTUAL_END_FIELD").I16(0), 6);
  EXPECT_EQ(f.P("MIRRORCAP:VIEWS").Strings(), t.views);
  EXPECT_EQ(f.P("MIRRORCAP:FRAME").Text(), "camera");
  EXPECT_EQ(f.points.frame_count, 6);
}

TEST(TrajectoriesC3d, FourthWordHoldsResidualAndCameraMask) {
  Trajectories t = Sample();
  t.at(3, 2).smoothed = true;
  const testing::C3dFile f = testing::ReadC3d(EncodeC3d(TrajectoriesToC3d(t)));
  const float step = std::abs(f.points.scale);
  for (int fr = 0; fr < t.frame_count; ++fr)
    for (int m = 0; m < t.marker_count(); ++m) {
      const Point3D& p = t.at(fr, m);
      const auto& d = f.points.data[fr * 3 + m];
      if (!p.valid()) {
        EXPECT_EQ(d[3], -1.f);
        continue;
      }
      for (int k = 0; k < 3; ++k) EXPECT_EQ(d[k], static_cast<float>(p.position_mm[k]));  // bit for bit
      const int word = static_cast<int>(d[3]);
      EXPECT_EQ(static_cast<float>(word), d[3]);
      if (p.status == PointStatus::kInterpolated || p.smoothed) {
        EXPECT_EQ(word, 0);
        continue;
      }
      EXPECT_EQ(word >> 8, p.views_used);
      const double residual_mm = (word & 0xff) * step;
      EXPECT_GE(word & 0xff, 1);
      EXPECT_NEAR(residual_mm, p.rms_mm, 0.5 * step + 1e-9);
    }
}

TEST(TrajectoriesC3d, RoundTripsBitForBit) {
  for (const auto& [frames, markers] : {std::pair{6, 3}, std::pair{40, 300}, std::pair{1, 1}}) {
    const Trajectories t = Sample(frames, markers, frames + markers);
    const std::string bytes = EncodeC3d(TrajectoriesToC3d(t));
    const testing::C3dFile f = testing::ReadC3d(bytes);
    ASSERT_EQ(f.points.labels.size(), static_cast<size_t>(markers));
    if (markers > 255) {
      EXPECT_EQ(f.P("POINT:LABELS").dims[1], 255);
      EXPECT_EQ(f.P("POINT:LABELS2").dims[1], markers - 255);
    }
    EXPECT_EQ(EncodeC3d(f.points), bytes) << frames << "x" << markers;
  }
}

TEST(TrajectoriesC3d, MoreThan65535FramesUseTrialFields) {
  Trajectories t;
  t.markers = {"a"};
  t.views = {"front", "left"};
  t.frame_count = 70000;
  t.rate_hz = 240;
  t.Resize();
  t.at(69999, 0).status = PointStatus::kInterpolated;
  t.at(69999, 0).position_mm = Eigen::Vector3d(1, 2, 3);
  const std::string bytes = EncodeC3d(TrajectoriesToC3d(t));
  const testing::C3dFile f = testing::ReadC3d(bytes);
  EXPECT_EQ(f.points.frame_count, 70000);
  EXPECT_EQ(f.points.data.back()[0], 1.f);
  EXPECT_EQ(EncodeC3d(f.points), bytes);
}

TEST(TrajectoriesTrc, FullHeaderMillimetresAndEmptyMissing) {
  const Trajectories t = Sample();
  const std::string text = TrajectoriesToTrc(t, "take.trc");
  const testing::TrcFile r = testing::ReadTrc(text);
  EXPECT_EQ(r.path_line_name, "take.trc");
  for (const char* key : {"DataRate", "CameraRate", "NumFrames", "NumMarkers", "Units",
                          "OrigDataRate", "OrigDataStartFrame", "OrigNumFrames"})
    EXPECT_TRUE(r.header.count(key)) << key;
  EXPECT_EQ(r.header.at("Units"), "mm");
  EXPECT_EQ(r.header.at("NumFrames"), "6");
  EXPECT_EQ(r.header.at("NumMarkers"), "3");
  EXPECT_EQ(r.header.at("OrigDataStartFrame"), "1");
  EXPECT_NEAR(std::stod(r.header.at("DataRate")), 29.97, 1e-9);
  EXPECT_EQ(r.markers, t.markers);
  ASSERT_EQ(r.points.size(), 6u);
  for (int f = 0; f < 6; ++f) {
    EXPECT_EQ(r.frame_numbers[f], f + 1);
    EXPECT_NEAR(r.times[f], f / 29.97, 5e-7);
    for (int m = 0; m < 3; ++m) {
      const Point3D& p = t.at(f, m);
      ASSERT_EQ(r.points[f][m].has_value(), p.valid());
      if (p.valid()) {
        EXPECT_LT((*r.points[f][m] - p.position_mm).cwiseAbs().maxCoeff(), 5e-6);
      }
    }
  }
  EXPECT_EQ(text.find("nan"), std::string::npos);
  EXPECT_EQ(text.find("NaN"), std::string::npos);
}

TEST(TrajectoriesTrc, RoundTripsBitForBit) {
  const Trajectories t = Sample(30, 12, 5);
  const std::string text = TrajectoriesToTrc(t, "x.trc");
  const testing::TrcFile r = testing::ReadTrc(text);
  Trajectories back;
  back.markers = r.markers;
  back.views = t.views;
  back.frame_count = std::stoi(r.header.at("NumFrames"));
  back.rate_hz = std::stod(r.header.at("DataRate"));
  back.Resize();
  for (int f = 0; f < back.frame_count; ++f)
    for (int m = 0; m < back.marker_count(); ++m)
      if (r.points[f][m]) {
        back.at(f, m).status = PointStatus::kMeasured;
        back.at(f, m).position_mm = *r.points[f][m];
      }
  EXPECT_EQ(TrajectoriesToTrc(back, r.path_line_name), text);
}

TEST(TrajectoriesExport, FilesAreWrittenAtomicallyAndBadInputIsClear) {
  const fs::path dir = TempDir("export");
  const Trajectories t = Sample();
  for (const char* name : {"t.csv", "t.C3D", "t.trc"}) {
    WriteTrajectories(dir / name, t);
    EXPECT_TRUE(fs::exists(dir / name));
  }
  EXPECT_EQ(test_util::ReadFile(dir / "t.csv"), TrajectoriesToCsv(t));
  EXPECT_EQ(test_util::ReadFile(dir / "t.C3D"), EncodeC3d(TrajectoriesToC3d(t)));
  EXPECT_EQ(test_util::ReadFile(dir / "t.trc"), TrajectoriesToTrc(t, "t.trc"));
  EXPECT_THROW(WriteTrajectories(dir / "t.txt", t), InputError);
  EXPECT_THROW(WriteTrajectories(dir / "no" / "such" / "t.csv", t), InputError);

  Trajectories bad = t;
  bad.markers[1] = "left cheek";  // a space breaks the TRC and CSV columns
  for (const char* name : {"b.csv", "b.c3d", "b.trc"}) {
    try {
      WriteTrajectories(dir / name, bad);
      FAIL() << name;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("left cheek"), std::string::npos) << e.what();
    }
    EXPECT_FALSE(fs::exists(dir / name)) << "half-written " << name;
  }
  Trajectories no_rate = t;
  no_rate.rate_hz = 0;
  EXPECT_THROW(WriteTrajectories(dir / "r.c3d", no_rate), InputError);
  EXPECT_THROW(WriteTrajectories(dir / "r.trc", no_rate), InputError);
  for (const auto& e : fs::directory_iterator(dir))
    EXPECT_EQ(e.path().string().find(".tmp"), std::string::npos) << "left " << e.path();
}

}  // namespace
}  // namespace mirrorcap
