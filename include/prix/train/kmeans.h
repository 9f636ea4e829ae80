// k-means with k-means++ initialisation and several restarts (torch-free), used to make the
// trajectory anchors (`plan_anchor`, spec §5.3) from training trajectories.
//
// Deterministic: the same data, options and seed give the same centroids on any platform (the
// random numbers come from std::mt19937_64 bits, not from implementation-defined distributions).
#pragma once
#include <cstddef>
#include <cstdint>
#include <vector>

namespace prix::train {

struct KMeansOptions {
  int k = 20;
  int restarts = 10;      // independent k-means++ inits; the lowest inertia wins
  int max_iter = 300;     // Lloyd iterations per restart
  double tol = 1e-10;     // stop when no centroid moves more than this (squared distance)
  uint64_t seed = 0;
};

struct KMeansResult {
  std::vector<double> centroids;  // [k, dim] row-major
  std::vector<int> labels;        // [n] cluster of each point
  double inertia = 0.0;           // sum of squared distances to the assigned centroid
  int iterations = 0;             // Lloyd iterations of the winning restart
};

// data: [n, dim] row-major. Requires n >= k >= 1. Empty clusters are re-seeded with the point
// farthest from its centroid. Throws prix::Error on bad sizes or non-finite data.
KMeansResult kmeans(const std::vector<double>& data, size_t n, size_t dim, const KMeansOptions& opt);

}  // namespace prix::train
