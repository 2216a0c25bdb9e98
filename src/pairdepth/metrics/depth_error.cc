#include "pairdepth/metrics/depth_error.h"

#include <cmath>

#include "pairdepth/util/check.h"

namespace pairdepth {

std::optional<double> FrameRmseM(const cv::Mat& pred_m, const cv::Mat& target_m,
                                 const cv::Mat& mask, size_t* pixel_count) {
  THROW_CHECK_EQ(pred_m.type(), CV_32FC1);
  THROW_CHECK_EQ(target_m.type(), CV_32FC1);
  THROW_CHECK_EQ(pred_m.size(), target_m.size());
  if (!mask.empty()) {
    THROW_CHECK_EQ(mask.type(), CV_8UC1);
    THROW_CHECK_EQ(mask.size(), target_m.size());
  }
  double sum_sq = 0.0;
  size_t count = 0;
  for (int y = 0; y < target_m.rows; ++y) {
    const float* p = pred_m.ptr<float>(y);
    const float* t = target_m.ptr<float>(y);
    const uchar* m = mask.empty() ? nullptr : mask.ptr<uchar>(y);
    for (int x = 0; x < target_m.cols; ++x) {
      if (t[x] > 0.0f && p[x] > 0.0f && (m == nullptr || m[x] != 0)) {
        const double e = static_cast<double>(p[x]) - static_cast<double>(t[x]);
        sum_sq += e * e;
        ++count;
      }
    }
  }
  if (pixel_count != nullptr) *pixel_count = count;
  if (count == 0) return std::nullopt;
  return std::sqrt(sum_sq / static_cast<double>(count));
}

std::optional<double> MeanFrameRmseM(const std::vector<std::optional<double>>& frame_rmse_m) {
  double sum = 0.0;
  size_t count = 0;
  for (const auto& value : frame_rmse_m) {
    if (!value) continue;
    sum += *value;
    ++count;
  }
  if (count == 0) return std::nullopt;
  return sum / static_cast<double>(count);
}

}  // namespace pairdepth
