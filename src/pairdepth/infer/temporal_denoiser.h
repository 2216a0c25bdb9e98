#pragma once
// Streaming inference with the full model of the paper (section 5, "Testing"): each LQ
// frame goes through the first-level UNet U, and U's prediction (with the frame's inputs)
// through the second-level temporal network L, which carries its ConvLSTM state from frame
// to frame. The state is a fixed set of tensors per frame size, so memory stays flat over
// any length of recording. It starts afresh at the first frame, when the time since the
// previous frame exceeds the reset gap (a dropped stretch: L has never seen such a jump),
// when time goes backwards, and when the frame size changes.
//
// The model is a stack folder (train/stacking.h): MODELS/U (the first-level UNet trained
// on P1+P2) and MODELS/L (the temporal network trained on U1/U2's out-of-fold predictions).
// Like denoiser.h, this header keeps LibTorch out of its users.

#include <filesystem>
#include <memory>
#include <opencv2/core.hpp>
#include <string>

#include "pairdepth/dataset/mask_settings.h"
#include "pairdepth/infer/denoiser.h"
#include "pairdepth/util/json.h"

namespace pairdepth {

// Whether `folder` is a stack folder (holds U/model.json) rather than a single model.
bool IsStackFolder(const std::filesystem::path& folder);

// The single-frame model a folder stands for: the folder itself, or a stack's U.
std::filesystem::path SingleFrameModelFolder(const std::filesystem::path& folder);

struct TemporalDenoiserOptions {
  DenoiserOptions denoiser;  // device, threads (channels_last applies to U only)
  // Reset L's state when consecutive frames are further apart than this, seconds. 0 = the
  // gap L was trained with (MODELS/L/model.json training.max_step_gap_s).
  double reset_gap_s = 0.0;
};

class TemporalDenoiser {
 public:
  // Loads MODELS/U and MODELS/L. InputError naming the file for a folder that is not a
  // stack with both, or when they do not belong together: L's model.json records the
  // weights checksum of the U it was trained beside (training.stack.U_fnv1a64), which must
  // be MODELS/U's (a U retrained after L needs L retrained too).
  explicit TemporalDenoiser(const std::filesystem::path& stack,
                            const TemporalDenoiserOptions& options = {});
  ~TemporalDenoiser();
  TemporalDenoiser(TemporalDenoiser&&) noexcept;
  TemporalDenoiser& operator=(TemporalDenoiser&&) noexcept;

  // The next frame of the stream, at `timestamp_s` (the recording's clock): inputs as
  // Denoiser::Denoise. Returns L's depth, CV_32FC1 metres, finite, 0 where <= 0 and, when
  // `apply_mask`, outside the mask. If `first_level` is not null it receives U's depth for
  // the frame (same rules). Not thread-safe: one stream per object.
  cv::Mat Next(const cv::Mat& color_bgr, const cv::Mat& depth_m, const cv::Mat& mask,
               double timestamp_s, bool apply_mask, cv::Mat* first_level = nullptr);
  // Forgets the state: the next frame starts a new stream.
  void Reset();

  // Frames since the state last started, and how many times it started (the first frame
  // counts).
  size_t frames_in_stream() const;
  size_t streams() const;
  // Bytes of L's state now (flat over a stream of one frame size).
  size_t StateBytes() const;
  double reset_gap_s() const;
  // The median time between L's training samples (MODELS/L/model.json
  // training.median_sample_interval_s; 0 when the model does not record it).
  double trained_sample_interval_s() const;

  const std::filesystem::path& stack_folder() const;
  // U's training mask (the stack's members share the dataset's).
  const MaskSettings& training_mask() const;
  const std::string& device() const;
  // Provenance: the stack folder and both members' identities (as Denoiser::ModelSummary).
  Json ModelSummary() const;
  // Floating-point operations of U and L on one height×width frame.
  double ForwardFlops(int height, int width) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// A warning when a recording's median frame interval is far from the one L trained on
// (outside [0.7, 1.4] x), else "". L learns how much to trust the frames before from how far
// apart they were in training: one trained on every second frame (build-dataset
// --frame-stride 2) and fed every frame averages over half the time it learnt to, and
// measurably less well than one trained on every frame. 0 for either interval: "".
std::string TemporalRateWarning(double trained_interval_s, double recording_interval_s);

// DenoiseRecording (denoiser.h) with the full model: the frames in order through one
// stream. denoise.json records "temporal": true, the reset gap, the number of streams and
// both sample intervals ("sample_interval_s": {"trained", "recording"}); a
// TemporalRateWarning is logged.
DenoiseReport DenoiseRecordingTemporal(TemporalDenoiser& denoiser, const Recording& in,
                                       const std::filesystem::path& out,
                                       const DenoiseOptions& options);

}  // namespace pairdepth
