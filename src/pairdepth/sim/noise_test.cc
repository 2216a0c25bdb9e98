// Tests for noise.h: the LQ (structured light) and HQ (time of flight) depth models and
// the colour sensor model, measured on hand-built RenderBuffers (fronto-parallel and
// tilted planes, a box in front of a plane), independent of Scene.

#include "pairdepth/sim/noise.h"

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <limits>
#include <opencv2/core.hpp>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "pairdepth/sim/noise_json.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/parallel.h"
#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

constexpr double kPi = 3.14159265358979323846;

// The simulator's LQ depth camera (640x480, TrueDepth-like) and HQ depth camera (Kinect v2).
PinholeCamera LqCamera() {
  return PinholeCamera::FromIntrinsics(640, 480, 593.7, 593.7, 319.5, 239.5);
}
PinholeCamera HqCamera() {
  return PinholeCamera::FromIntrinsics(512, 424, 365.5, 365.5, 254.9, 205.4);
}

// Buffers whose depth, albedo and |cos incidence| come from per-pixel functions.
RenderBuffers MakeBuffers(const PinholeCamera& camera,
                          const std::function<double(int u, int v)>& depth,
                          const std::function<double(int u, int v)>& albedo,
                          const std::function<double(int u, int v)>& cos_incidence) {
  RenderBuffers b;
  const cv::Size size(camera.width, camera.height);
  b.depth_m.create(size, CV_32FC1);
  b.albedo.create(size, CV_32FC1);
  b.cos_incidence.create(size, CV_32FC1);
  b.color = cv::Mat(size, CV_32FC3, cv::Scalar(0.5, 0.5, 0.5));
  b.object_id.create(size, CV_8UC1);
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      const double z = depth(u, v);
      b.depth_m.at<float>(v, u) = static_cast<float>(z);
      b.albedo.at<float>(v, u) = static_cast<float>(albedo(u, v));
      b.cos_incidence.at<float>(v, u) = static_cast<float>(cos_incidence(u, v));
      b.object_id.at<uint8_t>(v, u) = z > 0 ? kObjectStatic : kObjectNone;
    }
  }
  return b;
}

RenderBuffers FrontoPlane(const PinholeCamera& camera, double z, double albedo = 0.5) {
  return MakeBuffers(
      camera, [&](int, int) { return z; }, [&](int, int) { return albedo; },
      [](int, int) { return 1.0; });
}

// The plane {X : n.X = d} in the camera frame, with its true depth and incidence.
RenderBuffers PlaneBuffers(const PinholeCamera& camera, const Eigen::Vector3d& normal, double d) {
  const Eigen::Vector3d n = normal.normalized();
  auto ray = [&](int u, int v) {
    return Eigen::Vector3d((u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, 1.0);
  };
  return MakeBuffers(
      camera,
      [&](int u, int v) {
        const double denom = n.dot(ray(u, v));
        const double z = denom > 1e-9 ? d / denom : 0.0;
        return z > 0 ? z : 0.0;
      },
      [](int, int) { return 0.5; },
      [&](int u, int v) {
        const Eigen::Vector3d r = ray(u, v);
        return std::abs(n.dot(r)) / r.norm();
      });
}

// A box face at z_near over the rectangle `box` of the image, in front of a plane at z_far.
RenderBuffers BoxBuffers(const PinholeCamera& camera, double z_near, double z_far,
                         const cv::Rect& box) {
  return MakeBuffers(
      camera, [&](int u, int v) { return box.contains(cv::Point(u, v)) ? z_near : z_far; },
      [](int, int) { return 0.5; }, [](int, int) { return 1.0; });
}

// LQ options with every dropout off and the range limits out of the way.
LqDepthNoiseOptions LqNoDropouts() {
  LqDepthNoiseOptions o;
  o.shadow_band_px = 0;
  o.edge_dropout = 0.0;
  o.dark_dropout = 0.0;
  o.grazing_dropout = 0.0;
  o.range_falloff_m = 50.0;
  o.max_range_m = 100.0;
  o.min_range_m = 0.0;
  return o;
}

// Whether pixel (u, v) has a 4-neighbour whose clean depth differs by more than jump.
bool NextToJump(const cv::Mat& depth, int u, int v, double jump) {
  const float z = depth.at<float>(v, u);
  const int du[4] = {-1, 1, 0, 0}, dv[4] = {0, 0, -1, 1};
  for (int k = 0; k < 4; ++k) {
    const int un = u + du[k], vn = v + dv[k];
    if (un < 0 || vn < 0 || un >= depth.cols || vn >= depth.rows) continue;
    const float zn = depth.at<float>(vn, un);
    if (zn > 0 && std::abs(zn - z) > jump) return true;
  }
  return false;
}

void ExpectValidDepthImage(const cv::Mat& depth, const cv::Size& size) {
  ASSERT_EQ(depth.type(), CV_32FC1);
  ASSERT_EQ(depth.size(), size);
  for (int v = 0; v < depth.rows; ++v) {
    for (int u = 0; u < depth.cols; ++u) {
      const float z = depth.at<float>(v, u);
      ASSERT_TRUE(std::isfinite(z) && z >= 0.0f) << "at " << u << "," << v << ": " << z;
    }
  }
}

bool SameBytes(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type() || !a.isContinuous() || !b.isContinuous()) {
    return false;
  }
  return std::memcmp(a.data, b.data, a.total() * a.elemSize()) == 0;
}

// Restores the thread count a test changes.
class ThreadCountGuard {
 public:
  ThreadCountGuard() : saved_(GetNumThreads()) {}
  ~ThreadCountGuard() { SetNumThreads(saved_); }

 private:
  int saved_;
};

// Mean and standard deviation of (noisy - clean) over all pixels of `frames` frames; fails
// when a pixel is lost.
struct ErrorStats {
  double mean = 0, std = 0;
  size_t count = 0;
};
ErrorStats MeasureLqError(const LqDepthNoise& noise, const RenderBuffers& clean, int frames,
                          uint64_t rng_seed) {
  std::mt19937_64 rng(rng_seed);
  double sum = 0, sum_sq = 0;
  size_t count = 0, lost = 0;
  for (int f = 0; f < frames; ++f) {
    const cv::Mat noisy = noise.Apply(clean, &rng);
    for (int v = 0; v < noisy.rows; ++v) {
      for (int u = 0; u < noisy.cols; ++u) {
        const float z = noisy.at<float>(v, u);
        if (z <= 0) {
          ++lost;
          continue;
        }
        const double e = z - clean.depth_m.at<float>(v, u);
        sum += e;
        sum_sq += e * e;
        ++count;
      }
    }
  }
  EXPECT_EQ(lost, 0u);
  ErrorStats s;
  s.count = count;
  s.mean = sum / count;
  s.std = std::sqrt(sum_sq / count - s.mean * s.mean);
  return s;
}

