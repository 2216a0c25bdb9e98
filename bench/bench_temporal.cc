// Streaming inference speed and memory of the full model (infer/temporal_denoiser.h: U
// then L with its carried state) next to single-frame U (infer/denoiser.h), measured in the
// same run so the ratio survives a loaded machine.
//
//   ./build/bin/bench_temporal [--models MODELS] [--frames 20] [--threads 2]
//                              [--width 640 --height 480]
//
// Without --models it saves an untrained stack (U: width 8, levels 4; L: width 8, levels 3,
// the `pairdepth demo` sizes) in a temporary folder: speed does not depend on the weights.
// Prints ms/frame for U alone and for U+L, their ratio, the GFLOP/frame of each, L's state
// size, and the peak resident memory after the first frames and after all of them (flat
// memory: the two agree).

#include <sys/resource.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "bench_stack.h"
#include "bench_util.h"
#include "pairdepth/infer/denoiser.h"
#include "pairdepth/infer/temporal_denoiser.h"
#include "pairdepth/nn/model_io.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/timer.h"

namespace {

using pairdepth::SecondsSince;
using pairdepth::bench::LoadAverage;
using pairdepth::bench::PeakRssMiB;
using pairdepth::bench::UpperMedian;

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("Streaming U+L inference speed next to single-frame U");
  pairdepth::bench::StackBenchArgs args;
  pairdepth::bench::AddStackBenchOptions(app, &args);
  CLI11_PARSE(app, argc, argv);
  if (!pairdepth::bench::CheckStackBenchArgs(args, "bench_temporal")) return 2;
  pairdepth::bench::InitBenchProcess(0);
  const std::string& models = args.models;
  const int frames = args.frames, threads = args.threads, width = args.width, height = args.height;

  // An untrained stack goes to a temporary folder, removed at exit.
  pairdepth::bench::BenchTempFolder temp("bench_temporal");
  const fs::path stack = models.empty()
                             ? pairdepth::bench::SaveBenchStack(temp.path / "stack", false)
                             : fs::path(models);

  std::vector<cv::Mat> colors, depths;
  pairdepth::bench::RandomFrames(width, height, 4, &colors, &depths);
  const cv::Mat mask(height, width, CV_8UC1, cv::Scalar(255));

  pairdepth::DenoiserOptions dopt;
  dopt.threads = threads;
  const pairdepth::Denoiser single(stack, dopt);
  pairdepth::TemporalDenoiserOptions topt;
  topt.denoiser = dopt;
  pairdepth::TemporalDenoiser streaming(stack, topt);

  // Warm-up, then alternate so both see the same machine load.
  single.Denoise(colors[0], depths[0], mask, true);
  streaming.Next(colors[0], depths[0], mask, 0.0, true);
  const double rss_first = PeakRssMiB();
  const size_t state_first = streaming.StateBytes();
  std::vector<double> u_times, ul_times;
  for (int i = 1; i <= frames; ++i) {
    const cv::Mat& c = colors[i % 4];
    const cv::Mat& d = depths[i % 4];
    Clock::time_point t0 = Clock::now();
    single.Denoise(c, d, mask, true);
    u_times.push_back(SecondsSince(t0));
    t0 = Clock::now();
    streaming.Next(c, d, mask, i / 30.0, true);
    ul_times.push_back(SecondsSince(t0));
  }
  const double u_ms = 1e3 * UpperMedian(u_times), ul_ms = 1e3 * UpperMedian(ul_times);
  const double u_gflop = single.ForwardFlops(height, width) / 1e9;
  const double ul_gflop = streaming.ForwardFlops(height, width) / 1e9;
  std::printf("bench_temporal: %dx%d, %d frames, %d threads, load average %s\n", width, height,
              frames, threads, LoadAverage().c_str());
  std::printf("stack: %s\n", models.empty() ? "untrained (U width 8 levels 4, L width 8 levels 3)"
                                            : stack.c_str());
  std::printf("%-28s %10s %12s %10s\n", "", "ms/frame", "GFLOP/frame", "GFLOP/s");
  std::printf("%-28s %10.1f %12.2f %10.1f\n", "U alone (single frame)", u_ms, u_gflop,
              u_gflop / (u_ms / 1e3));
  std::printf("%-28s %10.1f %12.2f %10.1f\n", "U then L (streaming)", ul_ms, ul_gflop,
              ul_gflop / (ul_ms / 1e3));
  std::printf("U+L / U: %.2fx the time, %.2fx the work\n", ul_ms / u_ms, ul_gflop / u_gflop);
  std::printf("L state: %.1f MiB after frame 1, %.1f MiB after frame %d; streams %zu\n",
              state_first / 1048576.0, streaming.StateBytes() / 1048576.0, frames + 1,
              streaming.streams());
  std::printf("peak RSS: %.0f MiB after the first frame, %.0f MiB after %d frames\n", rss_first,
              PeakRssMiB(), frames + 1);
  return 0;
}
