#include "pairdepth/nn/unet.h"

#include <cmath>
#include <cstring>
#include <string>

#include "pairdepth/util/check.h"

namespace pairdepth {
namespace F = torch::nn::functional;

void InputNormalization::Check() const {
  if (!std::isfinite(depth_offset_m)) {
    THROW_INPUT_ERROR << "normalization.depth_offset_m: must be finite, got " << depth_offset_m;
  }
  if (!(depth_scale_m > 0.0) || !std::isfinite(depth_scale_m)) {
    THROW_INPUT_ERROR << "normalization.depth_scale_m: must be > 0, got " << depth_scale_m;
  }
  for (int c = 0; c < 3; ++c) {
    if (!std::isfinite(color_mean[c])) {
      THROW_INPUT_ERROR << "normalization.color_mean[" << c << "]: must be finite, got "
                        << color_mean[c];
    }
    if (!(color_std[c] > 0.0) || !std::isfinite(color_std[c])) {
      THROW_INPUT_ERROR << "normalization.color_std[" << c << "]: must be > 0, got "
                        << color_std[c];
    }
  }
}

bool InputNormalization::operator==(const InputNormalization& other) const {
  return depth_offset_m == other.depth_offset_m && depth_scale_m == other.depth_scale_m &&
         color_mean == other.color_mean && color_std == other.color_std;
}

void UNetOptions::Check() const {
  if (width < 1 || width > 512) {
    THROW_INPUT_ERROR << "architecture.width: must be in [1, 512], got " << width;
  }
  if (levels < 1 || levels > 6) {
    THROW_INPUT_ERROR << "architecture.levels: must be in [1, 6], got " << levels;
  }
  const auto bad = [](int n) { return n < 0 || n > 1024; };
  if (bad(depth_correction_cols) || bad(depth_correction_rows) ||
      (depth_correction_cols > 0) != (depth_correction_rows > 0)) {
    THROW_INPUT_ERROR << "architecture.depth_correction: need cols and rows both 0 or both in "
                         "[1, 1024], got "
                      << depth_correction_cols << " x " << depth_correction_rows;
  }
}

bool UNetOptions::operator==(const UNetOptions& other) const {
  return width == other.width && levels == other.levels && residual == other.residual &&
         batch_norm == other.batch_norm && fill_holes == other.fill_holes &&
         fill_within_mask == other.fill_within_mask &&
         depth_correction_cols == other.depth_correction_cols &&
         depth_correction_rows == other.depth_correction_rows;
}

UNetInput UNetInput::To(const torch::Device& device) const {
  UNetInput out;
  auto move = [&](const torch::Tensor& t) { return t.defined() ? t.to(device) : t; };
  out.color = move(color);
  out.depth_m = move(depth_m);
  out.mask = move(mask);
  out.xy = move(xy);
  out.source_xy = move(source_xy);
  return out;
}

torch::Tensor MeshGrid(int64_t height, int64_t width, int64_t frame_height, int64_t frame_width,
                       int64_t y0, int64_t x0) {
  THROW_CHECK_GT(height, 0);
  THROW_CHECK_GT(width, 0);
  THROW_CHECK_GE(y0, 0);
  THROW_CHECK_GE(x0, 0);
  THROW_CHECK_LE(y0 + height, frame_height);
  THROW_CHECK_LE(x0 + width, frame_width);
  const auto opts = torch::TensorOptions().dtype(torch::kFloat32);
  // Pixel centres: 2 (x0 + j + 0.5) / W - 1.
  const torch::Tensor xs =
      (torch::arange(width, opts) + (static_cast<double>(x0) + 0.5)) * (2.0 / frame_width) - 1.0;
  const torch::Tensor ys =
      (torch::arange(height, opts) + (static_cast<double>(y0) + 0.5)) * (2.0 / frame_height) - 1.0;
  return torch::stack({xs.view({1, width}).expand({height, width}),
                       ys.view({height, 1}).expand({height, width})})
      .unsqueeze(0);
}

UNetInput UNetInputFromMats(const cv::Mat& color_bgr, const cv::Mat& depth_m, const cv::Mat& mask) {
  THROW_CHECK_EQ(depth_m.type(), CV_32FC1);
  THROW_CHECK_EQ(color_bgr.type(), CV_8UC3);
  THROW_CHECK(color_bgr.size() == depth_m.size());
  const int64_t h = depth_m.rows, w = depth_m.cols;
  UNetInput input;
  const cv::Mat depth = depth_m.isContinuous() ? depth_m : depth_m.clone();
  input.depth_m =
      torch::from_blob(const_cast<float*>(depth.ptr<float>()), {1, 1, h, w}, torch::kFloat32)
          .clone();
  const cv::Mat color = color_bgr.isContinuous() ? color_bgr : color_bgr.clone();
  // HWC BGR uint8 -> CHW RGB float in [0, 1].
  input.color =
      torch::from_blob(const_cast<uint8_t*>(color.ptr<uint8_t>()), {h, w, 3}, torch::kUInt8)
          .flip({2})
          .permute({2, 0, 1})
          .to(torch::kFloat32)
          .div_(255.0)
          .unsqueeze(0)
          .contiguous();
  if (mask.empty()) {
    input.mask = torch::ones({1, 1, h, w});
  } else {
    THROW_CHECK_EQ(mask.type(), CV_8UC1);
    THROW_CHECK(mask.size() == depth_m.size());
    const cv::Mat m = mask.isContinuous() ? mask : mask.clone();
    input.mask =
        torch::from_blob(const_cast<uint8_t*>(m.ptr<uint8_t>()), {1, 1, h, w}, torch::kUInt8)
            .gt(0)
            .to(torch::kFloat32);
  }
  return input;
}

cv::Mat DepthTensorToMat(const torch::Tensor& depth_m) {
  torch::Tensor t = depth_m.detach().to(torch::kCPU, torch::kFloat32);
  THROW_CHECK_MSG(t.dim() == 2 || (t.dim() == 4 && t.size(0) == 1 && t.size(1) == 1),
                  "expected [H,W] or [1,1,H,W], got " << t.sizes());
  t = t.reshape({t.size(-2), t.size(-1)}).clamp_min(0.0).contiguous();
  cv::Mat out(static_cast<int>(t.size(0)), static_cast<int>(t.size(1)), CV_32FC1);
  std::memcpy(out.ptr<float>(), t.data_ptr<float>(), sizeof(float) * t.numel());
  return out;
}

ConvBlockImpl::ConvBlockImpl(int64_t in_channels, int64_t out_channels, bool batch_norm) {
  const auto conv = [](int64_t in, int64_t out, bool bias) {
    return torch::nn::Conv2d(torch::nn::Conv2dOptions(in, out, 3).padding(1).bias(bias));
  };
  // BatchNorm's shift makes a conv bias redundant.
  conv1 = register_module("conv1", conv(in_channels, out_channels, !batch_norm));
  conv2 = register_module("conv2", conv(out_channels, out_channels, !batch_norm));
  if (batch_norm) {
    bn1 = register_module("bn1", torch::nn::BatchNorm2d(out_channels));
    bn2 = register_module("bn2", torch::nn::BatchNorm2d(out_channels));
  }
}

torch::Tensor ConvBlockImpl::forward(torch::Tensor x) {
  x = conv1->forward(x);
  if (bn1) x = bn1->forward(x);
  x = torch::relu_(x);
  x = conv2->forward(x);
  if (bn2) x = bn2->forward(x);
  return torch::relu_(x);
}

UNetImpl::UNetImpl(const UNetOptions& options, const InputNormalization& normalization)
    : options_(options), normalization_(normalization) {
  options_.Check();
  normalization_.Check();
  const int64_t w = options_.width;
  const int levels = options_.levels;
  for (int l = 0; l <= levels; ++l) {
    // Level 0 sees the input; level l > 0 sees the pooled level l-1 features plus the input
    // pooled to its resolution (the paper's input-to-encoder skips).
    const int64_t in = l == 0 ? kUNetInputChannels : (w << (l - 1)) + kUNetInputChannels;
    encoders_.push_back(
        register_module("enc" + std::to_string(l), ConvBlock(in, w << l, options_.batch_norm)));
  }
  for (int l = 0; l < levels; ++l) {
    upsamplers_.push_back(
        register_module("up" + std::to_string(l),
                        torch::nn::ConvTranspose2d(
                            torch::nn::ConvTranspose2dOptions(w << (l + 1), w << l, 2).stride(2))));
    decoders_.push_back(register_module("dec" + std::to_string(l),
                                        ConvBlock(2 * (w << l), w << l, options_.batch_norm)));
  }
  head_ = register_module("head", torch::nn::Conv2d(torch::nn::Conv2dOptions(w, 1, 1)));
  if (options_.residual) {
    // Start at the identity: the untrained model returns the input depth.
    torch::NoGradGuard no_grad;
    head_->weight.zero_();
    head_->bias.zero_();
  }
  if (options_.has_depth_correction()) {
    depth_correction_ = register_buffer(
        "depth_correction",
        torch::zeros({1, 1, options_.depth_correction_rows, options_.depth_correction_cols}));
  }
}

void CopyDepthCorrection(const torch::Tensor& grid, const char* network, torch::Tensor* buffer) {
  THROW_CHECK_MSG(buffer->defined(), network << " was built without a depth correction");
  THROW_CHECK_MSG(grid.sizes() == buffer->sizes(), "depth correction grid " << grid.sizes() << ", "
                                                                            << network << "'s is "
                                                                            << buffer->sizes());
  torch::NoGradGuard no_grad;
  buffer->copy_(grid);
}

void UNetImpl::set_depth_correction(const torch::Tensor& grid) {
  CopyDepthCorrection(grid, "the UNet", &depth_correction_);
}

void UNetImpl::set_normalization(const InputNormalization& normalization) {
  normalization.Check();
  normalization_ = normalization;
}

torch::Tensor FillDepthHoles(const torch::Tensor& depth_m) {
  torch::Tensor filled;
  torch::Tensor valid;
  {
    torch::NoGradGuard no_grad;
    valid = depth_m.gt(0).to(depth_m.scalar_type());
    // Push: weighted sums down the pyramid (ceil so odd sizes keep their border).
    std::vector<torch::Tensor> sums{depth_m.detach() * valid}, weights{valid};
    while (sums.back().size(2) > 1 || sums.back().size(3) > 1) {
      const auto pool = F::AvgPool2dFuncOptions(2).ceil_mode(true);
      sums.push_back(F::avg_pool2d(sums.back(), pool));
      weights.push_back(F::avg_pool2d(weights.back(), pool));
      if (sums.size() > 16) break;
    }
    // Pull: from the coarsest level up, holes take the coarser level's value.
    for (int l = static_cast<int>(sums.size()) - 1; l >= 0; --l) {
      const torch::Tensor has = weights[l].gt(1e-6);
      const torch::Tensor mean = sums[l] / weights[l].clamp_min(1e-6);
      if (!filled.defined()) {
        filled = torch::where(has, mean, torch::zeros_like(mean));
        continue;
      }
      const torch::Tensor up =
          F::interpolate(filled, F::InterpolateFuncOptions()
                                     .size(std::vector<int64_t>{sums[l].size(2), sums[l].size(3)})
                                     .mode(torch::kNearest));
      filled = torch::where(has, mean, up);
    }
  }
  // Valid pixels are the input itself (gradients flow through them).
  return torch::where(valid.gt(0), depth_m, filled);
}

torch::Tensor FillDepthHolesWithinMask(const torch::Tensor& depth_m, const torch::Tensor& mask) {
  torch::Tensor inside, all;
  torch::Tensor in_mask;
  {
    torch::NoGradGuard no_grad;
    in_mask = mask.gt(0.5);
    // Push-pull over the mask's valid depth only, and over all of it.
    inside = FillDepthHoles(torch::where(in_mask, depth_m.detach(), torch::zeros_like(depth_m)));
    all = FillDepthHoles(depth_m.detach());
    const torch::Tensor use_inside = in_mask & inside.gt(0);
    all = torch::where(use_inside, inside, all);
  }
  return torch::where(depth_m.gt(0), depth_m, all);
}

namespace {

// The depth the network sees and its residual is added to: the LQ depth, holes filled as
// the options say.
torch::Tensor BaseDepth(const UNetOptions& options, const UNetInput& input) {
  if (!options.fill_holes) return input.depth_m;
  if (options.fill_within_mask && input.mask.defined()) {
    return FillDepthHolesWithinMask(input.depth_m, input.mask);
  }
  return FillDepthHoles(input.depth_m);
}

}  // namespace

torch::Tensor UNetImpl::AssembleInput(const UNetInput& input) const {
  torch::Tensor base;
  return AssembleInput(input, &base);
}

torch::Tensor UNetImpl::AssembleInput(const UNetInput& input, torch::Tensor* base_depth) const {
  return AssembleUNetChannels(input, options_, normalization_, base_depth, depth_correction_);
}

torch::Tensor CorrectDepth(const torch::Tensor& depth_m, const torch::Tensor& grid,
                           const torch::Tensor& xy) {
  THROW_CHECK_MSG(grid.dim() == 4 && grid.size(0) == 1 && grid.size(1) == 1,
                  "depth correction grid must be [1,1,rows,cols], got " << grid.sizes());
  const int64_t n = depth_m.size(0);
  THROW_CHECK_MSG(xy.dim() == 4 && xy.size(0) == n && xy.size(1) == 2 &&
                      xy.size(2) == depth_m.size(2) && xy.size(3) == depth_m.size(3),
                  "xy must be [N,2,H,W] like the depth, got " << xy.sizes());
  const torch::Tensor field = F::grid_sample(grid.to(depth_m.options()).expand({n, 1, -1, -1}),
                                             xy.to(depth_m.options()).permute({0, 2, 3, 1}),
                                             F::GridSampleFuncOptions()
                                                 .mode(torch::kBilinear)
                                                 .padding_mode(torch::kBorder)
                                                 .align_corners(false));
  // depth 0 stays 0: 0 / (1 + c 0).
  return depth_m / (1.0 + field * depth_m).clamp_min(0.5);
}

torch::Tensor AssembleUNetChannels(const UNetInput& input, const UNetOptions& options,
                                   const InputNormalization& normalization,
                                   torch::Tensor* base_depth,
                                   const torch::Tensor& depth_correction) {
  const torch::Tensor& depth = input.depth_m;
  THROW_CHECK_MSG(depth.defined() && depth.dim() == 4 && depth.size(1) == 1,
                  "depth_m must be [N,1,H,W], got "
                      << (depth.defined() ? depth.sizes() : torch::IntArrayRef{}));
  const int64_t n = depth.size(0), h = depth.size(2), w = depth.size(3);
  const auto expect = [&](const torch::Tensor& t, int64_t c, const char* name) {
    THROW_CHECK_MSG(t.defined() && t.dim() == 4 && t.size(0) == n && t.size(1) == c &&
                        t.size(2) == h && t.size(3) == w,
                    name << " must be [" << n << "," << c << "," << h << "," << w << "], got "
                         << (t.defined() ? t.sizes() : torch::IntArrayRef{}));
  };
  expect(input.color, 3, "color");
  expect(input.mask, 1, "mask");
  const auto opts = depth.options();
  const torch::Tensor mean = torch::tensor(std::vector<float>(normalization.color_mean.begin(),
                                                              normalization.color_mean.end()))
                                 .view({1, 3, 1, 1})
                                 .to(opts);
  const torch::Tensor std_dev = torch::tensor(std::vector<float>(normalization.color_std.begin(),
                                                                 normalization.color_std.end()))
                                    .view({1, 3, 1, 1})
                                    .to(opts);
  torch::Tensor xy = input.xy;
  if (xy.defined()) {
    expect(xy, 2, "xy");
  } else {
    xy = MeshGrid(h, w, h, w).to(opts).expand({n, 2, h, w});
  }
  if (depth_correction.defined()) {
    UNetInput corrected = input;
    const torch::Tensor& source = input.source_xy.defined() ? input.source_xy : xy;
    if (input.source_xy.defined()) expect(source, 2, "source_xy");
    corrected.depth_m = CorrectDepth(depth, depth_correction, source);
    *base_depth = BaseDepth(options, corrected);
  } else {
    *base_depth = BaseDepth(options, input);  // after the shape checks above
  }
  return torch::cat({(input.color - mean) / std_dev,
                     (*base_depth - normalization.depth_offset_m) / normalization.depth_scale_m,
                     depth.gt(0).to(depth.scalar_type()), input.mask, xy},
                    1);
}

torch::Tensor PadToMultiple(const torch::Tensor& x, int64_t multiple, Padding* padding) {
  const int64_t h = x.size(2), w = x.size(3);
  const int64_t pad_h = (multiple - h % multiple) % multiple;
  const int64_t pad_w = (multiple - w % multiple) % multiple;
  *padding = Padding{pad_h / 2, pad_h - pad_h / 2, pad_w / 2, pad_w - pad_w / 2};
  if (!padding->any()) return x;
  return F::pad(x, F::PadFuncOptions({padding->left, padding->right, padding->top, padding->bottom})
                       .mode(torch::kReplicate));
}

torch::Tensor CropPadding(const torch::Tensor& x, const Padding& padding) {
  if (!padding.any()) return x;
  return x.slice(2, padding.top, x.size(2) - padding.bottom)
      .slice(3, padding.left, x.size(3) - padding.right);
}

torch::Tensor UNetImpl::forward(const UNetInput& input) {
  // The hole fill (push-pull pyramids) is computed once per forward pass.
  torch::Tensor base;
  torch::Tensor x = AssembleInput(input, &base);
  Padding padding;
  x = PadToMultiple(x, options_.PadMultiple(), &padding);
  if (encoders_[0]->conv1->weight.is_contiguous(torch::MemoryFormat::ChannelsLast)) {
    // ToChannelsLast: keep activations NHWC from the start, not only from the first conv.
    x = x.contiguous(torch::MemoryFormat::ChannelsLast);
  }
  const int levels = options_.levels;
  std::vector<torch::Tensor> skips(levels);
  torch::Tensor pooled_input = x;
  torch::Tensor features = encoders_[0]->forward(x);
  for (int l = 1; l <= levels; ++l) {
    skips[l - 1] = features;
    pooled_input = F::avg_pool2d(pooled_input, F::AvgPool2dFuncOptions(2));
    features = F::max_pool2d(features, F::MaxPool2dFuncOptions(2));
    features = encoders_[l]->forward(torch::cat({features, pooled_input}, 1));
  }
  for (int l = levels - 1; l >= 0; --l) {
    features = upsamplers_[l]->forward(features);
    features = decoders_[l]->forward(torch::cat({features, skips[l]}, 1));
  }
  const torch::Tensor out = CropPadding(head_->forward(features), padding);
  const double scale = normalization_.depth_scale_m;
  if (options_.residual) {
    return base + out * scale;
  }
  return out * scale + normalization_.depth_offset_m;
}

double ConvFlops(const torch::nn::Conv2dImpl& conv, double out_pixels) {
  const auto& o = conv.options;
  const double k = static_cast<double>(o.kernel_size()->at(0) * o.kernel_size()->at(1));
  return 2.0 * k * static_cast<double>(o.in_channels() * o.out_channels()) * out_pixels;
}

double ConvTransposeFlops(const torch::nn::ConvTranspose2dImpl& conv, double in_pixels) {
  const auto& o = conv.options;
  const double k = static_cast<double>(o.kernel_size()->at(0) * o.kernel_size()->at(1));
  return 2.0 * k * static_cast<double>(o.in_channels() * o.out_channels()) * in_pixels;
}

double UNetImpl::ForwardFlops(int64_t height, int64_t width) const {
  const int64_t m = options_.PadMultiple();
  const double h = static_cast<double>((height + m - 1) / m * m);
  const double w = static_cast<double>((width + m - 1) / m * m);
  double flops = 0.0;
  for (int l = 0; l <= options_.levels; ++l) {
    const double pixels = (h / (1 << l)) * (w / (1 << l));
    flops += ConvFlops(*encoders_[l]->conv1, pixels) + ConvFlops(*encoders_[l]->conv2, pixels);
    if (l < options_.levels) {
      flops += ConvFlops(*decoders_[l]->conv1, pixels) + ConvFlops(*decoders_[l]->conv2, pixels);
      flops += ConvTransposeFlops(*upsamplers_[l], pixels / 4.0);  // from level l+1
    }
  }
  flops += ConvFlops(*head_, h * w);
  return flops;
}

void ToChannelsLast(UNet& model) {
  torch::NoGradGuard no_grad;
  for (auto& p : model->parameters()) {
    if (p.dim() == 4) p.set_data(p.contiguous(torch::MemoryFormat::ChannelsLast));
  }
}

torch::Tensor PredictDepth(UNet& model, const UNetInput& input, bool apply_mask) {
  const bool was_training = model->is_training();
  model->eval();
  torch::Tensor out;
  {
    c10::InferenceMode inference;
    out = model->forward(input);
    if (apply_mask) out = out * input.mask.gt(0.5);
  }
  if (was_training) model->train();
  // Inference tensors cannot enter autograd later; callers get a plain tensor.
  return out.clone();
}

}  // namespace pairdepth