// ---------------------------------------------------------------------------------------
// LQ depth.

TEST(LqDepthNoiseTest, ErrorSigmaFormula) {
  const LqDepthNoiseOptions o;  // defaults: 1.5 mm + 3.5 mm/m^2 z^2, ratio 0.6, b 2 cm, 1/8 px
  const LqDepthNoise noise(o, LqCamera(), 1);
  const double z = 1.5;
  const double sigma = 0.0015 + 0.0035 * z * z;
  const double q = z * z / (593.7 * 0.02 * 8.0);
  EXPECT_NEAR(noise.ErrorSigmaM(z), std::sqrt(sigma * sigma * 1.36 + q * q / 12.0), 1e-12);
  EXPECT_EQ(noise.ErrorSigmaM(0.0), 0.0);
}

TEST(LqDepthNoiseTest, MeasuredErrorMatchesErrorSigmaOnFrontoParallelPlanes) {
  const LqDepthNoise noise(LqNoDropouts(), LqCamera(), 7);
  for (const double z : {0.8, 1.5, 2.5}) {
    const ErrorStats s = MeasureLqError(noise, FrontoPlane(LqCamera(), z), 30, 100 + z * 10);
    const double predicted = noise.ErrorSigmaM(z);
    SCOPED_TRACE("z = " + std::to_string(z));
    EXPECT_EQ(s.count, 30u * 640u * 480u);
    EXPECT_NEAR(s.std / predicted, 1.0, 0.10) << "measured " << s.std << " predicted " << predicted;
    // The mean is the device's disparity-offset bias (nearer, growing with z²).
    EXPECT_LT(std::abs(s.mean - noise.BiasM(z)), 0.2 * predicted)
        << "mean error " << s.mean << ", bias " << noise.BiasM(z);
  }
}

TEST(LqDepthNoiseTest, DisparityOffsetBiasesDepthNearerByZSquared) {
  const LqDepthNoise noise(LqDepthNoiseOptions{}, LqCamera(), 7);
  const double fb = LqCamera().fx * 0.02;
  for (const double z : {1.0, 2.0, 3.0}) {
    EXPECT_NEAR(noise.BiasM(z), fb / (fb / z + 0.03) - z, 1e-12);
    EXPECT_NEAR(noise.BiasM(z), -z * z * 0.03 / fb, 0.02 * z * z * 0.03 / fb);
  }
  EXPECT_LT(noise.BiasM(2.0), 4.0 * noise.BiasM(1.0) * 0.95);  // a bit more than z² (nearer)
  // Measured without the white and low-frequency noise, on a slanted plane spanning many
  // disparity levels (so the rounding averages out): the mean error is the mean bias.
  LqDepthNoiseOptions o = LqNoDropouts();
  o.sigma0_m = 0.0;
  o.sigma2_per_m = 0.0;
  const PinholeCamera camera = LqCamera();
  const LqDepthNoise biased(o, camera, 7);
  const RenderBuffers clean = PlaneBuffers(camera, Eigen::Vector3d(0.5, 0.0, 1.0),
                                           2.5 * Eigen::Vector3d(0.5, 0, 1).normalized().z());
  std::mt19937_64 rng(5);
  const cv::Mat noisy = biased.Apply(clean, &rng);
  double error = 0, bias = 0;
  size_t n = 0;
  for (int v = 0; v < noisy.rows; ++v) {
    for (int u = 0; u < noisy.cols; ++u) {
      const double z = clean.depth_m.at<float>(v, u);
      if (noisy.at<float>(v, u) <= 0.0f) continue;
      error += noisy.at<float>(v, u) - z;
      bias += biased.BiasM(z);
      ++n;
    }
  }
  ASSERT_GT(n, 1000u);
  EXPECT_NEAR(error / n, bias / n, 0.1 * std::abs(bias / n));
  EXPECT_LT(bias / n, -0.005);
}

// One device records every take: the fixed pattern comes from the device seed.
TEST(LqDepthNoiseTest, TheStaticPatternBelongsToTheDevice) {
  LqDepthNoiseOptions o = LqNoDropouts();
  o.sigma0_m = 0.0;
  o.sigma2_per_m = 0.01;
  o.lowfreq_ratio = 1.0;
  o.lowfreq_temporal_share = 0.0;  // only the static field
  o.subpixel = 1024.0;             // quantisation negligible
  o.disparity_offset_px = 0.0;
  const RenderBuffers plane = FrontoPlane(LqCamera(), 1.0);
  auto frame = [&](uint64_t device, uint64_t frame_seed) {
    std::mt19937_64 rng(frame_seed);
    return LqDepthNoise(o, LqCamera(), device).Apply(plane, &rng);
  };
  // Two "takes" (different frame streams) with one device share the pattern: their
  // difference is the white noise alone; with another device it holds the pattern too.
  const cv::Mat same = frame(1, 10) - frame(1, 20);
  const cv::Mat other = frame(1, 10) - frame(2, 20);
  cv::Scalar m, sd_same, sd_other;
  cv::meanStdDev(same, m, sd_same);
  cv::meanStdDev(other, m, sd_other);
  // sqrt(2) σ against sqrt(2 + 2) σ.
  EXPECT_NEAR(sd_other[0] / sd_same[0], std::sqrt(2.0), 0.15)
      << sd_same[0] << " vs " << sd_other[0];
}

