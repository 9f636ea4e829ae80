#include "prix/train/optim.h"

#include <torch/torch.h>

#include <cmath>
#include <map>

#include "prix/core/error.h"

namespace prix::train {

const std::vector<std::string>& schedule_types() {
  static const std::vector<std::string> t = {"warmup_cos", "multistep", "constant"};
  return t;
}

double schedule_lr(const ScheduleConfig& s, double base, int epoch, int total_epochs) {
  if (epoch < 0) throw Error("schedule: epoch must be >= 0, got " + std::to_string(epoch));
  if (s.type == "constant") return base;
  if (s.type == "multistep") {
    int n = 0;
    for (int m : s.milestones) n += (m <= epoch);
    return base * std::pow(s.gamma, n);
  }
  if (s.type == "warmup_cos") {
    const int W = s.warmup_epochs;
    const int E = s.cosine_epochs > 0 ? s.cosine_epochs : total_epochs;
    if (W < 0 || E <= W)
      throw Error("schedule warmup_cos: need cosine_epochs (" + std::to_string(E) + ") > warmup_epochs (" +
                  std::to_string(W) + ")");
    if (epoch < W) return base * (epoch + 1) / W;
    const double pi = std::acos(-1.0);
    return s.min_lr + 0.5 * (base - s.min_lr) * (1 + std::cos(pi * (epoch - W) / (E - W)));
  }
  std::string list;
  for (auto& t : schedule_types()) list += (list.empty() ? "" : ", ") + t;
  throw Error("unknown schedule type '" + s.type + "' (valid: " + list + ")");
}

TrainOptimizer::TrainOptimizer(torch::nn::Module& model, const OptimConfig& opt, const ScheduleConfig& sched,
                               int total_epochs)
    : opt_(opt), sched_(sched), total_epochs_(total_epochs) {
  if (opt.grad_accum_steps < 1) throw Error("optimizer: grad_accum_steps must be >= 1");
  std::vector<torch::Tensor> rest, enc;
  std::vector<std::vector<torch::Tensor>> extra(opt.lr_mults.size());
  // Index of the first lr_mults prefix (sorted order) that names the parameter, or -1.
  auto extra_group = [&](const std::string& name) {
    int k = 0;
    for (auto& [prefix, mult] : opt.lr_mults) {
      if (!prefix.empty() && name.rfind(prefix, 0) == 0) return k;
      ++k;
    }
    return -1;
  };
  for (auto& kv : model.named_parameters(/*recurse=*/true)) {
    if (!kv.value().requires_grad()) continue;
    params_.emplace_back(kv.key(), kv.value());
    if (const int k = extra_group(kv.key()); k >= 0) {
      extra[k].push_back(kv.value());
      continue;
    }
    const bool is_enc = !opt.encoder_prefix.empty() && kv.key().rfind(opt.encoder_prefix, 0) == 0;
    (is_enc ? enc : rest).push_back(kv.value());
  }
  n_encoder_ = enc.size();
  if (params_.empty()) throw Error("optimizer: the model has no trainable parameters");
  auto make = [&](double mult) {
    auto o = std::make_unique<torch::optim::AdamWOptions>(opt.lr * mult);
    o->betas({opt.beta1, opt.beta2}).eps(opt.eps).weight_decay(opt.weight_decay);
    return o;
  };
  std::vector<torch::optim::OptimizerParamGroup> groups;
  groups.emplace_back(rest, make(1.0));
  group_mult_.push_back(1.0);
  if (!enc.empty()) {
    encoder_group_ = (int)groups.size();
    groups.emplace_back(enc, make(opt.encoder_lr_mult));
    group_mult_.push_back(opt.encoder_lr_mult);
  }
  size_t k = 0;
  for (auto& [prefix, mult] : opt.lr_mults) {
    if (extra[k].empty()) throw Error("optimizer: lr_mults prefix '" + prefix + "' matches no trainable parameter");
    groups.emplace_back(extra[k++], make(mult));
    group_mult_.push_back(mult);
  }
  adamw_ = std::make_unique<torch::optim::AdamW>(std::move(groups), torch::optim::AdamWOptions(opt.lr));
  set_epoch(0);
}

void TrainOptimizer::set_epoch(int epoch) {
  epoch_ = epoch;
  const double lr = schedule_lr(sched_, opt_.lr, epoch, total_epochs_);
  auto& g = adamw_->param_groups();
  for (size_t i = 0; i < g.size(); ++i)
    static_cast<torch::optim::AdamWOptions&>(g[i].options()).lr(lr * group_mult_[i]);
}

double TrainOptimizer::lr() const {
  return static_cast<const torch::optim::AdamWOptions&>(adamw_->param_groups()[0].options()).lr();
}
double TrainOptimizer::encoder_lr() const {
  // Without encoder parameters, report the lr the group would have.
  if (encoder_group_ < 0) return lr() * opt_.encoder_lr_mult;
  const auto& g = adamw_->param_groups();
  return static_cast<const torch::optim::AdamWOptions&>(g[encoder_group_].options()).lr();
}

void TrainOptimizer::zero_grad() {
  for (auto& [n, p] : params_)
    if (p.grad().defined()) {
      p.grad().detach_();
      p.grad().zero_();
    }
}

void TrainOptimizer::discard_partial() {
  zero_grad();
  micro_ = 0;
}

bool TrainOptimizer::step_micro(const std::function<void()>& before_update) {
  if (++micro_ < opt_.grad_accum_steps) return false;
  torch::NoGradGuard ng;
  if (opt_.grad_accum_steps > 1)
    for (auto& [n, p] : params_)
      if (p.grad().defined()) p.grad().div_(static_cast<double>(opt_.grad_accum_steps));
  if (before_update) before_update();
  grad_norm_ = -1.0;
  if (opt_.grad_clip_norm > 0) {
    std::vector<torch::Tensor> ps;
    for (auto& [n, p] : params_) ps.push_back(p);
    grad_norm_ = torch::nn::utils::clip_grad_norm_(ps, opt_.grad_clip_norm);
  }
  adamw_->step();
  zero_grad();
  micro_ = 0;
  ++steps_;
  return true;
}

namespace {
std::string state_key(const torch::Tensor& p) { return c10::guts::to_string(p.unsafeGetTensorImpl()); }
}  // namespace

std::vector<std::pair<std::string, torch::Tensor>> TrainOptimizer::state_tensors() const {
  std::vector<std::pair<std::string, torch::Tensor>> out;
  auto& st = adamw_->state();
  for (auto& [name, p] : params_) {
    auto it = st.find(state_key(p));
    if (it == st.end()) continue;
    auto& s = static_cast<torch::optim::AdamWParamState&>(*it->second);
    out.emplace_back(name + ".exp_avg", s.exp_avg().detach().cpu().clone());
    out.emplace_back(name + ".exp_avg_sq", s.exp_avg_sq().detach().cpu().clone());
    out.emplace_back(name + ".step", torch::tensor({s.step()}, torch::kLong));
    if (s.max_exp_avg_sq().defined()) out.emplace_back(name + ".max_exp_avg_sq", s.max_exp_avg_sq().detach().cpu().clone());
  }
  out.emplace_back("__optim__.counters", torch::tensor({steps_, static_cast<int64_t>(micro_), static_cast<int64_t>(epoch_)}, torch::kLong));
  return out;
}

void TrainOptimizer::load_state_tensors(const std::vector<std::pair<std::string, torch::Tensor>>& state) {
  std::map<std::string, torch::Tensor> m(state.begin(), state.end());
  std::map<std::string, const torch::Tensor*> by_name;
  for (auto& [name, p] : params_) by_name[name] = &p;
  // Every entry must belong to a known parameter.
  for (auto& [k, v] : m) {
    if (k == "__optim__.counters") continue;
    const auto dot = k.rfind('.');
    const std::string pname = dot == std::string::npos ? k : k.substr(0, dot);
    if (!by_name.count(pname)) throw Error("optimizer state: '" + k + "' names no trainable parameter of this model");
  }
  auto& st = adamw_->state();
  st.clear();
  for (auto& [name, p] : params_) {
    auto ea = m.find(name + ".exp_avg");
    if (ea == m.end()) continue;
    auto es = m.find(name + ".exp_avg_sq"), sp = m.find(name + ".step");
    if (es == m.end() || sp == m.end()) throw Error("optimizer state: incomplete entries for '" + name + "'");
    if (ea->second.sizes() != p.sizes() || es->second.sizes() != p.sizes())
      throw Error("optimizer state: '" + name + "' has shape " + c10::str(ea->second.sizes()) + ", parameter is " +
                  c10::str(p.sizes()));
    auto s = std::make_unique<torch::optim::AdamWParamState>();
    s->step(sp->second.item<int64_t>());
    s->exp_avg(ea->second.to(p.options()).clone());
    s->exp_avg_sq(es->second.to(p.options()).clone());
    auto mx = m.find(name + ".max_exp_avg_sq");
    if (mx != m.end()) s->max_exp_avg_sq(mx->second.to(p.options()).clone());
    st[state_key(p)] = std::move(s);
  }
  auto c = m.find("__optim__.counters");
  if (c != m.end()) {
    steps_ = c->second[0].item<int64_t>();
    micro_ = static_cast<int>(c->second[1].item<int64_t>());
    set_epoch(static_cast<int>(c->second[2].item<int64_t>()));
  }
}

}  // namespace prix::train
