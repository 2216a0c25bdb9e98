#pragma once
// Dense optical flow between consecutive colour frames, and warping an image of the
// previous frame into the current one: the motion compensation of the temporal model L
// (nn/temporal_unet.h) and of the temporal oracle (bench/eval_unet.cc).
//
// The flow is OpenCV's DIS (Kroeger et al. 2016, cv::DISOpticalFlow): fast enough to run
// beside the networks on a CPU (a few ms at 640x480 with the "fast" preset) and dense,
// which the recurrent state needs. We do not write our own: DIS is the standard CPU
// method, and its failure modes (textureless regions fall back to the coarse level's
// motion) are the ones a recurrent network tolerates.
//
// Convention: BackwardFlow(previous, current) is CV_32FC2 at the current frame's size; at
// pixel x of the current frame it holds the offset d such that the current pixel x shows
// what the previous frame showed at x + d. WarpToCurrent(previous_image, flow) samples the
// previous image there, so the result lines up with the current frame.

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace pairdepth {

struct FlowOptions {
  // DIS preset: 0 ultrafast, 1 fast, 2 medium (cv::DISOpticalFlow::PRESET_*).
  int preset = 1;
  // The flow is computed on images downscaled by this factor (1 = full size) and scaled
  // back up: flow is smooth, and a factor of 2 makes it 3-4x cheaper.
  int downscale = 2;
  void Check() const;  // InputError naming the bad field
};

// Backward flow (above) from BGR or grey 8-bit images of one size. InputError for images
// of different sizes or types.
cv::Mat BackwardFlow(const cv::Mat& previous, const cv::Mat& current,
                     const FlowOptions& options = {});

// `previous_image` (any type with <= 4 channels) sampled at x + flow(x) for every pixel x
// of the current frame: INTER_NEAREST keeps depth values and masks unblended,
// INTER_LINEAR suits features. Pixels whose source lies outside the previous image are 0.
cv::Mat WarpToCurrent(const cv::Mat& previous_image, const cv::Mat& flow,
                      int interpolation = cv::INTER_NEAREST);

}  // namespace pairdepth
