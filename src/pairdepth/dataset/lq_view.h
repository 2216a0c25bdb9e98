#pragma once
// LQ colour in the LQ depth camera's view: what the dataset stores as a sample's lq_color
// and what the denoiser feeds the network at inference, so both see the same input.
//
// Three cases, decided once from the recording's metadata:
//   - registered (colour and depth share one camera): the colour as is;
//   - the colour camera is the depth camera at another resolution (identity
//     color_from_depth, same intrinsics up to scale): resized to the depth size (INTER_AREA);
//   - otherwise: resampled through the LQ depth (each depth pixel's point projected into
//     the colour camera and sampled bilinearly); pixels without depth are 0.

#include <opencv2/core.hpp>

#include "pairdepth/io/recording.h"
#include "pairdepth/warp/warp.h"

namespace pairdepth {

enum class LqColorMode { kAsIs, kResize, kWarp };

// Which of the three cases `lq`'s cameras are.
LqColorMode LqColorModeFor(const RecordingMetadata& lq);

// Keeps the depth camera's precomputed rays for a stream of frames. InDepthView() is const
// and may run on many threads at once.
class LqColorRegistration {
 public:
  explicit LqColorRegistration(const RecordingMetadata& lq);
  // color: CV_8UC3 of the colour camera's size; depth_m: CV_32FC1 of the depth camera's.
  // Returns CV_8UC3 of the depth camera's size (the input itself in the as-is case).
  cv::Mat InDepthView(const cv::Mat& color, const cv::Mat& depth_m) const;
  LqColorMode mode() const { return mode_; }

 private:
  RecordingMetadata lq_;
  LqColorMode mode_ = LqColorMode::kAsIs;
  DepthWarper depth_to_color_;
};

// One-off convenience over LqColorRegistration.
cv::Mat LqColorInDepthView(const RecordingMetadata& lq, const cv::Mat& color,
                           const cv::Mat& depth_m);

}  // namespace pairdepth
