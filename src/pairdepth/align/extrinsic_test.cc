#include "pairdepth/align/extrinsic.h"

#include <gtest/gtest.h>

#include <random>

#include "pairdepth/geometry/testing.h"

namespace pairdepth {
namespace {

struct Scene {
  LqProjection lq;
  Rigid3d lq_from_hq;
  double offset = 0.0;
  std::vector<Correspondence> correspondences;
};

// Points 1–5 m in front of the HQ camera; `moving_share` of them move at ~1 m/s. LQ frames
// at 30 Hz, HQ frames at 29.7 Hz; each LQ keypoint sees the point at its own instant.
Scene MakeScene(int frames, int points_per_frame, double moving_share, double outlier_share,
                double pixel_noise, uint32_t seed, const PinholeCamera* lq_camera = nullptr) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::normal_distribution<double> n(0.0, 1.0);
  Scene s;
  s.lq.color_camera = PinholeCamera::FromIntrinsics(640, 480, 593.7, 593.7, 319.5, 239.5);
  s.lq.color_camera.distortion = {0.012, -0.025, 0.0, 0.0, 0.0};
  if (lq_camera) s.lq.color_camera = *lq_camera;
  s.lq.color_from_depth = Rigid3d();
  s.lq_from_hq = Rigid3d(
      Eigen::Quaterniond(Eigen::AngleAxisd(0.05, Eigen::Vector3d(0.3, 1, 0.2).normalized())),
      Eigen::Vector3d(0.08, -0.02, 0.01));
  s.offset = 0.0237;
  const double hq_period = 1.0 / 29.7;
  for (int f = 0; f < frames; ++f) {
    const double t_lq = 500.0 + f / 30.0;
    const double t_hq_true = t_lq - s.offset;
    const double j0 = std::floor((t_hq_true - 480.0) / hq_period);
    const double t0 = 480.0 + j0 * hq_period, t1 = t0 + hq_period;
    for (int k = 0; k < points_per_frame; ++k) {
      const Eigen::Vector3d x0(u(rng) * 1.5, u(rng) * 1.0, 3.0 + 2.0 * u(rng));
      const bool moving = (u(rng) + 1) / 2 < moving_share;
      const Eigen::Vector3d v =
          moving ? Eigen::Vector3d(n(rng), 0.3 * n(rng), 0.5 * n(rng)) : Eigen::Vector3d::Zero();
      auto at = [&](double t) -> Eigen::Vector3d { return x0 + v * (t - t0); };
      Eigen::Vector2d pixel;
      if (!s.lq.color_camera.Project(s.lq_from_hq * at(t_hq_true), &pixel)) continue;
      if (!s.lq.color_camera.IsInImage(pixel)) continue;
      pixel += pixel_noise * Eigen::Vector2d(n(rng), n(rng));
      if ((u(rng) + 1) / 2 < outlier_share)
        pixel = Eigen::Vector2d(320 + 300 * u(rng), 240 + 220 * u(rng));
      Correspondence c;
      c.lq_pixel = pixel;
      c.hq_point0 = at(t0);
      c.hq_point1 = at(t1);
      c.lq_time_s = t_lq;
      c.hq_time0_s = t0;
      c.hq_time1_s = t1;
      c.frame = f;
      s.correspondences.push_back(c);
    }
  }
  return s;
}

TEST(RefineExtrinsic, RecoversRotationTranslationAndSubMillisecondOffset) {
  const Scene s = MakeScene(40, 150, 0.3, 0.15, 0.3, 1);
  const Rigid3d start =
      Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.03, Eigen::Vector3d::UnitX())),
              Eigen::Vector3d(0.02, 0.01, -0.02)) *
      s.lq_from_hq;
  RefineOptions options;
  const RefineResult r = RefineExtrinsic(s.correspondences, s.lq, start, s.offset + 0.012, options);
  EXPECT_LT(RotationDifferenceDeg(r.lq_from_hq, s.lq_from_hq), 0.01);
  EXPECT_LT(TranslationDifferenceM(r.lq_from_hq, s.lq_from_hq), 0.001);
  EXPECT_NEAR(r.time_offset_s, s.offset, 2e-4);
  ASSERT_TRUE(r.covariance_ok);
  // The reported uncertainty is honest: the error is within a few σ, and σ is small.
  EXPECT_LT(std::abs(r.time_offset_s - s.offset), 4 * r.time_offset_std_s + 1e-5);
  EXPECT_LT(r.time_offset_std_s, 2e-4);
  EXPECT_GT(r.time_offset_std_s, 0.0);
  EXPECT_LT(r.rotation_std_deg, 0.01);
  EXPECT_LT(r.translation_std_m, 0.001);
}

