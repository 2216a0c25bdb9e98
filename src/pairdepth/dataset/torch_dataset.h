#pragma once
// The dataset as tensors for training (the one dataset/ file with LibTorch, in its own
// library pairdepth_dataset_torch): samples decoded once and kept in memory while they fit
// a byte budget (the rest are decoded on each use), and a seeded sampler of random crops
// with horizontal flips. Everything a run draws comes from one mt19937_64 whose state can
// be saved and restored, so a resumed training run draws exactly what an uninterrupted
// one would.

#include <torch/torch.h>

#include <cstdint>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "pairdepth/dataset/dataset.h"

namespace pairdepth {

// One sample as CPU tensors: colour uint8 [3,H,W] RGB; LQ depth, target depth float
// [1,H,W] metres (0 = none); mask uint8 [1,H,W] 0/1; the first-level (out-of-fold UNet)
// prediction float [1,H,W] metres, undefined when the sample has none.
struct SampleTensors {
  torch::Tensor color, depth_m, target_m, mask;
  torch::Tensor first_level_m;
};
SampleTensors SampleToTensors(const SampleImages& images);

class SampleStore {
 public:
  // `samples` point into `manifest` (which must outlive the store). Samples are cached in
  // order until `cache_bytes` is used up.
  SampleStore(std::filesystem::path dataset_dir, const DatasetManifest* manifest,
              std::vector<const DatasetSample*> samples, size_t cache_bytes);
  size_t size() const { return samples_.size(); }
  SampleTensors Get(size_t i) const;
  const DatasetSample& sample(size_t i) const { return *samples_[i]; }
  size_t cached() const { return cached_count_; }
  size_t cached_bytes() const { return cached_bytes_; }

 private:
  std::filesystem::path dir_;
  const DatasetManifest* manifest_;
  std::vector<const DatasetSample*> samples_;
  std::vector<SampleTensors> cache_;
  size_t cached_count_ = 0, cached_bytes_ = 0;
};

// A batch of crops: colour float [N,3,c,c] RGB in [0,1], depth/target float [N,1,c,c]
// metres, mask float [N,1,c,c] 0/1, and where each crop sits in its frame (for the XY
// meshgrid input; a flipped crop keeps the position of the region it came from).
struct CropBatch {
  torch::Tensor color, depth_m, target_m, mask;
  std::vector<int64_t> y0, x0, frame_height, frame_width;
  std::vector<bool> flipped;
};

struct CropOptions {
  int crop = 128;  // side (clamped to the frame)
  int batch = 8;
  double focus_share = 0.8;  // crops centred on a random pixel the loss sees (else uniform)
  bool flip = true;          // horizontal flips with probability 0.5 (TrainOptions::flip)
  // > 0: each crop's colour is scaled by exp(b) * exp(g_c) per channel c, b drawn in
  // [-color_jitter, color_jitter] and g_c in [-color_jitter / 2, color_jitter / 2], then
  // clamped to [0, 1] (TrainOptions::color_jitter). 0 draws nothing, so the crops of a run
  // without it are those of runs made before the option.
  double color_jitter = 0.0;
};

class CropSampler {
 public:
  CropSampler(const SampleStore* store, const CropOptions& options, uint64_t seed);
  CropBatch Next();
  // Crops [begin, end) of the next batch: the generator advances over the whole batch as
  // Next() does (every crop's draws are made, including those that need the sample's
  // content), but only this slice is cut and stacked. The ranks of a data-parallel run
  // each take their slice of the one global batch a single process would draw.
  CropBatch NextSlice(int begin, int end);
  // The generator's state, for checkpoints.
  std::string State() const;
  void SetState(const std::string& state);

 private:
  uint64_t Uniform(uint64_t n);  // in [0, n)
  double Unit();                 // in [0, 1)
  const SampleStore* store_;
  CropOptions options_;
  std::mt19937_64 rng_;
};

}  // namespace pairdepth
