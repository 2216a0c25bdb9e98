// Simulator throughput: frames/s of `pairdepth simulate` for both presets, whole pipeline
// (render, sensor noise, encode, write), and the single-core cost of each stage of a
// frame, each camera rendered with the buffers the simulator asks for. Issue target: one
// 30 s default pair (about 1800 LQ + HQ frames) in under a minute on a 2-core machine,
// i.e. >= 30 frames/s.
// Stage costs on the 2-core development machine (shared, so +-20 %; min of 5 runs):
// 1920x1080 HQ colour render 41 ms (65 ms before the colour-only, tile-ordered-rays and
// four-lane shading work), its ColorSensor 8.4 ms (23 ms), 640x480 LQ render 7.5 ms
// (10.5 ms), 512x424 HQ depth render without textures 2.9 ms (6.8 ms), LQ depth noise
// 2.3 ms; encoding (io, JPEG q95 + PNG16) about 30 ms a pair, now the largest stage after
// the HQ colour render.
// Run: ./build/bin/bench_sim  (uses all cores; --benchmark_filter=tiny for the quick one)

#include <benchmark/benchmark.h>

#include <filesystem>

#include "pairdepth/sim/noise.h"
#include "pairdepth/sim/scene.h"
#include "pairdepth/sim/simulator.h"
#include "pairdepth/util/logging.h"
#include "pairdepth/util/parallel.h"

namespace fs = std::filesystem;
using namespace pairdepth;

namespace {

void RunPreset(benchmark::State& state, const std::string& preset, double seconds) {
  SetProgressEnabled(false);
  SetNumThreads(0);  // all cores, as the command line does
  const fs::path out = fs::temp_directory_path() / ("pairdepth-bench-sim-" + preset);
  size_t frames = 0;
  for (auto _ : state) {
    SimulateOptions options;
    options.preset = preset;
    options.seconds = seconds;
    options.force = true;
    frames += Simulate(out, options).frames_written;
  }
  fs::remove_all(out);
  state.counters["frames_per_s"] =
      benchmark::Counter(static_cast<double>(frames), benchmark::Counter::kIsRate);
  state.counters["s_per_30s_pair"] =
      benchmark::Counter(static_cast<double>(frames) / 1800.0,  // a 30 s pair at 30 + 30 fps
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

void BM_SimulateTiny(benchmark::State& state) { RunPreset(state, "tiny", 4.0); }
BENCHMARK(BM_SimulateTiny)->Unit(benchmark::kSecond)->UseRealTime()->Iterations(3);

void BM_SimulateDefault(benchmark::State& state) { RunPreset(state, "default", 3.0); }
BENCHMARK(BM_SimulateDefault)->Unit(benchmark::kSecond)->UseRealTime()->Iterations(1);

// The stages of one frame, single-threaded, to show where a pair's time goes.
struct Stages {
  RigCameras cameras = PresetCameras("default");
  Scene scene = Scene::Random(7);
  Rigid3d world_from_lq = scene.SuggestedWorldFromCamera();
};

Stages& GetStages() {
  static Stages stages;
  return stages;
}

void RenderStage(benchmark::State& state, const PinholeCamera& camera,
                 unsigned outputs = kRenderAll) {
  SetNumThreads(1);
  RenderBuffers buffers;
  double t = 3.0;
  for (auto _ : state) {
    GetStages().scene.Render(t, camera, GetStages().world_from_lq, &buffers, outputs);
    t += 1.0 / 30.0;
  }
  state.SetItemsProcessed(state.iterations() * camera.width * camera.height);
  SetNumThreads(0);
}
// Each camera with the buffers the simulator asks for.
void BM_RenderLq640x480(benchmark::State& state) { RenderStage(state, GetStages().cameras.lq); }
BENCHMARK(BM_RenderLq640x480)->Unit(benchmark::kMillisecond);
void BM_RenderHqDepth512x424(benchmark::State& state) {
  RenderStage(state, GetStages().cameras.hq_depth, kRenderDepth | kRenderCosIncidence);
}
BENCHMARK(BM_RenderHqDepth512x424)->Unit(benchmark::kMillisecond);
void BM_RenderHqColor1920x1080(benchmark::State& state) {
  RenderStage(state, GetStages().cameras.hq_color, kRenderColor);
}
BENCHMARK(BM_RenderHqColor1920x1080)->Unit(benchmark::kMillisecond);
// The two HQ cameras with all buffers, for comparison.
void BM_RenderHqDepthAllBuffers512x424(benchmark::State& state) {
  RenderStage(state, GetStages().cameras.hq_depth);
}
BENCHMARK(BM_RenderHqDepthAllBuffers512x424)->Unit(benchmark::kMillisecond);
void BM_RenderHqColorAllBuffers1920x1080(benchmark::State& state) {
  RenderStage(state, GetStages().cameras.hq_color);
}
BENCHMARK(BM_RenderHqColorAllBuffers1920x1080)->Unit(benchmark::kMillisecond);

void BM_LqDepthNoise640x480(benchmark::State& state) {
  SetNumThreads(1);
  RenderBuffers clean;
  GetStages().scene.Render(3.0, GetStages().cameras.lq, GetStages().world_from_lq, &clean);
  const LqDepthNoise noise({}, GetStages().cameras.lq, 1);
  std::mt19937_64 rng(1);
  for (auto _ : state) benchmark::DoNotOptimize(noise.Apply(clean, &rng));
  SetNumThreads(0);
}
BENCHMARK(BM_LqDepthNoise640x480)->Unit(benchmark::kMillisecond);

void BM_ColorSensor1920x1080(benchmark::State& state) {
  SetNumThreads(1);
  RenderBuffers clean;
  GetStages().scene.Render(3.0, GetStages().cameras.hq_color, GetStages().world_from_lq, &clean);
  const ColorSensor sensor({});
  std::mt19937_64 rng(1);
  cv::Mat out;  // reused, as the simulator does
  for (auto _ : state) {
    sensor.Apply(clean.color, &rng, &out);
    benchmark::DoNotOptimize(out.data);
  }
  SetNumThreads(0);
}
BENCHMARK(BM_ColorSensor1920x1080)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