TEST(RefineExtrinsic, RecoversTheRigThroughTheDevicesDistortionModels) {
  // The LQ colour camera as real devices describe it: Azure Kinect's 8-coefficient rational
  // polynomial, and a RealSense stream's inverse Brown–Conrady (the Ceres functor inverts
  // the polynomial; RANSAC sees undistorted pixels).
  PinholeCamera rational = PinholeCamera::FromIntrinsics(640, 480, 593.7, 593.7, 319.5, 239.5);
  rational.distortion = {0.5195, -2.7039, 0.00066, -0.00019, 1.6346, 0.3980, -2.5277, 1.5627};
  PinholeCamera inverse = rational;
  inverse.distortion = {0.12, -0.21, 0.0009, -0.0004, 0.08, 0.0, 0.0, 0.0};
  inverse.distortion_model = DistortionModel::kInverseBrownConrady;
  PinholeCamera modified = rational;
  modified.distortion = {-0.0553, 0.0650, 0.004, 0.009, -0.0207, 0.0, 0.0, 0.0};
  modified.distortion_model = DistortionModel::kModifiedBrownConrady;
  for (const PinholeCamera& camera : {rational, inverse, modified}) {
    SCOPED_TRACE(::testing::Message() << camera);
    const Scene s = MakeScene(20, 150, 0.3, 0.15, 0.3, 7, &camera);
    RansacResult ransac;
    ASSERT_TRUE(EstimateExtrinsicRansac(s.correspondences, s.lq, 3.0, 100, &ransac));
    EXPECT_LT(RotationDifferenceDeg(ransac.lq_from_hq, s.lq_from_hq), 0.2);
    const RefineResult r =
        RefineExtrinsic(s.correspondences, s.lq, ransac.lq_from_hq, s.offset + 0.008, {});
    EXPECT_LT(RotationDifferenceDeg(r.lq_from_hq, s.lq_from_hq), 0.01);
    EXPECT_LT(TranslationDifferenceM(r.lq_from_hq, s.lq_from_hq), 0.001);
    EXPECT_NEAR(r.time_offset_s, s.offset, 3e-4);
  }
}

TEST(RefineExtrinsic, KeepsTheOffsetWhenToldTo) {
  const Scene s = MakeScene(10, 100, 0.3, 0.0, 0.2, 2);
  RefineOptions options;
  options.refine_time_offset = false;
  const RefineResult r =
      RefineExtrinsic(s.correspondences, s.lq, s.lq_from_hq, s.offset + 0.005, options);
  EXPECT_DOUBLE_EQ(r.time_offset_s, s.offset + 0.005);
}

TEST(RefineExtrinsic, AStaticSceneLeavesTheOffsetUndetermined) {
  const Scene s = MakeScene(20, 100, 0.0, 0.0, 0.3, 3);
  const RefineResult r =
      RefineExtrinsic(s.correspondences, s.lq, s.lq_from_hq, s.offset + 0.01, {});
  EXPECT_LT(RotationDifferenceDeg(r.lq_from_hq, s.lq_from_hq), 0.01);
  // Nothing moves, so nothing pins Δ: either no covariance or a huge one.
  EXPECT_TRUE(!r.covariance_ok || r.time_offset_std_s > 0.01) << r.time_offset_std_s;
}