// The low-frequency field is part static (the same in every frame of a take) and part new
// each frame: the per-pixel mean error over many frames keeps the static part.
TEST(LqDepthNoiseTest, StaticShareOfLowFrequencyErrorSurvivesTemporalAveraging) {
  const double z = 1.5;
  const RenderBuffers clean = FrontoPlane(LqCamera(), z);
  const int frames = 30;
  for (const double share : {0.5, 1.0}) {
    LqDepthNoiseOptions o = LqNoDropouts();
    o.lowfreq_temporal_share = share;
    const LqDepthNoise noise(o, LqCamera(), 3);
    std::mt19937_64 rng(11);
    cv::Mat sum = cv::Mat::zeros(480, 640, CV_64FC1);
    for (int f = 0; f < frames; ++f) {
      cv::Mat noisy = noise.Apply(clean, &rng), e;
      noisy.convertTo(e, CV_64FC1);
      sum += e - z;
    }
    const cv::Mat mean_error = sum / frames;
    cv::Scalar m, sd;
    cv::meanStdDev(mean_error, m, sd);
    const double sigma = o.sigma0_m + o.sigma2_per_m * z * z;
    const double lowfreq_var = o.lowfreq_ratio * o.lowfreq_ratio * sigma * sigma;
    const double total_var = std::pow(noise.ErrorSigmaM(z), 2);
    const double static_var = (1.0 - share) * lowfreq_var;
    const double predicted = std::sqrt(static_var + (total_var - static_var) / frames);
    EXPECT_NEAR(sd[0] / predicted, 1.0, 0.15) << "share " << share << ": std of the temporal "
                                              << "mean " << sd[0] << ", predicted " << predicted;
  }
}

TEST(LqDepthNoiseTest, QuantisationAloneGivesTheDisparityLevels) {
  LqDepthNoiseOptions o = LqNoDropouts();
  o.sigma0_m = 0.0;
  o.sigma2_per_m = 0.0;
  o.lowfreq_ratio = 0.0;
  o.disparity_offset_px = 0.0;  // (the device's calibration error; tested above)
  const PinholeCamera camera = LqCamera();
  const LqDepthNoise noise(o, camera, 1);
  // A plane slanted about the vertical axis: depth from about 1.2 m to 2.1 m.
  const RenderBuffers clean = PlaneBuffers(camera, Eigen::Vector3d(0.5, 0.0, 1.0),
                                           1.5 * Eigen::Vector3d(0.5, 0, 1).normalized().z());
  std::mt19937_64 rng(5);
  const cv::Mat noisy = noise.Apply(clean, &rng);
  const double fb = camera.fx * o.baseline_m;
  std::set<float> values;
  std::set<long> clean_levels;
  double d_min = 1e9, d_max = 0;
  double worst_level_error = 0, worst_disparity_error = 0;
  for (int v = 0; v < noisy.rows; ++v) {
    for (int u = 0; u < noisy.cols; ++u) {
      const float z = noisy.at<float>(v, u);
      ASSERT_GT(z, 0.0f);
      const double d_clean = fb / clean.depth_m.at<float>(v, u);
      const double levels = fb / z * o.subpixel;
      worst_level_error = std::max(worst_level_error, std::abs(levels - std::round(levels)));
      worst_disparity_error = std::max(worst_disparity_error, std::abs(fb / z - d_clean));
      values.insert(z);
      clean_levels.insert(std::lround(d_clean * o.subpixel));
      d_min = std::min(d_min, d_clean);
      d_max = std::max(d_max, d_clean);
    }
  }
  // Every output is a disparity level k / subpixel, the nearest to the true disparity.
  EXPECT_LT(worst_level_error, 1e-3);
  EXPECT_LE(worst_disparity_error, 0.5 / o.subpixel + 1e-4);
  EXPECT_EQ(values.size(), clean_levels.size());
  EXPECT_LE(values.size(), static_cast<size_t>((d_max - d_min) * o.subpixel) + 2);
  EXPECT_GT(values.size(), 10u);  // the plane really spans many levels
}

// Correlation of the errors of adjacent pixels (right neighbours, or those below),
// pooled over frames.
double NeighbourCorrelation(const LqDepthNoise& noise, const RenderBuffers& clean, int frames,
                            bool vertical = false) {
  std::mt19937_64 rng(21);
  const int du = vertical ? 0 : 1, dv = vertical ? 1 : 0;
  double sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
  size_t n = 0;
  for (int f = 0; f < frames; ++f) {
    const cv::Mat noisy = noise.Apply(clean, &rng);
    for (int v = 0; v + dv < noisy.rows; ++v) {
      for (int u = 0; u + du < noisy.cols; ++u) {
        const double a = noisy.at<float>(v, u) - clean.depth_m.at<float>(v, u);
        const double b = noisy.at<float>(v + dv, u + du) - clean.depth_m.at<float>(v + dv, u + du);
        sa += a;
        sb += b;
        saa += a * a;
        sbb += b * b;
        sab += a * b;
        ++n;
      }
    }
  }
  const double ma = sa / n, mb = sb / n;
  return (sab / n - ma * mb) / std::sqrt((saa / n - ma * ma) * (sbb / n - mb * mb));
}

TEST(LqDepthNoiseTest, LowFrequencyErrorIsSpatiallyCorrelated) {
  const double z = 0.6;
  const RenderBuffers clean = FrontoPlane(LqCamera(), z);
  const LqDepthNoiseOptions with = LqNoDropouts();  // lowfreq_ratio 0.6
  const LqDepthNoise noise_with(with, LqCamera(), 2);
  // Adjacent pixels share the smooth field; white and quantisation errors are independent.
  const double sigma = with.sigma0_m + with.sigma2_per_m * z * z;
  const double predicted =
      std::pow(with.lowfreq_ratio * sigma, 2) / std::pow(noise_with.ErrorSigmaM(z), 2);
  const double corr_with = NeighbourCorrelation(noise_with, clean, 10);
  EXPECT_GT(corr_with, 0.2);
  EXPECT_NEAR(corr_with, predicted, 0.03);
  EXPECT_NEAR(NeighbourCorrelation(noise_with, clean, 10, /*vertical=*/true), predicted, 0.03);

  // Without it, neither horizontal nor vertical neighbours are correlated (the per-row
  // generators are independent).
  LqDepthNoiseOptions without = with;
  without.lowfreq_ratio = 0.0;
  const LqDepthNoise noise_without(without, LqCamera(), 2);
  EXPECT_LT(std::abs(NeighbourCorrelation(noise_without, clean, 10)), 0.05);
  EXPECT_LT(std::abs(NeighbourCorrelation(noise_without, clean, 10, /*vertical=*/true)), 0.05);
}

