#include "pairdepth/dataset/depth_correction.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace pairdepth {
namespace {

// A device whose disparity is off by a smooth field: 1/z_lq = 1/z + field, on scenes of
// slanted planes 0.8-3 m away, with white depth noise growing as z² and 2 % gross outliers
// (a target from the background behind an edge).
struct Device {
  cv::Size frame{160, 120};
  double Field(int x, int y) const {
    return 0.004 + 0.003 * std::sin(x / 23.0) * std::cos(y / 17.0);  // 1/m
  }
  void Pair(std::mt19937_64* rng, cv::Mat* lq, cv::Mat* target, cv::Mat* truth_lq) const {
    std::uniform_real_distribution<double> u(0.0, 1.0);
    std::normal_distribution<double> noise(0.0, 1.0);
    const double z0 = 0.8 + 2.2 * u(*rng), gx = (u(*rng) - 0.5) * 0.01, gy = (u(*rng) - 0.5) * 0.01;
    *lq = cv::Mat(frame, CV_32FC1, cv::Scalar(0));
    *target = cv::Mat(frame, CV_32FC1, cv::Scalar(0));
    *truth_lq = cv::Mat(frame, CV_32FC1, cv::Scalar(0));
    for (int y = 0; y < frame.height; ++y) {
      for (int x = 0; x < frame.width; ++x) {
        const double z = std::clamp(z0 + gx * (x - 80) + gy * (y - 60), 0.5, 4.0);
        if (u(*rng) < 0.1) continue;  // a hole
        const double distorted = 1.0 / (1.0 / z + Field(x, y));
        truth_lq->at<float>(y, x) = static_cast<float>(distorted);
        lq->at<float>(y, x) = static_cast<float>(distorted + 0.004 * z * z * noise(*rng));
        target->at<float>(y, x) = static_cast<float>(u(*rng) < 0.02 ? z + 0.6 : z);
      }
    }
  }
};

TEST(DepthCorrection, RecoversASmoothDisparityDistortionFromNoisyPairs) {
  const Device device;
  DepthCorrectionOptions options;
  options.cell_px = 8;
  options.pixel_stride = 1;
  const cv::Size grid = DepthCorrectionGrid(device.frame, options.cell_px);
  EXPECT_EQ(grid, cv::Size(20, 15));
  DepthCorrectionFitter fitter(options, grid);
  std::mt19937_64 rng(3);
  for (int k = 0; k < 60; ++k) {
    cv::Mat lq, target, truth;
    device.Pair(&rng, &lq, &target, &truth);
    fitter.Add(lq, target);
  }
  const DepthCorrection c = fitter.Fit();
  ASSERT_FALSE(c.empty());
  EXPECT_EQ(c.pairs, 60u);
  EXPECT_NEAR(c.global_offset_per_m, -0.004, 6e-4);  // 1/target − 1/lq = −field
  // The fitted field against the true one at every pixel: within 10 % of its spread.
  const cv::Mat field = DepthCorrectionField(c, device.frame);
  double err2 = 0, spread2 = 0;
  for (int y = 0; y < device.frame.height; ++y) {
    for (int x = 0; x < device.frame.width; ++x) {
      const double e = field.at<float>(y, x) + device.Field(x, y);
      err2 += e * e;
      const double s = device.Field(x, y) - 0.004;
      spread2 += s * s;
    }
  }
  EXPECT_LT(std::sqrt(err2 / spread2), 0.1);

  // On a new pair the corrected LQ depth has lost the systematic error: its error against
  // the truth is the white noise's, and the raw depth's far more.
  cv::Mat lq, target, truth;
  device.Pair(&rng, &lq, &target, &truth);
  const cv::Mat corrected = ApplyDepthCorrection(lq, c);
  const cv::Mat clean = ApplyDepthCorrection(truth, c);
  double raw2 = 0, fixed2 = 0, noise2 = 0, distortion2 = 0, left2 = 0, n = 0;
  for (int y = 0; y < device.frame.height; ++y) {
    for (int x = 0; x < device.frame.width; ++x) {
      const double t = target.at<float>(y, x), z = truth.at<float>(y, x);
      if (!(z > 0) || std::abs(t - z) > 0.3) continue;  // holes, outliers
      raw2 += std::pow(lq.at<float>(y, x) - t, 2);
      fixed2 += std::pow(corrected.at<float>(y, x) - t, 2);
      noise2 += std::pow(lq.at<float>(y, x) - z, 2);
      distortion2 += std::pow(z - t, 2);
      left2 += std::pow(clean.at<float>(y, x) - t, 2);
      n += 1;
    }
  }
  ASSERT_GT(n, 1000);
  EXPECT_LT(std::sqrt(left2 / distortion2), 0.1);  // what is left of the distortion
  EXPECT_GT(std::sqrt(raw2 / noise2), 1.3);        // the distortion mattered...
  EXPECT_LT(std::sqrt(fixed2 / noise2), 1.03);     // ...and only the noise is left
  // Holes stay holes.
  EXPECT_EQ(cv::countNonZero(corrected), cv::countNonZero(lq));
}

TEST(DepthCorrection, AFrameOfAnotherSizeUsesTheSameFieldAndNoPairsFitNothing) {
  DepthCorrection c;
  c.inverse_offset_per_m = (cv::Mat_<float>(1, 2) << 0.01f, -0.01f);
  // Left half nearer, right half further: 2 m with c = 0.01 1/m is 2 / 1.02.
  const cv::Mat depth(4, 8, CV_32FC1, cv::Scalar(2.0));
  const cv::Mat out = ApplyDepthCorrection(depth, c);
  EXPECT_NEAR(out.at<float>(0, 0), 2.0 / 1.02, 1e-6);
  EXPECT_NEAR(out.at<float>(3, 7), 2.0 / 0.98, 1e-6);
  EXPECT_NEAR(c.RmsChangeAtM(2.0), (2.0 / 0.98 - 2.0 / 1.02) / 2, 1e-3);
  const cv::Mat wide = ApplyDepthCorrection(cv::Mat(4, 16, CV_32FC1, cv::Scalar(2.0)), c);
  EXPECT_NEAR(wide.at<float>(0, 0), 2.0 / 1.02, 1e-6);

  DepthCorrectionFitter fitter({}, cv::Size(4, 3));
  fitter.Add(cv::Mat(48, 64, CV_32FC1, cv::Scalar(0)), cv::Mat(48, 64, CV_32FC1, cv::Scalar(1)));
  EXPECT_TRUE(fitter.Fit().empty());
  EXPECT_TRUE(fitter.Fit().Summary().is_null());
}

}  // namespace
}  // namespace pairdepth
