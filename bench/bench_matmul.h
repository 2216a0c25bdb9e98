#pragma once
// The reference the inference benches (bench_unet, bench_denoise) report their speed
// against: a 2048² float matmul through LibTorch, the best rate this CPU's BLAS reaches
// right now. Timed round by round beside the measured work, a ratio to it cancels most of
// a shared machine's drift. The one LibTorch-using bench helper (bench_util.h stays
// torch-free).

#include <torch/torch.h>

#include <chrono>

#include "bench_util.h"
#include "pairdepth/util/timer.h"

namespace pairdepth::bench {

class MatmulProbe {
 public:
  explicit MatmulProbe(int64_t n = 2048)
      : n_(n), a_(torch::rand({n, n})), b_(torch::rand({n, n})) {}

  // One timed product: its rate in GFLOP/s (2n³ floating-point operations).
  double Gflops() const {
    const auto start = std::chrono::steady_clock::now();
    torch::mm(a_, b_);
    return 2.0 * static_cast<double>(n_) * n_ * n_ / SecondsSince(start) * 1e-9;
  }
  // The rate at the upper median of `reps` products after one warm-up product.
  double MedianGflops(int reps) const {
    const double s = MedianSeconds(reps, [&] { torch::mm(a_, b_); });
    return 2.0 * static_cast<double>(n_) * n_ * n_ / s * 1e-9;
  }

 private:
  int64_t n_;
  torch::Tensor a_, b_;
};

}  // namespace pairdepth::bench