// Share of invalid pixels of `noisy` among those where `where(u, v)` holds.
double LostShare(const cv::Mat& noisy, const std::function<bool(int, int)>& where) {
  size_t n = 0, lost = 0;
  for (int v = 0; v < noisy.rows; ++v) {
    for (int u = 0; u < noisy.cols; ++u) {
      if (!where(u, v)) continue;
      ++n;
      lost += noisy.at<float>(v, u) <= 0;
    }
  }
  return n == 0 ? -1.0 : static_cast<double>(lost) / n;
}

// Columns of the invalid pixels in each row.
std::vector<std::vector<int>> InvalidColumnsPerRow(const cv::Mat& depth) {
  std::vector<std::vector<int>> rows(depth.rows);
  for (int v = 0; v < depth.rows; ++v) {
    for (int u = 0; u < depth.cols; ++u) {
      if (depth.at<float>(v, u) <= 0) rows[v].push_back(u);
    }
  }
  return rows;
}

TEST(LqDepthNoiseTest, ProjectorShadowBandLiesLeftOfForegroundEdges) {
  const cv::Rect box(240, 160, 160, 160);  // columns 240..399, rows 160..319
  const RenderBuffers clean = BoxBuffers(LqCamera(), 1.0, 2.0, box);
  for (const int band : {4, 7}) {
    LqDepthNoiseOptions o = LqNoDropouts();
    o.shadow_band_px = band;  // edge_dropout stays 0
    const LqDepthNoise noise(o, LqCamera(), 1);
    std::mt19937_64 rng(3);
    const cv::Mat noisy = noise.Apply(clean, &rng);
    const std::vector<std::vector<int>> invalid = InvalidColumnsPerRow(noisy);
    for (int v = 0; v < noisy.rows; ++v) {
      SCOPED_TRACE("band " + std::to_string(band) + ", row " + std::to_string(v));
      if (v < box.y || v >= box.y + box.height) {
        EXPECT_TRUE(invalid[v].empty());
        continue;
      }
      // A contiguous run ending just left of the box's left edge, nothing on the right.
      ASSERT_GE(static_cast<int>(invalid[v].size()), band - 1);
      ASSERT_LE(static_cast<int>(invalid[v].size()), band + 1);
      EXPECT_EQ(invalid[v].back(), box.x - 1);
      EXPECT_EQ(invalid[v].back() - invalid[v].front() + 1, static_cast<int>(invalid[v].size()));
      for (const int u : invalid[v]) EXPECT_LT(u, box.x);
    }
  }
}

TEST(LqDepthNoiseTest, SteepContinuousSlopeCastsNoShadow) {
  // Depth rising leftwards by 2 cm per pixel: 8 cm over the 4-pixel band, but no pixel-to-
  // pixel jump above edge_jump_m (5 cm), so no foreground edge and no shadow.
  LqDepthNoiseOptions o = LqNoDropouts();
  o.shadow_band_px = 4;
  const RenderBuffers clean = MakeBuffers(
      LqCamera(), [](int u, int) { return 1.0 + 0.02 * (640 - u); }, [](int, int) { return 0.5; },
      [](int, int) { return 1.0; });
  std::mt19937_64 rng(3);
  EXPECT_EQ(
      LostShare(LqDepthNoise(o, LqCamera(), 1).Apply(clean, &rng), [](int, int) { return true; }),
      0.0);
}

TEST(LqDepthNoiseTest, EdgeDropoutHitsOnlyPixelsNextToDepthJumps) {
  const cv::Rect box(240, 160, 160, 160);
  const RenderBuffers clean = BoxBuffers(LqCamera(), 1.0, 2.0, box);
  LqDepthNoiseOptions o = LqNoDropouts();
  o.edge_dropout = 0.5;
  const LqDepthNoise noise(o, LqCamera(), 1);
  std::mt19937_64 rng(4);
  size_t edge = 0, edge_lost = 0, other_lost = 0;
  for (int f = 0; f < 10; ++f) {
    const cv::Mat noisy = noise.Apply(clean, &rng);
    for (int v = 0; v < noisy.rows; ++v) {
      for (int u = 0; u < noisy.cols; ++u) {
        const bool lost = noisy.at<float>(v, u) <= 0;
        if (NextToJump(clean.depth_m, u, v, o.edge_jump_m)) {
          ++edge;
          edge_lost += lost;
        } else {
          other_lost += lost;
        }
      }
    }
  }
  // Both sides of the four box edges: 4 * 160 - 4 pixels inside (the corners touch two
  // edges), 4 * 160 outside.
  EXPECT_EQ(edge, 10u * (4u * 160u - 4u + 4u * 160u));
  EXPECT_NEAR(static_cast<double>(edge_lost) / edge, 0.5, 0.05);
  EXPECT_EQ(other_lost, 0u);
}

TEST(LqDepthNoiseTest, DarkSurfacesLoseDarkDropoutOfTheirPixels) {
  LqDepthNoiseOptions o = LqNoDropouts();
  o.dark_dropout = 0.6;
  const LqDepthNoise noise(o, LqCamera(), 1);
  const RenderBuffers clean = MakeBuffers(
      LqCamera(), [](int, int) { return 1.2; }, [](int u, int) { return u < 320 ? 0.03 : 0.5; },
      [](int, int) { return 1.0; });
  std::mt19937_64 rng(6);
  const cv::Mat noisy = noise.Apply(clean, &rng);
  EXPECT_NEAR(LostShare(noisy, [](int u, int) { return u < 320; }), 0.6, 0.05);
  EXPECT_EQ(LostShare(noisy, [](int u, int) { return u >= 320; }), 0.0);
}

TEST(LqDepthNoiseTest, GrazingSurfacesLoseGrazingDropoutOfTheirPixels) {
  LqDepthNoiseOptions o = LqNoDropouts();
  o.grazing_dropout = 0.7;
  const LqDepthNoise noise(o, LqCamera(), 1);
  const RenderBuffers clean = MakeBuffers(
      LqCamera(), [](int, int) { return 1.2; }, [](int, int) { return 0.5; },
      [](int, int v) { return v < 240 ? 0.2 : 0.9; });
  std::mt19937_64 rng(6);
  const cv::Mat noisy = noise.Apply(clean, &rng);
  EXPECT_NEAR(LostShare(noisy, [](int, int v) { return v < 240; }), 0.7, 0.05);
  EXPECT_EQ(LostShare(noisy, [](int, int v) { return v >= 240; }), 0.0);
}

