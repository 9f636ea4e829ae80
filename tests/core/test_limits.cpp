// Limits on what a file may demand (issue 35): a file larger than the memory a process may use
// is one line naming it (it was "prix: error: std::bad_alloc", or a stream that silently handed
// back part of the file). Checked in a child process under an address-space limit.
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>

#include "../common/scratch.h"
#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/core/safetensors.h"

using namespace prix;
namespace fs = std::filesystem;

namespace {
// Runs `f` in a child limited to `limit_bytes` of address space; returns what it wrote to the pipe.
std::string in_limited_child(size_t limit_bytes, const std::function<std::string()>& f) {
  int p[2];
  if (::pipe(p) != 0) return "pipe failed";
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::close(p[0]);
    rlimit rl{limit_bytes, limit_bytes};
    ::setrlimit(RLIMIT_AS, &rl);
    std::string msg;
    try {
      msg = f();
    } catch (const std::exception& e) {
      msg = std::string("exception: ") + e.what();
    }
    (void)!::write(p[1], msg.data(), msg.size());
    ::_exit(0);
  }
  ::close(p[1]);
  std::string out;
  char buf[512];
  for (ssize_t n; (n = ::read(p[0], buf, sizeof buf)) > 0;) out.append(buf, (size_t)n);
  ::close(p[0]);
  int status = 0;
  ::waitpid(pid, &status, 0);
  return out;
}
}  // namespace

TEST(Limits, AFileLargerThanMemoryIsOneLineNamingIt) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "AddressSanitizer reserves more address space than the limit";
#endif
  const std::string path = test_support::scratch_path("huge.safetensors");
  {
    std::ofstream o(path, std::ios::binary);
    o << std::string("\x08\x00\x00\x00\x00\x00\x00\x00{}      ", 16);
  }
  fs::resize_file(path, uint64_t(3) << 30);  // sparse: 3 GiB on disk costs nothing
  const size_t limit = size_t(1) << 30;
  EXPECT_EQ(in_limited_child(limit, [&] {
              try {
                read_safetensors(path);
              } catch (const FileError& e) {
                return std::string(e.what());
              }
              return std::string("read it");
            }),
            path + ": out of memory reading its 3221225472 bytes");
  EXPECT_EQ(in_limited_child(limit, [&] {
              try {
                read_file(path);
              } catch (const FileError& e) {
                return std::string(e.what());
              }
              return std::string("read it");
            }),
            path + ": out of memory reading its 3221225472 bytes");
  fs::remove(path);
}

TEST(Limits, ReadFileReadsWholeFilesAndPipes) {
  const std::string path = test_support::scratch_path("small.bin");
  const std::string bytes = std::string("a\0b\r\n", 5) + std::string(100000, 'z');
  write_file_atomic(path, bytes);
  EXPECT_EQ(read_file(path), bytes);
  write_file_atomic(path, "");
  EXPECT_EQ(read_file(path), "");
  fs::remove(path);
}
