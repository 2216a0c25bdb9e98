#pragma once
// What the two trainers (trainer.cc: the UNet; temporal_trainer.cc: L) share: the device
// check, the held-out split of each training sequence, the learning-rate setter and the
// plateau rule. Internal to train/ (LibTorch in the signatures); the public headers stay
// torch-free.

#include <torch/torch.h>

#include <map>
#include <string>
#include <vector>

#include "pairdepth/dataset/dataset.h"

namespace pairdepth {

// "cpu" or "cuda" as a device; InputError when CUDA is asked for and this LibTorch has none.
torch::Device TrainingDevice(const std::string& device);

// One training sequence's samples in time order, split: the first ones train, the last
// ceil(val_share × count) are held out for validation (none with val_share 0; at least one
// sample always trains).
struct SequenceSplit {
  std::vector<const DatasetSample*> train, held;
};
// The split of every sequence of `manifest` that has samples in `by_sequence`, in the
// manifest's order. Sorts each list by LQ frame.
std::vector<SequenceSplit> SplitSequences(
    const DatasetManifest& manifest,
    std::map<std::string, std::vector<const DatasetSample*>>& by_sequence, double val_share);

// Sets Adam's learning rate in every parameter group.
void SetLearningRate(torch::optim::Adam& adam, double learning_rate);

// Reduce-on-plateau after a validation: `improved` resets the count of epochs without
// improvement; past `patience` such epochs the rate is multiplied by `factor` (not below
// `min_rate`) and the count restarts. Returns true when the rate changed.
struct PlateauRule {
  double factor = 0.5;
  int patience = 2;
  double min_rate = 1e-5;
  bool Update(bool improved, int* bad_epochs, double* rate) const;
};

}  // namespace pairdepth
