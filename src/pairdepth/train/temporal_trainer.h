#pragma once
// Training the second-level temporal model L (paper section 5 and "Technical details"):
// the ConvLSTM-UNet (nn/temporal_unet.h) on windows of `window` (4) consecutive samples of
// the training folds, each sample's input being its LQ frame and its *out-of-fold*
// first-level prediction (train/stacking.h: U2's on P1, U1's on P2, so L learns from
// predictions as good as the ones it will see on new data). Masked L1 on every step of the
// window, Adam with reduce-on-plateau, validation on held-out frames streamed through the
// model as inference runs it, keeping the best model. Then, as the paper does, fine-tuning
// on the pairs whose time gap is at most 5 ms (finetune stage): the windows stay the same
// frames, but only steps with |dt_s| <= finetune_max_gap_s are scored.
//
// Departure from the paper: with `chain` > 1 a batch row runs through consecutive windows
// carrying L's state (truncated back-propagation through time, TemporalStreams), so L
// learns to use a memory longer than its window; measured in docs/training.md.
//
// Departure from the paper: L validates on the last val_share of every P1/P2 sequence (in
// time), not on U(Ptest); Ptest stays untouched for the evaluation.

#include <cstdint>
#include <filesystem>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "pairdepth/dataset/dataset.h"
#include "pairdepth/dataset/depth_correction.h"
#include "pairdepth/nn/network_options.h"
#include "pairdepth/train/distributed.h"
#include "pairdepth/train/training_options.h"
#include "pairdepth/util/json.h"

namespace pairdepth {

// A window: sample positions (into the list given to MakeTemporalWindows), consecutive in
// time, and which steps the loss scores.
struct TemporalWindow {
  std::vector<size_t> samples;
  std::vector<bool> scored;
};

// Every window of `length` samples of one sequence that follow each other in the list's
// (manifest) order with LQ timestamps at most `max_step_gap_s` apart (a longer gap is a
// dropped stretch: a window never spans it). Step k is scored when |dt_s| <=
// max_pair_gap_s; windows with no scored step are left out. Windows slide by one sample.
std::vector<TemporalWindow> MakeTemporalWindows(const std::vector<const DatasetSample*>& samples,
                                                int length, double max_step_gap_s,
                                                double max_pair_gap_s);

// The median LQ time between consecutive samples of one sequence (0 when there is none).
double MedianSampleInterval(const std::vector<const DatasetSample*>& samples);

// The windows of a training step's `rows` streams (truncated back-propagation through
// time). A row starts at a window of `windows` drawn by `draw(n)` (a uniform index below
// n: the caller's generator), then goes on through the windows that follow it without
// overlap - the next `length` samples - for `chain` windows in all, as long as every step
// stays within one sequence and `max_step_gap_s` (the rule of MakeTemporalWindows); then,
// or at a break, it starts again. A continued window's steps are scored as
// MakeTemporalWindows scores them (|dt_s| <= max_pair_gap_s), and may have none. Chain 1:
// every window is a fresh draw.
class TemporalStreams {
 public:
  TemporalStreams(const std::vector<const DatasetSample*>& samples,
                  const std::vector<TemporalWindow>& windows, int rows, int chain,
                  double max_step_gap_s, double max_pair_gap_s);
  struct Step {
    TemporalWindow window;
    bool restarted = false;  // the row began a new stream: its state starts from zeros
  };
  Step Next(size_t row, const std::function<uint64_t(uint64_t)>& draw);
  size_t window_length() const { return windows_[0].samples.size(); }

 private:
  struct Row {
    size_t next = 0;  // first sample of the row's next window
    int left = 0;     // windows its stream may still run through
  };
  bool Continues(size_t p) const;  // samples p .. p+length-1 follow p-1 unbroken
  std::vector<TemporalWindow> windows_;
  int chain_;
  std::vector<Row> rows_;
  std::vector<bool> continues_, scored_;  // per sample: the next one follows it; scored
};

// L's options; the fields it shares with the UNet's (validation, crops, the step loop,
// device) are TrainingLoopOptions', here with L's defaults.
struct TemporalTrainOptions : TrainingLoopOptions {
  TemporalTrainOptions() {
    val_frames = 16;  // in all, streamed whole (the first of each sequence's held-out end)
    crop = 96;
    batch = 4;  // windows per step
    steps = 1000;
    steps_per_epoch = 50;
    learning_rate = 5e-4;
  }
  TemporalUNetOptions architecture;
  int window = 4;  // frames per training window (the paper: 4)
  // Windows each training stream runs through in a row, carrying L's state from one to the
  // next (truncated back-propagation through time: the gradient stops at a window's start,
  // the state does not), so L learns to use a memory longer than a window at a window's
  // cost. 1: every window from a zero state (the paper). 8 (32 frames of history) gains 2
  // points of U over 1, and 16 no more (docs/training.md).
  int chain = 8;
  double max_step_gap_s = 0.0;  // 0: 2.5 × the median interval between samples
  // Pairs scored: |t_lq − (t_hq + Δ)| <= this (the dataset's own limit, 15 ms, by default;
  // the finetune stage passes 5 ms).
  double max_pair_gap_s = std::numeric_limits<double>::infinity();
  // Start from this temporal model folder's weights instead of the zero-head identity
  // (fine-tuning); its architecture wins over `architecture`.
  std::filesystem::path init;
  // Data-parallel (distributed.h): `batch` is the global number of streams, split evenly
  // over the ranks; each rank runs its own rows' streams (each row draws from its own
  // generator, so the split leaves every row's windows and crops as one process draws
  // them), the loss is normalised by the global pixel count per step, the gradients are
  // summed, validation streams are shared out and their sums reduced; rank 0 alone writes.
  DistributedOptions distributed;
  void Check() const;
  Json ToJson() const;
};

struct TemporalTrainReport {
  int steps = 0;
  double seconds = 0;
  size_t train_windows = 0, val_frames = 0;
  double best_val_rmse_mm = 0;         // L on the validation frames
  double first_level_val_rmse_mm = 0;  // the out-of-fold first level on the same frames
  int best_epoch = 0;
  double collective_s = 0;  // data-parallel: this rank's time waiting in collectives
};

// What L takes from the stack's U: its weights checksum (recorded in L's model.json
// training.stack, checked by the streaming denoiser), its input normalisation, and its LQ
// depth correction (empty: none), which L applies to the LQ depth it sees too.
struct FirstLevelModel {
  std::string weights_fnv1a64;
  InputNormalization normalization;
  DepthCorrection depth_correction;
};

// Trains L on `dataset_dir`'s P1+P2 samples, whose first-level predictions must be there
// (InputError naming manifest.json otherwise: run the predict stage). No window at all is
// an InputError, except when fine-tuning (options.init): then `out` is the init model as
// it is, its training section saying "finetune_skipped", and the report has 0 steps. Writes the
// model folder `out` (via "<out>.partial", renamed at the end) with training_log.csv and loss.png.
TemporalTrainReport TrainTemporal(const std::filesystem::path& dataset_dir,
                                  const std::filesystem::path& out, const FirstLevelModel& u,
                                  const TemporalTrainOptions& options);

}  // namespace pairdepth
