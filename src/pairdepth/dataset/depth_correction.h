#pragma once
// The LQ sensor's static depth distortion, fitted from the pairs (docs/training.md, "The
// depth correction"): a smooth per-pixel offset of inverse depth that the first-level
// model applies to the LQ depth before the network sees it,
//
//   1 / z_corrected = 1 / z + c(x, y)      i.e.  z_corrected = z / (1 + c(x, y) z)
//
// c is a grid of cols × rows cells over the whole frame, sampled bilinearly at pixel
// centres (OpenCV's INTER_LINEAR resize, PyTorch's grid_sample with align_corners=false and
// border padding: the same field). Why this form: a triangulating sensor measures disparity
// d = f b / z, and its calibration errors (a projector/camera baseline or focal-length
// error, a pattern that shifted with temperature, lens distortion left in the disparity
// map) are offsets of disparity that vary smoothly over the image and not with depth:
// constant in inverse depth, so a depth error that grows as z². Kinect v1 and other
// structured-light sensors have exactly this (Smisek et al. 2011, Herrera et al. 2012 "a
// spatially varying disparity distortion"; Teichman et al. 2013 fit a per-pixel depth
// multiplier from the data alone). A network sees the depth, the colour and its position;
// learning a fixed random field of the device from the XY channels costs it capacity and
// steps it does not have (docs/training.md: the small UNet left half the far-range bias),
// while the field is a plain robust average of (1/target − 1/LQ) over the training pairs.
//
// The fit: every `pixel_stride`-th pixel of every pair where both depths are valid and the
// inverse-depth residual is below `max_residual_per_m` (gross disagreements: edges,
// background through gaps) adds its residual to its cell; each cell keeps a reservoir of
// at most `max_values_per_cell` residuals (deterministic: a seeded generator, the pairs'
// order). A cell's value is the trimmed mean (within 2.5 MADs of its median) shrunk towards
// the whole frame's median by n / (n + prior_values), so a cell the subject seldom covers
// stays near the global offset instead of taking its few pixels' noise.

#include <cstdint>
#include <opencv2/core.hpp>
#include <random>
#include <vector>

#include "pairdepth/util/json.h"

namespace pairdepth {

struct DepthCorrectionOptions {
  int cell_px = 16;  // cells of about this many pixels a side of the fitted frames
  int pixel_stride = 2;
  double max_residual_per_m = 0.05;  // |1/target − 1/LQ| gate, 1/m (20 cm at 2 m)
  int max_values_per_cell = 4096;
  double prior_values = 100;
  uint64_t seed = 1;
  void Check() const;  // InputError naming the bad field
};

struct DepthCorrection {
  cv::Mat inverse_offset_per_m;    // CV_32FC1 rows × cols, c of the header; empty = none
  double global_offset_per_m = 0;  // the whole frame's median residual (what cells shrink to)
  size_t pairs = 0;                // depth pairs fitted
  size_t values = 0;               // pixels that entered the fit
  bool empty() const { return inverse_offset_per_m.empty(); }
  int cols() const { return inverse_offset_per_m.cols; }
  int rows() const { return inverse_offset_per_m.rows; }
  // The depth change the field makes at depth z, RMS over the cells, metres (≈ rms(c) z²).
  double RmsChangeAtM(double z_m) const;
  Json Summary() const;  // what model.json's training section records
};

// The grid's cell count for frames of `frame`: ceil(width / cell_px) × ceil(height / cell_px).
cv::Size DepthCorrectionGrid(const cv::Size& frame, int cell_px);

class DepthCorrectionFitter {
 public:
  DepthCorrectionFitter(const DepthCorrectionOptions& options, const cv::Size& grid);
  // One pair: LQ depth and its target, CV_32FC1 metres (0 = none), the same size (any
  // size: the grid spans the frame).
  void Add(const cv::Mat& lq_depth_m, const cv::Mat& target_depth_m);
  DepthCorrection Fit() const;

 private:
  DepthCorrectionOptions options_;
  cv::Size grid_;
  std::vector<std::vector<float>> cells_;
  std::vector<uint64_t> seen_;  // residuals offered to each cell (reservoir sampling)
  std::mt19937_64 rng_;
  size_t pairs_ = 0, values_ = 0;
};

// The field at every pixel of a frame of `frame` (CV_32FC1, 1/m), and the corrected depth
// (holes stay 0; 1 + c z is clamped at 0.5 so no depth changes sign or blows up).
cv::Mat DepthCorrectionField(const DepthCorrection& correction, const cv::Size& frame);
cv::Mat ApplyDepthCorrection(const cv::Mat& depth_m, const DepthCorrection& correction);

}  // namespace pairdepth
