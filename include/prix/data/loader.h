// Training/evaluation data from a split of any scene source: per-scene features + targets built by the
// official builders (builders.h), optionally cached on disk, batched with worker threads and
// prefetched while the model trains on the previous batch.
//
// Feature cache: CACHE/<fingerprint>/<token>.safetensors, where the fingerprint hashes the
// FeatureSpec, whether camera features are included and the cache format version, so a change of
// either builds a new cache instead of reusing stale tensors. Entries are written atomically and
// built on first use (incrementally).
#pragma once
#include <torch/types.h>

#include <atomic>
#include <future>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "prix/data/features.h"
#include "prix/data/targets.h"
#include "prix/scene/source.h"

namespace prix::data {

struct Sample {
  std::string token;
  torch::Tensor camera;  // [3,H,W] (undefined without camera features)
  torch::Tensor status;  // [8]
  torch::Tensor trajectory, agent_states, agent_labels, bev_semantic_map;
};

struct Batch {
  std::vector<std::string> tokens;
  torch::Tensor camera;  // [B,3,H,W] (a [B,3,1,1] placeholder without camera features)
  torch::Tensor status;  // [B,8]
  Targets targets;
};

class SceneDataset {
 public:
  // Throws prix::Error if the split has no scenes ("loud when it produces nothing").
  SceneDataset(scene::SceneSourcePtr source, std::string split, FeatureSpec spec, bool with_camera, std::string cache_dir = "");
  size_t size() const { return tokens_.size(); }
  const std::string& token(size_t i) const { return tokens_.at(i); }
  const std::vector<std::string>& tokens() const { return tokens_; }
  Sample get(size_t i) const;  // thread-safe
  Batch collate(const std::vector<size_t>& idx, int threads) const;
  std::string fingerprint() const;
  // Class-balanced sampling by driving command: each scene appears repeats[command] times in
  // tokens() (left, straight, right, unknown: NAVSIM's one-hot order), so an epoch sees the rare
  // turning commands more often. Reads every scene once without images. Throws prix::Error when
  // command_repeats_problem(repeats) names a problem or nothing would be left.
  void repeat_by_command(const std::vector<int>& repeats);
  size_t cache_hits() const { return hits_; }
  size_t cache_builds() const { return builds_; }
  const scene::SceneSource& source() const { return *source_; }

 private:
  Sample build(size_t i) const;
  Sample get_uncached(size_t i) const;  // the feature cache on disk, else build
  scene::SceneSourcePtr source_;
  std::string split_, cache_dir_;
  FeatureSpec spec_;
  bool with_camera_;
  std::vector<std::string> tokens_;
  mutable std::atomic<size_t> hits_{0}, builds_{0};
  // Without cameras a sample is a few hundred bytes plus its BEV map (kept as uint8): held in
  // memory after its first build, so that a status-only model (the ego-status MLP, 40 epochs)
  // does not re-read and re-parse every scene or cache file every epoch.
  mutable std::mutex memo_mu_;
  mutable std::vector<std::shared_ptr<const Sample>> memo_;
};

// Overlaps batch building with training: prefetch(next) starts building in the background;
// get(idx) returns it (or builds it now if a different batch was announced).
class PrefetchLoader {
 public:
  PrefetchLoader(const SceneDataset& ds, int workers) : ds_(ds), workers_(std::max(1, workers)) {}
  ~PrefetchLoader();
  void prefetch(const std::vector<size_t>& idx);
  Batch get(const std::vector<size_t>& idx);

 private:
  const SceneDataset& ds_;
  int workers_;
  std::vector<size_t> pending_idx_;
  std::future<Batch> pending_;
};

}  // namespace prix::data