TEST(EstimateExtrinsicRansac, FindsTheRigDespiteOutliers) {
  Scene s = MakeScene(10, 200, 0.0, 0.35, 0.5, 4);
  RansacResult ransac;
  ASSERT_TRUE(EstimateExtrinsicRansac(s.correspondences, s.lq, 3.0, 100, &ransac));
  EXPECT_LT(RotationDifferenceDeg(ransac.lq_from_hq, s.lq_from_hq), 0.1);
  EXPECT_LT(TranslationDifferenceM(ransac.lq_from_hq, s.lq_from_hq), 0.01);
  EXPECT_GT(ransac.inliers.size(), s.correspondences.size() * 6 / 10);
  EXPECT_LT(ransac.inliers.size(), s.correspondences.size() * 7 / 10);
}

TEST(EstimateExtrinsicRansac, RefusesTooFewOrIncoherentMatches) {
  Scene s = MakeScene(1, 20, 0.0, 0.0, 0.5, 5);
  RansacResult ransac;
  EXPECT_FALSE(EstimateExtrinsicRansac(s.correspondences, s.lq, 3.0, 100, &ransac));
  Scene noise = MakeScene(5, 100, 0.0, 1.0, 0.5, 6);  // all outliers
  EXPECT_FALSE(EstimateExtrinsicRansac(noise.correspondences, noise.lq, 3.0, 100, &ransac));
}

TEST(Correspondence, InterpolatesThePointAtTheLqInstant) {
  Correspondence c;
  c.hq_point0 = Eigen::Vector3d(0, 0, 2);
  c.hq_point1 = Eigen::Vector3d(0.1, 0, 2);
  c.hq_time0_s = 10.0;
  c.hq_time1_s = 10.1;
  c.lq_time_s = 10.07;
  EXPECT_NEAR(c.Alpha(0.02), 0.5, 1e-12);
  EXPECT_NEAR(c.PointAt(0.02).x(), 0.05, 1e-12);
  const Correspondence s = Correspondence::Static(Eigen::Vector2d(1, 2), Eigen::Vector3d(1, 1, 3));
  EXPECT_EQ(s.PointAt(123.0), Eigen::Vector3d(1, 1, 3));
}

TEST(Correspondence, PlacesAnAcceleratingPointOnTheParabolaThroughThreeFrames) {
  // x(t) = x0 + v t + a t²/2 observed at t = 0, 1/30 and -1/30 s.
  const Eigen::Vector3d x0(0.2, -0.1, 2.0), v(1.0, 0.2, 0.0), a(6.0, -3.0, 1.0);
  auto x = [&](double t) -> Eigen::Vector3d { return x0 + v * t + 0.5 * a * t * t; };
  Correspondence c;
  c.hq_time0_s = 0.0;
  c.hq_time1_s = 1.0 / 30;
  c.hq_point0 = x(c.hq_time0_s);
  c.hq_point1 = x(c.hq_time1_s);
  c.lq_time_s = 0.02;  // the point at 0.02 - Δ
  // The chord is off by |a| T² α(1−α)/2.
  EXPECT_NEAR((c.PointAt(0.0) - x(0.02)).norm(), 0.5 * a.norm() * 0.02 * (1.0 / 30 - 0.02), 1e-9);
  c.quadratic = true;
  c.hq_time2_s = -1.0 / 30;
  c.hq_point2 = x(c.hq_time2_s);
  for (double offset : {0.0, 0.005, -0.01}) {
    EXPECT_LT((c.PointAt(offset) - x(0.02 - offset)).norm(), 1e-12) << offset;
  }
}

