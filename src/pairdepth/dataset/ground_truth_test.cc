// GroundTruthMaker against the simulator's clean depth at one instant: both sensors of a
// rig rendered at the same time, so the only errors left are the builder's (no motion of
// the scene between two captures, no alignment error).

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <opencv2/core.hpp>
#include <random>
#include <vector>

#include "pairdepth/dataset/dataset.h"
#include "pairdepth/sim/noise.h"
#include "pairdepth/sim/scene.h"
#include "pairdepth/sim/simulator.h"

namespace pairdepth {
namespace {

constexpr double kPi = 3.14159265358979323846;

// One instant of a rig: the HQ depth through its time-of-flight model (rounded to the
// recordings' 1 mm), and the LQ view's clean depth and figure mask.
struct Instant {
  cv::Mat hq_depth_m, lq_clean_m, lq_mask;
};

Instant RenderInstant(const Scene& scene, const RigCameras& cameras, const Rigid3d& lq_from_hq,
                      double t_s, uint64_t seed) {
  const Rigid3d world_from_lq = scene.SuggestedWorldFromCamera();
  RenderBuffers lq, hq;
  scene.Render(t_s, cameras.lq, world_from_lq, &lq, kRenderDepth | kRenderObjectId);
  scene.Render(t_s, cameras.hq_depth, world_from_lq * lq_from_hq, &hq,
               kRenderDepth | kRenderCosIncidence);
  std::mt19937_64 rng(seed);
  Instant instant;
  const cv::Mat noisy = HqDepthNoise(HqDepthNoiseOptions{}).Apply(hq, &rng);
  noisy.convertTo(instant.hq_depth_m, CV_32FC1, 1000.0);
  for (int y = 0; y < noisy.rows; ++y) {
    float* row = instant.hq_depth_m.ptr<float>(y);
    for (int x = 0; x < noisy.cols; ++x) row[x] = std::round(row[x]) * 1e-3f;
  }
  instant.lq_clean_m = lq.depth_m.clone();
  instant.lq_mask = lq.object_id == kObjectFigure;
  return instant;
}

// A rig: the HQ `baseline_m` from the LQ in the image-plane direction `direction_deg`
// (0 = to the LQ's right, 90 = below it), turned by 2 degrees.
Rigid3d Rig(double baseline_m, double direction_deg) {
  const double a = direction_deg * kPi / 180.0;
  const Rigid3d hq_from_lq(
      Eigen::Quaterniond(
          Eigen::AngleAxisd(2.0 * kPi / 180.0, Eigen::Vector3d(0.3, 1.0, 0.2).normalized())),
      Eigen::Vector3d(baseline_m * std::cos(a), baseline_m * std::sin(a), 0.01));
  return hq_from_lq.Inverse();
}

// The default preset's cameras as recordings' metadata, and a grey HQ colour frame (the
// tests read depth only).
struct PresetRig {
  RigCameras cameras;
  RecordingMetadata lq, hq;
  cv::Mat hq_color;
};

PresetRig DefaultPresetRig() {
  PresetRig rig;
  rig.cameras = PresetCameras("default");
  rig.lq.depth_camera = rig.lq.color_camera = rig.cameras.lq;
  rig.hq.depth_camera = rig.cameras.hq_depth;
  rig.hq.color_camera = rig.cameras.hq_color;
  rig.hq.color_from_depth = rig.cameras.hq_color_from_depth;
  rig.hq_color = cv::Mat(rig.cameras.hq_color.height, rig.cameras.hq_color.width, CV_8UC3,
                         cv::Scalar::all(128));
  return rig;
}

struct GrossCount {
  size_t target = 0, gross = 0;        // pixels with a target and a clean depth; of them off
  size_t person = 0, person_with = 0;  // the figure's pixels; of them with a target
  double Share() const { return target ? static_cast<double>(gross) / target : 0.0; }
  double Coverage() const { return person ? static_cast<double>(person_with) / person : 0.0; }
  void Add(const cv::Mat& target_m, const Instant& instant) {
    for (int y = 0; y < target_m.rows; ++y) {
      const float* t = target_m.ptr<float>(y);
      const float* c = instant.lq_clean_m.ptr<float>(y);
      const uint8_t* m = instant.lq_mask.ptr<uint8_t>(y);
      for (int x = 0; x < target_m.cols; ++x) {
        if (m[x]) {
          ++person;
          person_with += t[x] > 0.0f;
        }
        if (!(t[x] > 0.0f && c[x] > 0.0f)) continue;
        ++target;
        gross += std::abs(t[x] - c[x]) > 0.1f * c[x];
      }
    }
  }
};

// Gross target errors (off the clean depth by more than 10 % of it) over takes of the
// gaps scene (legs together, arms against the torso, a slatted chair, the far wall at
// 4.2 m inside the HQ's range), rigs of 6-15 cm in four directions, and instants standing
// (turning round) and walking.
struct GapsRun {
  GrossCount points, mesh, points_before, mesh_before;
};

GapsRun RunGaps() {
  const PresetRig rig = DefaultPresetRig();
  const RigCameras& cameras = rig.cameras;
  const RecordingMetadata &lq = rig.lq, &hq = rig.hq;
  const cv::Mat& hq_color = rig.hq_color;
  GroundTruthOptions points, mesh;
  points.warp.method = WarpMethod::kPoints;  // the default is the mesh
  mesh.warp.method = WarpMethod::kMesh;
  // The builder before: the points warp had only the see-through test; the mesh's hidden
  // test read the cleaned HQ depth, closed its gaps over 2 pixels and held one tolerance
  // along the whole ray.
  WarpOptions mesh_before;
  mesh_before.method = WarpMethod::kMesh;
  mesh_before.hidden_tolerance = 0.02;
  mesh_before.occluder_clearance = -0.02;
  mesh_before.hidden_gap_radius = 2;
  const DepthWarper points_before_warper(cameras.hq_depth, cameras.lq, WarpOptions{});
  const DepthWarper mesh_before_warper(cameras.hq_depth, cameras.lq, mesh_before);
  GapsRun run;
  SceneOptions scene_options = SceneSettings("gaps", "default", 10.0);
  scene_options.texture_size = 64;  // depth only: no texture is read
  uint64_t seed = 1;
  for (const uint64_t scene_seed : {1u, 2u}) {
    const Scene scene = Scene::Random(scene_seed, scene_options);
    for (const auto& [baseline, direction] : std::vector<std::pair<double, double>>{
             {0.06, 0.0}, {0.1, 60.0}, {0.15, 200.0}, {0.08, 300.0}}) {
      const Rigid3d lq_from_hq = Rig(baseline, direction);
      for (const double t : {1.0, 3.0, 5.0, 8.0}) {
        const Instant instant = RenderInstant(scene, cameras, lq_from_hq, t, ++seed);
        auto add = [&](const GroundTruthOptions& options, GrossCount* count) {
          const GroundTruthMaker maker(lq, hq, lq_from_hq, options);
          count->Add(maker.Make(instant.hq_depth_m, hq_color).depth_m, instant);
        };
        add(points, &run.points);
        add(mesh, &run.mesh);
        const cv::Mat hq_clean = RemoveDepthEdges(instant.hq_depth_m, 0.01);
        run.points_before.Add(
            RemoveSeeThrough(points_before_warper.Warp(hq_clean, lq_from_hq), 0.03, 3), instant);
        run.mesh_before.Add(mesh_before_warper.Warp(hq_clean, lq_from_hq), instant);
      }
    }
  }
  return run;
}

TEST(GroundTruthGaps, BackgroundSeenThroughNarrowGapsIsDropped) {
  const GapsRun run = RunGaps();
  for (const auto& [name, count] :
       std::vector<std::pair<const char*, GrossCount>>{{"points", run.points},
                                                       {"mesh", run.mesh},
                                                       {"points, before", run.points_before},
                                                       {"mesh, before", run.mesh_before}}) {
    std::printf("%-15s gross %.4f %% of %zu target pixels, %.1f %% of the person with a target\n",
                name, 100 * count.Share(), count.target, 100 * count.Coverage());
  }
  EXPECT_LE(run.points.Share(), 0.0005);
  EXPECT_LE(run.mesh.Share(), 0.0005);
  // The tests the fix replaced let through many times more.
  EXPECT_GT(run.points_before.Share(), 5 * run.points.Share());
  EXPECT_GT(run.mesh_before.Share(), 5 * run.mesh.Share());
  // And the silhouette stays: the person keeps nearly all of its target.
  EXPECT_GT(run.mesh.Coverage(), 0.95 * run.mesh_before.Coverage());
  EXPECT_GT(run.points.Coverage(), 0.95 * run.points_before.Coverage());
}

TEST(BlendTargetsInTime, InterpolatesOneSurfaceAndKeepsTheNearerFrameAtASilhouette) {
  cv::Mat d0(2, 3, CV_32FC1), d1(2, 3, CV_32FC1);
  // One surface moving 40 mm along the ray; a silhouette (2.0 -> 3.0 m); a target in one
  // frame only, either way round.
  d0.at<float>(0, 0) = 1.50f, d1.at<float>(0, 0) = 1.54f;
  d0.at<float>(0, 1) = 2.00f, d1.at<float>(0, 1) = 3.00f;
  d0.at<float>(0, 2) = 1.00f, d1.at<float>(0, 2) = 0.0f;
  d0.at<float>(1, 0) = 0.0f, d1.at<float>(1, 0) = 1.20f;
  d0.at<float>(1, 1) = 2.40f, d1.at<float>(1, 1) = 2.40f * 1.049f;  // just within 5 %
  d0.at<float>(1, 2) = 2.40f, d1.at<float>(1, 2) = 2.40f * 1.051f;  // just beyond
  int blended = 0;
  const cv::Mat out = BlendTargetsInTime(d0, d1, 0.25, 0.05, &blended);
  EXPECT_NEAR(out.at<float>(0, 0), 1.51f, 1e-6);
  EXPECT_EQ(out.at<float>(0, 1), 2.00f);
  EXPECT_EQ(out.at<float>(0, 2), 1.00f);
  EXPECT_EQ(out.at<float>(1, 0), 0.0f);  // the nearer frame has none: none
  EXPECT_NEAR(out.at<float>(1, 1), 2.40f * (1.0f + 0.25f * 0.049f), 1e-6);
  EXPECT_EQ(out.at<float>(1, 2), 2.40f);
  EXPECT_EQ(blended, 2);
  // Weight 0 is frame 0 itself.
  EXPECT_EQ(cv::norm(BlendTargetsInTime(d0, d1, 0.0, 0.05), d0, cv::NORM_INF), 0.0);
}

// The target of a walking, turning person at an LQ instant between two HQ frames 33 ms
// apart, 45 % of the way (the nearer frame 15 ms off, the build's largest gap): from the
// nearer frame alone (the paper) and interpolated between the two, against the LQ view's
// clean depth at the instant, on the person's pixels.
TEST(GroundTruthMaker, InterpolatingBetweenTheTwoHqFramesRemovesTheMotionBetweenCaptures) {
  const PresetRig rig = DefaultPresetRig();
  const RigCameras& cameras = rig.cameras;
  const RecordingMetadata &lq = rig.lq, &hq = rig.hq;
  const cv::Mat& hq_color = rig.hq_color;
  const Rigid3d lq_from_hq = Rig(0.08, 30.0);
  const GroundTruthMaker maker(lq, hq, lq_from_hq, GroundTruthOptions{});
  SceneOptions scene_options = SceneSettings("default", "default", 10.0);
  scene_options.texture_size = 64;
  const Scene scene = Scene::Random(3, scene_options);
  const double period = 1.0 / 30.0, alpha = 0.45;
  double sq_nearest = 0.0, sq_blended = 0.0, bias_nearest = 0.0, bias_blended = 0.0;
  size_t n = 0, gross_nearest = 0, gross_blended = 0;
  uint64_t seed = 100;
  for (double t0 = 0.5; t0 < 9.6; t0 += 0.5) {
    const Instant a = RenderInstant(scene, cameras, lq_from_hq, t0, ++seed);
    const Instant b = RenderInstant(scene, cameras, lq_from_hq, t0 + period, ++seed);
    const Instant at = RenderInstant(scene, cameras, lq_from_hq, t0 + alpha * period, ++seed);
    const cv::Mat nearest = maker.Make(a.hq_depth_m, hq_color).depth_m;
    const cv::Mat blended = maker.MakeBetween(a.hq_depth_m, hq_color, b.hq_depth_m, alpha).depth_m;
    for (int y = 0; y < nearest.rows; ++y) {
      for (int x = 0; x < nearest.cols; ++x) {
        const float c = at.lq_clean_m.at<float>(y, x);
        const float p = nearest.at<float>(y, x), q = blended.at<float>(y, x);
        if (!at.lq_mask.at<uint8_t>(y, x) || !(c > 0.0f) || !(p > 0.0f) || !(q > 0.0f)) continue;
        const double ep = p - c, eq = q - c;
        if (std::abs(ep) > 0.1 * c || std::abs(eq) > 0.1 * c) {
          gross_nearest += std::abs(ep) > 0.1 * c;
          gross_blended += std::abs(eq) > 0.1 * c;
          continue;
        }
        sq_nearest += ep * ep;
        sq_blended += eq * eq;
        bias_nearest += std::abs(ep);
        bias_blended += std::abs(eq);
        ++n;
      }
    }
  }
  ASSERT_GT(n, 100000u);
  const double rms_nearest = std::sqrt(sq_nearest / n), rms_blended = std::sqrt(sq_blended / n);
  std::printf(
      "person's target at 45 %% between HQ frames over %zu pixels: RMS %.2f mm nearest frame, "
      "%.2f mm interpolated (mean |error| %.2f / %.2f mm); gross %zu / %zu\n",
      n, rms_nearest * 1e3, rms_blended * 1e3, bias_nearest / n * 1e3, bias_blended / n * 1e3,
      gross_nearest, gross_blended);
  EXPECT_LT(rms_blended, 0.5 * rms_nearest);
  // A silhouette that moved keeps the nearer frame's target: no new gross errors.
  EXPECT_LE(gross_blended, gross_nearest + gross_nearest / 20 + 10);
}

}  // namespace
}  // namespace pairdepth
