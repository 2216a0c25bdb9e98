#pragma once
// What the two trainers (trainer.cc: the UNet; temporal_trainer.cc: L) share: the device
// check, the held-out split of each training sequence, a whole frame as the network's
// input, the learning-rate setter, the epoch's loss and log line, the improvement test, the
// plateau rule and the loss plot. Internal to train/ (LibTorch in the signatures); the public
// headers stay torch-free.

#include <torch/torch.h>

#include <limits>
#include <map>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "pairdepth/dataset/dataset.h"
#include "pairdepth/dataset/torch_dataset.h"
#include "pairdepth/nn/unet.h"
#include "pairdepth/util/timer.h"
#include "pairdepth/util/training_log.h"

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

// A whole sample as a batch of one, on the CPU: colour in 0..1, LQ depth, the loss mask as
// float (no meshgrid: the networks make the full frame's).
UNetInput WholeFrameInput(const SampleTensors& sample);

// A fitted depth correction's grid (CV_32FC1 rows × cols, dataset/depth_correction.h) as
// the networks' buffer shape [1,1,rows,cols] (a copy).
torch::Tensor DepthCorrectionTensor(const cv::Mat& grid);

// A run's training time: this process's since `start`, plus `earlier_s` of the runs it
// continues (a resumed checkpoint's).
struct RunClock {
  double earlier_s = 0;
  SteadyClock::time_point start = SteadyClock::now();
  double ThisRun() const { return SecondsSince(start); }
  double Elapsed() const { return earlier_s + ThisRun(); }
};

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

// The training loss of the epoch so far: its sum and count (the UNet checkpoints both).
struct EpochLoss {
  double sum = 0;
  int count = 0;
  void Add(double loss);
  double Mean() const { return count ? sum / count : 0.0; }
};

// Where a run's steps stand: the step, the rate, the best validation so far and the epoch
// log. The UNet trainer checkpoints all of it (checkpoint/state.json); L's stage restarts
// whole, so its `seconds` and `best_mae` stay unused there.
struct TrainingProgress {
  int step = 0;
  double learning_rate = 0;
  double best_val = std::numeric_limits<double>::infinity();
  double best_mae = 0;
  int best_epoch = 0;
  int bad_epochs = 0;
  EpochLoss loss;      // of the epoch in progress
  double seconds = 0;  // training time of earlier runs (a resumed UNet run)
  std::vector<EpochLog> log;
};

// The log entry of the epoch that ends at `step` (after the `log` so far), its validation
// figures left for the caller.
EpochLog NextEpochLog(const std::vector<EpochLog>& log, int step, const EpochLoss& loss,
                      double learning_rate);

// Whether a validation RMSE is a new best: lower than `best_mm` by more than 0.01 %.
bool IsImprovement(double val_rmse_mm, double best_mm);

// The loss curve (loss.png): the train L1 and the validation RMSE per epoch in mm, and
// with `first_level_mm` a flat line of the first level's validation RMSE (L's plot).
cv::Mat PlotTrainingCurves(const std::vector<EpochLog>& log, const std::string& title,
                           std::optional<double> first_level_mm = std::nullopt);

}  // namespace pairdepth
