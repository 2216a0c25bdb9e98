#include "pairdepth/align/align_context.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

namespace pairdepth {
namespace {

constexpr double kPeriod = 1.0 / 30.0;

// HQ frames at 30 fps, captures 5 and 6 dropped; the LQ clock is shifted by 16 ms, so at
// Δ = 0 every LQ instant is 16 ms after an HQ capture and 17.3 ms before the next.
AlignContext GivenOffsetContext(double max_gap_s) {
  AlignContext ctx;
  ctx.options.time_offset_given = true;
  ctx.options.time_offset_s = 0.0;
  ctx.options.max_gap_s = max_gap_s;
  for (int j = 0; j < 12; ++j) {
    if (j != 5 && j != 6) ctx.hq_times.push_back(j * kPeriod);
  }
  for (int i = 0; i < 12; ++i) ctx.lq_times.push_back(i * kPeriod + 0.016);
  ctx.hq_period_s = kPeriod;
  return ctx;
}

size_t Paired(const AlignContext& ctx, double time_offset_s) {
  FrameBracket b;
  size_t n = 0;
  for (size_t i = 0; i < ctx.lq_times.size(); ++i) n += PairAt(ctx, i, time_offset_s, &b);
  return n;
}

// With Δ given an LQ frame counts when an HQ frame lies within --max-gap-ms of it; between
// two HQ frames its point is interpolated at the LQ instant, past the last one (or across
// no bracket) the nearest frame pairs alone.
TEST(PairAtTest, AGivenOffsetPairsTheFramesWithAnHqFrameWithinTheGap) {
  FrameBracket b;
  const AlignContext tight = GivenOffsetContext(0.015);
  EXPECT_EQ(Paired(tight, 0.0), 0u);  // every LQ frame 16 ms from its nearest HQ frame
  // Δ = 2 ms brings each 14 ms from the HQ frame before it: all but the two LQ frames
  // inside the dropped stretch (5: 47 ms past capture 4, 6: 19.3 ms before capture 7).
  EXPECT_EQ(Paired(tight, 0.002), 10u);
  ASSERT_TRUE(PairAt(tight, 2, 0.002, &b));
  EXPECT_EQ(b.hq0, 2u);
  EXPECT_EQ(b.hq1, 3u);
  EXPECT_NEAR(b.alpha, 0.014 / kPeriod, 1e-9);
  EXPECT_FALSE(PairAt(tight, 5, 0.002, &b));

  const AlignContext loose = GivenOffsetContext(0.02);
  EXPECT_EQ(Paired(loose, 0.0), 11u);      // all but LQ frame 5 (49 ms past capture 4)
  ASSERT_TRUE(PairAt(loose, 6, 0.0, &b));  // 17.3 ms before capture 7: the wide bracket
  EXPECT_EQ(b.hq0, 4u);                    // from capture 4 interpolates
  EXPECT_EQ(b.hq1, 5u);                    // capture 7 is the sixth HQ frame kept
  EXPECT_NEAR(b.alpha, (0.216 - 4 * kPeriod) / (3 * kPeriod), 1e-9);
  ASSERT_TRUE(PairAt(loose, 11, 0.0, &b));  // 16 ms after the last HQ frame: alone
  EXPECT_EQ(b.hq0, loose.hq_times.size() - 1);
  EXPECT_EQ(b.hq1, b.hq0);
  EXPECT_EQ(b.alpha, 0.0);
}

// A still pair: one frame each, stamped 4 ms apart. It pairs at Δ = 0; a Δ that puts the
// HQ frame beyond the gap pairs nothing.
TEST(PairAtTest, AStillPairPairsItsOneFrameWithinTheGapOnly) {
  AlignContext still;
  still.options.time_offset_given = true;
  still.options.max_gap_s = 0.015;
  still.lq_times = {10.0};
  still.hq_times = {10.004};
  still.hq_period_s = still.options.max_gap_s;  // MedianFramePeriodS's fallback
  FrameBracket b;
  ASSERT_TRUE(PairAt(still, 0, 0.0, &b));
  EXPECT_EQ(b.hq0, 0u);
  EXPECT_EQ(b.hq1, 0u);
  EXPECT_TRUE(PairAt(still, 0, 0.01, &b));    // 14 ms
  EXPECT_FALSE(PairAt(still, 0, 0.012, &b));  // 16 ms
  EXPECT_FALSE(PairAt(still, 0, 0.03, &b));
}

// The same texture through two sensors of different gain and offset (and so different
// contrast) normalises to the same image, and a flat region stays flat at 128.
TEST(ContrastNormalizedTest, AGainAndOffsetChangeLeavesTheImageAlone) {
  cv::Mat texture(120, 160, CV_8UC1);
  cv::RNG rng(3);
  rng.fill(texture, cv::RNG::UNIFORM, 0, 255);
  cv::GaussianBlur(texture, texture, cv::Size(0, 0), 1.5);
  cv::Mat dim;
  texture.convertTo(dim, CV_8U, 0.5, 40.0);  // half the contrast, 40 grey levels up
  const cv::Mat a = ContrastNormalized(texture), b = ContrastNormalized(dim);
  cv::Mat difference;
  cv::absdiff(a, b, difference);
  const cv::Rect inner(10, 10, 140, 100);  // away from the border's replication
  EXPECT_LT(cv::mean(difference(inner))[0], 3.0);
  cv::Mat raw_difference;
  cv::absdiff(texture, dim, raw_difference);
  EXPECT_GT(cv::mean(raw_difference(inner))[0], 15.0);
  const cv::Mat flat = ContrastNormalized(cv::Mat(50, 50, CV_8UC1, cv::Scalar(90)));
  double lo = 0, hi = 0;
  cv::minMaxLoc(flat, &lo, &hi);
  EXPECT_EQ(lo, 128.0);
  EXPECT_EQ(hi, 128.0);
}

// HQ colour reprojected into the LQ view is black where HQ saw nothing. Normalised over
// its valid pixels only, the pixels beside such a hole look as they would without it,
// and the hole itself is flat (no gradient, so no weight in Lucas–Kanade).
TEST(ContrastNormalizedTest, AHoleNeitherDarkensItsNeighboursNorMakesAnEdge) {
  cv::Mat texture(120, 160, CV_8UC1);
  cv::RNG rng(5);
  rng.fill(texture, cv::RNG::UNIFORM, 0, 255);
  cv::GaussianBlur(texture, texture, cv::Size(0, 0), 1.5);
  cv::Mat holed = texture.clone(), valid(texture.size(), CV_8UC1, cv::Scalar(255));
  holed.colRange(80, 160).setTo(0);
  valid.colRange(80, 160).setTo(0);
  const cv::Mat whole = ContrastNormalized(texture);
  const cv::Mat masked = ContrastNormalized(holed, valid);
  const cv::Mat unmasked = ContrastNormalized(holed);
  const cv::Rect beside(72, 10, 8, 100);  // the 8 columns next to the hole
  cv::Mat difference;
  cv::absdiff(masked(beside), whole(beside), difference);
  const double masked_error = cv::mean(difference)[0];
  cv::absdiff(unmasked(beside), whole(beside), difference);
  const double unmasked_error = cv::mean(difference)[0];
  RecordProperty("masked_error", std::to_string(masked_error));
  RecordProperty("unmasked_error", std::to_string(unmasked_error));
  EXPECT_LT(masked_error, 6.0);
  EXPECT_GT(unmasked_error, 3.0 * masked_error);
  double lo = 0, hi = 0;
  cv::minMaxLoc(masked.colRange(80, 160), &lo, &hi);
  EXPECT_EQ(lo, 128.0);
  EXPECT_EQ(hi, 128.0);
  // Away from the hole the mask changes nothing.
  cv::absdiff(masked(cv::Rect(10, 10, 40, 100)), whole(cv::Rect(10, 10, 40, 100)), difference);
  EXPECT_LT(cv::mean(difference)[0], 1.0);
}

}  // namespace
}  // namespace pairdepth
