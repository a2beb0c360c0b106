// TRC (OpenSim / Motion Analysis marker trajectories): tab-separated text, millimetres.

#include "format.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/trajectories/export.h"

namespace mirrorcap {

using internal::AppendFixed;
using internal::AppendInt;

std::string TrajectoriesToTrc(const Trajectories& t, const std::string& file_name) {
  CheckExportLabels(t.markers);
  Require(t.rate_hz > 0, "TRC", "the frame rate must be known (positive)");
  for (char c : file_name)
    Require(c != '\t' && c != '\n' && c != '\r', "TRC", "file name holds a tab or line break");
  std::string out;
  out.reserve(256 + t.points.size() * 30);
  out += "PathFileType\t4\t(X/Y/Z)\t" + file_name + "\n";
  out += "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame"
         "\tOrigNumFrames\n";
  AppendFixed(&out, t.rate_hz, 6);
  out += '\t';
  AppendFixed(&out, t.rate_hz, 6);
  out += '\t';
  AppendInt(&out, t.frame_count);
  out += '\t';
  AppendInt(&out, t.marker_count());
  out += "\tmm\t";
  AppendFixed(&out, t.rate_hz, 6);
  out += "\t1\t";
  AppendInt(&out, t.frame_count);
  out += "\nFrame#\tTime";
  for (const std::string& m : t.markers) out += "\t" + m + "\t\t";
  out += "\n\t";
  for (int m = 0; m < t.marker_count(); ++m) {
    const std::string n = std::to_string(m + 1);
    out += "\tX" + n + "\tY" + n + "\tZ" + n;
  }
  out += "\n\n";
  for (int f = 0; f < t.frame_count; ++f) {
    AppendInt(&out, f + 1);
    out += '\t';
    AppendFixed(&out, t.TimeS(f), 6);
    for (int m = 0; m < t.marker_count(); ++m) {
      const Point3D& p = t.at(f, m);
      for (int k = 0; k < 3; ++k) {
        out += '\t';
        if (p.valid()) AppendFixed(&out, p.position_mm[k], 5);  // missing: empty field
      }
    }
    out += '\n';
  }
  return out;
}

}  // namespace mirrorcap
