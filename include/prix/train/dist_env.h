// Where a training process stands in a data-parallel group: torchrun's variables (see
// distributed.h). Its own light header so that TrainRunOptions can carry one without torch.
#pragma once
#include <string>

namespace prix::train {

struct DistEnv {
  int world_size = 1;
  int rank = 0;
  int local_rank = 0;
  std::string master_addr = "127.0.0.1";
  int master_port = 29500;
  // Reads WORLD_SIZE, RANK, LOCAL_RANK, MASTER_ADDR, MASTER_PORT; malformed or inconsistent
  // values throw prix::Error.
  static DistEnv from_env();
};

}  // namespace prix::train
