// Inference speed of the first-level UNet (nn/unet.h) on this CPU, next to a torch matmul
// measured in the same run, so the figure survives a loaded machine as a ratio.
//
//   ./build/bin/bench_unet [--threads 2] [--frames 5] [--sweep 8,12,16,24] [--glibc-default-malloc]
//
// Prints: the matmul rate (2048² float), for the default width the inference ms/frame at
// 640×480 under plain NoGradGuard, InferenceMode and channels-last weights, the network's
// GFLOP/frame (conv layers, counted from the module's shapes), the achieved GFLOP/s and its
// ratio to the matmul rate; a width sweep with training throughput on 128×128 crops; and
// the peak resident memory.

#include <sys/resource.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include "bench_matmul.h"
#include "bench_util.h"
#include "pairdepth/nn/losses.h"
#include "pairdepth/nn/unet.h"
#include "pairdepth/util/memory.h"
#include "pairdepth/util/timer.h"

namespace {

using pairdepth::SecondsSince;
using pairdepth::bench::LoadAverage;
using pairdepth::bench::MatmulProbe;
using pairdepth::bench::MedianSeconds;
using pairdepth::bench::PeakRssMiB;
using pairdepth::bench::UpperMedian;

using Clock = std::chrono::steady_clock;
using pairdepth::UNet;
using pairdepth::UNetInput;
using pairdepth::UNetOptions;

UNetInput Frame(int64_t batch, int64_t h, int64_t w) {
  UNetInput input;
  input.color = torch::rand({batch, 3, h, w});
  input.depth_m =
      (1.0 + 2.0 * torch::rand({batch, 1, h, w})) * torch::rand({batch, 1, h, w}).gt(0.1);
  input.mask = torch::rand({batch, 1, h, w}).gt(0.5).to(torch::kFloat32);
  return input;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"UNet inference speed vs a torch matmul"};
  int threads = 2, frames = 5, width = UNetOptions{}.width;
  int64_t image_w = 640, image_h = 480;
  std::string sweep = "8,12,16,24";
  bool train = true, default_malloc = false;
  app.add_option("--threads", threads, "torch intra-op threads");
  app.add_option("--frames", frames, "timed frames per variant (median)");
  app.add_option("--width", width, "UNet width for the detailed figures (default: the default)");
  app.add_option("--image-width", image_w, "frame width, pixels");
  app.add_option("--image-height", image_h, "frame height, pixels");
  app.add_option("--sweep", sweep, "comma-separated widths for the sweep (empty: none)");
  app.add_flag("--train,!--no-train", train, "measure training throughput in the sweep");
  app.add_flag("--glibc-default-malloc", default_malloc,
               "leave glibc's malloc thresholds alone (InitProcess, which pairdepth calls, sets "
               "RetainFreedMemory); shows what the page faults of mmap'd activations cost");
  CLI11_PARSE(app, argc, argv);
  std::setvbuf(stdout, nullptr, _IOLBF, 0);  // show each figure as it is measured
  pairdepth::bench::InitBenchProcess(0, !default_malloc);

  torch::set_num_threads(threads);
  torch::manual_seed(0);
  std::printf("threads %d, load average (1, 5 min) %s, frame %lldx%lld, malloc %s\n", threads,
              LoadAverage().c_str(), static_cast<long long>(image_w),
              static_cast<long long>(image_h),
              default_malloc ? "glibc defaults" : "freed memory retained (RetainFreedMemory)");
  const MatmulProbe matmul_probe;
  const double matmul_before = matmul_probe.MedianGflops(3);
  std::printf("matmul 2048^2 float: %.1f GFLOP/s\n", matmul_before);

  UNetOptions options;
  options.width = width;
  UNet model(options);
  model->eval();
  UNet channels_last(options);
  channels_last->eval();
  pairdepth::ToChannelsLast(channels_last);
  const UNetInput input = Frame(1, image_h, image_w);
  const double gflop = model->ForwardFlops(image_h, image_w) * 1e-9;
  int64_t parameters = 0;
  for (const auto& p : model->parameters()) parameters += p.numel();
  std::printf("\nUNet width %d, %d levels: %.2f GFLOP/frame (conv layers), %.2f M parameters\n",
              width, options.levels, gflop, parameters * 1e-6);