TEST(LqDepthNoiseTest, RangeDropoutRisesFromFalloffToMaxRange) {
  LqDepthNoiseOptions o;  // range_falloff 2.2 m, max_range 3.5 m, min_range 0.2 m
  o.edge_dropout = 0.0;
  o.dark_dropout = 0.0;
  o.grazing_dropout = 0.0;
  o.shadow_band_px = 0;
  const PinholeCamera camera = LqCamera();
  const LqDepthNoise noise(o, camera, 1);
  // A floor 0.5 m below the camera: depth from 1.2 m at the bottom row to far away.
  const RenderBuffers clean = PlaneBuffers(camera, Eigen::Vector3d(0, 1, 0), 0.5);
  std::mt19937_64 rng(8);
  const cv::Mat noisy = noise.Apply(clean, &rng);
  auto clean_z = [&](int u, int v) { return clean.depth_m.at<float>(v, u); };
  EXPECT_EQ(LostShare(noisy, [&](int u, int v) { return clean_z(u, v) > o.max_range_m; }), 1.0);
  EXPECT_EQ(LostShare(noisy,
                      [&](int u, int v) {
                        return clean_z(u, v) > 0 && clean_z(u, v) < o.range_falloff_m;
                      }),
            0.0);
  // In between, each pixel is lost with probability smoothstep((z - falloff) / (max -
  // falloff)); the measured share of each half of the interval matches the mean of that.
  const double mid = 0.5 * (o.range_falloff_m + o.max_range_m);
  for (const bool near_half : {true, false}) {
    auto in_half = [&](int u, int v) {
      const double z = clean_z(u, v);
      return near_half ? (z > o.range_falloff_m && z < mid) : (z >= mid && z < o.max_range_m);
    };
    double expected = 0;
    size_t n = 0;
    for (int v = 0; v < noisy.rows; ++v) {
      for (int u = 0; u < noisy.cols; ++u) {
        if (!in_half(u, v)) continue;
        const double t = (clean_z(u, v) - o.range_falloff_m) / (o.max_range_m - o.range_falloff_m);
        expected += t * t * (3 - 2 * t);
        ++n;
      }
    }
    ASSERT_GT(n, 5000u);
    EXPECT_NEAR(LostShare(noisy, in_half), expected / n, 0.02) << "near half " << near_half;
  }

  // Nothing closer than min_range_m.
  std::mt19937_64 rng2(9);
  EXPECT_EQ(LostShare(noise.Apply(FrontoPlane(camera, 0.15), &rng2), [](int, int) { return true; }),
            1.0);
  EXPECT_EQ(LostShare(noise.Apply(FrontoPlane(camera, 0.25), &rng2), [](int, int) { return true; }),
            0.0);
}

TEST(LqDepthNoiseTest, OutputIsFiniteAndNonNegativeAndZeroWhereNothingWasHit) {
  const PinholeCamera camera = LqCamera();
  const LqDepthNoise noise(LqDepthNoiseOptions{}, camera, 1);
  RenderBuffers clean = BoxBuffers(camera, 0.7, 2.6, cv::Rect(100, 100, 200, 200));
  clean.depth_m(cv::Rect(0, 0, 50, 50)).setTo(0.0f);
  clean.depth_m.at<float>(400, 400) = std::numeric_limits<float>::quiet_NaN();
  clean.depth_m.at<float>(401, 400) = -1.0f;
  clean.depth_m.at<float>(402, 400) = std::numeric_limits<float>::infinity();
  std::mt19937_64 rng(1);
  const cv::Mat noisy = noise.Apply(clean, &rng);
  ExpectValidDepthImage(noisy, cv::Size(640, 480));
  EXPECT_EQ(cv::countNonZero(noisy(cv::Rect(0, 0, 50, 50))), 0);
  EXPECT_EQ(noisy.at<float>(400, 400), 0.0f);
  EXPECT_EQ(noisy.at<float>(401, 400), 0.0f);
  EXPECT_EQ(noisy.at<float>(402, 400), 0.0f);
  // Buffers of the wrong size are a programming error.
  std::mt19937_64 rng2(1);
  EXPECT_FALSE(
      CheckErrorMessage([&] { noise.Apply(FrontoPlane(HqCamera(), 1.0), &rng2); }).empty());
}

// ---------------------------------------------------------------------------------------
// HQ depth.

TEST(HqDepthNoiseTest, AxialSigmaIsFankhauserModel) {
  const HqDepthNoise noise(HqDepthNoiseOptions{});
  EXPECT_NEAR(noise.AxialSigmaM(1.0), (1.5 - 0.5 + 0.3 + 0.0) * 1e-3, 1e-12);
  EXPECT_NEAR(noise.AxialSigmaM(3.0), (1.5 - 1.5 + 2.7) * 1e-3, 1e-12);
  // theta = 60 deg: theta^2 / (pi/2 - theta)^2 = 4.
  EXPECT_NEAR(noise.AxialSigmaM(1.0, kPi / 3), (1.3 + 0.1 * 4.0) * 1e-3, 1e-12);
  // Finite at and beyond grazing incidence.
  EXPECT_TRUE(std::isfinite(noise.AxialSigmaM(2.0, kPi / 2)));
  EXPECT_TRUE(std::isfinite(noise.AxialSigmaM(2.0, 2.0)));
  HqDepthNoiseOptions scaled;
  scaled.scale = 2.0;
  EXPECT_NEAR(HqDepthNoise(scaled).AxialSigmaM(1.0), 2.6e-3, 1e-12);
}

