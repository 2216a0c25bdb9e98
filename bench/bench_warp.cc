// Hot paths of warp/: the HQ (Kinect v2, 512x424) depth reprojected into a 640x480 LQ
// depth camera 10 cm and 3 degrees away, as the ground-truth builder does for every pair,
// and a 1920x1080 colour image resampled into that view; DIS optical flow between two
// 640x480 LQ colour frames (the motion compensation of the temporal figures) per preset
// and downscale, and a depth map warped by it. Single-threaded (the builder
// parallelises over frames). Run e.g. ./build/bin/bench_warp --benchmark_min_time=0.5
//
// items/s (points/s) counts valid source pixels for the warps and target pixels with
// depth for the colour sampling.

#include <benchmark/benchmark.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "pairdepth/geometry/camera.h"
#include "pairdepth/geometry/rigid3d.h"
#include "pairdepth/util/parallel.h"
#include "pairdepth/warp/optical_flow.h"
#include "pairdepth/warp/warp.h"

namespace pairdepth {
namespace {

constexpr double kPi = 3.14159265358979323846;

PinholeCamera KinectDepthCamera() {
  PinholeCamera camera = PinholeCamera::FromIntrinsics(512, 424, 365.5, 365.5, 254.9, 205.4);
  camera.distortion = {0.0905, -0.2707, 0.0, 0.0, 0.0957};
  return camera;
}

PinholeCamera LqDepthCamera() {
  PinholeCamera camera = PinholeCamera::FromIntrinsics(640, 480, 593.7, 593.7, 319.5, 239.5);
  camera.distortion = {0.012, -0.025, 0.0, 0.0, 0.0};
  return camera;
}

PinholeCamera HqColorCamera() {
  PinholeCamera camera = PinholeCamera::FromIntrinsics(1920, 1080, 1081.4, 1081.4, 959.5, 539.5);
  camera.distortion = {0.05, -0.07, 0.0, 0.0, 0.0};
  return camera;
}

Rigid3d LqFromHq() {
  const Eigen::Quaterniond rotation(
      Eigen::AngleAxisd(3.0 * kPi / 180.0, Eigen::Vector3d(0.1, 1.0, 0.2).normalized()));
  return Rigid3d(rotation, Eigen::Vector3d(0.1, 0.005, 0.01));
}

// A slanted wall (1.6 to 4 m) with a sphere of radius 0.5 m at 1.5 m in front of it, ray
// cast exactly; a band of invalid pixels (dark material, sensor edge) every 64 columns.
cv::Mat SceneDepth(const PinholeCamera& camera) {
  cv::Mat depth(camera.height, camera.width, CV_32FC1, cv::Scalar(0.0));
  const Eigen::Vector3d wall_normal = Eigen::Vector3d(-0.35, 0.1, 1.0).normalized();
  const double wall_offset = 2.2;
  const Eigen::Vector3d centre(-0.2, 0.1, 1.5);
  const double radius = 0.5;
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      if (u % 64 < 3) continue;
      const Eigen::Vector3d ray = camera.Unproject(Eigen::Vector2d(u, v), 1.0);
      double s = wall_offset / wall_normal.dot(ray);
      // |s * ray - centre|^2 = radius^2.
      const double a = ray.squaredNorm(), b = -2.0 * ray.dot(centre),
                   c = centre.squaredNorm() - radius * radius;
      const double discriminant = b * b - 4.0 * a * c;
      if (discriminant >= 0.0) s = std::min(s, (-b - std::sqrt(discriminant)) / (2.0 * a));
      if (s > 0.0 && s < 4.0) depth.at<float>(v, u) = static_cast<float>(s);
    }
  }
  return depth;
}

void WarpBenchmark(benchmark::State& state, const WarpOptions& options) {
  SetNumThreads(1);
  const PinholeCamera source = KinectDepthCamera();
  const PinholeCamera target = LqDepthCamera();
  const DepthWarper warper(source, target, options);
  const cv::Mat depth = SceneDepth(source);
  const Rigid3d transform = LqFromHq();
  const int points = cv::countNonZero(depth);
  for (auto _ : state) {
    cv::Mat warped = warper.Warp(depth, transform);
    benchmark::DoNotOptimize(warped.data);
  }
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations()) * points);
  state.counters["points/s"] = benchmark::Counter(static_cast<double>(points),
                                                  benchmark::Counter::kIsIterationInvariantRate);
  const cv::Mat warped = warper.Warp(depth, transform);
  state.counters["target_filled"] =
      static_cast<double>(cv::countNonZero(warped)) / (target.width * target.height);
  SetNumThreads(0);
}

void BM_WarpKinectIntoVga(benchmark::State& state) { WarpBenchmark(state, WarpOptions{}); }
BENCHMARK(BM_WarpKinectIntoVga)->Unit(benchmark::kMillisecond);

void BM_WarpKinectIntoVgaSplat1(benchmark::State& state) {
  WarpOptions options;
  options.splat_radius = 1;
  WarpBenchmark(state, options);
}
BENCHMARK(BM_WarpKinectIntoVgaSplat1)->Unit(benchmark::kMillisecond);

