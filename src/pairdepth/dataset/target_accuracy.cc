#include "pairdepth/dataset/target_accuracy.h"

#include <algorithm>
#include <cmath>
#include <mutex>

#include "pairdepth/util/check.h"
#include "pairdepth/util/parallel.h"

namespace pairdepth {

namespace {

// One sample's figures, before they are pooled over the dataset.
struct FrameAccuracy {
  bool used = false;  // >= min_pixels compared in the mask: counts in the RMSE figures
  double rmse = 0, bound = 0, valid_share = 0, dt_s = 0;
  // Pixels with a target and a reference (the frame, the mask) and those grossly off.
  size_t compared = 0, compared_mask = 0, gross = 0, gross_mask = 0;
};

// The figures of one sample's target (im.target_depth_m) against `reference` (CV_32FC1
// metres, the target's size); dt_s is the sample's.
FrameAccuracy MeasureFrame(const SampleImages& im, const cv::Mat& reference, double dt_s,
                           const std::function<double(double)>& sigma_m, double slack_m,
                           int min_pixels, double gross_relative) {
  double se = 0.0, bound_sq = 0.0;
  int n = 0, in_mask = 0, with_target = 0;
  FrameAccuracy f;
  f.dt_s = dt_s;
  const float gross = static_cast<float>(gross_relative);
  for (int y = 0; y < reference.rows; ++y) {
    const uint8_t* m = im.mask.ptr<uint8_t>(y);
    const float* t = im.target_depth_m.ptr<float>(y);
    const float* r = reference.ptr<float>(y);
    for (int x = 0; x < reference.cols; ++x) {
      if (t[x] > 0.0f && r[x] > 0.0f) {
        const bool off = std::abs(t[x] - r[x]) > gross * r[x];
        ++f.compared;
        f.gross += off;
        if (m[x]) {
          ++f.compared_mask;
          f.gross_mask += off;
        }
      }
      if (!m[x]) continue;
      ++in_mask;
      if (t[x] <= 0.0f) continue;
      ++with_target;
      if (r[x] <= 0.0f) continue;
      const double e = static_cast<double>(t[x]) - r[x];
      se += e * e;
      const double sigma = sigma_m(r[x]);
      bound_sq += sigma * sigma;
      ++n;
    }
  }
  if (in_mask == 0 || n < min_pixels) return f;
  f.used = true;
  f.rmse = std::sqrt(se / n);
  f.bound = std::sqrt(bound_sq / n) + slack_m;
  f.valid_share = static_cast<double>(with_target) / in_mask;
  return f;
}

// The gross-error shares, pooled over the pixels of every frame (used or not).
void PoolGrossErrors(const std::vector<FrameAccuracy>& frames, TargetAccuracy* a) {
  size_t gross = 0, gross_mask = 0, gross_5ms = 0, compared_5ms = 0;
  for (const FrameAccuracy& f : frames) {
    if (std::abs(f.dt_s) <= 0.005) {
      gross_5ms += f.gross;
      compared_5ms += f.compared;
    }
    a->compared_pixels += f.compared;
    a->compared_mask_pixels += f.compared_mask;
    gross += f.gross;
    gross_mask += f.gross_mask;
  }
  if (a->compared_pixels > 0) a->gross_share = static_cast<double>(gross) / a->compared_pixels;
  if (compared_5ms > 0) a->gross_share_5ms = static_cast<double>(gross_5ms) / compared_5ms;
  if (a->compared_mask_pixels > 0) {
    a->gross_share_mask = static_cast<double>(gross_mask) / a->compared_mask_pixels;
  }
}

// The RMSE figures over the used frames: medians, mean, the shares within their bounds.
void SummarizeRmse(const std::vector<FrameAccuracy>& frames, TargetAccuracy* a) {
  std::vector<double> rmses, bounds;
  double valid = 0.0, within = 0.0;
  for (const FrameAccuracy& f : frames) {
    if (!f.used) continue;
    rmses.push_back(f.rmse);
    bounds.push_back(f.bound);
    valid += f.valid_share;
    within += f.rmse <= f.bound;
    if (std::abs(f.dt_s) <= 0.005) {
      ++a->frames_5ms;
      a->share_within_5ms += f.rmse <= f.bound;
    }
  }
  if (a->frames_5ms > 0) a->share_within_5ms /= a->frames_5ms;
  a->frames = rmses.size();
  if (rmses.empty()) return;
  for (double r : rmses) a->mean_rmse_m += r / rmses.size();
  std::sort(rmses.begin(), rmses.end());
  std::sort(bounds.begin(), bounds.end());
  a->median_rmse_m = rmses[rmses.size() / 2];
  a->median_bound_m = bounds[bounds.size() / 2];
  a->share_within = within / a->frames;
  a->valid_share = valid / a->frames;
}

}  // namespace

TargetAccuracy MeasureTargetAccuracy(
    const std::filesystem::path& dataset_dir, const DatasetManifest& manifest,
    const std::function<cv::Mat(const DatasetSample&)>& reference_depth_m,
    const std::function<double(double)>& sigma_m, double slack_m, int min_pixels,
    double gross_relative) {
  std::vector<FrameAccuracy> frames(manifest.samples.size());
  ParallelFor(0, frames.size(), [&](size_t k) {
    const DatasetSample& s = manifest.samples[k];
    const SampleImages im = LoadSample(dataset_dir, manifest, s);
    const cv::Mat reference = reference_depth_m(s);
    THROW_CHECK(reference.type() == CV_32FC1 && reference.size() == im.target_depth_m.size());
    frames[k] = MeasureFrame(im, reference, s.dt_s, sigma_m, slack_m, min_pixels, gross_relative);
  });
  TargetAccuracy a;
  PoolGrossErrors(frames, &a);
  SummarizeRmse(frames, &a);
  return a;
}

}  // namespace pairdepth
