#include "mirrorcap/tracking/marker_color.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <queue>

#include "mirrorcap/common/errors.h"
#include "mirrorcap/common/input_limits.h"

namespace mirrorcap {

namespace {
struct NamedRange {
  const char* name;
  HsvRange range;
};
// Hue bands of the colour wheel with saturation floors high enough to keep skin (hue 0-40 deg,
// saturation 20-60 %) out of every colour but red and orange, and value floors low enough for
// shaded markers and the mirrors' loss.
const NamedRange kNamed[] = {
    {"red", {340, 12, 50, 100, 12, 100}},
    {"orange", {12, 40, 60, 100, 20, 100}},
    {"yellow", {42, 72, 45, 100, 20, 100}},
    {"green", {80, 160, 30, 100, 10, 100}},
    {"cyan", {165, 200, 35, 100, 10, 100}},
    {"blue", {200, 255, 35, 100, 10, 100}},
    {"purple", {255, 285, 30, 100, 10, 100}},
    {"magenta", {285, 330, 35, 100, 12, 100}},
    {"pink", {315, 350, 25, 100, 25, 100}},
};

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

bool ParsePair(const std::string& s, double* a, double* b) {
  const size_t dash = s.find('-', 1);
  if (dash == std::string::npos) return false;
  try {
    size_t p1 = 0, p2 = 0;
    const std::string sa = s.substr(0, dash), sb = s.substr(dash + 1);
    *a = std::stod(sa, &p1);
    *b = std::stod(sb, &p2);
    return p1 == sa.size() && p2 == sb.size() && std::isfinite(*a) && std::isfinite(*b);
  } catch (const std::logic_error&) {
    return false;
  }
}

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(q * (v.size() - 1) + 0.5));
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[k];
}

double HueDiff(double a, double b) {
  double d = std::fmod(std::abs(a - b), 360.0);
  return d > 180 ? 360 - d : d;
}
}  // namespace

void BgrToHsv(const cv::Vec3b& bgr, double* h, double* s, double* v) {
  const double b = bgr[0], g = bgr[1], r = bgr[2];
  const double mx = std::max({b, g, r}), mn = std::min({b, g, r});
  const double c = mx - mn;
  *v = mx / 2.55;
  *s = mx > 0 ? 100.0 * c / mx : 0;
  double hue = 0;
  if (c > 0) {
    if (mx == r) hue = 60.0 * std::fmod((g - b) / c + 6.0, 6.0);
    else if (mx == g) hue = 60.0 * ((b - r) / c + 2.0);
    else hue = 60.0 * ((r - g) / c + 4.0);
  }
  *h = hue >= 360 ? hue - 360 : hue;
}

bool HsvRange::Check(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (!(h_lo_deg >= 0 && h_lo_deg <= 360 && h_hi_deg >= 0 && h_hi_deg <= 360))
    return fail("hue bounds must be in [0, 360] degrees");
  if (h_lo_deg == h_hi_deg) return fail("hue range is empty");
  if (!(s_lo_pct >= 0 && s_hi_pct <= 100 && s_lo_pct < s_hi_pct))
    return fail("saturation bounds must satisfy 0 <= S1 < S2 <= 100 (percent)");
  if (!(v_lo_pct >= 0 && v_hi_pct <= 100 && v_lo_pct < v_hi_pct))
    return fail("value bounds must satisfy 0 <= V1 < V2 <= 100 (percent)");
  return true;
}

bool HsvRange::Contains(double h, double s, double v) const {
  if (s < s_lo_pct || s > s_hi_pct || v < v_lo_pct || v > v_hi_pct) return false;
  if (h_lo_deg <= h_hi_deg) return h >= h_lo_deg && h <= h_hi_deg;
  return h >= h_lo_deg || h <= h_hi_deg;
}

bool HsvRange::ContainsBgr(const cv::Vec3b& bgr) const {
  double h, s, v;
  BgrToHsv(bgr, &h, &s, &v);
  return Contains(h, s, v);
}

double HsvRange::HueCenterDeg() const {
  double width = h_hi_deg - h_lo_deg;
  if (width < 0) width += 360;
  return std::fmod(h_lo_deg + width / 2, 360.0);
}

std::string HsvRange::ToString() const {
  char buf[96];
  std::snprintf(buf, sizeof(buf), "hsv:%g-%g,%g-%g,%g-%g", std::round(h_lo_deg),
                std::round(h_hi_deg), std::round(s_lo_pct), std::round(s_hi_pct),
                std::round(v_lo_pct), std::round(v_hi_pct));
  return buf;
}

std::vector<std::string> MarkerColorNames() {
  std::vector<std::string> names;
  for (const auto& n : kNamed) names.push_back(n.name);
  return names;
}

