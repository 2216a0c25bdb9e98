#pragma once
// The whole training of the paper's two-level model as one resumable run
// (`pairdepth train --stage all --dataset DIR --out MODELS`):
//
//   unets     MODELS/U1 (P1), MODELS/U2 (P2), MODELS/U (P1+P2)        stacking.h
//   predict   out-of-fold predictions into the dataset                 stacking.h
//   temporal  MODELS/L-pretrain: L on windows of pairs within the dataset's gap (15 ms)
//   finetune  MODELS/L: L-pretrain fine-tuned on pairs within 5 ms     temporal_trainer.h
//
// Each stage skips work that is already done with the same inputs and options, so a killed
// run continues where it stopped; a stage whose output was made from other inputs is an
// InputError unless `force`. MODELS/stack.json is rewritten after every stage with what the
// stack holds and its validation figures.

#include <filesystem>
#include <string>

#include "pairdepth/train/stacking.h"
#include "pairdepth/train/temporal_trainer.h"
#include "pairdepth/train/trainer.h"

namespace pairdepth {

inline constexpr const char* kStackLPretrain = "L-pretrain";
inline constexpr const char* kStackJsonFile = "stack.json";

enum class TrainStage { kUNets, kPredict, kTemporal, kFinetune, kAll };
// "unets", "predict", "temporal", "finetune", "all"; InputError naming --stage otherwise.
TrainStage ParseTrainStage(const std::string& name);

struct StackOptions {
  TrainOptions unet;  // every first-level member (folds, force, resume are set per member)
  TemporalTrainOptions temporal;  // L's main run (init, max_pair_gap_s are set by the stage)
  int finetune_steps = 300;
  double finetune_max_gap_s = 0.005;  // the paper's 5 ms
  double finetune_learning_rate = 1e-4;
  double finetune_time_limit_s = 0.0;
  bool force = false;
  void Check() const;
};

struct StackReport {
  FirstLevelReport first_level;
  PredictReport predict;
  bool temporal_trained = false, finetune_trained = false;
  TemporalTrainReport temporal, finetune;
  Json summary;  // stack.json as written
};

// Runs `stage` (kAll: all four in order). A stage needs the outputs of the ones before it
// (InputError naming what is missing and the stage that makes it).
StackReport TrainStack(const std::filesystem::path& dataset, const std::filesystem::path& models,
                       TrainStage stage, const StackOptions& options);

}  // namespace pairdepth
