#include "pairdepth/align/features.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>
#include <random>

#include "pairdepth/util/check.h"
#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

cv::Mat TexturedImage(int width, int height, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> x(0, width), y(0, height), r(3, 25), g(0, 255);
  cv::Mat image(height, width, CV_8UC1, cv::Scalar(128));
  for (int k = 0; k < 600; ++k) {
    if (k % 2) {
      cv::circle(image, {x(rng), y(rng)}, r(rng), cv::Scalar(g(rng)), cv::FILLED, cv::LINE_AA);
    } else {
      const cv::Point p(x(rng), y(rng));
      cv::rectangle(image, p, p + cv::Point(r(rng), r(rng)), cv::Scalar(g(rng)), cv::FILLED);
    }
  }
  cv::GaussianBlur(image, image, cv::Size(3, 3), 0.8);
  return image;
}

cv::Mat Shifted(const cv::Mat& image, double dx, double dy) {
  const cv::Matx23d m(1, 0, dx, 0, 1, dy);
  cv::Mat out;
  cv::warpAffine(image, out, m, image.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
  return out;
}

// Share of matches whose pixels differ by the shift (within 1.5 px).
double ShareConsistent(const Features& a, const Features& b,
                       const std::vector<std::pair<int, int>>& m, const Eigen::Vector2d& shift) {
  int good = 0;
  for (const auto& [i, j] : m) good += ((b.pixels[j] - a.pixels[i]) - shift).norm() < 1.5;
  return m.empty() ? 0.0 : static_cast<double>(good) / m.size();
}

class FeatureTypes : public ::testing::TestWithParam<std::string> {};

TEST_P(FeatureTypes, MatchesAShiftedImage) {
  FeatureOptions options;
  options.type = GetParam();
  const cv::Mat a = TexturedImage(480, 360, 1);
  const cv::Mat b = Shifted(a, 9.0, -4.0);
  const Features fa = ExtractFeatures(a, 1.0, options);
  const Features fb = ExtractFeatures(b, 1.0, options);
  ASSERT_GT(fa.size(), 150u);
  EXPECT_EQ(fa.descriptors.rows, static_cast<int>(fa.size()));
  const auto m = MatchFeatures(fa, fb, options);
  EXPECT_GT(m.size(), fa.size() / 4);
  // ORB's binary descriptors are the least distinctive of the three.
  const double expected = GetParam() == "orb" ? 0.8 : 0.95;
  EXPECT_GT(ShareConsistent(fa, fb, m, {9.0, -4.0}), expected);
}

INSTANTIATE_TEST_SUITE_P(All, FeatureTypes, ::testing::Values("sift", "orb", "akaze"));

TEST(ExtractFeatures, ReportsFullResolutionPixelsOfAReducedImage) {
  FeatureOptions options;
  const cv::Mat full = TexturedImage(640, 480, 2);
  cv::Mat half;
  cv::resize(full, half, cv::Size(320, 240), 0, 0, cv::INTER_AREA);
  const Features ff = ExtractFeatures(full, 1.0, options);
  const Features fh = ExtractFeatures(half, 0.5, options);
  // The same texture: matches between the two agree with a zero shift in full pixels.
  const auto m = MatchFeatures(fh, ff, options);
  ASSERT_GT(m.size(), 50u);
  EXPECT_GT(ShareConsistent(fh, ff, m, {0.0, 0.0}), 0.9);
}

TEST(ExtractFeatures, HonoursTheMaskAndTheLimit) {
  FeatureOptions options;
  options.max_features = 100;
  const cv::Mat image = TexturedImage(480, 360, 3);
  cv::Mat mask(image.size(), CV_8UC1, cv::Scalar(0));
  mask(cv::Rect(0, 0, 240, 360)).setTo(255);
  const Features f = ExtractFeatures(image, 1.0, options, mask);
  EXPECT_LE(f.size(), 110u);  // SIFT keeps ties at the cut-off
  EXPECT_GT(f.size(), 30u);
  for (const Eigen::Vector2d& p : f.pixels) EXPECT_LT(p.x(), 245.0);
}

TEST(MatchFeaturesNear, GatesCandidatesByPosition) {
  FeatureOptions options;
  const cv::Mat a = TexturedImage(480, 360, 4);
  const cv::Mat b = Shifted(a, 3.0, 2.0);
  const Features fa = ExtractFeatures(a, 1.0, options);
  const Features fb = ExtractFeatures(b, 1.0, options);
  const auto near = MatchFeaturesNear(fa, fb, 6.0, options);
  EXPECT_GT(near.size(), fa.size() / 3);
  EXPECT_GT(ShareConsistent(fa, fb, near, {3.0, 2.0}), 0.98);
  for (const auto& [i, j] : near) EXPECT_LE((fb.pixels[j] - fa.pixels[i]).norm(), 6.0);
  // A radius smaller than the shift finds (almost) nothing right.
  const auto too_small = MatchFeaturesNear(fa, fb, 2.0, options);
  EXPECT_LT(ShareConsistent(fa, fb, too_small, {3.0, 2.0}) * too_small.size(), 0.05 * near.size());
}

TEST(FeatureOptions, RejectsUnknownTypes) {
  FeatureOptions options;
  options.type = "superpoint";
  EXPECT_TRUE(
      Contains(InputErrorMessage([&] { options.Check(); }), "unknown feature type 'superpoint'"));
  options.type = "sift";
  options.ratio = 1.5;
  EXPECT_THROW(options.Check(), InputError);
}

}  // namespace
}  // namespace pairdepth