TEST(HqDepthNoiseTest, MeasuredStdMatchesAxialSigma) {
  const HqDepthNoise noise(HqDepthNoiseOptions{});
  struct Case {
    double z, cos_incidence;
  };
  for (const Case c : {Case{1.0, 1.0}, Case{3.0, 1.0}, Case{2.0, 0.5}}) {
    const RenderBuffers clean = MakeBuffers(
        HqCamera(), [&](int, int) { return c.z; }, [](int, int) { return 0.5; },
        [&](int, int) { return c.cos_incidence; });
    std::mt19937_64 rng(31);
    double sum = 0, sum_sq = 0;
    size_t n = 0;
    for (int f = 0; f < 10; ++f) {
      const cv::Mat noisy = noise.Apply(clean, &rng);
      for (int v = 0; v < noisy.rows; ++v) {
        for (int u = 0; u < noisy.cols; ++u) {
          const float z = noisy.at<float>(v, u);
          ASSERT_GT(z, 0.0f);
          const double e = z - c.z;
          sum += e;
          sum_sq += e * e;
          ++n;
        }
      }
    }
    const double mean = sum / n, std = std::sqrt(sum_sq / n - mean * mean);
    const double predicted = noise.AxialSigmaM(c.z, std::acos(c.cos_incidence));
    SCOPED_TRACE("z = " + std::to_string(c.z) + ", cos = " + std::to_string(c.cos_incidence));
    EXPECT_NEAR(std / predicted, 1.0, 0.10) << "measured " << std << ", predicted " << predicted;
    EXPECT_LT(std::abs(mean), 0.2 * predicted);
  }
}

TEST(HqDepthNoiseTest, FlyingPixelsOnlyAtJumpsAndBetweenTheSurfaces) {
  const HqDepthNoiseOptions o;  // flying_pixel_share 0.3
  const HqDepthNoise noise(o);
  const double z_near = 1.0, z_far = 2.0;
  const RenderBuffers clean = BoxBuffers(HqCamera(), z_near, z_far, cv::Rect(180, 140, 150, 140));
  std::mt19937_64 rng(41);
  size_t edge = 0, edge_flying = 0, away_flying = 0, outside = 0;
  for (int f = 0; f < 20; ++f) {
    const cv::Mat noisy = noise.Apply(clean, &rng);
    for (int v = 0; v < noisy.rows; ++v) {
      for (int u = 0; u < noisy.cols; ++u) {
        const double z0 = clean.depth_m.at<float>(v, u);
        const double z = noisy.at<float>(v, u);
        // Further from the own surface than 8 sigma: not sensor noise, a mixed pixel.
        const bool flying = std::abs(z - z0) > 8.0 * noise.AxialSigmaM(z0);
        if (NextToJump(clean.depth_m, u, v, o.edge_jump_m)) {
          ++edge;
          edge_flying += flying;
          if (flying && !(z > z_near && z < z_far)) ++outside;
        } else {
          away_flying += flying;
        }
      }
    }
  }
  EXPECT_EQ(away_flying, 0u);
  EXPECT_EQ(outside, 0u);
  EXPECT_NEAR(static_cast<double>(edge_flying) / edge, o.flying_pixel_share, 0.1);
  EXPECT_GT(edge_flying, 0u);
}

TEST(HqDepthNoiseTest, InvalidOutsideOperatingRangeAndAtGrazingIncidence) {
  const HqDepthNoise noise(HqDepthNoiseOptions{});  // 0.5 .. 4.5 m, grazing_cos 0.1
  std::mt19937_64 rng(51);
  auto lost = [&](double z, double cos_incidence) {
    const RenderBuffers clean = MakeBuffers(
        HqCamera(), [&](int, int) { return z; }, [](int, int) { return 0.5; },
        [&](int, int) { return cos_incidence; });
    const cv::Mat noisy = noise.Apply(clean, &rng);
    ExpectValidDepthImage(noisy, cv::Size(512, 424));
    return LostShare(noisy, [](int, int) { return true; });
  };
  EXPECT_EQ(lost(5.0, 1.0), 1.0);
  EXPECT_EQ(lost(4.6, 1.0), 1.0);
  EXPECT_EQ(lost(0.4, 1.0), 1.0);
  EXPECT_EQ(lost(2.0, 0.05), 1.0);
  EXPECT_EQ(lost(4.4, 1.0), 0.0);
  EXPECT_EQ(lost(0.6, 1.0), 0.0);
  EXPECT_EQ(lost(2.0, 0.15), 0.0);
}

// ---------------------------------------------------------------------------------------
// Colour.

cv::Mat Grey(int width, int height, double value) {
  return cv::Mat(height, width, CV_32FC3, cv::Scalar(value, value, value));
}

// Predicted std (output DN) of a channel with linear value `lin`: the noise in linear DN
// through the slope of the gamma encoding, plus the rounding to integers.
double PredictedColorStd(const ColorSensorOptions& o, double lin) {
  const double sigma_linear_dn =
      std::sqrt(o.shot_noise_dn * o.shot_noise_dn * lin / 0.5 + o.read_noise_dn * o.read_noise_dn);
  const double slope = std::pow(lin, 1.0 / o.gamma - 1.0) / o.gamma;  // d(out DN)/d(linear DN)
  return std::sqrt(std::pow(slope * sigma_linear_dn, 2) + 1.0 / 12.0);
}

TEST(ColorSensorTest, GreyGivesGammaEncodedMeanAndPredictedNoise) {
  ColorSensorOptions o;
  o.exposure = 1.2;
  o.white_balance = cv::Vec3d(0.9, 1.0, 1.3);
  const ColorSensor sensor(o);
  // Mid grey (the brief's case) and a dark grey, where read noise dominates the shot noise
  // and the gamma curve is steeper.
  for (const double grey : {0.5, 0.1}) {
    const cv::Mat input = Grey(640, 480, grey);
    std::mt19937_64 rng(61);
    const cv::Rect centre(304, 224, 32, 32);
    std::vector<double> sum(3, 0), sum_sq(3, 0);
    size_t n = 0;
    for (int f = 0; f < 10; ++f) {
      const cv::Mat out = sensor.Apply(input, &rng);
      ASSERT_EQ(out.type(), CV_8UC3);
      ASSERT_EQ(out.size(), input.size());
      for (int v = centre.y; v < centre.br().y; ++v) {
        for (int u = centre.x; u < centre.br().x; ++u) {
          const cv::Vec3b p = out.at<cv::Vec3b>(v, u);
          for (int ch = 0; ch < 3; ++ch) {
            sum[ch] += p[ch];
            sum_sq[ch] += static_cast<double>(p[ch]) * p[ch];
          }
          ++n;
        }
      }
    }
    for (int ch = 0; ch < 3; ++ch) {
      const double lin = grey * o.exposure * o.white_balance[ch];
      const double mean = sum[ch] / n, std = std::sqrt(sum_sq[ch] / n - mean * mean);
      SCOPED_TRACE("grey " + std::to_string(grey) + ", channel " + std::to_string(ch));
      EXPECT_NEAR(mean, 255.0 * std::pow(lin, 1.0 / 2.2), 2.0);
      EXPECT_NEAR(std / PredictedColorStd(o, lin), 1.0, 0.2) << "std " << std;
    }
  }
}

