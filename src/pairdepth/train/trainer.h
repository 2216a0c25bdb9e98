#pragma once
// Training the first-level denoiser (paper sections 5 and 6, "Technical details"): the
// UNet on random crops of a dataset's training folds, masked L1, Adam with
// reduce-on-plateau, validation every epoch with the evaluation's metric (per-frame RMSE
// in mm, and MAE) on held-out frames, keeping the best model.
//
// Output: a model folder (nn/model_io.h) with the best weights and model.json (its
// "training" section records the dataset, folds, sequences, mask settings and options;
// "metrics" the best validation figures), plus training_log.csv and loss.png. The run
// works in "<out>.partial/" (util/files.h ResumableDirectory, kExplicit) and renames it at the
// end; a checkpoint is written atomically every `checkpoint_every` steps, and `resume`
// continues a killed run to the same result an uninterrupted run with the same seed gives
// (same thread count).

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "pairdepth/dataset/folds.h"
#include "pairdepth/nn/network_options.h"
#include "pairdepth/train/distributed.h"
#include "pairdepth/train/training_options.h"
#include "pairdepth/util/json.h"
#include "pairdepth/util/training_log.h"

namespace pairdepth {

// The UNet's options; the fields it shares with L's (validation, crops, the step loop,
// device) are TrainingLoopOptions', with the UNet's defaults.
struct TrainOptions : TrainingLoopOptions {
  UNetOptions architecture;
  std::vector<Fold> folds = {Fold::kP1, Fold::kP2};  // trained on
  // "plateau": reduce-on-plateau (plateau_factor, plateau_patience). "cosine": the rate
  // follows half a cosine from learning_rate at step 0 to min_learning_rate at the last
  // step (steps, not a time, end such a run), with no plateau reductions; a fixed budget
  // of steps ends lower.
  std::string lr_schedule = "plateau";
  // The rate rises linearly from learning_rate / warmup_steps to learning_rate over the
  // first warmup_steps steps, under either schedule (no plateau reduction before its end).
  // The residual UNet starts as the identity (a zero head), and Adam's first full-size
  // steps at 1e-3 can leave it there for the whole run (a demo seed did: 1800 steps at the
  // identity's error).
  int warmup_steps = 0;
  // The LQ sensor's static depth distortion fitted from the training pairs before the
  // first step (dataset/depth_correction.h), a grid of cells of about this many pixels,
  // kept with the weights and applied to the LQ depth before the network; 0 = none.
  int depth_correction_cell_px = 16;
  int checkpoint_every = 100;  // steps
  // Continue "<out>.partial" from its checkpoint; `force` (without resume) discards it.
  bool resume = false;
  // Called after every step; returning true stops the run there, as a kill would (tests).
  std::function<bool(int step)> stop_after_step;
  // Data-parallel training (distributed.h): `batch` is the global batch, split evenly over
  // the ranks. Not part of the run key: a checkpoint resumes at any world size.
  DistributedOptions distributed;
  void Check() const;
  Json ToJson() const;  // the options that shape the result
};

struct TrainReport {
  bool complete = false;
  int steps = 0;
  double seconds = 0, samples_per_s = 0;
  double best_val_rmse_mm = 0, best_val_mae_mm = 0;
  int best_epoch = 0;
  std::vector<EpochLog> log;
  size_t train_samples = 0, val_samples = 0, cached_samples = 0;
  int world_size = 1;       // ranks of a data-parallel run
  double collective_s = 0;  // of `seconds`, this rank's time in all-reduces and broadcasts
  // Not empty when the run did not learn: the best validation RMSE is within 5 % of the
  // first epoch's over at least 3 epochs (the residual UNet stayed at its start, the
  // identity on hole-filled depth). Also logged as a warning and in model.json's
  // metrics.warning.
  std::string warning;
};

// The warning of TrainReport::warning for a log and its best validation RMSE ("" = learned).
std::string NotLearningWarning(const std::vector<EpochLog>& log, double best_val_rmse_mm);

// LibTorch's intra-op threads for the training calls of this process (TrainUNet,
// TrainTemporal, TrainStack); results are bit-identical for the same count (docs/training.md).
void SetTrainingThreads(int threads);

// What a run's "<out>.partial" is recognised by (util/files.h ResumableDirectory): the
// dataset's absolute path and options.ToJson(). The stack decides per member with it.
Json TrainRunKey(const std::filesystem::path& dataset_dir, const TrainOptions& options);

TrainReport TrainUNet(const std::filesystem::path& dataset_dir, const std::filesystem::path& out,
                      const TrainOptions& options);

}  // namespace pairdepth
