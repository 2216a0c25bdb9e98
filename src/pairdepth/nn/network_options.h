#pragma once
// The options of the two networks (unet.h, temporal_unet.h) and the first one's input
// normalisation, without LibTorch: what trainers' and pipelines' options hold, so that
// code above nn/, train/ and infer/ configures the networks without LibTorch headers.

#include <array>
#include <cstdint>

namespace pairdepth {

// Channels of the first-level UNet's input (unet.h lists them).
inline constexpr int64_t kUNetInputChannels = 8;

// Maps raw inputs to the network's range. Stored with the model (model.json
// "normalization"); a trainer may fit it to its data (depth mean/std, colour mean/std).
struct InputNormalization {
  double depth_offset_m = 2.0;                           // subtracted from depth, metres
  double depth_scale_m = 1.0;                            // then divided by this, metres (> 0)
  std::array<double, 3> color_mean = {0.5, 0.5, 0.5};    // RGB, of colour in [0, 1]
  std::array<double, 3> color_std = {0.25, 0.25, 0.25};  // RGB, > 0
  void Check() const;                                    // InputError naming the bad field
  bool operator==(const InputNormalization& other) const;
};

struct UNetOptions {
  int width = 16;          // channels at full resolution; level l has width * 2^l
  int levels = 4;          // downsamplings (the paper: 4); inputs are padded to 2^levels
  bool residual = true;    // predict depth as input depth + correction
  bool batch_norm = true;  // BatchNorm after every 3×3 convolution
  bool fill_holes = true;  // fill LQ holes (FillDepthHoles) before the network and the residual
  // Fill holes inside the mask from the mask's own depth (FillDepthHolesWithinMask).
  // model.json files written before this option existed read as false.
  bool fill_within_mask = true;
  // The LQ sensor's static depth distortion (dataset/depth_correction.h): a grid of
  // inverse-depth offsets over the frame, cols × rows, applied to the LQ depth before the
  // hole fill, the network and the residual (1/z' = 1/z + c). Fitted by the trainer from
  // the training pairs and kept as the buffer "depth_correction" with the weights; 0 × 0 =
  // none (model.json files written before this option read so).
  int depth_correction_cols = 0;
  int depth_correction_rows = 0;
  bool has_depth_correction() const { return depth_correction_cols > 0; }
  void Check() const;  // InputError naming the bad field
  bool operator==(const UNetOptions& other) const;
  int64_t PadMultiple() const { return int64_t{1} << levels; }
};

// Channels of the temporal network's input without the previous-frame channels 9-10
// (temporal_unet.h lists them).
inline constexpr int64_t kTemporalInputChannels = kUNetInputChannels + 1;

struct TemporalUNetOptions {
  int width = 8;         // channels at full resolution; level l has width * 2^l
  int levels = 3;        // downsamplings; inputs are padded to 2^levels
  bool residual = true;  // predict depth as first-level prediction + correction
  // Channels 9-10 (temporal_unet.h). model.json files written before this option existed read as
  // false.
  bool previous_inputs = true;
  // The first level's LQ depth correction (UNetOptions'), applied to the LQ depth channel
  // L sees too, so that both levels see the sensor's depth corrected alike; the grid is
  // the buffer "depth_correction", copied from the stack's U. 0 x 0 = none (model.json
  // files written before this option read so).
  int depth_correction_cols = 0;
  int depth_correction_rows = 0;
  bool has_depth_correction() const { return depth_correction_cols > 0; }
  void Check() const;  // InputError naming the bad field
  int64_t InputChannels() const { return kTemporalInputChannels + (previous_inputs ? 2 : 0); }
  bool operator==(const TemporalUNetOptions& other) const;
  int64_t PadMultiple() const { return int64_t{1} << levels; }
};

}  // namespace pairdepth
