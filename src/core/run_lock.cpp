#include "prix/core/run_lock.h"

#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"

namespace prix {

namespace {
std::string host_name() {
  char h[256] = {0};
  ::gethostname(h, sizeof h - 1);
  return h;
}
}  // namespace

RunLock::RunLock(const std::string& dir, const std::string& name) : path_(dir + "/" + name) {
  make_dirs(dir);
  const std::string me = std::to_string(::getpid()) + " " + host_name() + "\n";
  for (int attempt = 0; attempt < 3; ++attempt) {
    const int fd = ::open(path_.c_str(), O_WRONLY | O_CREAT | O_EXCL, 0644);
    if (fd >= 0) {
      const ssize_t n = ::write(fd, me.data(), me.size());
      ::close(fd);
      if (n != (ssize_t)me.size()) throw FileError(path_, "cannot write the run lock");
      return;
    }
    if (errno != EEXIST) throw FileError(path_, std::string("cannot create the run lock: ") + std::strerror(errno));
    std::string held;
    try {
      held = read_file(path_);
    } catch (const std::exception&) {
      continue;  // released meanwhile
    }
    const long pid = std::atol(held.c_str());
    const std::string host = held.find(' ') != std::string::npos ? held.substr(held.find(' ') + 1) : "";
    const bool same_host = host.empty() || host == host_name() + "\n" || host == host_name();
    if (pid > 0 && (!same_host || ::kill((pid_t)pid, 0) == 0 || errno == EPERM))
      throw Error(dir + ": the run folder is in use by process " + std::to_string(pid) +
                  (same_host ? "" : " on " + host.substr(0, host.find('\n'))) + " (" + path_ + "); use another --out");
    ::unlink(path_.c_str());  // its process is gone: a stale lock
  }
  throw FileError(path_, "cannot take the run lock");
}

RunLock::~RunLock() { ::unlink(path_.c_str()); }

}  // namespace prix
