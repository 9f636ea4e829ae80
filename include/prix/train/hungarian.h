// Rectangular linear sum assignment (torch-free): a shortest-augmenting-path solver with dual
// potentials (Jonker–Volgenant style), O(n^2 m) for n = min(rows, cols).
//
// Given a rows × cols cost matrix (row-major), finds the assignment of min(rows, cols) distinct
// (row, col) pairs that minimises the summed cost — what scipy's `linear_sum_assignment` returns.
// Costs must be finite (NaN or ±inf throw prix::Error).
#pragma once
#include <cstddef>
#include <vector>

namespace prix::train {

struct Assignment {
  // For every row the assigned column, or -1 if the row is unassigned (only when rows > cols).
  std::vector<int> row_to_col;
  // For every column the assigned row, or -1 (only when cols > rows).
  std::vector<int> col_to_row;
  double cost = 0.0;  // sum of the assigned entries
};

Assignment linear_sum_assignment(const std::vector<double>& cost, size_t rows, size_t cols);

}  // namespace prix::train
