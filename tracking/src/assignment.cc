#include "assignment.h"

#include <algorithm>
#include <limits>
#include <queue>

namespace mirrorcap::internal {

namespace {

// Square Hungarian method (e-maxx formulation with potentials), a[1..n][1..n].
std::vector<int> Hungarian(const std::vector<std::vector<double>>& a, int n) {
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> u(n + 1), v(n + 1);
  std::vector<int> p(n + 1), way(n + 1);
  for (int i = 1; i <= n; ++i) {
    p[0] = i;
    int j0 = 0;
    std::vector<double> minv(n + 1, inf);
    std::vector<char> used(n + 1, 0);
    do {
      used[j0] = 1;
      const int i0 = p[j0];
      double delta = inf;
      int j1 = 0;
      for (int j = 1; j <= n; ++j) {
        if (used[j]) continue;
        const double cur = a[i0][j] - u[i0] - v[j];
        if (cur < minv[j]) {
          minv[j] = cur;
          way[j] = j0;
        }
        if (minv[j] < delta) {
          delta = minv[j];
          j1 = j;
        }
      }
      for (int j = 0; j <= n; ++j) {
        if (used[j]) {
          u[p[j]] += delta;
          v[j] -= delta;
        } else {
          minv[j] -= delta;
        }
      }
      j0 = j1;
    } while (p[j0] != 0);
    do {
      const int j1 = way[j0];
      p[j0] = p[j1];
      j0 = j1;
    } while (j0);
  }
  std::vector<int> row_to_col(n + 1, 0);
  for (int j = 1; j <= n; ++j) row_to_col[p[j]] = j;
  return row_to_col;
}

}  // namespace

std::vector<int> SolveGatedAssignment(const std::vector<std::vector<double>>& cost,
                                      double unassigned_cost) {
  const int rows = static_cast<int>(cost.size());
  std::vector<int> result(rows, -1);
  if (rows == 0) return result;
  const int cols = static_cast<int>(cost[0].size());
  if (cols == 0) return result;
  // Connected components of the bipartite gating graph (rows 0..R-1, cols R..R+C-1).
  std::vector<int> comp(rows + cols, -1);
  int ncomp = 0;
  for (int start = 0; start < rows; ++start) {
    if (comp[start] >= 0) continue;
    std::queue<int> q;
    q.push(start);
    comp[start] = ncomp;
    while (!q.empty()) {
      const int x = q.front();
      q.pop();
      if (x < rows) {
        for (int c = 0; c < cols; ++c)
          if (cost[x][c] < kNoEdge && comp[rows + c] < 0) {
            comp[rows + c] = ncomp;
            q.push(rows + c);
          }
      } else {
        const int c = x - rows;
        for (int r = 0; r < rows; ++r)
          if (cost[r][c] < kNoEdge && comp[r] < 0) {
            comp[r] = ncomp;
            q.push(r);
          }
      }
    }
    ++ncomp;
  }
  std::vector<std::vector<int>> comp_rows(ncomp), comp_cols(ncomp);
  for (int r = 0; r < rows; ++r) comp_rows[comp[r]].push_back(r);
  for (int c = 0; c < cols; ++c)
    if (comp[rows + c] >= 0) comp_cols[comp[rows + c]].push_back(c);
  for (int k = 0; k < ncomp; ++k) {
    const auto& R = comp_rows[k];
    const auto& C = comp_cols[k];
    if (C.empty()) continue;
    if (R.size() == 1 && C.size() == 1) {
      if (cost[R[0]][C[0]] < 2 * unassigned_cost) result[R[0]] = C[0];
      continue;
    }
    // Square problem of size |R| + |C|: real pairs, row misses, column misses, dummy pairs.
    const int nr = static_cast<int>(R.size()), nc = static_cast<int>(C.size());
    const int n = nr + nc;
    const double big = 1e12;
    std::vector<std::vector<double>> a(n + 1, std::vector<double>(n + 1, 0.0));
    for (int i = 0; i < nr; ++i)
      for (int j = 0; j < nc; ++j) {
        const double c = cost[R[i]][C[j]];
        a[i + 1][j + 1] = c < kNoEdge ? c : big;
      }
    for (int i = 0; i < nr; ++i)
      for (int j = 0; j < nr; ++j) a[i + 1][nc + j + 1] = (i == j) ? unassigned_cost : big;
    for (int i = 0; i < nc; ++i)
      for (int j = 0; j < nc; ++j) a[nr + i + 1][j + 1] = (i == j) ? unassigned_cost : big;
    // Dummy-dummy block stays 0.
    const std::vector<int> match = Hungarian(a, n);
    for (int i = 0; i < nr; ++i) {
      const int j = match[i + 1] - 1;
      if (j >= 0 && j < nc && cost[R[i]][C[j]] < kNoEdge) result[R[i]] = C[j];
    }
  }
  return result;
}

std::vector<double> AssignmentMargins(const std::vector<std::vector<double>>& cost,
                                      double unassigned_cost, const std::vector<int>& match) {
  // The solver's objective is the matched costs plus unassigned_cost per unmatched row and
  // column, i.e. a constant plus the sum of (cost - 2 unassigned_cost) over matched pairs.
  auto objective = [&](const std::vector<std::vector<double>>& c, const std::vector<int>& m) {
    double sum = 0;
    for (size_t r = 0; r < m.size(); ++r)
      if (m[r] >= 0) sum += c[r][m[r]] - 2 * unassigned_cost;
    return sum;
  };
  const double best = objective(cost, match);
  std::vector<double> out(match.size(), kNoEdge);
  std::vector<std::vector<double>> forbidden = cost;
  for (size_t r = 0; r < match.size(); ++r) {
    if (match[r] < 0) continue;
    const double keep = forbidden[r][match[r]];
    forbidden[r][match[r]] = kNoEdge;
    out[r] = objective(forbidden, SolveGatedAssignment(forbidden, unassigned_cost)) - best;
    forbidden[r][match[r]] = keep;
  }
  return out;
}

}  // namespace mirrorcap::internal