// The mesh warp (build-dataset --warp mesh), without and with its hidden-surface test.
void BM_WarpKinectIntoVgaMesh(benchmark::State& state) {
  WarpOptions options;
  options.method = WarpMethod::kMesh;
  options.hidden_tolerance = state.range(0) ? 0.02 : 0.0;
  WarpBenchmark(state, options);
}
BENCHMARK(BM_WarpKinectIntoVgaMesh)
    ->ArgName("hidden")
    ->Arg(0)
    ->Arg(1)
    ->Unit(benchmark::kMillisecond);

// Construction: one Newton undistortion per source pixel (once per camera pair).
void BM_DepthWarperConstruction(benchmark::State& state) {
  SetNumThreads(1);
  const PinholeCamera source = KinectDepthCamera();
  const PinholeCamera target = LqDepthCamera();
  for (auto _ : state) {
    DepthWarper warper(source, target);
    benchmark::DoNotOptimize(&warper);
  }
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations()) * source.width * source.height);
  SetNumThreads(0);
}
BENCHMARK(BM_DepthWarperConstruction)->Unit(benchmark::kMillisecond);

// The HQ colour (1920x1080) into the LQ view, through the LQ depth; with the occlusion
// test against the HQ depth seen from the colour camera.
void BM_SampleColorIntoVga(benchmark::State& state) {
  SetNumThreads(1);
  const PinholeCamera lq = LqDepthCamera();
  const PinholeCamera color_camera = HqColorCamera();
  const cv::Mat lq_depth = SceneDepth(lq);
  cv::Mat color(color_camera.height, color_camera.width, CV_8UC3);
  cv::RNG rng(3);
  rng.fill(color, cv::RNG::UNIFORM, cv::Scalar::all(0), cv::Scalar::all(256));
  const Rigid3d color_from_lq = LqFromHq().Inverse();
  const DepthWarper sampler(lq, color_camera);
  const cv::Mat color_view_depth = sampler.Warp(lq_depth, color_from_lq);
  const bool occlusion = state.range(0) != 0;
  const int points = cv::countNonZero(lq_depth);
  for (auto _ : state) {
    cv::Mat sampled = sampler.SampleColor(lq_depth, color, color_from_lq,
                                          occlusion ? &color_view_depth : nullptr);
    benchmark::DoNotOptimize(sampled.data);
  }
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations()) * points);
  state.counters["points/s"] = benchmark::Counter(static_cast<double>(points),
                                                  benchmark::Counter::kIsIterationInvariantRate);
  SetNumThreads(0);
}
BENCHMARK(BM_SampleColorIntoVga)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

// The one-off SampleColorIntoView, rays of the distorted LQ camera included.
void BM_SampleColorIntoViewOneOff(benchmark::State& state) {
  SetNumThreads(1);
  const PinholeCamera lq = LqDepthCamera();
  const PinholeCamera color_camera = HqColorCamera();
  const cv::Mat lq_depth = SceneDepth(lq);
  cv::Mat color(color_camera.height, color_camera.width, CV_8UC3, cv::Scalar(90, 120, 200));
  const Rigid3d color_from_lq = LqFromHq().Inverse();
  for (auto _ : state) {
    cv::Mat sampled = SampleColorIntoView(lq_depth, lq, color, color_camera, color_from_lq);
    benchmark::DoNotOptimize(sampled.data);
  }
  SetNumThreads(0);
}
BENCHMARK(BM_SampleColorIntoViewOneOff)->Unit(benchmark::kMillisecond);

// Two 640x480 frames of a textured scene, the second moved by (3, -2) px.
std::pair<cv::Mat, cv::Mat> FlowFrames() {
  cv::RNG rng(7);
  cv::Mat noise(480, 640, CV_32FC3);
  rng.fill(noise, cv::RNG::UNIFORM, 0.0, 255.0);
  cv::GaussianBlur(noise, noise, cv::Size(0, 0), 2.5);
  cv::normalize(noise, noise, 0, 255, cv::NORM_MINMAX);
  cv::Mat a, b;
  noise.convertTo(a, CV_8UC3);
  const cv::Mat m = (cv::Mat_<double>(2, 3) << 1, 0, 3, 0, 1, -2);
  cv::warpAffine(a, b, m, a.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
  return {a, b};
}

// Arg 0: DIS preset (0 ultrafast, 1 fast, 2 medium); arg 1: downscale.
void BM_BackwardFlowVga(benchmark::State& state) {
  SetNumThreads(1);
  const auto [previous, current] = FlowFrames();
  FlowOptions o;
  o.preset = static_cast<int>(state.range(0));
  o.downscale = static_cast<int>(state.range(1));
  for (auto _ : state) benchmark::DoNotOptimize(BackwardFlow(previous, current, o));
  state.SetItemsProcessed(state.iterations() * previous.total());
  SetNumThreads(0);
}
BENCHMARK(BM_BackwardFlowVga)
    ->Args({0, 2})
    ->Args({1, 2})
    ->Args({1, 1})
    ->Args({2, 2})
    ->Unit(benchmark::kMillisecond);

void BM_WarpDepthByFlowVga(benchmark::State& state) {
  const auto [previous, current] = FlowFrames();
  const cv::Mat flow = BackwardFlow(previous, current);
  cv::Mat depth(previous.size(), CV_32FC1, cv::Scalar(1.5f));
  for (auto _ : state) benchmark::DoNotOptimize(WarpToCurrent(depth, flow));
  state.SetItemsProcessed(state.iterations() * depth.total());
}
BENCHMARK(BM_WarpDepthByFlowVga)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace pairdepth

BENCHMARK_MAIN();
