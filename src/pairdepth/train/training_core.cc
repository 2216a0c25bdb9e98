#include "pairdepth/train/training_core.h"

#include <algorithm>
#include <cmath>

#include "pairdepth/util/check.h"

namespace pairdepth {

torch::Device TrainingDevice(const std::string& device) {
  if (device == "cuda" && !torch::cuda::is_available()) {
    THROW_INPUT_ERROR << "--device cuda: this LibTorch has no CUDA device available";
  }
  return torch::Device(device == "cuda" ? torch::kCUDA : torch::kCPU);
}

std::vector<SequenceSplit> SplitSequences(
    const DatasetManifest& manifest,
    std::map<std::string, std::vector<const DatasetSample*>>& by_sequence, double val_share) {
  std::vector<SequenceSplit> splits;
  for (const DatasetSequence& seq : manifest.sequences) {
    auto it = by_sequence.find(seq.name);
    if (it == by_sequence.end()) continue;
    std::vector<const DatasetSample*>& list = it->second;
    std::sort(list.begin(), list.end(),
              [](const DatasetSample* a, const DatasetSample* b) { return a->lq_frame < b->lq_frame; });
    size_t held = static_cast<size_t>(std::ceil(val_share * static_cast<double>(list.size())));
    if (val_share == 0.0) held = 0;
    held = std::min(held, list.size() > 1 ? list.size() - 1 : 0);
    SequenceSplit split;
    split.train.assign(list.begin(), list.end() - static_cast<std::ptrdiff_t>(held));
    split.held.assign(list.end() - static_cast<std::ptrdiff_t>(held), list.end());
    splits.push_back(std::move(split));
  }
  return splits;
}

void SetLearningRate(torch::optim::Adam& adam, double learning_rate) {
  for (auto& group : adam.param_groups()) {
    static_cast<torch::optim::AdamOptions&>(group.options()).lr(learning_rate);
  }
}

bool PlateauRule::Update(bool improved, int* bad_epochs, double* rate) const {
  if (improved) {
    *bad_epochs = 0;
    return false;
  }
  if (++*bad_epochs <= patience) return false;
  *rate = std::max(min_rate, *rate * factor);
  *bad_epochs = 0;
  return true;
}

}  // namespace pairdepth
