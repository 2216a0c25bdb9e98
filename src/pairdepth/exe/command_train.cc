// pairdepth train --dataset DIR --out MODEL: the first-level UNet denoiser.

#include <torch/torch.h>

#include <cstdio>

#include "pairdepth/exe/command.h"
#include "pairdepth/train/trainer.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/parallel.h"
#include "pairdepth/util/strings.h"

namespace pairdepth {
namespace {

class TrainCommand : public Command {
 public:
  std::string Name() const override { return "train"; }
  std::string Description() const override {
    return "Train the UNet denoiser on a dataset's training folds (masked L1, Adam, "
           "reduce-on-plateau, best model by validation RMSE); resumable with --resume";
  }
  void Register(CLI::App* app) override {
    app->add_option("--dataset", dataset_, "Dataset folder (pairdepth build-dataset)")->required();
    app->add_option("--out", out_, "Model folder to write")->required();
    app->add_flag("--resume", options_.resume, "Continue the unfinished run at OUT.partial");
    app->add_flag("--force", options_.force, "Replace an existing model / discard an unfinished run");
    OptionsBinder& b = NewBinder(app);
    b.Add("folds", &folds_, "Folds to train on, comma-separated (P1, P2)");
    b.Add("width", &options_.architecture.width, "UNet channels at full resolution");
    b.Add("levels", &options_.architecture.levels, "UNet downsamplings");
    b.Add("steps", &options_.steps, "Optimiser steps");
    b.Add("steps-per-epoch", &options_.steps_per_epoch, "Steps between validations");
    b.Add("time-limit-min", &time_limit_min_, "Stop at the first epoch end past this (0 = none)");
    b.Add("batch", &options_.batch, "Crops per step");
    b.Add("crop", &options_.crop, "Crop side, pixels");
    b.Add("focus-share", &options_.focus_share, "Share of crops centred on pixels the loss sees");
    b.Add("lr", &options_.learning_rate, "Adam learning rate");
    b.Add("plateau-factor", &options_.plateau_factor, "Learning-rate factor on a plateau");
    b.Add("plateau-patience", &options_.plateau_patience, "Epochs without improvement first");
    b.Add("val-share", &options_.val_share, "Share of each training sequence held out (its end)");
    b.Add("val-frames", &options_.val_frames, "Validation frames per epoch (whole frames)");
    b.Add("checkpoint-every", &options_.checkpoint_every, "Steps between checkpoints");
    b.Add("cache-gb", &cache_gb_, "Decoded samples kept in memory, GiB");
    b.Add("seed", &seed_, "Seed of initialisation and crops");
    b.Add("device", &options_.device, "cpu or cuda (when LibTorch has CUDA)");
  }
  int Run() override {
    options_.folds.clear();
    for (std::string_view f : Split(folds_, ',')) options_.folds.push_back(ParseFoldName(std::string(Trim(f))));
    options_.time_limit_s = time_limit_min_ * 60.0;
    options_.seed = static_cast<uint64_t>(seed_);
    if (!(cache_gb_ >= 0.0)) THROW_INPUT_ERROR << "--cache-gb: need >= 0";
    options_.cache_bytes = static_cast<size_t>(cache_gb_ * (1ull << 30));
    torch::set_num_threads(GetNumThreads());
    const TrainReport r = TrainUNet(dataset_, out_, options_);
    THROW_CHECK(r.complete);
    std::printf("trained %d steps in %.1f s (%.1f crops/s) on %zu samples (%zu cached), "
                "validated on %zu\n",
                r.steps, r.seconds, r.samples_per_s, r.train_samples, r.cached_samples,
                r.val_samples);
    std::printf("best: epoch %d, validation RMSE %.2f mm, MAE %.2f mm\n", r.best_epoch,
                r.best_val_rmse_mm, r.best_val_mae_mm);
    std::printf("wrote %s (model.json, weights.pt, training_log.csv, loss.png)\n", out_.c_str());
    return 0;
  }

 private:
  std::string dataset_, out_, folds_ = "P1,P2";
  double time_limit_min_ = 0.0, cache_gb_ = 6.0;
  long long seed_ = 0;
  TrainOptions options_;
};

}  // namespace

std::unique_ptr<Command> MakeTrainCommand() { return std::make_unique<TrainCommand>(); }

}  // namespace pairdepth
