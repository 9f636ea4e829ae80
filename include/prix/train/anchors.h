// Trajectory anchors (`plan_anchor`, [K, T, 2] x/y metres in the ego frame, spec §5.3): k-means
// centroids of training trajectories. The official anchors are not public (spec Q1), so users
// make their own with `prix anchors`.
#pragma once
#include <torch/types.h>

#include <functional>
#include <map>
#include <string>

#include "prix/train/kmeans.h"

namespace prix::train {

// trajectories [N, T, >= 2] (x, y first; heading ignored) -> anchors [K, T, 2] float32.
// k-means on the flattened x, y (N × 2T). Centroids are sorted by their last waypoint (y, then
// x) so the order is stable and readable. *info receives the k-means result if given.
torch::Tensor compute_anchors(const torch::Tensor& trajectories, const KMeansOptions& opt,
                              KMeansResult* info = nullptr);

// Writes tensor "plan_anchor" [K, T, 2] float32 with metadata (atomic).
void save_anchors(const std::string& path, const torch::Tensor& anchors,
                  const std::map<std::string, std::string>& metadata = {});
// Reads "plan_anchor" and checks its shape is [K, T, 2] (K, T > 0).
torch::Tensor load_anchors(const std::string& path);

// Where `prix anchors` gets training trajectories: (data_dir, split) -> [N, T, 3] float. The
// data area registers its dataset reader here; until then calling it throws prix::Error.
using TrajectorySource = std::function<torch::Tensor(const std::string& data_dir, const std::string& split)>;
void set_trajectory_source(TrajectorySource src);
torch::Tensor load_trajectories(const std::string& data_dir, const std::string& split);

}  // namespace prix::train
