// pairdepth denoise --model MODEL --in REC --out REC: the trained UNet over every depth
// frame of a recording (single-frame inference, multiplied by the mask as in the paper);
// with --temporal, a stack's U then L over the frames in order, carrying L's state.

#include <filesystem>
#include <memory>

#include "pairdepth/exe/command.h"
#include "pairdepth/exe/output.h"
#include "pairdepth/infer/denoiser.h"
#include "pairdepth/infer/temporal_denoiser.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/parallel.h"

namespace pairdepth {
namespace {

namespace fs = std::filesystem;

class DenoiseCommand : public Command {
 public:
  std::string Name() const override { return "denoise"; }
  std::string Description() const override {
    return "Denoise every depth frame of a recording with a trained model folder (model.json + "
           "weights.pt); writes a native recording with the same timestamps and colour";
  }
  void Register(CLI::App* app) override {
    app->add_option("--model", model_,
                    "Model folder (model.json + weights.pt), or a stack folder (train --stage "
                    "all; its U without --temporal)")
        ->required();
    app->add_flag("--temporal", temporal_,
                  "Stream the frames through the stack's U and then its temporal model L, "
                  "carrying L's state from frame to frame");
    app->add_option("--in", in_,
                    "Input recording (a folder, or an .mkv / .bag file) of the LQ sensor the model "
                    "was trained on")
        ->required();
    app->add_option("--out", out_, "Output native recording folder (refused if it exists)")
        ->required();
    app->add_flag("--force", force_, "Replace the output folder if it exists");
    OptionsBinder& b = NewBinder(app);
    b.Add("full-frame", &options_.full_frame,
          "Keep every pixel's prediction (default: 0 outside the mask, as in the paper)");
    b.Add("keep-holes", &options_.keep_holes,
          "Leave the input's holes empty: 0 wherever the sensor measured no depth and within "
          "--hole-margin of it, where the prediction sees the network's own hole fill (for "
          "fusion; default: the network's hole fill)");
    b.Add("hole-margin", &options_.hole_margin_px,
          "--keep-holes: also clear this many pixels around each hole");
    b.Add("mask", &options_.mask,
          "Foreground mask: none, range or folder (default: the one the model was trained "
          "with, from model.json; none if it does not say)");
    b.Add("mask-dir", &mask_dir_,
          "--mask folder: one mask image per frame, named like the input's depth files");
    b.Add("device", &options_.denoiser.device, "cpu, or cuda when LibTorch has CUDA and a GPU");
    b.Add("reset-gap-ms", &reset_gap_ms_,
          "--temporal: start L afresh after a gap longer than this, ms (0 = the gap L was "
          "trained with)");
    AddRecordingReaderOptions(b, &reader_options_);
  }

  int Run() override {
    reader_options_.Check();
    std::error_code ec;
    if (fs::exists(out_) && fs::equivalent(in_, out_, ec)) {
      THROW_INPUT_ERROR << out_ << ": --out is the input recording; write to another folder";
    }
    CheckOutputPathFree(out_, force_);
    options_.model = model_;
    options_.mask_dir = mask_dir_;
    options_.force = force_;
    options_.denoiser.threads = GetNumThreads();
    const Recording recording = OpenRecording(in_, reader_options_);
    if (temporal_) return RunTemporal(recording);
    if (reset_gap_ms_ != 0.0) THROW_INPUT_ERROR << "--reset-gap-ms: only used with --temporal";
    const Denoiser denoiser(options_.model, options_.denoiser);
    const DenoiseReport report = DenoiseRecording(denoiser, recording, out_, options_);
    Print(
        "denoised %zu frames with %s on %s in %.1f s (%.2f frames/s); mask %s%s, %.0f%% of "
        "pixels in it; %.0f%% of pixels with depth\nwrote %s\n",
        report.frames, model_.c_str(), denoiser.device().c_str(), report.seconds,
        report.frames_per_s, MaskSourceName(report.mask.source).c_str(),
        options_.full_frame ? " (not applied: --full-frame)" : "", 100.0 * report.mean_mask_share,
        100.0 * report.mean_valid_share, out_.c_str());
    return 0;
  }

 private:
  int RunTemporal(const Recording& recording) {
    if (!(reset_gap_ms_ >= 0.0)) THROW_INPUT_ERROR << "--reset-gap-ms: need >= 0";
    TemporalDenoiserOptions o;
    o.denoiser = options_.denoiser;
    o.reset_gap_s = reset_gap_ms_ * 1e-3;
    TemporalDenoiser denoiser(model_, o);
    const DenoiseReport report = DenoiseRecordingTemporal(denoiser, recording, out_, options_);
    Print(
        "denoised %zu frames with %s (U then L, streaming) on %s in %.1f s (%.2f frames/s); "
        "%zu stream(s) (state reset after gaps over %.0f ms); mask %s%s, %.0f%% of pixels in "
        "it; %.0f%% of pixels with depth\nwrote %s\n",
        report.frames, model_.c_str(), denoiser.device().c_str(), report.seconds,
        report.frames_per_s, denoiser.streams(), denoiser.reset_gap_s() * 1e3,
        MaskSourceName(report.mask.source).c_str(),
        options_.full_frame ? " (not applied: --full-frame)" : "", 100.0 * report.mean_mask_share,
        100.0 * report.mean_valid_share, out_.c_str());
    return 0;
  }

  std::string model_, in_, out_, mask_dir_;
  bool force_ = false, temporal_ = false;
  double reset_gap_ms_ = 0.0;
  DenoiseOptions options_;
  RecordingReaderOptions reader_options_;
};

}  // namespace

std::unique_ptr<Command> MakeDenoiseCommand() { return std::make_unique<DenoiseCommand>(); }

}  // namespace pairdepth
