// The two halves of the `prix` command (apps/prix/tensor_module.h): torch-free verbs never load
// LibTorch, every tensor verb is reachable and listed, and a missing module is one clear error.
#include <gtest/gtest.h>

#include <algorithm>
#include <string>

#include "../common/run_command.h"

namespace {
using prix::test_support::run_command;

const char* kTensorVerbs[] = {"anchors", "bench", "demo", "forward", "plan", "train", "weights"};
const char* kLightVerbs[] = {"convert", "eval", "show", "world"};

// Shared objects the dynamic loader opened for a command line (LD_DEBUG=files).
std::string loaded_files(const std::string& args, const std::string& env = "") {
  return run_command(env + " LD_DEBUG=files " + std::string(PRIX_BINARY) + " " + args + " 2>&1 >/dev/null | grep 'file='").out;
}

TEST(PrixCommand, TorchFreeVerbsNeverLoadLibTorch) {
  for (const char* v : kLightVerbs) {
    const std::string f = loaded_files(std::string(v) + " --help");
    EXPECT_EQ(f.find("libtorch"), std::string::npos) << v;
    EXPECT_EQ(f.find("libprix_tensor"), std::string::npos) << v;
  }
  EXPECT_EQ(loaded_files("--help").find("libtorch"), std::string::npos);
  // ... and eval loads it exactly when it runs a model.
  EXPECT_EQ(loaded_files("eval --agent expert --help").find("libprix_tensor"), std::string::npos);
  EXPECT_NE(loaded_files("eval --agent checkpoint:x.safetensors --help").find("libprix_tensor"), std::string::npos);
}

TEST(PrixCommand, EveryVerbIsListedAndReachable) {
  const auto help = run_command(std::string(PRIX_BINARY) + " --help");
  ASSERT_EQ(help.code, 0) << help.out;
  for (const char* v : kTensorVerbs) {
    EXPECT_NE(help.out.find(std::string("  ") + v + " "), std::string::npos) << v << "\n" << help.out;
    // The module's own registration answers (its help lists the verb's options).
    const auto r = run_command(std::string(PRIX_BINARY) + " " + v + " --help");
    EXPECT_EQ(r.code, 0) << v << ": " << r.out;
    EXPECT_NE(r.out.find("Options:"), std::string::npos) << v << ": " << r.out;
    EXPECT_NE(loaded_files(std::string(v) + " --help").find("libprix_tensor"), std::string::npos) << v;
  }
  for (const char* v : kLightVerbs) EXPECT_NE(help.out.find(std::string("  ") + v + " "), std::string::npos) << v;
}

TEST(PrixCommand, MissingModuleIsOneClearError) {
  const auto r = run_command("PRIX_TENSOR_MODULE=/nonexistent/libprix_tensor.so " + std::string(PRIX_BINARY) + " train --help");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("/nonexistent/libprix_tensor.so: cannot load prix's tensor module"), std::string::npos) << r.out;
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << r.out;
  // The torch-free verbs do not need it.
  EXPECT_EQ(run_command("PRIX_TENSOR_MODULE=/nonexistent/libprix_tensor.so " + std::string(PRIX_BINARY) + " world --help").code, 0);
}

}  // namespace
