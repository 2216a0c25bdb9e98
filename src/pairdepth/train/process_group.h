#pragma once
// The c10d process group of a data-parallel run (distributed.h): ProcessGroupGloo on CPU
// over a TCPStore at MASTER_ADDR:MASTER_PORT (rank 0 serves it). Internal to train/
// (LibTorch in the signatures). Every failure of a collective (a rank died, a timeout)
// becomes one InputError naming this rank and what happened.

#include <torch/torch.h>

#include <memory>
#include <vector>

#include "pairdepth/train/distributed.h"

namespace pairdepth {

class ProcessGroup {
 public:
  // Joins the group (waits up to timeout_s for every rank); null when !options.enabled().
  // InputError for the nccl backend (Debian's LibTorch has no NCCL) or when the group cannot
  // form.
  static std::unique_ptr<ProcessGroup> Join(const DistributedOptions& options,
                                            const torch::Device& device);
  ~ProcessGroup();

  int rank() const;
  int size() const;

  // In place: the element-wise sum over the ranks.
  void AllReduceSum(std::vector<torch::Tensor>& tensors);
  // Every parameter's gradient summed over the ranks, in buckets of about `bucket_bytes`
  // (one flat tensor per bucket, all in flight at once). Parameters without a gradient
  // take part as zeros, so every rank reduces the same buckets.
  void AllReduceGradients(torch::nn::Module& module, size_t bucket_bytes = size_t{25} << 20);
  // Rank 0's parameters and buffers (only its buffers: BatchNorm statistics) copied to
  // every rank.
  void BroadcastModule(torch::nn::Module& module, bool buffers_only = false);
  // Waits until every rank is here.
  void Barrier();
  // The largest of `value` over the ranks (decisions every rank must take alike).
  double Max(double value);
  // Seconds spent in collectives so far (the all-reduce time per step is this / steps).
  double collective_seconds() const;

 private:
  ProcessGroup();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pairdepth
