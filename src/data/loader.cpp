#include "prix/data/loader.h"

#include <torch/torch.h>

#include <sstream>
#include <thread>

#include "prix/core/atomic_file.h"
#include "prix/core/safe_name.h"
#include "prix/core/error.h"
#include "prix/core/hash.h"
#include "prix/data/builders.h"
#include "prix/torchutil/tensor_io.h"

namespace prix::data {

namespace {
constexpr int kCacheVersion = 1;
}  // namespace

SceneDataset::SceneDataset(scene::SceneSourcePtr source, std::string split, FeatureSpec spec, bool with_camera, std::string cache_dir)
    : source_(std::move(source)), split_(std::move(split)), cache_dir_(std::move(cache_dir)), spec_(spec), with_camera_(with_camera) {
  if (!source_) throw Error("SceneDataset: no scene source");
  tokens_ = source_->tokens(split_);
  if (tokens_.empty()) throw Error(source_->name() + ": split '" + split_ + "' has no scenes");
  if (!with_camera_) memo_.resize(tokens_.size());
}

void SceneDataset::repeat_by_command(const std::vector<int>& repeats) {
  const std::string problem = command_repeats_problem(repeats);
  if (!problem.empty()) throw Error("command_repeats: " + problem);
  std::vector<std::string> out;
  for (const auto& tok : tokens_) {
    const int cmd = static_cast<int>(source_->load(tok, false).command);
    out.insert(out.end(), static_cast<size_t>(repeats.at(static_cast<size_t>(cmd))), tok);
  }
  if (out.empty()) throw Error(source_->name() + ": split '" + split_ + "': command_repeats leaves no scenes");
  tokens_ = std::move(out);
  // The in-memory samples are per position: a repeated scene is built once per copy (a few
  // hundred bytes each without cameras).
  if (!with_camera_) memo_.assign(tokens_.size(), nullptr);
}

std::string SceneDataset::fingerprint() const {
  std::ostringstream o;
  // The source is part of the key: two datasets may share token names but not features.
  o << "v" << kCacheVersion << " " << source_->name() << " cam" << with_camera_ << " " << spec_.image_width << "x" << spec_.image_height << " bev"
    << spec_.bev_rows << "x" << spec_.bev_cols << "@" << spec_.bev_pixel_m << " r" << spec_.bev_radius_m << " a"
    << spec_.num_agents << "@" << spec_.agent_range_m << " t" << spec_.num_poses;
  char buf[32];
  std::snprintf(buf, sizeof buf, "%016llx", (unsigned long long)fnv1a_64(o.str()));
  return buf;
}

Sample SceneDataset::build(size_t i) const {
  const std::string& tok = tokens_.at(i);
  scene::Scene s = source_->load(tok, with_camera_);
  Sample out;
  out.token = tok;
  if (with_camera_) out.camera = build_features(s, spec_).camera;
  auto st = status_feature(s);
  out.status = torch::from_blob(st.data(), {8}, torch::kFloat32).clone();
  auto t = build_targets(s, spec_);
  out.trajectory = t.trajectory;
  out.agent_states = t.agent_states;
  out.agent_labels = t.agent_labels;
  out.bev_semantic_map = t.bev_semantic_map;
  return out;
}

Sample SceneDataset::get(size_t i) const {
  if (!with_camera_) {
    std::shared_ptr<const Sample> m;
    {
      std::lock_guard<std::mutex> l(memo_mu_);
      m = memo_.at(i);
    }
    if (!m) {
      Sample s = get_uncached(i);
      if (s.bev_semantic_map.defined()) s.bev_semantic_map = s.bev_semantic_map.to(torch::kUInt8);
      m = std::make_shared<const Sample>(std::move(s));
      std::lock_guard<std::mutex> l(memo_mu_);
      memo_[i] = m;
    }
    // Copies: a caller may modify its batch in place.
    auto copy = [](const torch::Tensor& t) { return t.defined() ? t.clone() : t; };
    Sample out;
    out.token = m->token;
    out.status = copy(m->status);
    out.trajectory = copy(m->trajectory);
    out.agent_states = copy(m->agent_states);
    out.agent_labels = copy(m->agent_labels);
    if (m->bev_semantic_map.defined()) out.bev_semantic_map = m->bev_semantic_map.to(torch::kInt64);
    return out;
  }
  return get_uncached(i);
}

Sample SceneDataset::get_uncached(size_t i) const {
  if (cache_dir_.empty()) {
    ++builds_;
    return build(i);
  }
  // The token names a cache file: a split line of ../../x would write outside the cache folder.
  const std::string path = join_under(cache_dir_ + "/" + fingerprint(), tokens_.at(i) + ".safetensors",
                                      source_->name() + " split " + split_, "scene token");
  if (file_exists(path)) {
    try {
      auto t = load_tensors(path);
      Sample s;
      s.token = tokens_[i];
      for (auto& [k, v] : t) {
        if (k == "camera") s.camera = v.to(torch::kFloat32).div_(255.0);
        else if (k == "status") s.status = v;
        else if (k == "trajectory") s.trajectory = v;
        else if (k == "agent_states") s.agent_states = v;
        else if (k == "agent_labels") s.agent_labels = v;
        else if (k == "bev_semantic_map") s.bev_semantic_map = v.to(torch::kInt64);
      }
      if (s.status.defined() && s.trajectory.defined() && (!with_camera_ || s.camera.defined())) {
        ++hits_;
        return s;
      }
    } catch (const Error&) {
      // A corrupt entry is rebuilt below (and overwritten atomically).
    }
  }
  ++builds_;
  Sample s = build(i);
  NamedTensors t = {{"status", s.status},         {"trajectory", s.trajectory},
                    {"agent_states", s.agent_states}, {"agent_labels", s.agent_labels},
                    {"bev_semantic_map", s.bev_semantic_map.to(torch::kUInt8)}};
  // Camera stored as the exact uint8 values the builder saw (x255), 4x smaller than float.
  if (s.camera.defined()) t.emplace_back("camera", s.camera.mul(255.0).round_().to(torch::kUInt8));
  save_tensors(path, t, {{"fingerprint", fingerprint()}, {"token", s.token}});
  return s;
}

Batch SceneDataset::collate(const std::vector<size_t>& idx, int threads) const {
  std::vector<Sample> samples(idx.size());
  std::vector<std::thread> pool;
  std::atomic<size_t> next{0};
  std::exception_ptr err;
  std::mutex err_mu;
  const int n = std::max(1, std::min<int>(threads, (int)idx.size()));
  for (int w = 0; w < n; ++w)
    pool.emplace_back([&] {
      for (size_t k; (k = next++) < idx.size();) {
        try {
          samples[k] = get(idx[k]);
        } catch (...) {
          std::lock_guard<std::mutex> l(err_mu);
          if (!err) err = std::current_exception();
        }
      }
    });
  for (auto& t : pool) t.join();
  if (err) std::rethrow_exception(err);
  Batch b;
  std::vector<torch::Tensor> cam, st, tr, as, al, bev;
  for (auto& s : samples) {
    b.tokens.push_back(s.token);
    if (s.camera.defined()) cam.push_back(s.camera);
    st.push_back(s.status);
    tr.push_back(s.trajectory);
    as.push_back(s.agent_states);
    al.push_back(s.agent_labels);
    bev.push_back(s.bev_semantic_map);
  }
  b.camera = cam.empty() ? torch::zeros({(int64_t)idx.size(), 3, 1, 1}) : torch::stack(cam);
  b.status = torch::stack(st);
  b.targets.trajectory = torch::stack(tr);
  b.targets.agent_states = torch::stack(as);
  b.targets.agent_labels = torch::stack(al);
  b.targets.bev_semantic_map = torch::stack(bev);
  return b;
}

PrefetchLoader::~PrefetchLoader() {
  if (pending_.valid()) pending_.wait();
}

void PrefetchLoader::prefetch(const std::vector<size_t>& idx) {
  if (pending_.valid()) pending_.wait();
  pending_idx_ = idx;
  pending_ = std::async(std::launch::async, [this, idx] { return ds_.collate(idx, workers_); });
}

Batch PrefetchLoader::get(const std::vector<size_t>& idx) {
  if (pending_.valid() && pending_idx_ == idx) return pending_.get();
  if (pending_.valid()) pending_.wait();
  pending_ = std::future<Batch>();
  return ds_.collate(idx, workers_);
}

}  // namespace prix::data