// Moving points that all speed up (a along v, as a limb starting a swing): the chord of
// two HQ frames places each a·T²·α(1−α)/2 ahead of where it is, a bias of Δ; the parabola
// through three frames does not.
TEST(RefineExtrinsic, TheParabolaRemovesTheChordsBiasOnAcceleratingPoints) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::normal_distribution<double> n(0.0, 1.0);
  LqProjection lq;
  lq.color_camera = PinholeCamera::FromIntrinsics(640, 480, 593.7, 593.7, 319.5, 239.5);
  const Rigid3d truth(Eigen::Quaterniond(Eigen::AngleAxisd(0.04, Eigen::Vector3d::UnitY())),
                      Eigen::Vector3d(0.06, -0.01, 0.01));
  const double offset = 0.0137, hq_period = 1.0 / 29.7;
  std::vector<Correspondence> linear, quadratic;
  for (int f = 0; f < 40; ++f) {
    const double t_lq = 100.0 + f / 30.0, t_hq = t_lq - offset;
    const double t0 = 90.0 + std::floor((t_hq - 90.0) / hq_period) * hq_period;
    const double t1 = t0 + hq_period, t2 = t0 - hq_period;
    for (int k = 0; k < 120; ++k) {
      const Eigen::Vector3d x0(u(rng) * 1.2, u(rng) * 0.9, 2.5 + u(rng));
      const bool moving = k % 2 == 0;
      const Eigen::Vector3d dir = Eigen::Vector3d(n(rng), 0.3 * n(rng), 0.3 * n(rng)).normalized();
      const Eigen::Vector3d v = moving ? Eigen::Vector3d(dir) : Eigen::Vector3d::Zero();
      const Eigen::Vector3d acc = moving ? Eigen::Vector3d(8.0 * dir) : Eigen::Vector3d::Zero();
      auto at = [&](double t) -> Eigen::Vector3d {
        return x0 + v * (t - t0) + 0.5 * acc * (t - t0) * (t - t0);
      };
      Eigen::Vector2d pixel;
      if (!lq.color_camera.Project(truth * at(t_hq), &pixel) || !lq.color_camera.IsInImage(pixel))
        continue;
      Correspondence c;
      c.lq_pixel = pixel + 0.2 * Eigen::Vector2d(n(rng), n(rng));
      c.lq_time_s = t_lq;
      c.hq_time0_s = t0;
      c.hq_time1_s = t1;
      c.hq_point0 = at(t0);
      c.hq_point1 = at(t1);
      c.frame = f;
      linear.push_back(c);
      c.quadratic = true;
      c.hq_time2_s = t2;
      c.hq_point2 = at(t2);
      quadratic.push_back(c);
    }
  }
  RefineOptions options;
  const RefineResult chord = RefineExtrinsic(linear, lq, truth, offset, options);
  const RefineResult parabola = RefineExtrinsic(quadratic, lq, truth, offset, options);
  // Measured: the chord +0.88 ms off, the parabola -0.03 ms.
  EXPECT_GT(chord.time_offset_s - offset, 4e-4);
  EXPECT_LT(std::abs(parabola.time_offset_s - offset), 5e-5);
  EXPECT_LT(RotationDifferenceDeg(parabola.lq_from_hq, truth), 0.005);
  EXPECT_LT(TranslationDifferenceM(parabola.lq_from_hq, truth), 3e-4);
  // The same with every HQ frame's timestamp error modelled (the aligner's default).
  options.hq_frame_time_jitter_s = 0.002;
  options.frame_time_jitter_s = 0.002;
  for (Correspondence& c : quadratic) {
    const int j0 = static_cast<int>(std::lround((c.hq_time0_s - 90.0) / hq_period));
    c.hq_frame0 = j0;
    c.hq_frame1 = j0 + 1;
    c.hq_frame2 = j0 - 1;
  }
  const RefineResult with_jitter = RefineExtrinsic(quadratic, lq, truth, offset, options);
  EXPECT_LT(std::abs(with_jitter.time_offset_s - offset), 1e-4);
}

}  // namespace
}  // namespace pairdepth
