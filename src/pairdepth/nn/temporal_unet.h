#pragma once
// The second-level temporal denoiser of the paper (section 5, "Technical details"): a
// UNet-shaped network with a ConvLSTM layer after every convolution of its encoder and
// decoder, run frame by frame with its recurrent state. It sees what the first-level UNet
// sees plus that UNet's prediction, and refines the prediction using the frames before.
//
// Input channels, in this order (TemporalInputChannels(): 11, or 9 without
// previous_inputs):
//   0-7  the UNet's input (unet.h): colour, LQ depth (holes filled), validity, mask, XY
//   8    the first-level prediction, normalised like the depth channel (holes filled)
//   9    with previous_inputs: this frame's first-level prediction minus the previous
//        frame's, and
//   10   the previous output minus this frame's first-level prediction; both in units of
//        kPreviousScaleM, clipped to +-1, 0 on a stream's first frame and where either
//        depth is missing.
// Why 9 and 10 (a departure from the paper, which feeds the first-level prediction only):
// the frame-to-frame change a temporal model exploits is millimetres to centimetres, while
// the normalised depth channel spans metres (offset 2 m, scale 1 m). From channel 8 alone
// L must learn to difference its memory against the input at 1e-3 of the channel's range
// through saturating gates; measured on takes whose low-frequency error is all new each
// frame, it did not (validation 1.00 x the first level after 1000 steps). Given the
// differences, a recursive filter - blend the previous output where the change is small -
// is one ReLU layer away, and the ConvLSTM cells remain free to learn more than that.
// Output: depth in metres [N,1,H,W]. With options.residual (the default) the network adds
// a correction to the first-level prediction and its last layer starts at zero, so an
// untrained model returns the first-level prediction unchanged: training starts from U.
//
// Every encoder and decoder stage is a 3×3 convolution + ReLU followed by a ConvLSTM cell
// of the same width, whose gate convolution (3×3 over the stage's features and its own
// hidden state) is the stage's second convolution. The UNet's two plain convolutions per
// stage thus become one plain convolution and one ConvLSTM, which keeps L about 3× the
// first-level UNet's cost rather than 9× (a ConvLSTM after each of two plain convolutions).
//
// State: one (h, c) pair per cell at that stage's padded resolution, created as zeros on
// the first frame. Its size depends only on the frame size, so memory stays flat over any
// length of recording. A frame of another size than the state's starts a fresh state.

#include <torch/torch.h>

#include <vector>

#include "pairdepth/nn/unet.h"

namespace pairdepth {

inline constexpr double kPreviousScaleM = 0.05;  // channels 9-10: 5 cm = 1, clipped

struct ConvLstmState {
  torch::Tensor h, c;  // [N, hidden, H, W]; undefined = zeros
  bool defined() const { return h.defined() && c.defined(); }
};

// A ConvLSTM cell (Shi et al. 2015, without peepholes): one convolution over [x, h] gives
// the input, forget and output gates and the candidate; c' = f·c + i·g, h' = o·tanh(c').
// The forget gate's bias starts at 1 (remember by default).
class ConvLstmCellImpl : public torch::nn::Module {
 public:
  ConvLstmCellImpl(int64_t in_channels, int64_t hidden_channels, int64_t kernel = 3);
  // x [N,in,H,W]; `state` undefined (zeros) or [N,hidden,H,W] each. Returns the new state;
  // its h is the cell's output.
  ConvLstmState forward(const torch::Tensor& x, const ConvLstmState& state);
  int64_t hidden_channels() const { return hidden_; }
  torch::nn::Conv2d gates{nullptr};

 private:
  int64_t hidden_;
};
TORCH_MODULE(ConvLstmCell);

// One frame: the first-level UNet's input and its prediction [N,1,H,W] metres.
struct TemporalInput {
  UNetInput frame;
  torch::Tensor first_level_m;
  TemporalInput To(const torch::Device& device) const;
};

// The recurrent state between frames: one ConvLSTM state per cell (encoder levels 0..L,
// then decoder levels L-1..0), at the padded size (height, width) it was made for.
struct TemporalState {
  std::vector<ConvLstmState> cells;
  // With previous_inputs: the previous frame's hole-filled first-level prediction and L's
  // output for it, [N,1,H,W] metres, unpadded; undefined before the first frame.
  torch::Tensor previous_first_level_m, previous_output_m;
  int64_t batch = 0, height = 0, width = 0;
  bool empty() const { return cells.empty(); }
  void Reset() { *this = TemporalState{}; }
  // Bytes held by the state's tensors.
  size_t Bytes() const;
  // A copy detached from autograd (truncated back-propagation, tests).
  TemporalState Detached() const;
  // Zeroes the state of the batch rows where reset[row] is true, so those rows go on as from
  // a fresh state (their previous-frame channels are 0, as on a stream's first frame) while
  // the others keep theirs: training streams that restart at different times (issue 7).
  // InputError when reset's size is not the state's batch; an empty state is left as it is.
  void ResetRows(const std::vector<bool>& reset);
};

// Channels 9-10 for a frame whose hole-filled first-level prediction is `first_level_m`
// [N,1,H,W], from the state's previous frame: [N,2,H,W], zeros when the state holds no
// previous frame of that size.
torch::Tensor PreviousFrameChannels(const torch::Tensor& first_level_m, const TemporalState& state);

class TemporalUNetImpl : public torch::nn::Module {
 public:
  explicit TemporalUNetImpl(const TemporalUNetOptions& options = {},
                            const InputNormalization& normalization = {});

  // One step: depth [N,1,H,W] metres for this frame, updating *state (an empty state, or
  // one made for another batch or size, starts from zeros).
  torch::Tensor forward(const TemporalInput& input, TemporalState* state);
  // A window of frames from a fresh state: one prediction per frame. The same as calling
  // forward() on each frame in turn with one state (tests check it).
  std::vector<torch::Tensor> ForwardWindow(const std::vector<TemporalInput>& window);

  // The normalised 9-channel input before padding, and the residual's base (the hole-filled
  // first-level prediction).
  torch::Tensor AssembleInput(const TemporalInput& input, torch::Tensor* base_depth) const;

  // Floating-point operations (2 per multiply-add) of one step on a height×width frame.
  double ForwardFlops(int64_t height, int64_t width) const;

  const TemporalUNetOptions& options() const { return options_; }
  const InputNormalization& normalization() const { return normalization_; }
  void set_normalization(const InputNormalization& normalization);
  // The LQ depth correction's grid (UNetImpl's); undefined without one.
  const torch::Tensor& depth_correction() const { return depth_correction_; }
  void set_depth_correction(const torch::Tensor& grid);

 private:
  TemporalUNetOptions options_;
  torch::Tensor depth_correction_;  // [1,1,rows,cols] or undefined
  InputNormalization normalization_;
  std::vector<torch::nn::Conv2d> enc_conv_, dec_conv_;
  std::vector<ConvLstmCell> enc_lstm_, dec_lstm_;
  std::vector<torch::nn::ConvTranspose2d> upsamplers_;
  torch::nn::Conv2d head_{nullptr};
};
TORCH_MODULE(TemporalUNet);

}  // namespace pairdepth
