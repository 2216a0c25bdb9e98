#pragma once
// Image comparisons for the readers' tests (linked into tests only).

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <opencv2/core.hpp>

namespace pairdepth {

// Mean absolute difference of two CV_8UC3 images, over pixels and channels.
inline double MeanAbsDifference(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat diff;
  cv::absdiff(a, b, diff);
  const cv::Scalar mean = cv::mean(diff);
  return (mean[0] + mean[1] + mean[2]) / 3.0;
}

// Depth in metres (CV_32FC1) equals millimetres (CV_16UC1) exactly, pixel for pixel.
inline void ExpectDepthEqual(const cv::Mat& depth_m, const cv::Mat& expected_mm) {
  ASSERT_EQ(depth_m.type(), CV_32FC1);
  ASSERT_EQ(depth_m.size(), expected_mm.size());
  for (int y = 0; y < depth_m.rows; ++y) {
    for (int x = 0; x < depth_m.cols; ++x) {
      const long units = std::lround(depth_m.at<float>(y, x) * 1000.0);
      ASSERT_EQ(units, expected_mm.at<uint16_t>(y, x)) << "pixel " << x << "," << y;
    }
  }
}

}  // namespace pairdepth
