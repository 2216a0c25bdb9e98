// The filter baselines (filters/) on one 640x480 depth frame: a slanted wall with a sphere
// in front, 5 mm noise and 10 % holes, and a textured colour guide. Single-threaded (the
// filter command and the parameter search parallelise over frames). For scale, OpenCV's
// own cv::bilateralFilter on the same frame (which has no hole handling) is timed too:
// the ratio BF / OpenCV is the cost of the normalisation (one 3-channel joint pass).
// Run e.g. ./build/bin/bench_filters --benchmark_min_time=0.5
//
// Arg: sigma_space_px (the kernel radius is round(1.5 sigma)).

#include <benchmark/benchmark.h>

#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/ximgproc/edge_filter.hpp>

#include "pairdepth/filters/filters.h"
#include "pairdepth/util/parallel.h"

namespace pairdepth {
namespace {

constexpr int kWidth = 640;
constexpr int kHeight = 480;

cv::Mat BenchDepth() {
  cv::Mat depth(kHeight, kWidth, CV_32FC1);
  cv::RNG rng(42);
  for (int v = 0; v < kHeight; ++v) {
    for (int u = 0; u < kWidth; ++u) {
      const double x = (u - 320.0) / 525.0, y = (v - 240.0) / 525.0;
      double z = 2.0 + 1.2 * x;                   // the wall
      const double dx = x - 0.05, dy = y + 0.02;  // the sphere, ~1.2 m away
      if (dx * dx + dy * dy < 0.09) z = 1.2 - 0.3 * std::sqrt(1.0 - (dx * dx + dy * dy) / 0.09);
      z += rng.gaussian(0.005);
      depth.at<float>(v, u) = rng.uniform(0.0, 1.0) < 0.1 ? 0.0f : static_cast<float>(z);
    }
  }
  return depth;
}

cv::Mat BenchGuide() {
  cv::Mat guide(kHeight, kWidth, CV_8UC3);
  cv::randu(guide, 0, 256);
  cv::GaussianBlur(guide, guide, cv::Size(9, 9), 3.0);
  return guide;
}

void SetPixels(benchmark::State& state) {
  state.SetItemsProcessed(state.iterations() * kWidth * kHeight);
}

void BM_Bilateral(benchmark::State& state) {
  SetNumThreads(1);
  const cv::Mat depth = BenchDepth();
  BilateralParams params;
  params.sigma_space_px = static_cast<double>(state.range(0));
  for (auto _ : state) benchmark::DoNotOptimize(BilateralFilterDepth(depth, params));
  SetPixels(state);
  SetNumThreads(0);
}
BENCHMARK(BM_Bilateral)->Arg(2)->Arg(4)->Unit(benchmark::kMillisecond);

void BM_OpenCvBilateralNoHoleHandling(benchmark::State& state) {
  SetNumThreads(1);
  const cv::Mat depth = BenchDepth();
  cv::Mat out;
  for (auto _ : state) {
    cv::bilateralFilter(depth, out, 0, 0.02, static_cast<double>(state.range(0)));
    benchmark::DoNotOptimize(out.data);
  }
  SetPixels(state);
  SetNumThreads(0);
}
BENCHMARK(BM_OpenCvBilateralNoHoleHandling)->Arg(2)->Arg(4)->Unit(benchmark::kMillisecond);

void BM_JointBilateral(benchmark::State& state) {
  SetNumThreads(1);
  const cv::Mat depth = BenchDepth();
  const cv::Mat guide = BenchGuide();
  JointBilateralParams params;
  params.sigma_space_px = static_cast<double>(state.range(0));
  for (auto _ : state) benchmark::DoNotOptimize(JointBilateralFilterDepth(depth, guide, params));
  SetPixels(state);
  SetNumThreads(0);
}
BENCHMARK(BM_JointBilateral)->Arg(2)->Arg(4)->Unit(benchmark::kMillisecond);

void BM_RollingGuidance4Iterations(benchmark::State& state) {
  SetNumThreads(1);
  const cv::Mat depth = BenchDepth();
  RollingGuidanceParams params;
  params.sigma_space_px = static_cast<double>(state.range(0));
  params.iterations = 4;
  for (auto _ : state) benchmark::DoNotOptimize(RollingGuidanceFilterDepth(depth, params));
  SetPixels(state);
  SetNumThreads(0);
}
BENCHMARK(BM_RollingGuidance4Iterations)->Arg(2)->Arg(4)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace pairdepth

BENCHMARK_MAIN();
