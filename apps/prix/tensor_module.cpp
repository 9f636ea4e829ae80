#include "tensor_module.h"

#include <dlfcn.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <mutex>

#include "prix/core/error.h"

namespace prix::app {

bool needs_tensors(int argc, char** argv) {
  int verb = 1;
  while (verb < argc && argv[verb][0] == '-') ++verb;  // e.g. `prix --version`
  if (verb >= argc) return false;
  const std::string v = argv[verb];
  for (auto& [name, help] : tensor_verb_table())
    if (v == name) return true;
  if (v != "eval" && v != "drive") return false;
  // eval and drive run the model only for a checkpoint agent (`checkpoint:W`; a .safetensors FILE
  // agent is a trajectories file).
  auto is_model = [](const std::string& a) { return eval::is_checkpoint_spec(a); };
  for (int i = verb + 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--agent" && i + 1 < argc && is_model(argv[i + 1])) return true;
    if (a.rfind("--agent=", 0) == 0 && is_model(a.substr(8))) return true;
  }
  return false;
}

namespace {
std::string module_path() {
  if (const char* p = std::getenv("PRIX_TENSOR_MODULE"); p && *p) return p;
  std::error_code ec;
  auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) throw Error("cannot find the prix executable's folder (/proc/self/exe) to load libprix_tensor.so; set PRIX_TENSOR_MODULE");
  return (exe.parent_path() / "libprix_tensor.so").string();
}
}  // namespace

const TensorApi& tensor_api() {
  static std::once_flag once;
  static const TensorApi* api = nullptr;
  static std::string error;
  std::call_once(once, [] {
    const std::string path = module_path();
    void* h = ::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (!h) {
      const char* e = ::dlerror();
      error = path + ": cannot load prix's tensor module (" + std::string(e ? e : "unknown error") +
              "); it is built next to the prix executable (cmake --build ... --target prix)";
      return;
    }
    auto fn = reinterpret_cast<TensorApiFn>(::dlsym(h, "prix_tensor_api"));
    if (!fn) {
      error = path + ": not a prix tensor module (no prix_tensor_api)";
      return;
    }
    const TensorApi* a = fn();
    if (!a || a->abi != kTensorAbi) {
      error = path + ": tensor module of another prix build (ABI " + std::to_string(a ? a->abi : -1) + ", this executable " +
              std::to_string(kTensorAbi) + "); rebuild prix";
      return;
    }
    // The executable's --help lists the table; a module verb it does not know is a build error.
    for (auto& v : a->verbs) {
      bool known = false;
      for (auto& [name, help] : tensor_verb_table()) known |= name == v.name && help == v.help;
      if (!known) {
        error = path + ": verb '" + v.name + "' (\"" + v.help + "\") is not in tensor_verb_table() (apps/prix/tensor_module.cpp)";
        return;
      }
    }
    if (a->verbs.size() != tensor_verb_table().size()) {
      error = path + ": the module has " + std::to_string(a->verbs.size()) + " verbs, tensor_verb_table() lists " +
              std::to_string(tensor_verb_table().size());
      return;
    }
    api = a;
  });
  if (!api) throw Error(error);
  return *api;
}

}  // namespace prix::app
