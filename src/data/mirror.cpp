#include "prix/data/mirror.h"

#include "prix/data/status_layout.h"

#include <torch/torch.h>

#include "prix/core/error.h"

namespace prix::data {

namespace {
// x where flip (broadcast over the trailing dims), mirrored(x) elsewhere.
torch::Tensor where_flip(const torch::Tensor& flip, const torch::Tensor& mirrored, const torch::Tensor& x) {
  auto m = flip.to(x.device(), torch::kBool);
  while (m.dim() < x.dim()) m = m.unsqueeze(-1);
  return torch::where(m, mirrored, x);
}
// Negates the given channels of the last dimension.
torch::Tensor negate_last(const torch::Tensor& x, std::initializer_list<int64_t> channels) {
  auto sign = torch::ones({x.size(-1)}, x.options());
  for (auto c : channels) sign[c] = -1;
  return x * sign;
}
}  // namespace

void mirror_samples(Batch& b, const torch::Tensor& flip) {
  const int64_t B = b.status.size(0);
  if (flip.dim() != 1 || flip.size(0) != B)
    throw Error("mirror_samples: flip mask of " + std::to_string(flip.numel()) + " values for a batch of " + std::to_string(B));
  if (!flip.any().item<bool>()) return;
  if (b.camera.defined() && b.camera.size(-1) > 1) b.camera = where_flip(flip, b.camera.flip({-1}), b.camera);
  // Status: command one-hot (left, straight, right, unknown) left <-> right; v_y, a_y negated.
  namespace sl = status_layout;
  const std::vector<int64_t> order(std::begin(sl::kMirrorOrder), std::end(sl::kMirrorOrder));
  auto st = negate_last(b.status.index_select(1, torch::tensor(order, torch::kLong).to(b.status.device())),
                        {sl::kMirrorNegated[0], sl::kMirrorNegated[1]});
  b.status = where_flip(flip, st, b.status);
  auto& t = b.targets;
  if (t.trajectory.defined()) t.trajectory = where_flip(flip, negate_last(t.trajectory, {1, 2}), t.trajectory);
  if (t.agent_states.defined()) t.agent_states = where_flip(flip, negate_last(t.agent_states, {1, 2}), t.agent_states);
  if (t.bev_semantic_map.defined()) t.bev_semantic_map = where_flip(flip, t.bev_semantic_map.flip({-1}), t.bev_semantic_map);
}

}  // namespace prix::data