TEST(ColorSensorTest, VignettingDarkensTheCorners) {
  ColorSensorOptions o;  // vignetting 0.15
  o.read_noise_dn = 0.0;
  o.shot_noise_dn = 0.0;
  const ColorSensor sensor(o);
  std::mt19937_64 rng(62);
  const cv::Mat out = sensor.Apply(Grey(640, 480, 0.5), &rng);
  EXPECT_NEAR(out.at<cv::Vec3b>(0, 0)[1], 255.0 * std::pow(0.5 * (1 - 0.15), 1 / 2.2), 1.0);
  EXPECT_NEAR(out.at<cv::Vec3b>(479, 639)[1], 255.0 * std::pow(0.5 * (1 - 0.15), 1 / 2.2), 1.0);
  EXPECT_NEAR(out.at<cv::Vec3b>(240, 320)[1], 255.0 * std::pow(0.5, 1 / 2.2), 1.0);
  // Without noise the encoding is exactly round(255 v^(1/gamma)).
  EXPECT_EQ(out.at<cv::Vec3b>(240, 320)[1], std::lround(255.0 * std::pow(0.5, 1 / 2.2)));
}

TEST(ColorSensorTest, WhiteBalanceSetsTheChannelRatios) {
  ColorSensorOptions a, b;
  b.white_balance = cv::Vec3d(1.3, 1.0, 0.8);
  const cv::Mat input = Grey(320, 240, 0.4);
  std::mt19937_64 rng(63);
  const cv::Scalar mean_a = cv::mean(ColorSensor(a).Apply(input, &rng)(cv::Rect(140, 100, 40, 40)));
  const cv::Scalar mean_b = cv::mean(ColorSensor(b).Apply(input, &rng)(cv::Rect(140, 100, 40, 40)));
  const double ratio_a = mean_a[0] / mean_a[2], ratio_b = mean_b[0] / mean_b[2];
  EXPECT_NEAR(ratio_a, 1.0, 0.02);
  EXPECT_NEAR(ratio_b, std::pow(1.3 / 0.8, 1 / 2.2), 0.02);
  EXPECT_GT(ratio_b - ratio_a, 0.2);
}

TEST(ColorSensorTest, ClampsAndHandlesNonFiniteInput) {
  ColorSensorOptions o;
  const ColorSensor sensor(o);
  cv::Mat input = Grey(64, 48, 3.0);
  input.at<cv::Vec3f>(10, 10) = cv::Vec3f(-1.0f, std::numeric_limits<float>::quiet_NaN(), 0.0f);
  std::mt19937_64 rng(64);
  const cv::Mat out = sensor.Apply(input, &rng);
  EXPECT_EQ(out.at<cv::Vec3b>(20, 20), cv::Vec3b(255, 255, 255));
  EXPECT_LT(out.at<cv::Vec3b>(10, 10)[0], 20);
  EXPECT_LT(out.at<cv::Vec3b>(10, 10)[1], 20);
  std::mt19937_64 rng2(1);
  EXPECT_FALSE(CheckErrorMessage([&] { sensor.Apply(cv::Mat(4, 4, CV_8UC3), &rng2); }).empty());
}

// ---------------------------------------------------------------------------------------
// Determinism.

TEST(NoiseDeterminismTest, SameSeedSameOutputWhateverTheThreadCount) {
  ThreadCountGuard guard;
  const RenderBuffers lq_clean = BoxBuffers(LqCamera(), 0.9, 2.4, cv::Rect(200, 100, 200, 250));
  const RenderBuffers hq_clean = BoxBuffers(HqCamera(), 0.9, 2.4, cv::Rect(150, 100, 150, 200));
  const LqDepthNoise lq(LqDepthNoiseOptions{}, LqCamera(), 12);
  const HqDepthNoise hq(HqDepthNoiseOptions{});
  const ColorSensor color(ColorSensorOptions{});
  auto run = [&](int threads, uint64_t seed) {
    SetNumThreads(threads);
    std::mt19937_64 rng(seed);
    std::vector<cv::Mat> out;
    out.push_back(lq.Apply(lq_clean, &rng));
    out.push_back(hq.Apply(hq_clean, &rng));
    out.push_back(color.Apply(lq_clean.color, &rng));
    // Each Apply advanced the generator by exactly one draw.
    std::mt19937_64 expected(seed);
    expected.discard(3);
    EXPECT_TRUE(rng == expected);
    return out;
  };
  const std::vector<cv::Mat> one = run(1, 99), two = run(2, 99), other = run(2, 100);
  for (size_t i = 0; i < one.size(); ++i) {
    SCOPED_TRACE("output " + std::to_string(i));
    EXPECT_TRUE(SameBytes(one[i], two[i]));
    EXPECT_FALSE(SameBytes(one[i], other[i]));
  }
  // The static part of the low-frequency field comes from the constructor's seed.
  SetNumThreads(2);
  std::mt19937_64 rng_a(5), rng_b(5), rng_c(5);
  const cv::Mat a = lq.Apply(lq_clean, &rng_a);
  const cv::Mat b = LqDepthNoise(LqDepthNoiseOptions{}, LqCamera(), 12).Apply(lq_clean, &rng_b);
  const cv::Mat c = LqDepthNoise(LqDepthNoiseOptions{}, LqCamera(), 13).Apply(lq_clean, &rng_c);
  EXPECT_TRUE(SameBytes(a, b));
  EXPECT_FALSE(SameBytes(a, c));
}

// ---------------------------------------------------------------------------------------
// Option checks.

template <typename Options>
std::string CheckMessage(Options options, const std::function<void(Options*)>& spoil) {
  spoil(&options);
  return InputErrorMessage([&] { options.Check(); });
}

