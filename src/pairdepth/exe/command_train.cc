// pairdepth train --dataset DIR --out MODEL: the first-level UNet denoiser; with --stage,
// the paper's two-level stack (U1, U2, U, out-of-fold predictions, the temporal model L).

#include <tuple>

#include "pairdepth/exe/command.h"
#include "pairdepth/exe/output.h"
#include "pairdepth/train/stages.h"
#include "pairdepth/train/trainer.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/logging.h"
#include "pairdepth/util/parallel.h"
#include "pairdepth/util/strings.h"

namespace pairdepth {
namespace {

class TrainCommand : public Command {
 public:
  std::string Name() const override { return "train"; }
  std::string Description() const override {
    return "Train the UNet denoiser on a dataset's training folds (masked L1, Adam, "
           "reduce-on-plateau, best model by validation RMSE); resumable with --resume. "
           "--stage all trains the two-level stack: U1/U2/U out of fold, then the "
           "temporal ConvLSTM model L";
  }
  void Register(CLI::App* app) override {
    app->add_option("--dataset", dataset_, "Dataset folder (pairdepth build-dataset)")->required();
    app->add_option("--out", out_,
                    "Model folder to write (with --stage other than unet: the stack folder)")
        ->required();
    app->add_option("--stage", stage_,
                    "unet (one UNet, the default), or a stage of the stack: unets (U1, U2, U), "
                    "predict (out-of-fold predictions into the dataset), temporal (L on them), "
                    "finetune (L on pairs within 5 ms), all (the four in order; resumable)");
    app->add_flag("--resume", options_.resume, "Continue the unfinished run at OUT.partial");
    app->add_flag("--force", options_.force,
                  "Replace an existing model / discard an unfinished run");
    app->add_flag("--no-batch-norm", no_batch_norm_,
                  "A UNet without BatchNorm (data-parallel ranks then agree with one process to "
                  "float rounding; docs/scaling.md)");
    app->add_flag("--no-flip", no_flip_,
                  "No horizontal flips of the training crops (U and L): for a sensor whose "
                  "errors are not mirror-symmetric (one-sided projector shadows, fixed-pattern "
                  "error) and enough data to go without them");
    OptionsBinder& b = NewBinder(app);
    b.Add("folds", &folds_, "Folds to train on, comma-separated (P1, P2)");
    b.Add("color-jitter", &options_.color_jitter,
          "UNet: random brightness and white balance per crop, log-gain up to this (0 = none; "
          "docs/training.md)");
    b.Add("width", &options_.architecture.width, "UNet channels at full resolution");
    b.Add("levels", &options_.architecture.levels, "UNet downsamplings");
    b.Add("steps", &options_.steps, "Optimiser steps");
    b.Add("steps-per-epoch", &options_.steps_per_epoch, "Steps between validations");
    b.Add("time-limit-min", &time_limit_min_, "Stop at the first epoch end past this (0 = none)");
    b.Add("batch", &options_.batch, "Crops per step");
    b.Add("crop", &options_.crop, "Crop side, pixels");
    b.Add("focus-share", &options_.focus_share, "Share of crops centred on pixels the loss sees");
    b.Add("lr", &options_.learning_rate, "Adam learning rate");
    b.Add(
        "min-lr", &options_.min_learning_rate,
        "Lowest learning rate: the plateau reductions stop there; the cosine schedule ends there");
    b.Add("plateau-factor", &options_.plateau_factor, "Learning-rate factor on a plateau");
    b.Add("plateau-patience", &options_.plateau_patience, "Epochs without improvement first");
    b.Add("lr-schedule", &options_.lr_schedule,
          "UNet learning-rate schedule: plateau (reduce on a plateau) or cosine (half a cosine "
          "from --lr to --min-lr over --steps)");
    b.Add("warmup-steps", &options_.warmup_steps,
          "UNet: raise the learning rate linearly to --lr over this many first steps (0 = none)");
    b.Add("depth-correction-cell", &options_.depth_correction_cell_px,
          "UNet: fit the LQ sensor's static depth distortion from the training pairs on cells "
          "of this many pixels, kept with the model and applied before the network (0 = none)");
    b.Add("val-share", &options_.val_share, "Share of each training sequence held out (its end)");
    b.Add("val-frames", &options_.val_frames, "Validation frames per epoch (whole frames)");
    b.Add("checkpoint-every", &options_.checkpoint_every, "Steps between checkpoints");
    b.Add("cache-gb", &cache_gb_, "Decoded samples kept in memory, GiB");
    b.Add("seed", &seed_, "Seed of initialisation and crops");
    b.Add("device", &options_.device, "cpu or cuda (when LibTorch has CUDA)");
    // Data-parallel training (docs/scaling.md): the torchrun variables, or these flags.
    b.Add(
        "world-size", &dist_.world_size,
        "Ranks of a data-parallel run (default $WORLD_SIZE, else 1); --batch is the global batch");
    b.Add("rank", &dist_.rank, "This process's rank, 0..world-size-1 (default $RANK)");
    b.Add("local-rank", &dist_.local_rank, "Its rank on this machine (default $LOCAL_RANK)");
    b.Add("master-addr", &dist_.master_addr,
          "Rank 0's host (default $MASTER_ADDR, else 127.0.0.1)");
    b.Add("master-port", &dist_.master_port, "Rank 0's port (default $MASTER_PORT, else 29500)");
    b.Add("dist-backend", &dist_.backend, "gloo (CPU), nccl (CUDA) or auto");
    b.Add("dist-timeout-s", &dist_.timeout_s,
          "A rank that waits longer than this for the others fails (a rank died or hangs)");
    // The temporal model L (--stage temporal/finetune/all).
    b.Add("l-width", &stack_.temporal.architecture.width, "L: channels at full resolution");
    b.Add("l-levels", &stack_.temporal.architecture.levels, "L: downsamplings");
    b.Add("l-steps", &stack_.temporal.steps, "L: optimiser steps");
    b.Add("l-steps-per-epoch", &stack_.temporal.steps_per_epoch, "L: steps between validations");
    b.Add("l-time-limit-min", &l_time_limit_min_,
          "L: stop at the first epoch end past this (0 = none)");
    b.Add("l-batch", &stack_.temporal.batch, "L: windows per step");
    b.Add("l-crop", &stack_.temporal.crop, "L: crop side, pixels");
    b.Add("l-lr", &stack_.temporal.learning_rate, "L: Adam learning rate");
    b.Add("l-val-frames", &stack_.temporal.val_frames, "L: validation frames (streamed)");
    b.Add("window", &stack_.temporal.window, "L: frames per training window (the paper: 4)");
    b.Add("l-chain", &stack_.temporal.chain,
          "L: consecutive windows a training stream carries its state through (1 = the paper)");
    b.Add("max-step-gap-ms", &max_step_gap_ms_,
          "L: longest time between frames of a window, ms (0 = 2.5x the median sample interval)");
    b.Add("finetune-steps", &stack_.finetune_steps,
          "L: fine-tuning steps on close pairs (0 = none)");
    b.Add("finetune-max-gap-ms", &finetune_gap_ms_,
          "L: fine-tune on pairs within this time gap, ms");
    b.Add("finetune-lr", &stack_.finetune_learning_rate, "L: fine-tuning learning rate");
    b.Add("finetune-time-limit-min", &finetune_time_limit_min_,
          "L: fine-tuning time limit (0 = none)");
  }
  int Run() override {
    options_.folds.clear();
    for (std::string_view f : Split(folds_, ','))
      options_.folds.push_back(ParseFoldName(std::string(Trim(f))));
    options_.time_limit_s = time_limit_min_ * 60.0;
    options_.flip = !no_flip_;
    if (no_batch_norm_) options_.architecture.batch_norm = false;
    options_.seed = static_cast<uint64_t>(seed_);
    if (!(cache_gb_ >= 0.0)) THROW_INPUT_ERROR << "--cache-gb: need >= 0";
    options_.cache_bytes = static_cast<size_t>(cache_gb_ * (1ull << 30));
    SetTrainingThreads(GetNumThreads());
    if (!env_error_.empty()) THROW_INPUT_ERROR << env_error_;
    options_.distributed = dist_;
    if (options_.distributed.rank != 0) {
      // Rank 0 reports; the others say only what goes wrong.
      SetProgressEnabled(false);
      spdlog::set_level(spdlog::level::warn);
    }
    if (stage_ != "unet") return RunStack();
    const TrainReport r = TrainUNet(dataset_, out_, options_);
    THROW_CHECK(r.complete);
    if (options_.distributed.rank != 0) return 0;
    if (r.world_size > 1) {
      Print("data-parallel over %d ranks: %.3f s per step in collectives on rank 0\n", r.world_size,
            r.collective_s / std::max(1, r.steps));
    }
    Print(
        "trained %d steps in %.1f s (%.1f crops/s) on %zu samples (%zu cached), "
        "validated on %zu\n",
        r.steps, r.seconds, r.samples_per_s, r.train_samples, r.cached_samples, r.val_samples);
    Print("best: epoch %d, validation RMSE %.2f mm, MAE %.2f mm\n", r.best_epoch,
          r.best_val_rmse_mm, r.best_val_mae_mm);
    Print("wrote %s (model.json, weights.pt, training_log.csv, loss.png)\n", out_.c_str());
    return 0;
  }

