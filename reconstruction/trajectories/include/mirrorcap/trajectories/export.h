#pragma once
// The three exports of 3D trajectories (contracts, docs/trajectories.md):
//   trajectories.csv  frame,time_s,marker,x_mm,y_mm,z_mm,rms_px,views; one row per valid point
//   C3D               Intel-format, float data (POINT:SCALE < 0), residual and camera mask
//   TRC               OpenSim's marker format with the full header, mm
// Every file is written atomically (common/atomic_file.h). Marker labels must be non-empty
// printable ASCII without spaces, commas or quotes (InputError naming the label otherwise).
// Thread-safety: the functions are reentrant.

#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include "mirrorcap/trajectories/trajectories.h"

namespace mirrorcap {

enum class ExportFormat { kCsv, kC3d, kTrc };

// From the extension (.csv, .c3d, .trc, any case); InputError naming the path otherwise.
ExportFormat ExportFormatFromPath(const std::filesystem::path& path);

// Throws InputError naming the first label unfit for the exports.
void CheckExportLabels(const std::vector<std::string>& labels);

std::string TrajectoriesToCsv(const Trajectories& trajectories);
std::string TrajectoriesToTrc(const Trajectories& trajectories, const std::string& file_name);

// The content of a C3D file as MirrorCap writes it; EncodeC3d gives the file's bytes.
struct C3dPoints {
  std::vector<std::string> labels;  // POINT:LABELS (+ LABELS2, ... beyond 255)
  std::vector<std::string> views;   // MIRRORCAP:VIEWS: camera-mask bit i is views[i]
  std::string frame_name;           // MIRRORCAP:FRAME: "camera" or "head:m1,m2,m3"
  float rate_hz = 0;                // POINT:RATE, header words 11-12
  float scale = -0.01f;             // POINT:SCALE, negative (float data); |scale| mm per residual step
  int first_frame = 1;              // 1-based (TRIAL:ACTUAL_START_FIELD, header word 4)
  int frame_count = 0;
  // [frame * labels.size() + point] = {x_mm, y_mm, z_mm, word4}; word4 = -1 for a missing
  // point, 0 for an interpolated or filtered one, else (camera mask << 8) | residual steps.
  std::vector<std::array<float, 4>> data;
};

C3dPoints TrajectoriesToC3d(const Trajectories& trajectories);
std::string EncodeC3d(const C3dPoints& c3d);

// Writers: atomic, InputError on bad labels or an unwritable path.
void WriteTrajectoriesCsv(const std::filesystem::path& path, const Trajectories& trajectories);
void WriteTrajectoriesC3d(const std::filesystem::path& path, const Trajectories& trajectories);
void WriteTrajectoriesTrc(const std::filesystem::path& path, const Trajectories& trajectories);
// Picks the writer from the extension.
void WriteTrajectories(const std::filesystem::path& path, const Trajectories& trajectories);

}  // namespace mirrorcap
