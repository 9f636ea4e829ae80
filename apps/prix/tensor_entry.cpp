// The module's side of apps/prix/tensor_module.h: hands the executable its verbs (each run
// wrapped so a LibTorch error reaches the user as one line) and the checkpoint agent for eval.
#include <c10/util/Exception.h>

#include "common.h"
#include "prix/infer/checkpoint_agent.h"
#include "prix/core/error.h"
#include "prix/torchutil/runtime.h"
#include "tensor_module.h"

namespace {

std::string one_line(std::string msg) {
  for (auto& ch : msg)
    if (ch == '\n') ch = ' ';
  return msg;
}

// LibTorch appends a C++ backtrace to its messages; the user gets the message alone.
std::function<int()> torch_errors_as_prix_errors(std::function<int()> run) {
  return [run = std::move(run)]() -> int {
    try {
      return run();
    } catch (const c10::Error& e) {
      throw prix::Error(one_line(e.what_without_backtrace()));
    }
  };
}

// The checkpoint agent with LibTorch's errors turned into prix::Error at every call, so the light
// executable (which knows no c10::Error) gets one line.
class TorchErrorsAgent final : public prix::eval::Agent {
 public:
  explicit TorchErrorsAgent(prix::eval::AgentPtr inner) : inner_(std::move(inner)) {}
  std::string name() const override { return inner_->name(); }
  prix::eval::AgentInputs inputs() const override { return inner_->inputs(); }
  prix::eval::Plan plan(const prix::eval::AgentFrame& f) override {
    return guard([&] { return inner_->plan(f); });
  }
  std::vector<prix::eval::Plan> plan_batch(const std::vector<prix::eval::AgentFrame>& f) override {
    return guard([&] { return inner_->plan_batch(f); });
  }
  std::map<std::string, prix::eval::Plan> plan_split(prix::scene::SceneSourcePtr s, const std::string& split) override {
    return guard([&] { return inner_->plan_split(std::move(s), split); });
  }
  bool needs_images() const override { return inner_->needs_images(); }
  bool thread_safe() const override { return inner_->thread_safe(); }
  bool prefers_split() const override { return inner_->prefers_split(); }

  template <class F>
  static auto guard(F&& f) -> decltype(f()) {
    try {
      return f();
    } catch (const c10::Error& e) {
      throw prix::Error(one_line(e.what_without_backtrace()));
    }
  }

 private:
  prix::eval::AgentPtr inner_;
};

prix::eval::AgentPtr guarded_checkpoint_agent(const std::string& weights, const prix::eval::AgentOptions& opt) {
  return TorchErrorsAgent::guard(
      [&] { return std::make_shared<TorchErrorsAgent>(prix::infer::make_checkpoint_agent(weights, opt)); });
}

}  // namespace

extern "C" __attribute__((visibility("default"))) const prix::app::TensorApi* prix_tensor_api() {
  static const prix::app::TensorApi api = [] {
    prix::tune_allocator();  // the training loop's allocation pattern (torchutil/runtime.h)
    // The module's verbs (demo, plan, train) parse `checkpoint:` agents through its own copy of
    // eval/agent.cpp.
    prix::eval::set_checkpoint_agent_factory(guarded_checkpoint_agent);
    prix::app::TensorApi a;
    a.abi = prix::app::kTensorAbi;
    for (auto& v : prix::app::verbs()) {
      auto setup = v.setup;
      a.verbs.push_back({v.name, v.help, [setup](CLI::App& sub) { return torch_errors_as_prix_errors(setup(sub)); }});
    }
    a.make_checkpoint_agent = [](const std::string& weights, const prix::eval::AgentOptions& opt) -> prix::eval::AgentPtr {
      return guarded_checkpoint_agent(weights, opt);
    };
    return a;
  }();
  return &api;
}
