// Runs a shell command for CLI tests: exit code and combined stdout + stderr.
#pragma once
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <string>

namespace prix::test_support {

struct CommandResult {
  int code;
  std::string out;
};

inline CommandResult run_command(const std::string& cmd) {
  std::array<char, 4096> buf{};
  std::string out;
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return {-1, "popen failed"};
  while (fgets(buf.data(), buf.size(), p)) out += buf.data();
  return {WEXITSTATUS(pclose(p)), out};
}

}  // namespace prix::test_support
