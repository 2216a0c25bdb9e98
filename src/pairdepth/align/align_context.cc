#include "pairdepth/align/align_context.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>

#include "pairdepth/util/check.h"

namespace pairdepth {

namespace {

// Depth at a sub-pixel position by bilinear interpolation, refused near depth edges
// (the four neighbours must all be valid and agree within 3 %).
bool LookupDepth(const cv::Mat& depth_m, const Eigen::Vector2d& pixel, double* depth) {
  const int x0 = static_cast<int>(std::floor(pixel.x()));
  const int y0 = static_cast<int>(std::floor(pixel.y()));
  if (x0 < 0 || y0 < 0 || x0 + 1 >= depth_m.cols || y0 + 1 >= depth_m.rows) return false;
  const float d00 = depth_m.at<float>(y0, x0), d01 = depth_m.at<float>(y0, x0 + 1);
  const float d10 = depth_m.at<float>(y0 + 1, x0), d11 = depth_m.at<float>(y0 + 1, x0 + 1);
  const float lo = std::min({d00, d01, d10, d11}), hi = std::max({d00, d01, d10, d11});
  if (!(lo > 0.0f) || hi - lo > 0.03f * lo) return false;
  const double fx = pixel.x() - x0, fy = pixel.y() - y0;
  *depth = (1 - fy) * ((1 - fx) * d00 + fx * d01) + fy * ((1 - fx) * d10 + fx * d11);
  return true;
}

}  // namespace

cv::Mat ContrastNormalized(const cv::Mat& gray, const cv::Mat& valid) {
  THROW_CHECK_EQ(gray.type(), CV_8UC1);
  constexpr double kSigmaPx = 4.0;
  constexpr float kFloor = 2.0f;  // grey levels: flat regions stay flat, not amplified noise
  cv::Mat f;
  gray.convertTo(f, CV_32F);
  // With a mask: valid as 0/1 and its Gaussian sum (the normaliser, blurred once).
  cv::Mat weight, weight_sum;
  if (!valid.empty()) {
    THROW_CHECK_EQ(valid.type(), CV_8UC1);
    THROW_CHECK(valid.size() == gray.size());
    cv::Mat(valid != 0).convertTo(weight, CV_32F, 1.0 / 255.0);
    cv::GaussianBlur(weight, weight_sum, cv::Size(0, 0), kSigmaPx);
    weight_sum = cv::max(weight_sum, 1e-6f);
  }
  // Gaussian mean over the valid pixels (all without a mask).
  const auto local_mean = [&](const cv::Mat& x) {
    cv::Mat m;
    cv::GaussianBlur(weight.empty() ? x : cv::Mat(x.mul(weight)), m, cv::Size(0, 0), kSigmaPx);
    return weight.empty() ? m : cv::Mat(m / weight_sum);
  };
  const cv::Mat mean = local_mean(f);
  const cv::Mat detail = f - mean;
  const cv::Mat variance = local_mean(detail.mul(detail));
  cv::Mat spread;
  cv::sqrt(variance + kFloor * kFloor, spread);
  cv::Mat out;
  cv::Mat(128.0f + 40.0f * detail / spread).convertTo(out, CV_8U);  // ±3.2 spreads in range
  if (!weight.empty()) out.setTo(128, valid == 0);
  return out;
}

WarpOptions SplatOptions() {
  WarpOptions splat;
  splat.splat_radius = 1;
  return splat;
}

bool LiftPixel(const cv::Mat& depth_m, const PinholeCamera& camera, const Eigen::Vector2d& pixel,
               const Rigid3d& target_from_camera, Eigen::Vector3d* point) {
  double d = 0.0;
  if (!LookupDepth(depth_m, pixel, &d)) return false;
  *point = target_from_camera * camera.Unproject(pixel, d);
  return true;
}

bool PairAt(const AlignContext& ctx, size_t i, double time_offset_s, FrameBracket* b) {
  const double t = ctx.lq_times[i];
  if (!ctx.options.time_offset_given) return BracketFrame(ctx.hq_times, t, time_offset_s, b);
  const auto it = std::lower_bound(ctx.hq_times.begin(), ctx.hq_times.end(), t - time_offset_s);
  size_t nearest = 0;
  double gap = std::numeric_limits<double>::infinity();
  for (auto c : {it, it == ctx.hq_times.begin() ? it : it - 1}) {
    if (c == ctx.hq_times.end()) continue;
    const double g = std::abs(t - time_offset_s - *c);
    if (g < gap) {
      gap = g;
      nearest = static_cast<size_t>(c - ctx.hq_times.begin());
    }
  }
  if (!(gap <= ctx.options.max_gap_s)) return false;
  if (BracketFrame(ctx.hq_times, t, time_offset_s, b)) return true;
  b->hq0 = b->hq1 = nearest;
  b->alpha = 0.0;
  return true;
}

Correspondence MakeTriple(const AlignContext& ctx, size_t i, size_t j0, size_t j1,
                          const Eigen::Vector2d& pixel, const Eigen::Vector3d& p0,
                          const Eigen::Vector3d& p1) {
  Correspondence c;
  c.lq_pixel = pixel;
  c.hq_point0 = p0;
  c.hq_point1 = p1;
  c.lq_time_s = ctx.lq_times[i];
  c.hq_time0_s = ctx.hq_times[j0];
  // One HQ frame (p0 == p1): any later time keeps α finite.
  c.hq_time1_s = j1 == j0 ? ctx.hq_times[j0] + 1.0 : ctx.hq_times[j1];
  c.frame = static_cast<int>(i);
  c.hq_frame0 = static_cast<int>(j0);
  c.hq_frame1 = static_cast<int>(j1);
  return c;
}

}  // namespace pairdepth
