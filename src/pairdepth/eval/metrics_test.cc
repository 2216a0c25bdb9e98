#include "pairdepth/eval/metrics.h"

#include <gtest/gtest.h>

#include <cmath>

#include "pairdepth/metrics/depth_error.h"
#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

cv::Mat Row(std::initializer_list<float> values) {
  cv::Mat m(1, static_cast<int>(values.size()), CV_32FC1);
  int i = 0;
  for (float v : values) m.at<float>(0, i++) = v;
  return m;
}

cv::Mat MaskRow(std::initializer_list<int> values) {
  cv::Mat m(1, static_cast<int>(values.size()), CV_8UC1);
  int i = 0;
  for (int v : values) m.at<uchar>(0, i++) = static_cast<uchar>(v);
  return m;
}

constexpr double kMm = 1e-3;
constexpr double kTolM = 2e-7;  // float storage of the inputs

// Target hole, a masked-out pixel and a prediction hole; errors 4, 15 and 30 mm.
struct FirstFrame {
  cv::Mat target = Row({1.0f, 2.0f, 0.0f, 1.6f, 0.7f, 3.0f});
  cv::Mat pred = Row({1.004f, 2.015f, 1.5f, 0.0f, 0.6f, 3.03f});
  cv::Mat mask = MaskRow({255, 255, 255, 255, 0, 255});
};

TEST(Metrics, FrameMetricsMatchHandComputedValues) {
  const FirstFrame f;
  const FrameMetrics m = ComputeFrameMetrics(f.pred, f.target, f.mask);
  EXPECT_EQ(m.reference_pixels, 4u);  // target > 0 and mask set
  EXPECT_EQ(m.pixels, 3u);            // ... and a prediction
  EXPECT_DOUBLE_EQ(m.coverage, 0.75);
  ASSERT_TRUE(m.rmse_m);
  EXPECT_NEAR(*m.rmse_m, std::sqrt((16.0 + 225.0 + 900.0) / 3.0) * kMm, kTolM);
  EXPECT_NEAR(m.mae_m, 49.0 / 3.0 * kMm, kTolM);
  EXPECT_NEAR(m.median_m, 15.0 * kMm, kTolM);
  EXPECT_EQ(m.band_pixels, (std::vector<size_t>{1, 1, 1}));
  // 0.5 m bins: 1.0 m -> bin 2, 2.0 m -> bin 4, 3.0 m -> bin 6.
  ASSERT_EQ(m.bin_pixels.size(), 7u);
  EXPECT_EQ(m.bin_pixels, (std::vector<size_t>{0, 0, 1, 0, 1, 0, 1}));
  EXPECT_NEAR(m.bin_sum_sq_m2[6], 900.0 * kMm * kMm, 1e-8);
  // The same RMSE as the filter search's objective.
  EXPECT_DOUBLE_EQ(*m.rmse_m, *FrameRmseM(f.pred, f.target, f.mask));
}

TEST(Metrics, LeavingHolesLowersCoverageNotTheScoredSet) {
  const FirstFrame f;
  // Keep only the best pixel: lower RMSE, but the coverage tells.
  cv::Mat sparse = Row({1.004f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f});
  const FrameMetrics m = ComputeFrameMetrics(sparse, f.target, f.mask);
  EXPECT_EQ(m.reference_pixels, 4u);
  EXPECT_EQ(m.pixels, 1u);
  EXPECT_DOUBLE_EQ(m.coverage, 0.25);
  EXPECT_NEAR(*m.rmse_m, 4.0 * kMm, kTolM);
}

TEST(Metrics, EmptyFrameHasNoError) {
  const cv::Mat zero = cv::Mat::zeros(2, 2, CV_32FC1);
  const FrameMetrics m = ComputeFrameMetrics(zero, zero, cv::Mat());
  EXPECT_EQ(m.pixels, 0u);
  EXPECT_FALSE(m.rmse_m);
  EXPECT_EQ(m.coverage, 0.0);
}

