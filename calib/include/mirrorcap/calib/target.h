#pragma once
// Calibration targets: chessboards and ChArUco boards, their --target spelling and their
// corner geometry. Board frame: origin at corner id 0, x along a row of corners, y down the
// columns, z = 0 on the board, millimetres. Thread-safety: value types, reentrant.

#include <string>
#include <vector>

#include <Eigen/Core>

namespace mirrorcap {

struct TargetSpec {
  enum class Kind { kChessboard, kCharuco };
  Kind kind = Kind::kChessboard;
  // Chessboard: inner corners per row (cols) and per column (rows).
  // ChArUco: squares along x (cols) and y (rows); its inner corners are (cols-1) x (rows-1).
  int cols = 9, rows = 6;
  double square_mm = 20;  // side of one square, mm
  double marker_mm = 0;   // ChArUco marker side, mm
  std::string dictionary; // ChArUco dictionary name, e.g. DICT_5X5_100

  int CornersPerRow() const { return kind == Kind::kChessboard ? cols : cols - 1; }
  int CornersPerColumn() const { return kind == Kind::kChessboard ? rows : rows - 1; }
  int CornerCount() const { return CornersPerRow() * CornersPerColumn(); }
  // Corner `id` (row-major) on the board, mm, z = 0.
  Eigen::Vector3d CornerPosition(int id) const;
  // Relabelings of corner ids that map the board grid onto itself without mirroring it (the
  // identity, the 180-degree turn, and for square grids the 90-degree turns). A chessboard
  // detector cannot tell these apart; geometry must.
  std::vector<std::vector<int>> GridSymmetries() const;
  std::string ToString() const;
};

// Parses "chessboard:9x6:20" (inner corners WxH, square mm) or
// "charuco:<squares_x>x<squares_y>:<square_mm>:<marker_mm>:<dictionary>"; throws InputError
// naming the option.
TargetSpec ParseTargetSpec(const std::string& text);

}  // namespace mirrorcap
