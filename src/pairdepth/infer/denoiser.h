#pragma once
// Single-frame inference with a trained model folder (paper section 5, "Testing"): the
// first-level UNet applied to each LQ RGB-D frame on its own, multiplied by the mask.
//
// This header does not include LibTorch (the model lives behind a pointer), so the
// command and the benchmark compile without torch's headers; only denoiser.cc does.
//
// What the network sees is exactly what it saw in training: the LQ colour registered into
// the LQ depth view with the dataset's own code (dataset/lq_view.h), the raw LQ depth, and
// the foreground mask made the way the dataset made it (dataset/mask_settings.h: the
// model.json "training.mask" section the trainer copies from the dataset manifest).

#include <filesystem>
#include <memory>
#include <opencv2/core.hpp>
#include <string>

#include "pairdepth/dataset/mask_settings.h"
#include "pairdepth/filters/filters.h"
#include "pairdepth/io/recording.h"
#include "pairdepth/util/json.h"

namespace pairdepth {

struct DenoiserOptions {
  // "cpu" or "cuda". "cuda" needs a LibTorch built with CUDA and a visible GPU
  // (torch::cuda::is_available()); otherwise the Denoiser refuses with an InputError.
  std::string device = "cpu";
  // Convolution weights in channels-last (NHWC) layout: 20–35% faster on the CPU with
  // identical results to float rounding (docs/model.md "Speed").
  bool channels_last = true;
  // LibTorch's intra-op threads (torch::set_num_threads, process-wide); 0 leaves them as
  // they are. On a loaded machine fewer threads than cores is faster (docs/model.md).
  int threads = 0;
};

class Denoiser {
 public:
  // Loads folder/model.json and weights.pt (nn/model_io.h LoadModel: any problem is one
  // InputError naming the file). Reads the training mask settings from model.json's
  // "training.mask" (none when absent; InputError naming model.json when malformed).
  explicit Denoiser(const std::filesystem::path& model_folder, const DenoiserOptions& options = {});
  ~Denoiser();
  Denoiser(Denoiser&&) noexcept;
  Denoiser& operator=(Denoiser&&) noexcept;

  // Denoises one frame already in the LQ depth view: color_bgr CV_8UC3 and depth_m
  // CV_32FC1 metres (0 = hole) of the same size (any size: the UNet pads to a multiple of
  // 16); mask CV_8UC1 of that size, nonzero = foreground, or empty for all pixels. Returns
  // CV_32FC1 metres, finite, 0 where the prediction is <= 0 (or not finite) and, when
  // `apply_mask`, 0 outside the mask (the paper multiplies by the mask). Const and safe to
  // call from several threads (the model is in eval mode and read only).
  cv::Mat Denoise(const cv::Mat& color_bgr, const cv::Mat& depth_m, const cv::Mat& mask,
                  bool apply_mask) const;

  const std::filesystem::path& model_folder() const;
  // model.json's training.mask, or source none when model.json has no such section.
  const MaskSettings& training_mask() const;
  // "cpu" or "cuda".
  const std::string& device() const;
  // The model's identity for provenance files: folder, model.json's weights_bytes and
  // weights_fnv1a64, the checksum of model.json itself, parameter count, architecture.
  Json ModelSummary() const;
  // Floating-point operations of one forward pass on a height×width frame.
  double ForwardFlops(int height, int width) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The mask a run uses: the model's training mask unless `mask_flag` ("none", "range",
// "folder"; "" = the model's) overrides its source. `mask_dir` is needed exactly when the
// source is folder: missing -> InputError asking for --mask-dir; given with another source
// -> InputError (it would be ignored). For range, the model's min/max/close radius apply
// (DepthRangeMaskOptions' defaults when the model was not trained with a range mask).
MaskSettings ResolveMaskSettings(const MaskSettings& model_mask, const std::string& mask_flag,
                                 const std::filesystem::path& mask_dir);

// The mask of frame i of `in` as `settings` make it (what DenoiseRecording feeds the
// network): all 255 for none, DepthRangeMask of the frame's depth for range, the folder's
// PNG named like the depth file for folder (InputError naming the folder when it lacks one).
cv::Mat MakeFrameMask(const MaskSettings& settings, const std::filesystem::path& mask_dir,
                      const Recording& in, size_t i, const cv::Mat& depth_m);

// Clears `denoised_m` (CV_32FC1, the input's size) where the network's prediction does not
// rest on measured depth: at the input's holes (input_depth_m <= 0 or not finite) and
// within margin_px of them. A network's hole fill is its least accurate output, and its
// prediction next to a hole sees that fill: on the simulated chair-turn take the demo's
// UNet is 7.7 mm off the truth 1 px from a hole, 5.4 mm at 2 px and 3.1 mm from 8 px on,
// while the raw LQ's error does not change with the distance (docs/recon.md). Returns the
// pixels cleared that had depth.
size_t KeepMeasuredDepth(const cv::Mat& input_depth_m, int margin_px, cv::Mat* denoised_m);
// InputError naming --hole-margin unless margin_px is within [0, 50].
void CheckHoleMargin(int margin_px);

struct DenoiseOptions {
  std::filesystem::path model;  // the model folder
  DenoiserOptions denoiser;
  bool full_frame = false;  // keep all pixels (no mask multiply)
  // KeepMeasuredDepth with hole_margin_px: the prediction only where the sensor measured
  // depth and away from its holes (for fusion; docs/recon.md "What is fused").
  bool keep_holes = false;
  int hole_margin_px = 2;
  std::string mask;                // "" (the model's), "none", "range" or "folder"
  std::filesystem::path mask_dir;  // for mask folder: masks named like the depth files
  bool force = false;              // replace an existing output recording
};

struct DenoiseReport {
  size_t frames = 0;
  double seconds = 0;  // wall time of the frame loop
  double frames_per_s = 0;
  double inference_seconds = 0;  // of `seconds`, spent in Denoise (the rest: I/O not hidden)
  MaskSettings mask;             // what was used
  double mean_mask_share = 0;    // mean share of each frame inside the mask
  double mean_valid_share = 0;   // mean share of each frame with output depth > 0
};

// Denoises every frame of `in` into the native recording `out`: the same metadata,
// timestamps and frame indices; colour files copied byte for byte (re-encoded as PNG only
// when the input's colour files are not all PNG or all JPEG); depth in the input's depth
// unit (predictions the unit's 16 bits cannot hold become 0); out/denoise.json records the
// model (ModelSummary), the mask settings, full_frame, keep_holes and hole_margin_px. The output is
// staged and appears complete or not at all; an existing `out` is refused without options.force
// (InputError before any work). Shows a progress bar with frames/s.
DenoiseReport DenoiseRecording(const Recording& in, const std::filesystem::path& out,
                               const DenoiseOptions& options);
// The same with an already loaded denoiser (options.model and options.denoiser unused).
DenoiseReport DenoiseRecording(const Denoiser& denoiser, const Recording& in,
                               const std::filesystem::path& out, const DenoiseOptions& options);

// Filters every depth frame of `in` with a classic baseline (filters/FilterDepth: holes stay
// holes) into the native recording `out`, in the layout DenoiseRecording writes (metadata,
// timestamps, frame indices and colour files as they were; out/filter.json records the
// source and the parameters), frames filtered in parallel. JBF's guide is the colour in
// the depth view, as the dataset stores it and the evaluation's JBF sees it
// (LqColorRegistration). Staged; an existing `out` is refused without `force`.
DenoiseReport FilterRecording(const Recording& in, const std::filesystem::path& out,
                              const FilterParams& params, bool force);

}  // namespace pairdepth