// The defaults pass their own checks, and what truth.json records of an LQ model reads
// back as the same model: every field survives, so --lq-noise overrides and a recorded
// take's noise mean the same numbers.
TEST(NoiseOptionsTest, DefaultsAreValidAndTheLqModelSurvivesItsJson) {
  EXPECT_NO_THROW(LqDepthNoiseOptions{}.Check());
  EXPECT_NO_THROW(HqDepthNoiseOptions{}.Check());
  EXPECT_NO_THROW(ColorSensorOptions{}.Check());
  LqDepthNoiseOptions changed;
  changed.sigma0_m = 0.0021;
  changed.sigma2_per_m = 0.0047;
  changed.shadow_band_px = 6;
  changed.edge_dropout = 0.25;
  const Json json = LqNoiseToJson(changed);
  EXPECT_EQ(json.at("sigma0_m").get<double>(), 0.0021);
  EXPECT_EQ(json.at("shadow_band_px").get<int>(), 6);
  EXPECT_EQ(LqNoiseToJson(LqNoiseFromJson(json, "noise")), json);
  EXPECT_NE(LqNoiseToJson(LqDepthNoiseOptions{}), json);
}

TEST(NoiseOptionsTest, LqCheckNamesTheBadField) {
  using O = LqDepthNoiseOptions;
  const O base;
  EXPECT_TRUE(Contains(CheckMessage<O>(base, [](O* o) { o->sigma0_m = -0.001; }), "sigma0_m"));
  EXPECT_TRUE(Contains(CheckMessage<O>(base, [](O* o) { o->sigma2_per_m = NAN; }), "sigma2_per_m"));
  EXPECT_TRUE(
      Contains(CheckMessage<O>(base, [](O* o) { o->lowfreq_ratio = -1; }), "lowfreq_ratio"));
  EXPECT_TRUE(
      Contains(CheckMessage<O>(base, [](O* o) { o->lowfreq_cell_px = 0.5; }), "lowfreq_cell_px"));
  EXPECT_TRUE(Contains(CheckMessage<O>(base, [](O* o) { o->lowfreq_temporal_share = 1.5; }),
                       "lowfreq_temporal_share"));
  EXPECT_TRUE(Contains(CheckMessage<O>(base, [](O* o) { o->baseline_m = 0; }), "baseline_m"));
  EXPECT_TRUE(Contains(CheckMessage<O>(base, [](O* o) { o->subpixel = -8; }), "subpixel"));
  EXPECT_TRUE(Contains(CheckMessage<O>(base, [](O* o) { o->edge_jump_m = 0; }), "edge_jump_m"));
  EXPECT_TRUE(
      Contains(CheckMessage<O>(base, [](O* o) { o->shadow_band_px = -1; }), "shadow_band_px"));
  EXPECT_TRUE(Contains(CheckMessage<O>(base, [](O* o) { o->edge_dropout = 2; }), "edge_dropout"));
  EXPECT_TRUE(
      Contains(CheckMessage<O>(base, [](O* o) { o->dark_dropout = -0.1; }), "dark_dropout"));
  EXPECT_TRUE(Contains(CheckMessage<O>(base, [](O* o) { o->dark_albedo = 1.1; }), "dark_albedo"));
  EXPECT_TRUE(Contains(CheckMessage<O>(base, [](O* o) { o->grazing_cos = -0.1; }), "grazing_cos"));
  EXPECT_TRUE(
      Contains(CheckMessage<O>(base, [](O* o) { o->grazing_dropout = 1.1; }), "grazing_dropout"));
  EXPECT_TRUE(Contains(CheckMessage<O>(base, [](O* o) { o->min_range_m = -1; }), "min_range_m"));
  EXPECT_TRUE(Contains(CheckMessage<O>(base, [](O* o) { o->max_range_m = 0.2; }), "max_range_m"));
  EXPECT_TRUE(
      Contains(CheckMessage<O>(base, [](O* o) { o->range_falloff_m = 5.0; }), "range_falloff_m"));
  // The constructor checks too.
  O bad;
  bad.sigma0_m = -1;
  EXPECT_TRUE(Contains(InputErrorMessage([&] { LqDepthNoise(bad, LqCamera(), 1); }), "sigma0_m"));
}

TEST(NoiseOptionsTest, HqCheckNamesTheBadField) {
  using O = HqDepthNoiseOptions;
  const O base;
  EXPECT_TRUE(Contains(CheckMessage<O>(base, [](O* o) { o->scale = -1; }), "scale"));
  EXPECT_TRUE(Contains(CheckMessage<O>(base, [](O* o) { o->edge_jump_m = -1; }), "edge_jump_m"));
  EXPECT_TRUE(Contains(CheckMessage<O>(base, [](O* o) { o->flying_pixel_share = 1.5; }),
                       "flying_pixel_share"));
  EXPECT_TRUE(Contains(CheckMessage<O>(base, [](O* o) { o->min_range_m = -0.5; }), "min_range_m"));
  EXPECT_TRUE(Contains(CheckMessage<O>(base, [](O* o) { o->max_range_m = 0.5; }), "max_range_m"));
  EXPECT_TRUE(Contains(CheckMessage<O>(base, [](O* o) { o->grazing_cos = 2; }), "grazing_cos"));
  O bad;
  bad.flying_pixel_share = -1;
  EXPECT_TRUE(Contains(InputErrorMessage([&] { HqDepthNoise{bad}; }), "flying_pixel_share"));
}

TEST(NoiseOptionsTest, ColorCheckNamesTheBadField) {
  using O = ColorSensorOptions;
  const O base;
  EXPECT_TRUE(Contains(CheckMessage<O>(base, [](O* o) { o->exposure = 0; }), "exposure"));
  EXPECT_TRUE(
      Contains(CheckMessage<O>(base, [](O* o) { o->white_balance[2] = -1; }), "white_balance[2]"));
  EXPECT_TRUE(Contains(CheckMessage<O>(base, [](O* o) { o->gamma = 0; }), "gamma"));
  EXPECT_TRUE(
      Contains(CheckMessage<O>(base, [](O* o) { o->read_noise_dn = -1; }), "read_noise_dn"));
  EXPECT_TRUE(
      Contains(CheckMessage<O>(base, [](O* o) { o->shot_noise_dn = NAN; }), "shot_noise_dn"));
  EXPECT_TRUE(Contains(CheckMessage<O>(base, [](O* o) { o->vignetting = 1.5; }), "vignetting"));
  O bad;
  bad.gamma = -2;
  EXPECT_TRUE(Contains(InputErrorMessage([&] { ColorSensor{bad}; }), "gamma"));
}

// ---------------------------------------------------------------------------------------

}  // namespace
}  // namespace pairdepth
