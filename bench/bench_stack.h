#pragma once
// What the stack benchmarks (bench_temporal, bench_export) share: their flags, a stack of
// the `pairdepth demo` sizes (U: width 8, levels 4; L: width 8, levels 3) saved in a
// temporary folder when none is given, and random frames. Header-only; links LibTorch
// through pairdepth_nn (model_io.h).

#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "pairdepth/nn/model_io.h"

namespace pairdepth::bench {

struct StackBenchArgs {
  std::string models;  // a stack folder; empty = a generated one
  int frames = 20, threads = 2, width = 640, height = 480;
};

inline void AddStackBenchOptions(CLI::App& app, StackBenchArgs* args) {
  app.add_option("--models", args->models,
                 "A stack folder (train --stage all); default: generated");
  app.add_option("--frames", args->frames, "Frames timed (after one warm-up frame)");
  app.add_option("--threads", args->threads, "Threads of the runtimes");
  app.add_option("--width", args->width, "Frame width");
  app.add_option("--height", args->height, "Frame height");
}

// False (with a message naming `program`) when the flags are out of range.
inline bool CheckStackBenchArgs(const StackBenchArgs& args, const char* program) {
  if (args.frames < 2 || args.threads < 1 || args.width < 16 || args.height < 16) {
    std::fprintf(stderr, "%s: need --frames >= 2, --threads >= 1, sizes >= 16\n", program);
    return false;
  }
  return true;
}

// A temporary folder removed with its contents on destruction.
struct BenchTempFolder {
  explicit BenchTempFolder(const std::string& prefix)
      : path(std::filesystem::temp_directory_path() / (prefix + "-" + std::to_string(getpid()))) {}
  ~BenchTempFolder() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
  std::filesystem::path path;
};

// Saves a stack of the demo's sizes under `folder` (U/ and L/, L recorded as trained beside
// U): untrained, or with every parameter perturbed by N(0, 0.02²) when `perturb` (so that
// outputs differ from the identity and comparisons between runtimes mean something).
inline std::filesystem::path SaveBenchStack(const std::filesystem::path& folder, bool perturb) {
  torch::manual_seed(0);
  const auto jitter = [&](torch::nn::Module& m) {
    if (!perturb) return;
    torch::NoGradGuard no_grad;
    for (auto& p : m.parameters()) p.add_(0.02 * torch::randn_like(p));
  };
  UNetOptions uo;
  uo.width = 8;
  UNet u(uo);
  jitter(*u);
  const ModelInfo ui = SaveModel(folder / "U", u, Json::object(), Json::object(), false);
  TemporalUNet l(TemporalUNetOptions{});
  jitter(*l);
  SaveTemporalModel(folder / "L", l,
                    Json{{"stack", {{"U_fnv1a64", ui.weights_fnv1a64}}}, {"max_step_gap_s", 0.1}},
                    Json::object(), false);
  return folder;
}

// `count` random frames: colour CV_8UC3 and depth CV_32FC1 in [0.8, 3] m.
inline void RandomFrames(int width, int height, int count, std::vector<cv::Mat>* colors,
                         std::vector<cv::Mat>* depths) {
  cv::RNG rng(1);
  for (int i = 0; i < count; ++i) {
    cv::Mat c(height, width, CV_8UC3), d(height, width, CV_32FC1);
    rng.fill(c, cv::RNG::UNIFORM, 0, 256);
    rng.fill(d, cv::RNG::UNIFORM, 0.8, 3.0);
    colors->push_back(c);
    depths->push_back(d);
  }
}

}  // namespace pairdepth::bench
