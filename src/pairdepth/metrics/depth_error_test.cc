#include "pairdepth/metrics/depth_error.h"

#include <gtest/gtest.h>

#include <cmath>

namespace pairdepth {
namespace {

TEST(FrameRmse, HandComputedValues) {
  // pred - target on the scored pixels: 0.1, -0.2 (the others are excluded).
  cv::Mat pred = (cv::Mat_<float>(2, 3) << 1.1f, 1.8f, 5.0f, 0.0f, 2.0f, 9.0f);
  cv::Mat target = (cv::Mat_<float>(2, 3) << 1.0f, 2.0f, 0.0f, 3.0f, 2.5f, 1.0f);
  cv::Mat mask = (cv::Mat_<uchar>(2, 3) << 1, 255, 1, 1, 0, 0);
  size_t count = 0;
  // (0,2): no target; (1,0): no prediction; (1,1), (1,2): masked out.
  const std::optional<double> rmse = FrameRmseM(pred, target, mask, &count);
  ASSERT_TRUE(rmse);
  EXPECT_EQ(count, 2u);
  EXPECT_NEAR(*rmse, std::sqrt((0.01 + 0.04) / 2.0), 1e-7);
  // Without a mask (1,1) and (1,2) count too: errors 0.1, -0.2, -0.5, 8.
  EXPECT_NEAR(*FrameRmseM(pred, target), std::sqrt((0.01 + 0.04 + 0.25 + 64.0) / 4.0), 1e-6);
  // No scored pixel: skipped.
  EXPECT_FALSE(FrameRmseM(pred, target, cv::Mat::zeros(2, 3, CV_8UC1), &count));
  EXPECT_EQ(count, 0u);
  EXPECT_NEAR(*MeanFrameRmseM({0.01, std::nullopt, 0.03}), 0.02, 1e-12);
  EXPECT_FALSE(MeanFrameRmseM({std::nullopt}));
}

}  // namespace
}  // namespace pairdepth
