// Speed of single-frame inference (infer/denoiser.h) on this CPU:
//
//   ./build/bin/bench_denoise [--threads 1] [--frames 5] [--width 16] [--seconds 1]
//                             [--model DIR]
//
// Prints: Denoiser::Denoise ms/frame at 640×480 (channels-last, as `pairdepth denoise`
// runs it; NCHW beside it) with the achieved GFLOP/s and its ratio to a 2048² float matmul
// timed in the same rounds (interleaved, so load changes hit both); frames/s of
// DenoiseRecording over a simulated default-preset LQ take of --seconds (reading, colour
// registration, range mask, inference, writing) and how much of its time per frame is
// the network; and the peak resident memory. Without --model the UNet of the default
// width has random weights (speed does not depend on them).

#include <sys/resource.h>
#include <torch/torch.h>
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

#include "bench_matmul.h"
#include "bench_util.h"
#include "pairdepth/infer/denoiser.h"
#include "pairdepth/io/recording.h"
#include "pairdepth/nn/model_io.h"
#include "pairdepth/sim/simulator.h"
#include "pairdepth/util/logging.h"
#include "pairdepth/util/parallel.h"
#include "pairdepth/util/timer.h"

namespace {

using pairdepth::SecondsSince;
using pairdepth::bench::LoadAverage;
using pairdepth::bench::PeakRssMiB;
using pairdepth::bench::UpperMedian;

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// Removes the scratch folder on every exit path.
struct ScratchDir {
  fs::path path = fs::temp_directory_path() / ("bench_denoise-" + std::to_string(getpid()));
  ScratchDir() { fs::create_directories(path); }
  ~ScratchDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"pairdepth denoise speed: Denoiser ms/frame next to a matmul, recording frames/s"};
  int threads = 1, frames = 5, width = pairdepth::UNetOptions{}.width;
  double seconds = 1.0;
  std::string model_dir, device = "cpu";
  app.add_option("--threads", threads, "torch and OpenCV threads")->capture_default_str();
  app.add_option("--frames", frames, "timed rounds (median)")->capture_default_str();
  app.add_option("--width", width, "UNet width of the random model")->capture_default_str();
  app.add_option("--seconds", seconds, "length of the simulated take (0: skip)")
      ->capture_default_str();
  app.add_option("--model", model_dir, "a trained model folder instead of a random model");
  app.add_option("--device", device, "cpu or cuda")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  std::setvbuf(stdout, nullptr, _IOLBF, 0);
  pairdepth::bench::InitBenchProcess(0);

  try {
    torch::set_num_threads(threads);
    pairdepth::SetNumThreads(threads);
    torch::manual_seed(0);
    ScratchDir scratch;
    if (model_dir.empty()) {
      pairdepth::UNetOptions options;
      options.width = width;
      pairdepth::UNet model(options);
      model_dir = (scratch.path / "model").string();
      pairdepth::SaveModel(model_dir, model, pairdepth::Json::object(), pairdepth::Json::object(),
                           false);
    }
    std::printf("threads %d, device %s, load average (1, 5 min) %s, model %s\n", threads,
                device.c_str(), LoadAverage().c_str(), model_dir.c_str());
    pairdepth::DenoiserOptions options;
    options.device = device;
    const pairdepth::Denoiser denoiser(model_dir, options);
    options.channels_last = false;
    const pairdepth::Denoiser nchw(model_dir, options);
    const pairdepth::Json summary = denoiser.ModelSummary();

    const int w = 640, h = 480;
    cv::RNG rng(1);
    cv::Mat color(h, w, CV_8UC3), depth(h, w, CV_32FC1);
    rng.fill(color, cv::RNG::UNIFORM, 0, 256);
    rng.fill(depth, cv::RNG::UNIFORM, 0.5, 3.0);
    cv::Mat mask = cv::Mat::zeros(h, w, CV_8UC1);
    mask(cv::Rect(w / 4, 0, w / 2, h)).setTo(255);
    const double gflop = denoiser.ForwardFlops(h, w) * 1e-9;
    std::printf("UNet %s: %.2f GFLOP/frame at %dx%d, %.2f M parameters\n",
                summary["architecture"].dump().c_str(), gflop, w, h,
                summary["parameter_count"].get<double>() * 1e-6);

    denoiser.Denoise(color, depth, mask, true);  // warm-up (oneDNN primitive creation)
    nchw.Denoise(color, depth, mask, true);
    const pairdepth::bench::MatmulProbe matmul_probe;
    matmul_probe.Gflops();  // warm-up
    std::vector<double> matmul, fast, slow, fast_ratio, slow_ratio;
    for (int round = 0; round < frames; ++round) {
      matmul.push_back(matmul_probe.Gflops());
      auto start = Clock::now();
      denoiser.Denoise(color, depth, mask, true);
      fast.push_back(SecondsSince(start));
      fast_ratio.push_back(gflop / fast.back() / matmul.back());
      start = Clock::now();
      nchw.Denoise(color, depth, mask, true);
      slow.push_back(SecondsSince(start));
      slow_ratio.push_back(gflop / slow.back() / matmul.back());
    }
    std::printf("  %-36s %10s %9s %18s\n", "Denoiser::Denoise 640x480", "ms/frame", "GFLOP/s",
                "vs matmul (median)");
    std::printf("  %-36s %10.1f %9.1f %17.0f%%\n", "channels-last (pairdepth denoise)",
                UpperMedian(fast) * 1e3, gflop / UpperMedian(fast),
                100.0 * UpperMedian(fast_ratio));
    std::printf("  %-36s %10.1f %9.1f %17.0f%%\n", "NCHW", UpperMedian(slow) * 1e3,
                gflop / UpperMedian(slow), 100.0 * UpperMedian(slow_ratio));
    std::printf("  matmul 2048^2 in the same rounds: median %.1f GFLOP/s\n", UpperMedian(matmul));

    if (seconds > 0.0) {
      pairdepth::SimulateOptions sim;
      sim.preset = "default";
      sim.seconds = seconds;
      const auto sim_start = Clock::now();
      pairdepth::Simulate(scratch.path / "sim", sim);
      const pairdepth::Recording lq =
          pairdepth::ReadNativeRecording(scratch.path / "sim" / "seq000" / "lq");
      std::printf("\nsimulated a %.1f s default take (%zu LQ frames %dx%d) in %.1f s\n", seconds,
                  lq.NumFrames(), lq.metadata().depth_camera.width,
                  lq.metadata().depth_camera.height, SecondsSince(sim_start));
      pairdepth::DenoiseOptions run;
      run.mask = "range";
      const pairdepth::DenoiseReport report =
          pairdepth::DenoiseRecording(denoiser, lq, scratch.path / "out", run);
      const double per_frame_ms = 1e3 / report.frames_per_s;
      std::printf(
          "DenoiseRecording (read, register colour, range mask, UNet, write): %.2f frames/s, "
          "%.0f ms/frame, of which Denoise %.0f ms (%.0f%%: the rest is file work not hidden "
          "behind the network)\n",
          report.frames_per_s, per_frame_ms, 1e3 * report.inference_seconds / report.frames,
          100.0 * report.inference_seconds / report.seconds);
    }
    std::printf("\npeak resident memory: %.0f MiB; load average after %s\n", PeakRssMiB(),
                LoadAverage().c_str());
  } catch (const std::exception& error) {
    std::fprintf(stderr, "error: %s\n", error.what());
    return 1;
  }
  return 0;
}