 private:
  int RunStack() {
    const TrainStage stage = ParseTrainStage(stage_);
    if (options_.resume) {
      THROW_INPUT_ERROR << "--resume: the stack's stages resume by themselves; rerun without it";
    }
    stack_.unet = options_;
    stack_.unet.folds = {Fold::kP1, Fold::kP2};  // set per member
    stack_.force = options_.force;
    stack_.temporal.device = options_.device;
    stack_.temporal.seed = options_.seed;
    stack_.temporal.flip = options_.flip;
    stack_.temporal.cache_bytes = options_.cache_bytes;
    stack_.temporal.time_limit_s = l_time_limit_min_ * 60.0;
    stack_.temporal.max_step_gap_s = max_step_gap_ms_ * 1e-3;
    stack_.finetune_max_gap_s = finetune_gap_ms_ * 1e-3;
    stack_.finetune_time_limit_s = finetune_time_limit_min_ * 60.0;
    const StackReport r = TrainStack(dataset_, out_, stage, stack_);
    if (options_.distributed.rank != 0) return 0;  // rank 0 reports
    if (!r.first_level.trained.empty() || !r.first_level.skipped.empty()) {
      Print("first level: trained %zu of U1/U2/U, %zu already done\n", r.first_level.trained.size(),
            r.first_level.skipped.size());
    }
    if (r.predict.predicted + r.predict.skipped > 0) {
      Print("out-of-fold predictions: %zu written, %zu already there\n", r.predict.predicted,
            r.predict.skipped);
    }
    for (const auto& [trained, report, name] :
         {std::tuple<bool, const TemporalTrainReport*, const char*>{r.temporal_trained, &r.temporal,
                                                                    kStackLPretrain},
          {r.finetune_trained, &r.finetune, kStackL}}) {
      if (!trained || report->steps == 0) continue;
      Print(
          "%s: %d steps in %.1f s on %zu windows; validation RMSE %.2f mm vs the first "
          "level's %.2f mm (%.3fx)\n",
          name, report->steps, report->seconds, report->train_windows, report->best_val_rmse_mm,
          report->first_level_val_rmse_mm,
          report->first_level_val_rmse_mm > 0
              ? report->best_val_rmse_mm / report->first_level_val_rmse_mm
              : 0.0);
    }
    Print("wrote %s (stack.json; U1, U2, U, L-pretrain, L as far as --stage %s goes)\n",
          out_.c_str(), stage_.c_str());
    return 0;
  }

  std::string stage_ = "unet";
  StackOptions stack_;
  double l_time_limit_min_ = 0.0, max_step_gap_ms_ = 0.0, finetune_gap_ms_ = 5.0,
         finetune_time_limit_min_ = 0.0;
  std::string dataset_, out_, folds_ = "P1,P2";
  double time_limit_min_ = 0.0, cache_gb_ = 6.0;
  bool no_flip_ = false, no_batch_norm_ = false;
  long long seed_ = 0;
  TrainOptions options_;
  std::string env_error_;  // a torchrun variable that is not a number, reported by Run()
  DistributedOptions dist_ = [this] {
    try {
      return DistributedOptions::FromEnvironment();
    } catch (const InputError& e) {
      env_error_ = e.what();
      return DistributedOptions{};
    }
  }();
};

}  // namespace

std::unique_ptr<Command> MakeTrainCommand() { return std::make_unique<TrainCommand>(); }

}  // namespace pairdepth
