#include "mirrorcap/calib/target.h"

#include <cmath>
#include <cstdlib>
#include <regex>

#include "mirrorcap/common/errors.h"
#include "mirrorcap/common/input_limits.h"

namespace mirrorcap {

Eigen::Vector3d TargetSpec::CornerPosition(int id) const {
  const int per_row = CornersPerRow();
  return {(id % per_row) * square_mm, (id / per_row) * square_mm, 0.0};
}

std::vector<std::vector<int>> TargetSpec::GridSymmetries() const {
  const int w = CornersPerRow(), h = CornersPerColumn();
  std::vector<std::vector<int>> result;
  std::vector<int> identity(w * h), turned(w * h);
  for (int id = 0; id < w * h; ++id) {
    const int x = id % w, y = id / w;
    identity[id] = id;
    turned[id] = (h - 1 - y) * w + (w - 1 - x);
  }
  result.push_back(identity);
  result.push_back(turned);
  if (w == h) {
    std::vector<int> quarter(w * h), three_quarter(w * h);
    for (int id = 0; id < w * h; ++id) {
      const int x = id % w, y = id / w;
      quarter[id] = x * w + (w - 1 - y);
      three_quarter[id] = (w - 1 - x) * w + y;
    }
    result.push_back(quarter);
    result.push_back(three_quarter);
  }
  return result;
}

std::string TargetSpec::ToString() const {
  auto num = [](double v) {
    std::string s = std::to_string(v);
    s.erase(s.find_last_not_of('0') + 1);
    if (!s.empty() && s.back() == '.') s.pop_back();
    return s;
  };
  if (kind == Kind::kChessboard)
    return "chessboard:" + std::to_string(cols) + "x" + std::to_string(rows) + ":" + num(square_mm);
  return "charuco:" + std::to_string(cols) + "x" + std::to_string(rows) + ":" + num(square_mm) +
         ":" + num(marker_mm) + ":" + dictionary;
}

namespace {
constexpr int kMaxTargetCount = 200;        // squares or inner corners per side
constexpr double kMaxTargetSizeMm = 10000;  // square or marker size
}  // namespace

TargetSpec ParseTargetSpec(const std::string& text) {
  static const std::regex kChess(R"(^chessboard:(\d+)x(\d+):([0-9]*\.?[0-9]+)$)");
  static const std::regex kCharuco(
      R"(^charuco:(\d+)x(\d+):([0-9]*\.?[0-9]+):([0-9]*\.?[0-9]+):([A-Za-z0-9_]+)$)");
  const std::string ctx = "--target " + QuoteInput(text);
  // Short specs only: std::regex recurses per character, and no board needs more.
  Require(text.size() <= 128, ctx, "longer than 128 characters");
  // Counts and sizes as numbers within bounds (std::stoi/stod would throw out_of_range).
  auto count = [&](const std::string& digits) {
    Require(digits.size() <= 4 && std::stoi(digits) <= kMaxTargetCount, ctx,
            "board dimensions above " + std::to_string(kMaxTargetCount) + " are not a board");
    return std::stoi(digits);
  };
  auto size_mm = [&](const std::string& number) {
    const double v = std::strtod(number.c_str(), nullptr);
    Require(std::isfinite(v) && v <= kMaxTargetSizeMm, ctx,
            "a square or marker size above " + std::to_string(static_cast<int>(kMaxTargetSizeMm)) +
                " mm is not a board");
    return v;
  };
  std::smatch m;
  TargetSpec spec;
  if (std::regex_match(text, m, kChess)) {
    spec.kind = TargetSpec::Kind::kChessboard;
    spec.cols = count(m[1]);
    spec.rows = count(m[2]);
    spec.square_mm = size_mm(m[3]);
    Require(spec.cols >= 3 && spec.rows >= 3, ctx, "a chessboard needs at least 3x3 inner corners");
  } else if (std::regex_match(text, m, kCharuco)) {
    spec.kind = TargetSpec::Kind::kCharuco;
    spec.cols = count(m[1]);
    spec.rows = count(m[2]);
    spec.square_mm = size_mm(m[3]);
    spec.marker_mm = size_mm(m[4]);
    spec.dictionary = m[5];
    Require(spec.cols >= 3 && spec.rows >= 3, ctx, "a ChArUco board needs at least 3x3 squares");
    Require(spec.marker_mm > 0 && spec.marker_mm < spec.square_mm, ctx,
            "the marker must be smaller than the square");
  } else {
    throw InputError(ctx + ": expected chessboard:<W>x<H>:<square_mm> or "
                     "charuco:<squares_x>x<squares_y>:<square_mm>:<marker_mm>:<dictionary>");
  }
  Require(spec.square_mm > 0, ctx, "the square size must be positive");
  return spec;
}

}  // namespace mirrorcap
