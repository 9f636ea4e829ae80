#include "prix/train/hungarian.h"

#include <cmath>
#include <limits>
#include <string>

#include "prix/core/error.h"

namespace prix::train {
namespace {

// Solves the case n <= m on an n × m matrix `a` (row-major). Returns, for each row, its column.
// Rows are inserted one at a time; each insertion runs a Dijkstra-like search for the shortest
// augmenting path in reduced costs a[i][j] - u[i] - v[j] (kept >= 0 by the potentials), then
// flips the path. Index 0 of p/way is a virtual column holding the row being inserted.
std::vector<int> solve_tall_free(const std::vector<double>& a, size_t n, size_t m) {
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> u(n + 1, 0.0), v(m + 1, 0.0), minv(m + 1);
  std::vector<size_t> p(m + 1, 0), way(m + 1, 0);  // p[j]: row (1-based) on column j, 0 = free
  std::vector<char> used(m + 1);
  for (size_t i = 1; i <= n; ++i) {
    p[0] = i;
    size_t j0 = 0;
    std::fill(minv.begin(), minv.end(), inf);
    std::fill(used.begin(), used.end(), 0);
    do {
      used[j0] = 1;
      const size_t i0 = p[j0];
      double delta = inf;
      size_t j1 = 0;
      const double* row = &a[(i0 - 1) * m];
      for (size_t j = 1; j <= m; ++j) {
        if (used[j]) continue;
        const double cur = row[j - 1] - u[i0] - v[j];
        if (cur < minv[j]) {
          minv[j] = cur;
          way[j] = j0;
        }
        if (minv[j] < delta) {  // strict: lowest column index wins ties (deterministic)
          delta = minv[j];
          j1 = j;
        }
      }
      for (size_t j = 0; j <= m; ++j) {
        if (used[j]) {
          u[p[j]] += delta;
          v[j] -= delta;
        } else {
          minv[j] -= delta;
        }
      }
      j0 = j1;
    } while (p[j0] != 0);
    do {  // augment along the path back to the virtual column
      const size_t j1 = way[j0];
      p[j0] = p[j1];
      j0 = j1;
    } while (j0 != 0);
  }
  std::vector<int> row_to_col(n, -1);
  for (size_t j = 1; j <= m; ++j)
    if (p[j] != 0) row_to_col[p[j] - 1] = static_cast<int>(j - 1);
  return row_to_col;
}

}  // namespace

Assignment linear_sum_assignment(const std::vector<double>& cost, size_t rows, size_t cols) {
  if (cost.size() != rows * cols)
    throw Error("linear_sum_assignment: cost has " + std::to_string(cost.size()) + " entries, expected " +
                std::to_string(rows) + "x" + std::to_string(cols));
  for (size_t k = 0; k < cost.size(); ++k)
    if (!std::isfinite(cost[k]))
      throw Error("linear_sum_assignment: cost entry (" + std::to_string(k / (cols ? cols : 1)) + ", " +
                  std::to_string(k % (cols ? cols : 1)) + ") is not finite");
  Assignment out;
  out.row_to_col.assign(rows, -1);
  out.col_to_row.assign(cols, -1);
  if (rows == 0 || cols == 0) return out;
  if (rows <= cols) {
    out.row_to_col = solve_tall_free(cost, rows, cols);
  } else {  // more rows than columns: solve the transpose
    std::vector<double> t(rows * cols);
    for (size_t r = 0; r < rows; ++r)
      for (size_t c = 0; c < cols; ++c) t[c * rows + r] = cost[r * cols + c];
    const std::vector<int> c2r = solve_tall_free(t, cols, rows);
    for (size_t c = 0; c < cols; ++c) out.row_to_col[c2r[c]] = static_cast<int>(c);
  }
  for (size_t r = 0; r < rows; ++r) {
    const int c = out.row_to_col[r];
    if (c < 0) continue;
    out.col_to_row[c] = static_cast<int>(r);
    out.cost += cost[r * cols + c];
  }
  return out;
}

}  // namespace prix::train
