// Quality of a trained UNet on a dataset's test fold, against raw LQ depth: the issue's
// figure. Per-frame RMSE (filters/rmse.h: on mask pixels where the reference and the
// prediction are valid), averaged over frames, against
//   - the dataset's HQ-derived targets, and
//   - the simulator's clean LQ-view depth (when the sequence is simulated: its LQ
//     recording's parent folder holds truth.json),
// plus the share of the reference's pixels each method covers, and inference ms/frame.
//
//   ./build/bin/eval_unet --dataset DATASET --model MODEL [--split Ptest] [--frames 0]

#include <torch/torch.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>

#include "pairdepth/dataset/dataset.h"
#include "pairdepth/filters/rmse.h"
#include "pairdepth/nn/model_io.h"
#include "pairdepth/nn/unet.h"
#include "pairdepth/sim/simulator.h"
#include "pairdepth/util/logging.h"
#include "pairdepth/util/memory.h"
#include "pairdepth/util/parallel.h"

namespace fs = std::filesystem;
using namespace pairdepth;

namespace {

struct Score {
  std::vector<std::optional<double>> rmse;
  double coverage_sum = 0;
  int coverage_frames = 0;
  void Add(const cv::Mat& pred, const cv::Mat& reference, const cv::Mat& mask) {
    size_t n = 0;
    rmse.push_back(FrameRmseM(pred, reference, mask, &n));
    const int ref = cv::countNonZero((reference > 0.0f) & mask);
    if (ref > 0) {
      coverage_sum += static_cast<double>(n) / ref;
      ++coverage_frames;
    }
  }
  double MeanMm() const { return MeanFrameRmseM(rmse).value_or(0.0) * 1e3; }
  double Coverage() const { return coverage_frames ? coverage_sum / coverage_frames : 0.0; }
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("Quality of a trained UNet on a dataset's test fold, against raw LQ depth");
  std::string dataset, model_dir, split = "Ptest";
  int frames = 0, threads = 0;
  app.add_option("--dataset", dataset, "Dataset folder")->required();
  app.add_option("--model", model_dir, "Model folder")->required();
  app.add_option("--split", split, "Fold to evaluate (P1, P2 or Ptest)");
  app.add_option("--frames", frames, "Evaluate at most this many frames, spread evenly (0 = all)");
  app.add_option("--threads", threads, "Threads (0 = all cores)");
  CLI11_PARSE(app, argc, argv);
  InitLogging("warn", true);
  SetNumThreads(threads);
  RetainFreedMemory();  // as pairdepth does
  torch::set_num_threads(GetNumThreads());

  const DatasetManifest manifest = ReadManifest(dataset);
  std::vector<const DatasetSample*> samples = manifest.SamplesIn({ParseFoldName(split)});
  if (samples.empty()) {
    std::fprintf(stderr, "no samples in fold %s\n", split.c_str());
    return 1;
  }
  if (frames > 0 && static_cast<size_t>(frames) < samples.size()) {
    std::vector<const DatasetSample*> spread;
    for (int k = 0; k < frames; ++k)
      spread.push_back(samples[(2 * k + 1) * samples.size() / (2 * frames)]);
    samples = spread;
  }
  LoadedModel model = LoadModel(model_dir);
  ToChannelsLast(model.model);
  std::map<std::string, std::unique_ptr<SimulationTruth>> truths;
  for (const DatasetSequence& s : manifest.sequences) {
    const fs::path seq = fs::path(s.lq_path).parent_path();
    if (fs::exists(seq / "truth.json"))
      truths[s.name] = std::make_unique<SimulationTruth>(ReadSimulationTruth(seq));
  }

  // unet_*_same: the UNet on raw's pixels only (where the LQ measured a depth), so that the
  // holes it fills (and raw leaves unscored) are not in the comparison.
  Score raw_t, unet_t, raw_c, unet_c, unet_t_same, unet_c_same;
  double infer_s = 0;
  for (const DatasetSample* s : samples) {
    const SampleImages im = LoadSample(dataset, manifest, *s);
    const auto t0 = std::chrono::steady_clock::now();
    const cv::Mat pred = DepthTensorToMat(
        PredictDepth(model.model, UNetInputFromMats(im.lq_color, im.lq_depth_m, im.mask), false));
    infer_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    raw_t.Add(im.lq_depth_m, im.target_depth_m, im.mask);
    unet_t.Add(pred, im.target_depth_m, im.mask);
    const cv::Mat measured =
        (im.lq_depth_m > 0.0f) &
        (im.mask.empty() ? cv::Mat(im.lq_depth_m.size(), CV_8UC1, cv::Scalar(255)) : im.mask);
    unet_t_same.Add(pred, im.target_depth_m, measured);
    auto it = truths.find(s->sequence);
    if (it != truths.end()) {
      const cv::Mat clean = it->second->ReadCleanDepth(s->lq_frame);
      raw_c.Add(im.lq_depth_m, clean, im.mask);
      unet_c.Add(pred, clean, im.mask);
      unet_c_same.Add(pred, clean, measured);
    }
  }
  std::printf("%zu frames of fold %s, model %s (width %d)\n", samples.size(), split.c_str(),
              model_dir.c_str(), model.info.architecture.width);
  std::printf("%-22s %12s %10s %12s %10s\n", "", "vs target", "coverage", "vs clean", "coverage");
  std::printf("%-22s %9.2f mm %9.0f%% %9.2f mm %9.0f%%\n", "raw LQ", raw_t.MeanMm(),
              100 * raw_t.Coverage(), raw_c.MeanMm(), 100 * raw_c.Coverage());
  std::printf("%-22s %9.2f mm %9.0f%% %9.2f mm %9.0f%%\n", "UNet", unet_t.MeanMm(),
              100 * unet_t.Coverage(), unet_c.MeanMm(), 100 * unet_c.Coverage());
  std::printf("%-22s %9.2f mm %9.0f%% %9.2f mm %9.0f%%\n", "UNet on raw's pixels",
              unet_t_same.MeanMm(), 100 * unet_t_same.Coverage(), unet_c_same.MeanMm(),
              100 * unet_c_same.Coverage());
  std::printf("UNet / raw: %.3f against targets, %.3f against clean depth (target <= 0.55)\n",
              unet_t.MeanMm() / raw_t.MeanMm(),
              raw_c.MeanMm() > 0 ? unet_c.MeanMm() / raw_c.MeanMm() : 0.0);
  std::printf("on raw's pixels: %.3f against targets, %.3f against clean depth\n",
              unet_t_same.MeanMm() / raw_t.MeanMm(),
              raw_c.MeanMm() > 0 ? unet_c_same.MeanMm() / raw_c.MeanMm() : 0.0);
  std::printf("inference %.0f ms/frame on %d threads\n", 1e3 * infer_s / samples.size(),
              GetNumThreads());
  return 0;
}
