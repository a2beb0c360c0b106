#include <algorithm>
#include <cctype>

#include "format.h"
#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/trajectories/export.h"

namespace mirrorcap {

using internal::AppendFixed;
using internal::AppendInt;

ExportFormat ExportFormatFromPath(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (ext == ".csv") return ExportFormat::kCsv;
  if (ext == ".c3d") return ExportFormat::kC3d;
  if (ext == ".trc") return ExportFormat::kTrc;
  throw InputError(path.string() + ": output must end in .csv, .c3d or .trc");
}

void CheckExportLabels(const std::vector<std::string>& labels) {
  for (const std::string& label : labels) {
    Require(!label.empty(), "marker labels", "a marker label is empty");
    for (unsigned char c : label) {
      Require(c > 0x20 && c < 0x7f && c != ',' && c != '"' && c != '\'', "marker '" + label + "'",
              "labels must be printable ASCII without spaces, commas or quotes");
    }
  }
}

std::string TrajectoriesToCsv(const Trajectories& t) {
  CheckExportLabels(t.markers);
  std::string out = "frame,time_s,marker,x_mm,y_mm,z_mm,rms_px,views\n";
  out.reserve(out.size() + t.points.size() * 64);
  for (int f = 0; f < t.frame_count; ++f) {
    for (int m = 0; m < t.marker_count(); ++m) {
      const Point3D& p = t.at(f, m);
      if (!p.valid()) continue;
      AppendInt(&out, f);
      out += ',';
      AppendFixed(&out, t.TimeS(f), 6);
      out += ',';
      out += t.markers[m];
      for (int k = 0; k < 3; ++k) {
        out += ',';
        AppendFixed(&out, p.position_mm[k], 4);
      }
      out += ',';
      if (p.status == PointStatus::kMeasured) {
        AppendFixed(&out, p.rms_px, 4);
        out += ',';
        out += ViewMaskToString(p.views_used, t.views);
      } else {
        out += "0.0000,";  // interpolated: residual 0 and no views, as in the C3D
      }
      out += '\n';
    }
  }
  return out;
}

void WriteTrajectoriesCsv(const std::filesystem::path& path, const Trajectories& t) {
  WriteFileAtomic(path, TrajectoriesToCsv(t));
}

void WriteTrajectoriesTrc(const std::filesystem::path& path, const Trajectories& t) {
  WriteFileAtomic(path, TrajectoriesToTrc(t, path.filename().string()));
}

void WriteTrajectoriesC3d(const std::filesystem::path& path, const Trajectories& t) {
  WriteFileAtomic(path, EncodeC3d(TrajectoriesToC3d(t)));
}

void WriteTrajectories(const std::filesystem::path& path, const Trajectories& t) {
  switch (ExportFormatFromPath(path)) {
    case ExportFormat::kCsv: WriteTrajectoriesCsv(path, t); break;
    case ExportFormat::kC3d: WriteTrajectoriesC3d(path, t); break;
    case ExportFormat::kTrc: WriteTrajectoriesTrc(path, t); break;
  }
}

}  // namespace mirrorcap
