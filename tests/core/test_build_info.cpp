// The revision embedded at build time (cmake/git_revision.cmake) is the source tree's HEAD, read
// here independently with git.
#include <gtest/gtest.h>

#include <cstdio>
#include <regex>
#include <string>

#include "prix/core/build_info.h"

namespace {
std::string run(const std::string& cmd) {
  std::string out;
  if (FILE* p = popen(cmd.c_str(), "r")) {
    char buf[256];
    while (fgets(buf, sizeof buf, p)) out += buf;
    pclose(p);
  }
  while (!out.empty() && (out.back() == '\n' || out.back() == '\r')) out.pop_back();
  return out;
}
}  // namespace

TEST(BuildInfo, RevisionIsTheSourceTreesHeadAtBuildTime) {
  const std::string rev = prix::build_git_revision();
  const std::string head = run("git -C \"" PRIX_SOURCE_DIR "\" rev-parse HEAD 2>/dev/null");
  if (head.empty()) {
    EXPECT_EQ(rev, "unknown") << "built outside a git checkout";
    return;
  }
  EXPECT_TRUE(std::regex_match(rev, std::regex("[0-9a-f]{40}(\\+dirty)?"))) << rev;
  EXPECT_EQ(rev.substr(0, 40), head) << "rebuild after committing: the binary embeds the revision it was built from";
}
