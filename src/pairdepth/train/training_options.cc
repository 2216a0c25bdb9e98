#include "pairdepth/train/training_options.h"

#include "pairdepth/util/check.h"

namespace pairdepth {

void TrainingLoopOptions::CheckSampling() const {
  if (!(val_share >= 0.0 && val_share < 0.5)) {
    THROW_INPUT_ERROR << "--val-share: need 0 <= share < 0.5";
  }
  if (val_frames < 0) THROW_INPUT_ERROR << "--val-frames: need >= 0";
  if (crop < 16 || crop > 4096) THROW_INPUT_ERROR << "--crop " << crop << ": need 16..4096";
  if (batch < 1 || batch > 1024) THROW_INPUT_ERROR << "--batch " << batch << ": need 1..1024";
  if (!(focus_share >= 0.0 && focus_share <= 1.0)) {
    THROW_INPUT_ERROR << "--focus-share: need 0..1";
  }
  if (!(color_jitter >= 0.0 && color_jitter <= 1.0)) {
    THROW_INPUT_ERROR << "--color-jitter: need 0..1";
  }
}

void TrainingLoopOptions::CheckLoop() const {
  if (steps_per_epoch < 1) THROW_INPUT_ERROR << "--steps-per-epoch: need >= 1";
  if (!(learning_rate > 0.0) || !(min_learning_rate > 0.0)) THROW_INPUT_ERROR << "--lr: need > 0";
  if (!(plateau_factor > 0.0 && plateau_factor < 1.0)) {
    THROW_INPUT_ERROR << "--plateau-factor: need 0 < f < 1";
  }
  if (plateau_patience < 0) THROW_INPUT_ERROR << "--plateau-patience: need >= 0";
  if (!(time_limit_s >= 0.0)) THROW_INPUT_ERROR << "--time-limit: need >= 0";
  if (device != "cpu" && device != "cuda") {
    THROW_INPUT_ERROR << "--device '" << device << "': expected cpu or cuda";
  }
}

void TrainingLoopOptions::AddToJson(Json* json) const {
  Json& j = *json;
  j["val_share"] = val_share;
  j["val_frames"] = val_frames;
  j["crop"] = crop;
  j["batch"] = batch;
  j["focus_share"] = focus_share;
  j["steps"] = steps;
  j["steps_per_epoch"] = steps_per_epoch;
  j["learning_rate"] = learning_rate;
  j["plateau_factor"] = plateau_factor;
  j["plateau_patience"] = plateau_patience;
  j["min_learning_rate"] = min_learning_rate;
  j["seed"] = seed;
  if (!flip) j["flip"] = false;
  if (color_jitter > 0.0) j["color_jitter"] = color_jitter;
}

}  // namespace pairdepth
