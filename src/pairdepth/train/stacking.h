#pragma once
// Out-of-fold stacking of the first-level UNet (paper section 5, Fig. 4): the dataset's
// sequences are split into folds P1, P2 and Ptest (dataset/folds.h); U1 trains on P1 and
// predicts P2, U2 trains on P2 and predicts P1, U trains on P1 + P2 and predicts Ptest.
// No prediction comes from a model that saw its sequence, so the predictions are an
// unbiased input for the second-level temporal model L.
//
// The stack folder (docs/training.md, docs/formats.md):
//   MODELS/U1/  MODELS/U2/  MODELS/U/   UNet model folders (the layout TrainUNet writes)
//   MODELS/L/                           the temporal model (trained on the predictions)
// The predictions go into the dataset: DATASET/<sequence>/first_level/<frame>.png (uint16
// in the sequence's depth unit, 0 = none) and manifest.json (per-sample
// first_level_depth / first_level_model, and a first_level section naming the models).

#include <filesystem>
#include <string>
#include <vector>

#include "pairdepth/train/trainer.h"

namespace pairdepth {

inline constexpr const char* kStackU1 = "U1";
inline constexpr const char* kStackU2 = "U2";
inline constexpr const char* kStackU = "U";
inline constexpr const char* kStackL = "L";

struct FirstLevelReport {
  std::vector<std::string> trained, skipped;  // member names
  double seconds = 0;
};

// Stage "unets": trains MODELS/U1 on P1, MODELS/U2 on P2 and MODELS/U on P1+P2 with TrainUNet
// (`options` gives everything but folds and force/resume, which this function sets per
// member). Resumable member by member: a finished member folder whose model.json training
// section matches this dataset and options is skipped; an unfinished "<member>.partial" is
// resumed; a finished member made with another dataset/options is an InputError unless
// options.force (then retrained). Needs at least one sequence in each of P1 and P2
// (InputError naming manifest.json and listing the folds otherwise). Ptest may be empty
// (then U is still trained). A member stopped by options.stop_after_step ends the call
// there (as a kill would); the next call resumes it.
FirstLevelReport TrainFirstLevel(const std::filesystem::path& dataset,
                                 const std::filesystem::path& models, const TrainOptions& options);

struct PredictOptions {
  std::string device = "cpu";  // "cpu" or "cuda"
  bool force = false;          // replace predictions made by other models
  // Data-parallel (distributed.h): each rank predicts every size-th sample from its rank;
  // rank 0 alone writes the manifest, once every rank's files are written.
  DistributedOptions distributed;
};

struct PredictReport {
  size_t predicted = 0, skipped = 0;  // samples
  double seconds = 0;
};

// Stage "predict": every sample of P1 gets U2's prediction, P2 U1's, Ptest U's (whole
// frames, PredictDepth without the mask multiply, i.e. the UNet's raw output, clamped >= 0;
// depth that is not finite or does not fit 16 bits becomes 0), written beside the samples
// and recorded in the manifest (first_level section + per-sample fields). Files first
// (atomically, each), manifest.json last (atomically), so a kill leaves the old manifest
// valid. Resumable: if the manifest's first_level already names these exact models (weights
// checksums) every sample is skipped; predictions from *other* models are an InputError
// ("... were made by other models; pass --force") unless options.force (then the old
// first_level records are dropped from the manifest before any file is overwritten). Checks
// before writing anything that all three members exist and that each predicting model did
// not train on any sequence it predicts (its model.json training.sequences): InputError
// otherwise.
PredictReport PredictFirstLevel(const std::filesystem::path& dataset,
                                const std::filesystem::path& models, const PredictOptions& options);

}  // namespace pairdepth
