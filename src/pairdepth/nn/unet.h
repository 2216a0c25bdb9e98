#pragma once
// The first-level denoiser of the paper (sections 5 and "Technical details"): a UNet with
// `levels` (4) downsamplings that, besides the usual encoder–decoder skips, feeds the input
// (average-pooled to each level's resolution) into every encoder level.
//
// Input channels, in this order (kUNetInputChannels = 8):
//   0-2  LQ colour, RGB in [0, 1], normalised with InputNormalization's mean/std
//   3    LQ depth, (depth_m - depth_offset_m) / depth_scale_m; with options.fill_holes its
//        holes are first filled from the valid depth around them (FillDepthHoles), else
//        holes (0 m) go through the same formula and sit at -offset/scale
//   4    validity of the LQ depth, 1 where it measured, 0 in holes
//   5    foreground (person) mask, 0 or 1
//   6-7  XY meshgrid in [-1, 1] over the *full frame* (MeshGrid), also for training crops
// Output: depth in metres, [N, 1, H, W]. With options.residual (the default) the network
// predicts a correction added to the input depth (hole-filled with fill_holes), and its last
// layer starts at zero, so an untrained model returns that depth unchanged. Filling matters
// for a residual network: without it a hole's correction must be the whole depth.
//
// Any H×W works: the assembled input is padded (replicate) to a multiple of 2^levels and the
// output is cropped back. Tensors are float32, NCHW, on the model's device.
//
// Callers never build the 8 channels themselves: they pass UNetInput (colour, depth, mask
// and optionally the crop's meshgrid) and the model assembles and normalises them with the
// normalisation it was trained with (saved in model.json, see model_io.h).

#include <torch/torch.h>

#include <array>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "pairdepth/nn/network_options.h"

namespace pairdepth {

// Fills the holes (0) of depth [N,1,H,W] by push–pull: the valid depth is averaged down a
// pyramid of 2x2 blocks (weighted by validity) and each hole takes the value of the finest
// level that has data there, upsampled. Valid pixels are unchanged; a frame with no valid
// pixel stays 0. Gradients flow to the valid pixels only (the fill is an input transform).
torch::Tensor FillDepthHoles(const torch::Tensor& depth_m);

// The same, keeping the foreground and the rest apart: holes inside `mask` [N,1,H,W] (0/1)
// take only the valid depth inside the mask, holes outside it all valid depth. A hole at
// the person's silhouette is then filled with the person's depth, not a blend with the
// wall behind it (a hole of a mask with no valid depth falls back to all valid depth).
torch::Tensor FillDepthHolesWithinMask(const torch::Tensor& depth_m, const torch::Tensor& mask);

// One frame or a batch: colour [N,3,H,W] RGB in [0,1], depth_m [N,1,H,W] metres (0 = hole),
// mask [N,1,H,W] 0/1. `xy` is optional [N,2,H,W] (MeshGrid): leave it undefined when the
// tensors are whole frames; pass the crop's meshgrid when they are crops of larger frames.
struct UNetInput {
  torch::Tensor color;
  torch::Tensor depth_m;
  torch::Tensor mask;
  torch::Tensor xy;
  // Optional [N,2,H,W]: where each pixel came from in its frame, as MeshGrid gives it, when
  // that differs from `xy` (a mirrored training crop keeps xy of the region it came from,
  // but its pixels sit mirrored). Only the depth correction reads it; undefined = xy.
  torch::Tensor source_xy;
  // Moves all defined tensors to `device`.
  UNetInput To(const torch::Device& device) const;
};

// XY meshgrid of the crop rows [y0, y0+height) × cols [x0, x0+width) of a frame of
// frame_height × frame_width pixels: channel 0 is x = 2 (x0 + j + 0.5) / frame_width - 1,
// channel 1 is y likewise, so pixel centres of the full frame span (-1, 1). [1, 2, h, w].
torch::Tensor MeshGrid(int64_t height, int64_t width, int64_t frame_height, int64_t frame_width,
                       int64_t y0 = 0, int64_t x0 = 0);

// A frame from OpenCV as a batch of one: colour CV_8UC3 BGR (OpenCV's order; converted to
// RGB in [0,1]), depth CV_32FC1 metres, mask CV_8UC1 (nonzero = foreground; empty = all
// foreground). All the same size. CPU tensors.
UNetInput UNetInputFromMats(const cv::Mat& color_bgr, const cv::Mat& depth_m, const cv::Mat& mask);

// [1,1,H,W] (or [H,W]) float depth tensor -> CV_32FC1 metres (copied; negatives become 0).
cv::Mat DepthTensorToMat(const torch::Tensor& depth_m);

// The depth correction (dataset/depth_correction.h) of depth_m [N,1,H,W] by the grid
// [1,1,rows,cols] of inverse-depth offsets (1/m) over the whole frame, sampled bilinearly
// at `xy` [N,2,H,W] (MeshGrid: grid_sample, align_corners false, border): depth / (1 + c
// depth), the denominator clamped at 0.5; holes stay 0. The same field as
// DepthCorrectionField's on the CPU.
torch::Tensor CorrectDepth(const torch::Tensor& depth_m, const torch::Tensor& grid,
                           const torch::Tensor& xy);
// Copies a fitted grid into either network's "depth_correction" buffer (a programming
// error, naming `network`, when it has none or one of another shape).
void CopyDepthCorrection(const torch::Tensor& grid, const char* network, torch::Tensor* buffer);

// The normalised 8-channel input [N,8,H,W] (before padding) for these options and
// normalisation, and in *base_depth the LQ depth with holes filled as the options say. Shared
// by the UNet and the temporal network (temporal_unet.h), which sees the same channels.
// With a `depth_correction` grid the LQ depth is corrected first (CorrectDepth at the
// input's source_xy, else xy, else the whole frame's grid); the temporal network passes none.
torch::Tensor AssembleUNetChannels(const UNetInput& input, const UNetOptions& options,
                                   const InputNormalization& normalization,
                                   torch::Tensor* base_depth,
                                   const torch::Tensor& depth_correction = {});

// Padding of a feature map [N,C,H,W] to a multiple of 2^levels (replicate, split on both
// sides so it looks like more of the scene), and the crop back to the original size.
struct Padding {
  int64_t top = 0, bottom = 0, left = 0, right = 0;
  bool any() const { return top + bottom + left + right > 0; }
};
torch::Tensor PadToMultiple(const torch::Tensor& x, int64_t multiple, Padding* padding);
torch::Tensor CropPadding(const torch::Tensor& x, const Padding& padding);

// Floating-point operations (2 per multiply-add) of a convolution with `out_pixels` output
// pixels, and of a transposed convolution with `in_pixels` input pixels (k² multiply-adds
// per input pixel and channel pair). For ForwardFlops.
double ConvFlops(const torch::nn::Conv2dImpl& conv, double out_pixels);
double ConvTransposeFlops(const torch::nn::ConvTranspose2dImpl& conv, double in_pixels);

// A 3×3 conv (+ BatchNorm) + ReLU, twice.
class ConvBlockImpl : public torch::nn::Module {
 public:
  ConvBlockImpl(int64_t in_channels, int64_t out_channels, bool batch_norm);
  torch::Tensor forward(torch::Tensor x);
  torch::nn::Conv2d conv1{nullptr}, conv2{nullptr};
  torch::nn::BatchNorm2d bn1{nullptr}, bn2{nullptr};
};
TORCH_MODULE(ConvBlock);

class UNetImpl : public torch::nn::Module {
 public:
  explicit UNetImpl(const UNetOptions& options = {}, const InputNormalization& normalization = {});

