#pragma once
// What the two trainers' options share (TrainOptions, trainer.h: the UNet;
// TemporalTrainOptions, temporal_trainer.h: L): the held-out validation, the crops, the
// step loop with its learning rate, and where it runs. Each field, its check and its JSON
// key are written once here. Torch-free (a public header).

#include <cstddef>
#include <cstdint>
#include <string>

#include "pairdepth/util/json.h"

namespace pairdepth {

// The defaults are the UNet's; TemporalTrainOptions sets L's in its constructor.
struct TrainingLoopOptions {
  // The last `val_share` of each training sequence's samples (in time) are held out for
  // validation (at least one when a sequence has any). The test fold is never touched.
  double val_share = 0.1;
  int val_frames = 8;        // at most this many validation frames (whole frames)
  int crop = 128;            // crop side, pixels
  int batch = 8;             // crops (UNet) or windows (L) per step
  double focus_share = 0.8;  // share of crops centred on pixels the loss sees
  // Horizontal flips of the crops with probability 1/2 (`--no-flip` turns them off). A
  // depth camera's errors are not mirror-symmetric (a structured-light projector's shadow
  // falls on one side of every edge; a fixed-pattern error sits at fixed pixels, which the
  // meshgrid input is there to locate), and a flipped crop puts them on the mirrored side
  // while its meshgrid keeps the crop's true position; the paper does not flip. But on a
  // small dataset flips double the variety: the tests' two 1 s takes do not learn without
  // them. On the demo's takes the effect is within one run's spread, of either sign
  // (docs/training.md); the demo trains without.
  bool flip = true;
  // Colour augmentation (CropOptions::color_jitter; UNet crops only): a random brightness
  // and white balance per crop, so that the network cannot tell the training takes' people
  // apart by the colour of their clothes and has to read the depth. 0 = none.
  double color_jitter = 0.0;
  int steps = 2000;           // total optimiser steps
  int steps_per_epoch = 100;  // validation, log and plateau check after each epoch
  double time_limit_s = 0.0;  // > 0: stop at the first epoch end past this
  double learning_rate = 1e-3;
  double plateau_factor = 0.5;  // reduce-on-plateau: multiply the rate by this...
  int plateau_patience = 2;     // ...after this many epochs without a better validation
  double min_learning_rate = 1e-5;
  uint64_t seed = 0;
  std::string device = "cpu";            // "cpu" or "cuda"
  size_t cache_bytes = size_t{6} << 30;  // samples kept decoded in memory
  bool force = false;                    // replace an existing output

  // InputError naming the flag of the first bad field: val_share, val_frames, crop, batch,
  // focus_share.
  void CheckSampling() const;
  // The same for steps_per_epoch, the rates, the plateau, time_limit_s and device.
  void CheckLoop() const;
  // Adds the fields that shape the result to `json` (the resume key and model.json's
  // record): not time_limit_s, device, cache_bytes or force; flip only when off and
  // color_jitter only when on, so models made before the options keep their keys.
  void AddToJson(Json* json) const;
};

}  // namespace pairdepth
