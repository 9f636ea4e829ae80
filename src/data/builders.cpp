#include "prix/data/builders.h"

namespace prix::data {

SceneFeatures build_features(const scene::Scene& s, const FeatureSpec& spec) {
  SceneFeatures f;
  auto cam = camera_feature(s, spec);
  f.camera = torch::from_blob(cam.data(), {3, spec.image_height, spec.image_width}, torch::kFloat32).clone();
  auto st = status_feature(s);
  f.status = torch::from_blob(st.data(), {8}, torch::kFloat32).clone();
  return f;
}

SceneTargets build_targets(const scene::Scene& s, const FeatureSpec& spec) {
  SceneTargets t;
  auto tr = trajectory_target(s, spec.num_poses);
  t.trajectory = torch::from_blob(tr.data(), {spec.num_poses, 3}, torch::kFloat32).clone();
  auto ag = agent_targets(s, spec.num_agents, spec.agent_range_m);
  t.agent_states = torch::from_blob(ag.states.data(), {spec.num_agents, 5}, torch::kFloat32).clone();
  t.agent_labels = torch::from_blob(ag.labels.data(), {spec.num_agents}, torch::kUInt8).to(torch::kBool);
  auto bev = bev_semantic_map(s, spec);
  t.bev_semantic_map = torch::from_blob(bev.data(), {spec.bev_rows, spec.bev_cols}, torch::kUInt8).to(torch::kInt64);
  return t;
}

}  // namespace prix::data
