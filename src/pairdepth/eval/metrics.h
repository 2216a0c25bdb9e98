#pragma once
// Depth-error metrics for evaluation (paper section 6, Table 1), on masked valid pixels.
//
// All depth is CV_32FC1 metres, NaN-free, 0 = no measurement; masks are CV_8UC1, non-zero
// = scored (an empty mask scores every pixel).
//
// For one frame with prediction P, target T and mask M:
//   reference pixels  R = { p : T(p) > 0, M(p) set }          (where an answer is known)
//   scored pixels     S = { p ∈ R : P(p) > 0 }                 (where the method answered)
//   coverage          |S| / |R|   — a method cannot look better by leaving holes unscored
//                                  without this share showing it
//   e(p) = |P(p) − T(p)| over S, and
//   RMSE = sqrt(mean e²) (metrics/depth_error.h FrameRmseM), MAE = mean e, median e,
//   bands: the shares of S with e in [0, 10), [10, 20), [20, ∞) mm (edges configurable),
//   gross errors: the pixels of S with e > gross_relative · T (10 %: the other surface,
//   not noise -- a background painted into the subject, a hole filled with a wall),
//   by distance: per bin of T (0.5 m wide by default) the pixel count, Σe² and gross count.
// Across frames (AggregateFrameMetrics): RMSE, MAE, median and coverage are the mean of the
// per-frame values over frames with |S| > 0 (the paper's "MSE (mm)" is this mean per-frame
// RMSE); the bands, the distance-bin RMSE and the pooled RMSE pool the pixels of all frames.
//
// Temporal flicker between two consecutive samples (t−1, t) of one sequence:
//   static pixels F = { p : T_t(p) > 0, T_{t−1}(p) > 0, M_t(p), M_{t−1}(p) set,
//                           |T_t(p) − T_{t−1}(p)| < static_threshold_m,
//                           P_t(p) > 0, P_{t−1}(p) > 0 }
//   flicker = mean over F of |P_t(p) − P_{t−1}(p)|
// i.e. how much the prediction moves where the reference says the surface stood still.
// Across pairs: the mean of the per-pair values over pairs with |F| > 0.

#include <cstddef>
#include <opencv2/core.hpp>
#include <optional>
#include <vector>

#include "pairdepth/util/json.h"

namespace pairdepth {

struct MetricsOptions {
  // Upper edges of the error bands, mm, increasing; the last band is open. {10, 20} gives
  // [0, 10), [10, 20), [20, ∞).
  std::vector<double> band_edges_mm = {10.0, 20.0};
  // Width of the bins of target depth for the RMSE by distance, metres (bin k covers
  // [k·w, (k+1)·w)).
  double distance_bin_m = 0.5;
  // A pixel is static between two frames when the target moved by less than this, metres.
  double static_threshold_m = 0.005;
  // A gross error: e > gross_relative x the target depth.
  double gross_relative = 0.1;

  // Throws InputError naming the bad field.
  void Check() const;
};

// The metrics of one frame and the sums that pooled aggregates need.
struct FrameMetrics {
  size_t reference_pixels = 0;  // |R|
  size_t pixels = 0;            // |S|
  double coverage = 0.0;        // |S| / |R|; 0 when R is empty
  // Over S; nullopt / 0 when S is empty.
  std::optional<double> rmse_m;
  double mae_m = 0.0;
  double median_m = 0.0;
  double sum_sq_m2 = 0.0;                // Σ e² (pooled RMSE)
  std::vector<size_t> band_pixels;       // per band (band_edges_mm.size() + 1)
  size_t gross_pixels = 0;               // of S with e > gross_relative x target
  std::vector<size_t> bin_pixels;        // per distance bin, as many bins as the farthest needs
  std::vector<double> bin_sum_sq_m2;     // per distance bin, Σ e²
  std::vector<size_t> bin_gross_pixels;  // per distance bin, gross errors
};

// Metrics of prediction `pred_m` against `target_m` on `mask` (see the top of the file).
// pred_m, target_m: CV_32FC1 of one size; mask: empty or CV_8UC1 of that size.
FrameMetrics ComputeFrameMetrics(const cv::Mat& pred_m, const cv::Mat& target_m,
                                 const cv::Mat& mask, const MetricsOptions& options = {});

// Flicker of one consecutive pair; `pixel_count` receives |F|. nullopt when F is empty.
std::optional<double> FrameFlickerM(const cv::Mat& prev_pred_m, const cv::Mat& pred_m,
                                    const cv::Mat& prev_target_m, const cv::Mat& target_m,
                                    const cv::Mat& prev_mask, const cv::Mat& mask,
                                    const MetricsOptions& options = {},
                                    size_t* pixel_count = nullptr);

// One distance bin of the aggregate.
struct DistanceBin {
  double min_m = 0.0, max_m = 0.0;  // [min_m, max_m) of target depth
  size_t pixels = 0;
  std::optional<double> rmse_m;  // pooled over the bin's pixels of every frame
  size_t gross_pixels = 0;       // of them with a gross error
};

// A method's metrics over a set of frames.
struct AggregateMetrics {
  size_t frames = 0;         // frames given
  size_t scored_frames = 0;  // frames with |S| > 0 (the ones averaged)
  size_t pixels = 0;         // Σ |S|
  size_t reference_pixels = 0;
  // Means of per-frame values over scored frames; nullopt when none.
  std::optional<double> rmse_m;  // the paper's "MSE (mm)", in metres
  std::optional<double> mae_m;
  std::optional<double> median_m;
  double coverage = 0.0;                // mean per-frame coverage over frames with |R| > 0
  double pooled_coverage = 0.0;         // Σ|S| / Σ|R|
  std::optional<double> pooled_rmse_m;  // sqrt(Σ e² / Σ |S|)
  std::vector<double> band_shares;      // Σ band pixels / Σ |S|, per band
  size_t gross_pixels = 0;              // Σ over frames
  double gross_share = 0.0;             // Σ gross pixels / Σ |S|
  std::vector<DistanceBin> distance_bins;
  // Flicker: mean over consecutive pairs with |F| > 0.
  std::optional<double> flicker_m;
  size_t flicker_pairs = 0;
  size_t flicker_pixels = 0;
};

// Aggregates per-frame metrics and per-pair flicker values (nullopt pairs skipped).
AggregateMetrics AggregateFrameMetrics(const std::vector<FrameMetrics>& frames,
                                       const std::vector<std::optional<double>>& flicker_m,
                                       const std::vector<size_t>& flicker_pixels,
                                       const MetricsOptions& options = {});

// {"frames", "scored_frames", "pixels", "reference_pixels", "rmse_mm", "mae_mm",
//  "median_mm", "coverage", "pooled_coverage", "pooled_rmse_mm", "bands": [{"min_mm",
//  "max_mm" (null = open), "share"}], "gross_pixels", "gross_share", "distance_bins":
//  [{"min_m", "max_m", "pixels", "rmse_mm", "gross_share"}], "flicker_mm", "flicker_pairs",
//  "flicker_pixels"}; absent values are null.
Json AggregateMetricsToJson(const AggregateMetrics& metrics, const MetricsOptions& options);

}  // namespace pairdepth
