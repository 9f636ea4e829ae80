#include "prix/train/local_ranks.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>
#include <thread>

#include "prix/core/error.h"
#include "prix/core/atomic_file.h"

extern char** environ;

namespace prix::train {
namespace {

std::string fmt(double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

// The child ranks: started, watched, stopped. A child that fails while rank 0 still trains ends
// the process (rank 0 would otherwise wait in its next collective until Gloo's timeout).
class Children {
 public:
  ~Children() { stop(); }

  void start(const std::vector<std::string>& args, const std::vector<std::string>& env_overrides, const std::string& log,
             int rank) {
    std::vector<std::string> env;
    for (char** e = environ; *e; ++e) {
      const std::string kv = *e;
      bool overridden = false;
      for (auto& o : env_overrides) overridden |= kv.compare(0, o.find('=') + 1, o, 0, o.find('=') + 1) == 0;
      if (!overridden) env.push_back(kv);
    }
    env.insert(env.end(), env_overrides.begin(), env_overrides.end());
    std::vector<char*> argv, envp;
    for (auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    for (auto& e : env) envp.push_back(const_cast<char*>(e.c_str()));
    envp.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
    posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_adddup2(&fa, 1, 2);
    pid_t pid = 0;
    const int rc = posix_spawn(&pid, args[0].c_str(), &fa, nullptr, argv.data(), envp.data());
    posix_spawn_file_actions_destroy(&fa);
    if (rc != 0) throw Error("train: cannot start rank " + std::to_string(rank) + " (" + args[0] + "): " + std::strerror(rc));
    auto c = std::make_unique<Child>();
    c->pid = pid, c->rank = rank, c->log = log;
    kids_.push_back(std::move(c));
  }

  // After the last start (the watchers read kids_).
  void watch_all() {
    for (auto& c : kids_) c->watcher = std::thread([this, raw = c.get()] { watch(*raw); });
  }

  // Waits for every child after rank 0 finished; throws when one failed.
  void wait_all() {
    for (auto& c : kids_)
      if (c->watcher.joinable()) c->watcher.join();
    for (auto& c : kids_)
      if (c->status != 0)
        throw Error("train: " + failure(*c) + " (its log: " + c->log + ")");
  }

  // Stops the children still running (rank 0 failed) and reaps them.
  void stop() {
    stopping_ = true;
    for (auto& c : kids_)
      if (!c->done) ::kill(c->pid, SIGTERM);
    for (auto& c : kids_) {
      if (c->watcher.joinable()) {
        c->watcher.join();
      } else if (!c->done) {  // started, never watched
        reap(c->pid);
        c->done = true;
      }
    }
  }

 private:
  struct Child {
    pid_t pid = 0;
    int rank = 0;
    std::string log;
    std::thread watcher;
    std::atomic<bool> done{false};
    int status = 0;
  };

  // Waits for the child to end; its wait status.
  static int reap(pid_t pid) {
    int st = 0;
    while (::waitpid(pid, &st, 0) < 0 && errno == EINTR) {
    }
    return st;
  }

  static std::string describe(int status) {
    if (WIFEXITED(status)) return "exited with status " + std::to_string(WEXITSTATUS(status));
    if (WIFSIGNALED(status)) return std::string("was killed by signal ") + strsignal(WTERMSIG(status));
    return "ended abnormally";
  }

  // The child's last words (its error line), for the one line rank 0 prints.
  static std::string last_line(const std::string& log) {
    std::string text;
    try {
      text = read_file(log);
    } catch (const std::exception&) {
      return "";
    }
    std::string line, cur;  // progress bars redraw with \r: split on both
    for (char ch : text + "\n") {
      if (ch == '\n' || ch == '\r') {
        if (cur.find_first_not_of(" \t") != std::string::npos) line = cur;
        cur.clear();
      } else {
        cur += ch;
      }
    }
    return line.size() > 300 ? line.substr(0, 300) + "..." : line;
  }

  static std::string failure(const Child& c) {
    const std::string last = last_line(c.log);
    return "rank " + std::to_string(c.rank) + " " + describe(c.status) + (last.empty() ? "" : " (" + last + ")");
  }

  void watch(Child& c) {
    const int st = reap(c.pid);
    c.status = st;
    c.done = true;
    if (st != 0 && !stopping_) {
      std::fprintf(stderr, "prix: error: train: %s; stopping (its log: %s)\n", failure(c).c_str(), c.log.c_str());
      std::fflush(stderr);
      stopping_ = true;
      for (auto& o : kids_)
        if (o.get() != &c && !o->done) ::kill(o->pid, SIGTERM);
      std::_Exit(1);
    }
  }

  std::vector<std::unique_ptr<Child>> kids_;
  std::atomic<bool> stopping_{false};
};

}  // namespace

int free_local_port() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) throw Error(std::string("train: no socket for a local port: ") + std::strerror(errno));
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  socklen_t len = sizeof a;
  const bool ok = ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 &&
                  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) == 0;
  const int err = errno;
  ::close(fd);
  if (!ok) throw Error(std::string("train: cannot find a free local port: ") + std::strerror(err));
  return ntohs(a.sin_port);
}

