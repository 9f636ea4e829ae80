// Data-parallel training on this machine without a launcher (`prix train --procs N`, the demo):
// rank 0 runs in the calling process, ranks 1..N-1 are child `prix train` processes started with
// torchrun's variables in their environment (MASTER_ADDR 127.0.0.1, a free port), each on
// opt.threads intra-op threads.
//
// Why: prix-tiny's convolutions are too thin to split across intra-op threads; on a 2-core
// machine two single-thread ranks train 1.5x faster than one process on two threads
// (docs/training.md, "Many processes"). The global batch is procs x the recipe's batch_size.
//
// Failure: a child that exits with an error ends the whole run (rank 0 logs one line naming the
// rank and its log, run/rankK.log, and exits 1, as torchrun does); an error on rank 0 stops the
// children. Checkpoints are written atomically by rank 0 alone, so nothing half-written remains.
#pragma once
#include <string>
#include <vector>

#include "prix/train/trainer.h"

namespace prix::train {

// procs == 1: run_training(opt). procs > 1: opt must not set opt.dist and the environment must
// not already make this process a rank (WORLD_SIZE > 1); both throw prix::Error.
TrainRunResult run_training_local(TrainRunOptions opt, int procs);

// The `prix train` arguments that reproduce opt (for the child ranks); exe is argv[0].
std::vector<std::string> train_command_args(const std::string& exe, const TrainRunOptions& opt);

// A TCP port on 127.0.0.1 that was free a moment ago (bound to port 0, then closed).
int free_local_port();

}  // namespace prix::train