  // Predicted depth in metres, [N,1,H,W], same H×W as the input.
  torch::Tensor forward(const UNetInput& input);

  // The normalised 7-channel input [N,7,H,W] (before padding), as the network sees it.
  torch::Tensor AssembleInput(const UNetInput& input) const;
  // The same, also returning the hole-filled depth in *base_depth (forward() fills once and
  // uses it for both the input and the residual's base).
  torch::Tensor AssembleInput(const UNetInput& input, torch::Tensor* base_depth) const;

  // Floating-point operations (2 per multiply-add) of all convolutions of one forward pass
  // on a height×width frame (at its padded size), counted from the layers' shapes.
  double ForwardFlops(int64_t height, int64_t width) const;

  const UNetOptions& options() const { return options_; }
  const InputNormalization& normalization() const { return normalization_; }
  // Replacing the normalisation (a trainer fitting it to the data) keeps the weights.
  void set_normalization(const InputNormalization& normalization);
  // The depth correction's grid [1,1,rows,cols] (the buffer "depth_correction", saved with
  // the weights); undefined without options.has_depth_correction(). The setter copies a
  // grid of that shape in (a trainer's fit).
  const torch::Tensor& depth_correction() const { return depth_correction_; }
  void set_depth_correction(const torch::Tensor& grid);

 private:
  UNetOptions options_;
  InputNormalization normalization_;
  std::vector<ConvBlock> encoders_;                     // encoders_[l] at 1/2^l resolution
  std::vector<torch::nn::ConvTranspose2d> upsamplers_;  // upsamplers_[l]: level l+1 -> l
  std::vector<ConvBlock> decoders_;                     // decoders_[l] at level l, l < levels
  torch::nn::Conv2d head_{nullptr};                     // 1×1 conv to one channel
  torch::Tensor depth_correction_;                      // [1,1,rows,cols] or undefined
};
TORCH_MODULE(UNet);

// Stores the convolution weights channels-last (NHWC), which makes oneDNN run the whole
// network in that layout; outputs agree with NCHW to float rounding. Measured faster for
// inference on the build machine (bench_unet); saved weights load into either layout.
void ToChannelsLast(UNet& model);

// Inference on one batch: eval mode, no autograd (c10::InferenceMode). Returns depth in
// metres [N,1,H,W]; when `apply_mask`, pixels outside the mask are set to 0 as in the paper.
torch::Tensor PredictDepth(UNet& model, const UNetInput& input, bool apply_mask);

}  // namespace pairdepth
