// An exclusive lock on a run folder (DIR/.lock holding the owner's pid and host), so two
// `prix train` into one --out cannot interleave metrics.csv and checkpoints. A lock whose process
// is gone (same host) is taken over. Released by the destructor. Torch-free.
#pragma once
#include <string>

namespace prix {

class RunLock {
 public:
  // Throws prix::Error naming the folder and the holder's pid when another live process holds it.
  // `name`: the lock file in DIR; processes that share a folder by design (the shards of one
  // `world generate`) each take their own (".lock.shard-2-of-4").
  explicit RunLock(const std::string& dir, const std::string& name = ".lock");
  ~RunLock();
  RunLock(const RunLock&) = delete;
  RunLock& operator=(const RunLock&) = delete;

 private:
  std::string path_;
};

}  // namespace prix
