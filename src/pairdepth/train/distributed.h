#pragma once
// Data-parallel training on LibTorch's c10d (docs/scaling.md): where a process stands in its
// group, under the torchrun conventions. Torch-free (a public header: the command and the
// pipelines set it); the process group itself is train/process_group.h.
//
// Every rank runs the same `pairdepth train` with the same flags. Each computes its slice of
// the same global batch of crops (--batch is the global batch, split evenly), gradients are
// summed across the ranks with the loss normalised by the global count of pixels, so the
// step is the one a single process would take on the whole batch (to float rounding; with
// BatchNorm each rank normalises by its own slice's statistics, as PyTorch's DDP does
// without SyncBatchNorm). Rank 0 alone writes checkpoints, logs, plots and the model; the
// others read a checkpoint to resume from --out, so --out and the dataset must be on a
// filesystem every rank sees.

#include <string>

#include "pairdepth/util/json.h"

namespace pairdepth {

struct DistributedOptions {
  int world_size = 1;                     // WORLD_SIZE
  int rank = 0;                           // RANK
  int local_rank = 0;                     // LOCAL_RANK (the GPU of a CUDA rank)
  std::string master_addr = "127.0.0.1";  // MASTER_ADDR: rank 0's host (its TCP store)
  int master_port = 29500;                // MASTER_PORT
  // "gloo" (CPU), "nccl" (CUDA), or "auto": nccl for a CUDA run, gloo otherwise.
  std::string backend = "auto";
  // A collective that waits longer than this fails: a rank that died or hangs makes the
  // others exit with an error instead of waiting forever (a dead rank's broken connection
  // is noticed at once).
  double timeout_s = 600;

  bool enabled() const { return world_size > 1; }
  // InputError naming the variable or flag of the first bad field.
  void Check() const;
  // From WORLD_SIZE, RANK, LOCAL_RANK, MASTER_ADDR, MASTER_PORT where set (unset ones keep
  // their defaults); InputError naming a variable that is not a number.
  static DistributedOptions FromEnvironment();
  // For model.json's record (not the run key: a checkpoint resumes at any world size).
  Json ToJson() const;
};

}  // namespace pairdepth