  // The variants run interleaved with a matmul, round by round, so a change in the machine's
  // load hits all of them alike; each ratio is taken within a round.
  struct Variant {
    const char* name;
    std::function<void()> run;
    std::vector<double> seconds, ratios;
  };
  std::vector<Variant> variants;
  const auto add = [&](const char* name, std::function<void()> run) {
    variants.push_back(Variant{name, std::move(run), {}, {}});
  };
  add("NoGradGuard, NCHW", [&] {
    torch::NoGradGuard no_grad;
    model->forward(input);
  });
  add("InferenceMode, NCHW", [&] {
    c10::InferenceMode guard;
    model->forward(input);
  });
  add("InferenceMode, channels-last", [&] {
    c10::InferenceMode guard;
    channels_last->forward(input);
  });
  add("PredictDepth (+ mask)", [&] { pairdepth::PredictDepth(model, input, true); });
  for (auto& v : variants) v.run();  // warm-up (oneDNN primitive creation)
  std::vector<double> matmul_rates;
  for (int round = 0; round < frames; ++round) {
    const double matmul = matmul_probe.Gflops();
    matmul_rates.push_back(matmul);
    for (auto& v : variants) {
      const auto start = Clock::now();
      v.run();
      v.seconds.push_back(SecondsSince(start));
      v.ratios.push_back(gflop / v.seconds.back() / matmul);
    }
  }
  std::printf("  %-30s %10s %9s %18s\n", "variant", "ms/frame", "GFLOP/s", "vs matmul (median)");
  for (auto& v : variants) {
    const double s = UpperMedian(v.seconds);
    std::printf("  %-30s %10.1f %9.1f %17.0f%%\n", v.name, s * 1e3, gflop / s,
                100.0 * UpperMedian(v.ratios));
  }
  std::printf("  matmul 2048^2 in the same rounds: median %.1f GFLOP/s\n",
              UpperMedian(matmul_rates));

  if (!sweep.empty()) {
    std::printf(
        "\nwidth sweep (InferenceMode, %lldx%lld, ms/frame NCHW and channels-last, GFLOP/s of "
        "the latter; training samples/s: batches of 8 of 128x128, forward + backward + Adam)\n",
        static_cast<long long>(image_w), static_cast<long long>(image_h));
    std::printf("  %5s %9s %9s %9s %9s %8s %9s %9s\n", "width", "GFLOP/fr", "ms NCHW", "ms NHWC",
                "GFLOP/s", "matmul%", "trn NCHW", "trn NHWC");
    const UNetInput crops = Frame(8, 128, 128);
    const torch::Tensor target = crops.depth_m + 0.01;
    size_t pos = 0;
    while (pos <= sweep.size()) {
      const size_t comma = std::min(sweep.find(',', pos), sweep.size());
      const int w = std::stoi(sweep.substr(pos, comma - pos));
      pos = comma + 1;
      UNetOptions o;
      o.width = w;
      UNet m(o);
      m->eval();
      const double g = m->ForwardFlops(image_h, image_w) * 1e-9;
      const auto infer = [&] {
        c10::InferenceMode guard;
        m->forward(input);
      };
      const auto train_rate = [&] {
        if (!train) return 0.0;
        m->train();
        torch::optim::Adam adam(m->parameters(), torch::optim::AdamOptions(1e-3));
        const double step_s = MedianSeconds(3, [&] {
          adam.zero_grad();
          pairdepth::MaskedL1Loss(m->forward(crops), target, crops.mask).backward();
          adam.step();
        });
        m->eval();
        return 8.0 / step_s;
      };
      const int reps = std::max(1, frames / 2);
      const double s_nchw = MedianSeconds(reps, infer);
      const double train_nchw = train_rate();
      pairdepth::ToChannelsLast(m);
      const double s = MedianSeconds(reps, infer);
      const double train_nhwc = train_rate();
      std::printf("  %5d %9.2f %9.1f %9.1f %9.1f %7.0f%% %9.1f %9.1f\n", w, g, s_nchw * 1e3,
                  s * 1e3, g / s, 100.0 * g / s / UpperMedian(matmul_rates), train_nchw,
                  train_nhwc);
    }
  }
  std::printf("\npeak resident memory: %.0f MiB\n", PeakRssMiB());
  std::printf("load average at the end: %s\n", LoadAverage().c_str());
  return 0;
}
