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
  // The element-wise sum over the ranks of a few figures (in double precision).
  std::vector<double> SumOverRanks(const std::vector<double>& values);
  // Rank 0's parameters and buffers (only its buffers: BatchNorm statistics) copied to
  // every rank.
  void BroadcastModule(torch::nn::Module& module, bool buffers_only = false);
  // Waits until every rank is here.
  void Barrier();
  // The largest of `value` over the ranks (decisions every rank must take alike).
  double Max(double value);
  // Seconds spent waiting for collectives so far: the all-reduce time per step is this /
  // steps (with GradientReducer, only the part backward did not hide).
  double collective_seconds() const;

 private:
  friend class GradientReducer;
  ProcessGroup();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The gradients' all-reduce overlapped with the backward pass, as PyTorch's DDP does it.
// The parameters are grouped in buckets of about `bucket_bytes` in reverse order (the order
// backward produces their gradients). A hook on each parameter copies its gradient into
// its bucket's flat tensor, and a bucket whose gradients are all in goes on the wire at
// once, while backward goes on with the layers before it. Buckets are sent in order only,
// so every rank issues the same collectives in the same order. Finish(), after backward,
// sends what is left (a parameter without a gradient this step takes part as zeros), waits,
// and leaves the sums in the parameters' .grad. The hooks stay on the module while this
// object lives; a backward pass outside Arm() ... Finish() is left alone.
class GradientReducer {
 public:
  GradientReducer(ProcessGroup* group, torch::nn::Module& module,
                  size_t bucket_bytes = size_t{1} << 20);
  ~GradientReducer();
  GradientReducer(const GradientReducer&) = delete;
  GradientReducer& operator=(const GradientReducer&) = delete;

  // Before the step's backward: the hooks start filling the buckets.
  void Arm();
  // After it: every bucket summed over the ranks, into .grad.
  void Finish();
  size_t buckets() const;
  // Buckets already on the wire when backward returned, over all steps so far (how much
  // of the all-reduce the backward pass hid).
  size_t overlapped_buckets() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pairdepth