HsvRange ParseMarkerColor(const std::string& text, const std::string& ctx) {
  const std::string t = Lower(text);
  for (const auto& n : kNamed)
    if (t == n.name) return n.range;
  if (t.rfind("hsv:", 0) == 0) {
    std::vector<std::string> parts;
    std::string rest = t.substr(4), cur;
    for (char c : rest) {
      if (c == ',') {
        parts.push_back(cur);
        cur.clear();
      } else if (c != ' ') {
        cur += c;
      }
    }
    parts.push_back(cur);
    const std::string form = "expected hsv:H1-H2,S1-S2,V1-V2 (hue deg, S and V percent)";
    Require(parts.size() == 3, ctx, "marker colour " + QuoteInput(text) + ": " + form);
    HsvRange r;
    const bool ok = ParsePair(parts[0], &r.h_lo_deg, &r.h_hi_deg) &&
                    ParsePair(parts[1], &r.s_lo_pct, &r.s_hi_pct) &&
                    ParsePair(parts[2], &r.v_lo_pct, &r.v_hi_pct);
    Require(ok, ctx, "marker colour " + QuoteInput(text) + ": " + form);
    std::string why;
    Require(r.Check(&why), ctx, "marker colour " + QuoteInput(text) + ": " + why);
    return r;
  }
  std::string names;
  for (const auto& n : kNamed) names += std::string(names.empty() ? "" : ", ") + n.name;
  throw InputError(ctx + ": unknown marker colour '" + text + "' (use one of " + names +
                   ", or hsv:H1-H2,S1-S2,V1-V2)");
}

ColorProposal ProposeMarkerColor(const cv::Mat& frame, cv::Point2d clicked, int radius) {
  ColorProposal out;
  if (frame.empty() || frame.type() != CV_8UC3) {
    out.message = "the frame must be 8-bit BGR";
    return out;
  }
  const cv::Point c(cvRound(clicked.x), cvRound(clicked.y));
  if (c.x < 0 || c.y < 0 || c.x >= frame.cols || c.y >= frame.rows) {
    out.message = "the clicked pixel is outside the image";
    return out;
  }
  // The click may land on the blurred rim: start from the most saturated pixel nearby.
  const cv::Rect win = cv::Rect(c.x - radius, c.y - radius, 2 * radius + 1, 2 * radius + 1) &
                       cv::Rect(0, 0, frame.cols, frame.rows);
  cv::Point seed = c;
  double best_s = -1, seed_h = 0;
  for (int y = win.y; y < win.br().y; ++y) {
    for (int x = win.x; x < win.br().x; ++x) {
      if (std::hypot(x - c.x, y - c.y) > radius) continue;
      double h, s, v;
      BgrToHsv(frame.at<cv::Vec3b>(y, x), &h, &s, &v);
      const double score = s * std::min(1.0, v / 20.0) - 0.5 * std::hypot(x - c.x, y - c.y);
      if (score > best_s) {
        best_s = score;
        seed = {x, y};
        seed_h = h;
      }
    }
  }
  double seed_s, seed_v;
  BgrToHsv(frame.at<cv::Vec3b>(seed), &seed_h, &seed_s, &seed_v);
  if (seed_s < 25 || seed_v < 8) {
    out.message = "no saturated colour near the clicked pixel (skin, grey or dark)";
    return out;
  }
  // Flood fill of similar hue and enough saturation, bounded to the search window.
  std::vector<double> hs, ss, vs;
  cv::Mat seen = cv::Mat::zeros(win.size(), CV_8U);
  std::queue<cv::Point> q;
  q.push(seed);
  seen.at<uchar>(seed - win.tl()) = 1;
  while (!q.empty()) {
    const cv::Point p = q.front();
    q.pop();
    double h, s, v;
    BgrToHsv(frame.at<cv::Vec3b>(p), &h, &s, &v);
    if (HueDiff(h, seed_h) > 30 || s < 0.5 * seed_s || v < 0.3 * seed_v) continue;
    hs.push_back(h);
    ss.push_back(s);
    vs.push_back(v);
    static const cv::Point kN[4] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
    for (const cv::Point& d : kN) {
      const cv::Point n = p + d;
      if (!win.contains(n) || seen.at<uchar>(n - win.tl())) continue;
      seen.at<uchar>(n - win.tl()) = 1;
      q.push(n);
    }
  }
  out.pixels = static_cast<int>(hs.size());
  if (out.pixels < 3) {
    out.message = "the clicked blob is too small (under 3 pixels)";
    return out;
  }
  // Median hue relative to the seed (handles the wrap), spread from the 5th-95th percentiles.
  std::vector<double> rel;
  for (double h : hs) {
    double d = h - seed_h;
    if (d > 180) d -= 360;
    if (d < -180) d += 360;
    rel.push_back(d);
  }
  const double med = Percentile(rel, 0.5);
  const double lo = Percentile(rel, 0.05), hi = Percentile(rel, 0.95);
  const double half = std::clamp(std::max(med - lo, hi - med) + 15.0, 20.0, 45.0);
  const double hue = std::fmod(seed_h + med + 360.0, 360.0);
  out.hue_deg = hue;
  out.range.h_lo_deg = std::fmod(hue - half + 360.0, 360.0);
  out.range.h_hi_deg = std::fmod(hue + half, 360.0);
  out.range.s_lo_pct = std::clamp(0.5 * Percentile(ss, 0.1), 15.0, 60.0);
  out.range.s_hi_pct = 100;
  out.range.v_lo_pct = std::clamp(0.35 * Percentile(vs, 0.1), 5.0, 40.0);
  out.range.v_hi_pct = 100;
  out.ok = true;
  out.message = "proposed " + out.range.ToString() + " from " + std::to_string(out.pixels) +
                " pixels";
  return out;
}

}  // namespace mirrorcap
