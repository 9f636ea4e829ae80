// A per-process scratch path under gtest's temp directory. ctest runs every test case as its own
// process, several at once (-j), so two cases of one file that wrote "/tmp/x.json" raced each other
// (CI saw one case parse the other's half-written file); the process id keeps them apart.
#pragma once
#include <gtest/gtest.h>
#include <unistd.h>

#include <string>

namespace prix::test_support {

inline std::string scratch_path(const std::string& name) {
  return ::testing::TempDir() + "/prix_" + std::to_string(::getpid()) + "_" + name;
}

}  // namespace prix::test_support
