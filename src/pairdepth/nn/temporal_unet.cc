#include "pairdepth/nn/temporal_unet.h"

#include <algorithm>
#include <string>

#include "pairdepth/util/check.h"

namespace pairdepth {
namespace F = torch::nn::functional;

ConvLstmCellImpl::ConvLstmCellImpl(int64_t in_channels, int64_t hidden_channels, int64_t kernel)
    : hidden_(hidden_channels) {
  THROW_CHECK_GT(in_channels, 0);
  THROW_CHECK_GT(hidden_channels, 0);
  THROW_CHECK_EQ(kernel % 2, 1);
  gates = register_module("gates",
                          torch::nn::Conv2d(torch::nn::Conv2dOptions(in_channels + hidden_channels,
                                                                     4 * hidden_channels, kernel)
                                                .padding(kernel / 2)));
  torch::NoGradGuard no_grad;
  // Gate order: input, forget, output, candidate. A forget bias of 1 keeps the cell
  // remembering from the start (Jozefowicz et al. 2015).
  gates->bias.zero_();
  gates->bias.slice(0, hidden_channels, 2 * hidden_channels).fill_(1.0);
}

ConvLstmState ConvLstmCellImpl::forward(const torch::Tensor& x, const ConvLstmState& state) {
  THROW_CHECK_MSG(x.dim() == 4, "ConvLSTM input must be [N,C,H,W], got " << x.sizes());
  const int64_t n = x.size(0), h = x.size(2), w = x.size(3);
  torch::Tensor h_prev = state.h, c_prev = state.c;
  if (!state.defined()) {
    h_prev = torch::zeros({n, hidden_, h, w}, x.options());
    c_prev = torch::zeros({n, hidden_, h, w}, x.options());
  } else {
    THROW_CHECK_MSG(h_prev.size(0) == n && h_prev.size(1) == hidden_ && h_prev.size(2) == h &&
                        h_prev.size(3) == w,
                    "ConvLSTM state " << h_prev.sizes() << " does not fit input " << x.sizes());
  }
  const std::vector<torch::Tensor> g = gates->forward(torch::cat({x, h_prev}, 1)).chunk(4, 1);
  const torch::Tensor i = torch::sigmoid(g[0]);
  const torch::Tensor f = torch::sigmoid(g[1]);
  const torch::Tensor o = torch::sigmoid(g[2]);
  const torch::Tensor cand = torch::tanh(g[3]);
  ConvLstmState next;
  next.c = f * c_prev + i * cand;
  next.h = o * torch::tanh(next.c);
  return next;
}

void TemporalUNetOptions::Check() const {
  if (width < 1 || width > 256) {
    THROW_INPUT_ERROR << "architecture.width: must be in [1, 256], got " << width;
  }
  if (levels < 1 || levels > 6) {
    THROW_INPUT_ERROR << "architecture.levels: must be in [1, 6], got " << levels;
  }
  UNetOptions grid;  // the same rule as the first level's
  grid.depth_correction_cols = depth_correction_cols;
  grid.depth_correction_rows = depth_correction_rows;
  grid.Check();
}

bool TemporalUNetOptions::operator==(const TemporalUNetOptions& other) const {
  return width == other.width && levels == other.levels && residual == other.residual &&
         previous_inputs == other.previous_inputs &&
         depth_correction_cols == other.depth_correction_cols &&
         depth_correction_rows == other.depth_correction_rows;
}

TemporalInput TemporalInput::To(const torch::Device& device) const {
  TemporalInput out;
  out.frame = frame.To(device);
  out.first_level_m = first_level_m.defined() ? first_level_m.to(device) : first_level_m;
  return out;
}

size_t TemporalState::Bytes() const {
  size_t bytes = 0;
  for (const ConvLstmState& s : cells) {
    if (s.h.defined()) bytes += s.h.numel() * s.h.element_size();
    if (s.c.defined()) bytes += s.c.numel() * s.c.element_size();
  }
  for (const torch::Tensor* t : {&previous_first_level_m, &previous_output_m}) {
    if (t->defined()) bytes += t->numel() * t->element_size();
  }
  return bytes;
}

TemporalState TemporalState::Detached() const {
  TemporalState out = *this;
  for (ConvLstmState& s : out.cells) {
    if (s.h.defined()) s.h = s.h.detach();
    if (s.c.defined()) s.c = s.c.detach();
  }
  if (out.previous_first_level_m.defined()) {
    out.previous_first_level_m = out.previous_first_level_m.detach();
  }
  if (out.previous_output_m.defined()) out.previous_output_m = out.previous_output_m.detach();
  return out;
}

void TemporalState::ResetRows(const std::vector<bool>& reset) {
  if (empty()) return;
  if (static_cast<int64_t>(reset.size()) != batch) {
    THROW_INPUT_ERROR << "ResetRows: " << reset.size() << " flags for a state of batch " << batch;
  }
  if (std::none_of(reset.begin(), reset.end(), [](bool r) { return r; })) return;
  std::vector<float> keep(reset.size());
  for (size_t i = 0; i < reset.size(); ++i) keep[i] = reset[i] ? 0.0f : 1.0f;
  const torch::Tensor keep_cpu =
      torch::from_blob(keep.data(), {batch, 1, 1, 1}, torch::kFloat32).clone();
  auto apply = [&](torch::Tensor* t) {
    if (t->defined()) *t = *t * keep_cpu.to(t->device(), t->scalar_type());
  };
  for (ConvLstmState& s : cells) {
    apply(&s.h);
    apply(&s.c);
  }
  apply(&previous_first_level_m);
  apply(&previous_output_m);
}

torch::Tensor PreviousFrameChannels(const torch::Tensor& first_level_m,
                                    const TemporalState& state) {
  const torch::Tensor& base = first_level_m;
  torch::Tensor change = torch::zeros_like(base), lag = torch::zeros_like(base);
  if (state.previous_first_level_m.defined() && state.previous_output_m.defined() &&
      state.previous_first_level_m.sizes() == base.sizes()) {
    const torch::Tensor both = (base > 0) & (state.previous_first_level_m > 0);
    change = torch::where(both, (base - state.previous_first_level_m) / kPreviousScaleM, change)
                 .clamp(-1.0, 1.0);
    lag = torch::where(both & (state.previous_output_m > 0),
                       (state.previous_output_m - base) / kPreviousScaleM, lag)
              .clamp(-1.0, 1.0);
  }
  return torch::cat({change, lag}, 1);
}

TemporalUNetImpl::TemporalUNetImpl(const TemporalUNetOptions& options,
                                   const InputNormalization& normalization)
    : options_(options), normalization_(normalization) {
  options_.Check();
  normalization_.Check();
  const int64_t w = options_.width;
  const int levels = options_.levels;
  const auto conv3 = [](int64_t in, int64_t out) {
    return torch::nn::Conv2d(torch::nn::Conv2dOptions(in, out, 3).padding(1));
  };
  for (int l = 0; l <= levels; ++l) {
    // As in the UNet, every encoder level also sees the input pooled to its resolution.
    const int64_t channels = options_.InputChannels();
    const int64_t in = l == 0 ? channels : (w << (l - 1)) + channels;
    const std::string name = std::to_string(l);
    enc_conv_.push_back(register_module("enc_conv" + name, conv3(in, w << l)));
    enc_lstm_.push_back(register_module("enc_lstm" + name, ConvLstmCell(w << l, w << l)));
  }
  for (int l = 0; l < levels; ++l) {
    const std::string name = std::to_string(l);
    upsamplers_.push_back(register_module(
        "up" + name, torch::nn::ConvTranspose2d(
                         torch::nn::ConvTranspose2dOptions(w << (l + 1), w << l, 2).stride(2))));
    dec_conv_.push_back(register_module("dec_conv" + name, conv3(2 * (w << l), w << l)));
    dec_lstm_.push_back(register_module("dec_lstm" + name, ConvLstmCell(w << l, w << l)));
  }
  head_ = register_module("head", torch::nn::Conv2d(torch::nn::Conv2dOptions(w, 1, 1)));
  if (options_.residual) {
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

void TemporalUNetImpl::set_depth_correction(const torch::Tensor& grid) {
  CopyDepthCorrection(grid, "L", &depth_correction_);
}

void TemporalUNetImpl::set_normalization(const InputNormalization& normalization) {
  normalization.Check();
  normalization_ = normalization;
}

torch::Tensor TemporalUNetImpl::AssembleInput(const TemporalInput& input,
                                              torch::Tensor* base_depth) const {
  UNetOptions unet;  // hole filling as the first-level default (within the mask)
  torch::Tensor lq_base;
  const torch::Tensor x =
      AssembleUNetChannels(input.frame, unet, normalization_, &lq_base, depth_correction_);
  const torch::Tensor& first = input.first_level_m;
  THROW_CHECK_MSG(first.defined() && first.sizes() == input.frame.depth_m.sizes(),
                  "first_level_m must be "
                      << input.frame.depth_m.sizes() << ", got "
                      << (first.defined() ? first.sizes() : torch::IntArrayRef{}));
  // The first level predicts every pixel, but a stored prediction may hold zeros (depth the
  // file format cannot hold); fill them as LQ holes are filled.
  *base_depth = FillDepthHolesWithinMask(first.detach(), input.frame.mask);
  return torch::cat(
      {x, (*base_depth - normalization_.depth_offset_m) / normalization_.depth_scale_m}, 1);
}

torch::Tensor TemporalUNetImpl::forward(const TemporalInput& input, TemporalState* state) {
  THROW_CHECK_NOTNULL(state);
  torch::Tensor base;
  torch::Tensor x = AssembleInput(input, &base);
  const int64_t n = x.size(0);
  // (Zeros when the state's previous frame has another batch or size.)
  if (options_.previous_inputs) x = torch::cat({x, PreviousFrameChannels(base, *state)}, 1);
  Padding padding;
  x = PadToMultiple(x, options_.PadMultiple(), &padding);
  const int levels = options_.levels;
  const size_t cells = static_cast<size_t>(2 * levels + 1);
  if (state->cells.size() != cells || state->batch != n || state->height != x.size(2) ||
      state->width != x.size(3)) {
    state->Reset();
    state->cells.resize(cells);
    state->batch = n;
    state->height = x.size(2);
    state->width = x.size(3);
  }
  std::vector<torch::Tensor> skips(levels);
  torch::Tensor pooled_input = x;
  ConvLstmState s = enc_lstm_[0]->forward(torch::relu(enc_conv_[0]->forward(x)), state->cells[0]);
  state->cells[0] = s;
  torch::Tensor features = s.h;
  for (int l = 1; l <= levels; ++l) {
    skips[l - 1] = features;
    pooled_input = F::avg_pool2d(pooled_input, F::AvgPool2dFuncOptions(2));
    features = F::max_pool2d(features, F::MaxPool2dFuncOptions(2));
    features = torch::relu(enc_conv_[l]->forward(torch::cat({features, pooled_input}, 1)));
    s = enc_lstm_[l]->forward(features, state->cells[l]);
    state->cells[l] = s;
    features = s.h;
  }
  for (int l = levels - 1; l >= 0; --l) {
    features = upsamplers_[l]->forward(features);
    features = torch::relu(dec_conv_[l]->forward(torch::cat({features, skips[l]}, 1)));
    const size_t cell = static_cast<size_t>(levels + 1 + (levels - 1 - l));
    s = dec_lstm_[l]->forward(features, state->cells[cell]);
    state->cells[cell] = s;
    features = s.h;
  }
  const torch::Tensor out = CropPadding(head_->forward(features), padding);
  const double scale = normalization_.depth_scale_m;
  torch::Tensor depth =
      options_.residual ? base + out * scale : out * scale + normalization_.depth_offset_m;
  if (options_.previous_inputs) {
    // Inputs of the next frame, not paths for its gradient (a window's loss reaches the
    // earlier frames through the ConvLSTM states).
    state->previous_first_level_m = base.detach();
    state->previous_output_m = depth.detach();
  }
  return depth;
}

std::vector<torch::Tensor> TemporalUNetImpl::ForwardWindow(
    const std::vector<TemporalInput>& window) {
  TemporalState state;
  std::vector<torch::Tensor> out;
  out.reserve(window.size());
  for (const TemporalInput& frame : window) out.push_back(forward(frame, &state));
  return out;
}

double TemporalUNetImpl::ForwardFlops(int64_t height, int64_t width) const {
  const int64_t m = options_.PadMultiple();
  const double h = static_cast<double>((height + m - 1) / m * m);
  const double w = static_cast<double>((width + m - 1) / m * m);
  double flops = 0.0;
  for (int l = 0; l <= options_.levels; ++l) {
    const double pixels = (h / (1 << l)) * (w / (1 << l));
    flops += ConvFlops(*enc_conv_[l], pixels) + ConvFlops(*enc_lstm_[l]->gates, pixels);
    if (l < options_.levels) {
      flops += ConvFlops(*dec_conv_[l], pixels) + ConvFlops(*dec_lstm_[l]->gates, pixels);
      flops += ConvTransposeFlops(*upsamplers_[l], pixels / 4.0);
    }
  }
  flops += ConvFlops(*head_, h * w);
  return flops;
}

}  // namespace pairdepth
