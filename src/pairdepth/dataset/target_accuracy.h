#pragma once
// How good a dataset's targets are, against a reference depth of the LQ view that is
// better than the targets (the simulator's clean depth): the eval program's and the
// tests' figure for the ground-truth builder.

#include <filesystem>
#include <functional>
#include <opencv2/core.hpp>

#include "pairdepth/dataset/dataset.h"

namespace pairdepth {

struct TargetAccuracy {
  size_t frames = 0;         // samples with >= min_pixels compared pixels
  double median_rmse_m = 0;  // of the per-frame RMSEs
  double mean_rmse_m = 0;
  double share_within = 0;    // of frames whose RMSE <= their bound
  double median_bound_m = 0;  // of the per-frame bounds
  double valid_share = 0;     // mean share of mask pixels with a target
  // share_within over the frames whose HQ frame is within 5 ms (|dt_s|, the fine-tuning
  // set): the target is HQ depth from another instant, and a moving figure moves in it.
  size_t frames_5ms = 0;
  double share_within_5ms = 0;
};

// For each sample: RMSE of target − reference over mask pixels where both are valid, and
// the bound sqrt(mean sigma(z)^2) + slack_m over the same pixels (sigma: the HQ sensor's
// noise at the reference depth). Frames with fewer than `min_pixels` are skipped.
TargetAccuracy MeasureTargetAccuracy(
    const std::filesystem::path& dataset_dir, const DatasetManifest& manifest,
    const std::function<cv::Mat(const DatasetSample&)>& reference_depth_m,
    const std::function<double(double)>& sigma_m, double slack_m = 0.002, int min_pixels = 100);

}  // namespace pairdepth
