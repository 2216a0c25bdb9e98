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
  // Gross errors, pooled over every sample: the share of the pixels with both a target and
  // a reference depth (the whole frame, and within the mask) whose target is off by more
  // than gross_relative x the reference depth -- background taken for the subject or the
  // reverse, which the RMSE's median hides.
  size_t compared_pixels = 0, compared_mask_pixels = 0;
  double gross_share = 0, gross_share_mask = 0;
  // gross_share over the samples within 5 ms of their HQ frame: what is left there is the
  // builder's, not the motion of the scene between the two captures.
  double gross_share_5ms = 0;
};

// For each sample: RMSE of target − reference over mask pixels where both are valid, and
// the bound sqrt(mean sigma(z)^2) + slack_m over the same pixels (sigma: the HQ sensor's
// noise at the reference depth). Frames with fewer than `min_pixels` are skipped from
// those figures (not from the gross-error shares, which count every pixel).
TargetAccuracy MeasureTargetAccuracy(
    const std::filesystem::path& dataset_dir, const DatasetManifest& manifest,
    const std::function<cv::Mat(const DatasetSample&)>& reference_depth_m,
    const std::function<double(double)>& sigma_m, double slack_m = 0.002, int min_pixels = 100,
    double gross_relative = 0.1);

}  // namespace pairdepth
