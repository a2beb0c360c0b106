#pragma once
// Gated linear assignment (internal). Written by hand: none of the installed libraries
// (OpenCV, Eigen, Ceres) exposes a linear assignment solver. The Hungarian method (Kuhn-Munkres
// with potentials, O(n^3)) runs on each connected component of the gating graph, so the usual
// case (markers far apart compared to their motion) costs almost nothing.
// Thread-safety: reentrant.

#include <vector>

namespace mirrorcap::internal {

constexpr double kNoEdge = 1e18;

// cost[r][c] < kNoEdge marks an allowed pair; `unassigned_cost` is what leaving a row (or a
// column) unmatched costs, so a pair is only taken if it is cheaper than two misses. Returns
// the column of each row, or -1.
std::vector<int> SolveGatedAssignment(const std::vector<std::vector<double>>& cost,
                                      double unassigned_cost);

// How much worse the best assignment gets when each chosen pair is forbidden in turn (the
// cost of the runner-up that does without it; kNoEdge if a row had no pair). A small value
// means another assignment, possibly of several rows at once, explains the data nearly as
// well: the pair is ambiguous. `match` is SolveGatedAssignment's answer.
std::vector<double> AssignmentMargins(const std::vector<std::vector<double>>& cost,
                                      double unassigned_cost, const std::vector<int>& match);

}  // namespace mirrorcap::internal