std::vector<std::string> train_command_args(const std::string& exe, const TrainRunOptions& opt) {
  std::vector<std::string> a = {exe,      "train",        "--model",        opt.model_config, "--train",
                                opt.train_config, "--data", opt.data,         "--out",          opt.out_dir,
                                "--train-split",  opt.train_split, "--val-split", opt.val_split, "--threads",
                                std::to_string(opt.threads), "--dist-timeout", fmt(opt.dist_timeout_s)};
  if (opt.has_seed) a.insert(a.end(), {"--seed", std::to_string(opt.seed)});
  if (opt.epochs > 0) a.insert(a.end(), {"--epochs", std::to_string(opt.epochs)});
  if (!opt.anchors.empty()) a.insert(a.end(), {"--anchors", opt.anchors});
  if (opt.resume) a.push_back("--resume");
  if (opt.force) a.push_back("--force");
  return a;
}

TrainRunResult run_training_local(TrainRunOptions opt, int procs) {
  if (procs < 1 || procs > 64) throw Error("train: --procs " + std::to_string(procs) + " must be in [1, 64]");
  if (procs == 1) return run_training(opt);
  if (opt.dist) throw Error("train: --procs with an explicit rank (internal: TrainRunOptions::dist is set)");
  if (DistEnv::from_env().world_size > 1)
    throw Error("train: --procs " + std::to_string(procs) +
                " inside a launched group (WORLD_SIZE is set): use one or the other");
  // Intra-op threads per process: the cores shared out unless --threads says.
  if (opt.threads <= 0) opt.threads = std::max(1, static_cast<int>(std::thread::hardware_concurrency()) / procs);
  make_dirs(opt.out_dir);
  const int port = free_local_port();
  std::error_code ec;
  const std::string exe = std::filesystem::read_symlink("/proc/self/exe", ec).string();
  if (ec || exe.empty()) throw Error("train: cannot find this executable (/proc/self/exe) to start the other ranks");
  Children kids;
  for (int r = 1; r < procs; ++r)
    kids.start(train_command_args(exe, opt),
               {"MASTER_ADDR=127.0.0.1", "MASTER_PORT=" + std::to_string(port), "RANK=" + std::to_string(r),
                "LOCAL_RANK=" + std::to_string(r), "WORLD_SIZE=" + std::to_string(procs)},
               opt.out_dir + "/rank" + std::to_string(r) + ".log", r);
  kids.watch_all();
  DistEnv me;
  me.world_size = procs, me.rank = 0, me.local_rank = 0, me.master_addr = "127.0.0.1", me.master_port = port;
  opt.dist = me;
  TrainRunResult res;
  try {
    res = run_training(opt);
  } catch (...) {
    kids.stop();
    throw;
  }
  kids.wait_all();
  return res;
}

}  // namespace prix::train