TEST(Metrics, AggregateAveragesFramesAndPoolsBandsAndBins) {
  const FirstFrame f;
  // Second frame: errors 2 and 6 mm at 1.2 m, no mask.
  const cv::Mat target2 = Row({1.2f, 1.2f});
  const cv::Mat pred2 = Row({1.202f, 1.194f});
  const std::vector<FrameMetrics> frames = {ComputeFrameMetrics(f.pred, f.target, f.mask),
                                            ComputeFrameMetrics(pred2, target2, cv::Mat()),
                                            ComputeFrameMetrics(Row({0.0f}), Row({0.0f}), {})};
  EXPECT_NEAR(frames[1].median_m, 4.0 * kMm, kTolM);  // even count: mean of 2 and 6
  const AggregateMetrics a =
      AggregateFrameMetrics(frames, {15.0 * kMm, std::nullopt, 5.0 * kMm}, {2, 0, 4});
  EXPECT_EQ(a.frames, 3u);
  EXPECT_EQ(a.scored_frames, 2u);
  EXPECT_EQ(a.pixels, 5u);
  const double rmse1 = std::sqrt(1141.0 / 3.0), rmse2 = std::sqrt(20.0);
  EXPECT_NEAR(*a.rmse_m, (rmse1 + rmse2) / 2 * kMm, 1e-6);  // mean per-frame RMSE
  EXPECT_NEAR(*a.pooled_rmse_m, std::sqrt(1181.0 / 5.0) * kMm, 1e-6);
  EXPECT_NEAR(*a.mae_m, (49.0 / 3.0 + 4.0) / 2 * kMm, 1e-6);
  EXPECT_NEAR(*a.median_m, (15.0 + 4.0) / 2 * kMm, 1e-6);
  EXPECT_NEAR(a.coverage, (0.75 + 1.0) / 2, 1e-12);
  EXPECT_NEAR(a.pooled_coverage, 5.0 / 6.0, 1e-12);
  ASSERT_EQ(a.band_shares.size(), 3u);
  EXPECT_NEAR(a.band_shares[0], 0.6, 1e-12);
  EXPECT_NEAR(a.band_shares[1], 0.2, 1e-12);
  EXPECT_NEAR(a.band_shares[2], 0.2, 1e-12);
  // Bins from the first holding a pixel (2: [1.0, 1.5) m) to the last (6: [3.0, 3.5) m).
  ASSERT_EQ(a.distance_bins.size(), 5u);
  EXPECT_DOUBLE_EQ(a.distance_bins[0].min_m, 1.0);
  EXPECT_DOUBLE_EQ(a.distance_bins[0].max_m, 1.5);
  EXPECT_EQ(a.distance_bins[0].pixels, 3u);  // 4 mm, 2 mm, 6 mm
  EXPECT_NEAR(*a.distance_bins[0].rmse_m, std::sqrt(56.0 / 3.0) * kMm, 1e-6);
  EXPECT_FALSE(a.distance_bins[1].rmse_m);
  EXPECT_NEAR(*a.distance_bins[4].rmse_m, 30.0 * kMm, 1e-6);
  // Flicker: mean over the pairs that have static pixels.
  EXPECT_NEAR(*a.flicker_m, 10.0 * kMm, 1e-12);
  EXPECT_EQ(a.flicker_pairs, 2u);
  EXPECT_EQ(a.flicker_pixels, 6u);

  const Json json = AggregateMetricsToJson(a, MetricsOptions{});
  EXPECT_NEAR(json["rmse_mm"].get<double>(), (rmse1 + rmse2) / 2, 1e-3);
  EXPECT_TRUE(json["bands"][2]["max_mm"].is_null());
  EXPECT_EQ(json["bands"][1]["min_mm"].get<double>(), 10.0);
  EXPECT_TRUE(json["distance_bins"][1]["rmse_mm"].is_null());
}

TEST(Metrics, FlickerCountsOnlyStaticValidPixels) {
  // Pixel 0 static (target moved 2 mm), 1 moving (200 mm), 2 static (4 mm), 3 no previous target.
  const cv::Mat t0 = Row({1.0f, 1.0f, 2.0f, 0.0f});
  const cv::Mat t1 = Row({1.002f, 1.2f, 2.004f, 1.0f});
  const cv::Mat p0 = Row({1.01f, 1.1f, 2.0f, 1.0f});
  const cv::Mat p1 = Row({1.0f, 1.3f, 2.02f, 1.0f});
  size_t n = 0;
  std::optional<double> flicker = FrameFlickerM(p0, p1, t0, t1, cv::Mat(), cv::Mat(), {}, &n);
  ASSERT_TRUE(flicker);
  EXPECT_EQ(n, 2u);
  EXPECT_NEAR(*flicker, 15.0 * kMm, 1e-6);  // (10 + 20) / 2 mm
  // Masked out in the current frame: only pixel 0 remains.
  flicker = FrameFlickerM(p0, p1, t0, t1, cv::Mat(), MaskRow({255, 255, 0, 255}), {}, &n);
  EXPECT_EQ(n, 1u);
  EXPECT_NEAR(*flicker, 10.0 * kMm, 1e-6);
  // A stricter static threshold leaves nothing.
  MetricsOptions strict;
  strict.static_threshold_m = 0.001;
  EXPECT_FALSE(FrameFlickerM(p0, p1, t0, t1, cv::Mat(), cv::Mat(), strict, &n));
  EXPECT_EQ(n, 0u);
  // A prediction that holds still has no flicker.
  EXPECT_NEAR(*FrameFlickerM(p0, p0, t0, t1, cv::Mat(), cv::Mat()), 0.0, 1e-12);
}

TEST(Metrics, OptionsCheckNamesTheField) {
  MetricsOptions options;
  options.band_edges_mm = {20, 10};
  EXPECT_TRUE(Contains(InputErrorMessage([&] { options.Check(); }), "band_edges_mm"));
  options = MetricsOptions{};
  options.distance_bin_m = 0;
  EXPECT_TRUE(Contains(InputErrorMessage([&] { options.Check(); }), "distance_bin_m"));
}

}  // namespace
}  // namespace pairdepth
