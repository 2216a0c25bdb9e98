// Accuracy and speed of `pairdepth build-dataset` on simulated pairs with known truth: the
// issue's figures. Each seed's take is simulated (or reused from --work DIR/seedN), aligned
// with `pairdepth align`'s library call (alignment.json cached beside the take), and built
// into one dataset with the person masks; then, per take, the targets are compared with
// the simulator's clean LQ-view depth on the person where both are valid:
//   - per-frame RMSE, against the bound rms(HQ sigma at the clean depth) + 2 mm;
//   - the share of the person's pixels with a target;
//   - the same with the true alignment, which separates alignment error from the builder's;
// and the builder's samples/s.
//
//   ./build/bin/eval_dataset --seeds 3 --seconds 30 --work /tmp/eval-align [--warp mesh]

#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <vector>

#include "bench_util.h"
#include "pairdepth/align/aligner.h"
#include "pairdepth/dataset/dataset.h"
#include "pairdepth/dataset/target_accuracy.h"
#include "pairdepth/dataset/true_alignment.h"
#include "pairdepth/io/recording.h"
#include "pairdepth/sim/noise.h"
#include "pairdepth/sim/simulator.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/logging.h"
#include "pairdepth/util/parallel.h"

namespace fs = std::filesystem;
using namespace pairdepth;

int main(int argc, char** argv) {
  CLI::App app("Accuracy and speed of pairdepth build-dataset on simulated pairs");
  int seeds = 3, first_seed = 1, threads = 0, splat = 0;
  double seconds = 30.0;
  std::string work = (fs::temp_directory_path() / "pairdepth-eval-align").string();
  app.add_option("--seeds", seeds, "Number of simulated pairs");
  app.add_option("--first-seed", first_seed, "Seed of the first pair");
  app.add_option("--seconds", seconds, "Length of each take (when simulating)");
  app.add_option("--work", work, "Folder of simulated pairs seedN/ (reused when present)");
  app.add_option("--threads", threads, "Worker threads (0 = all cores)");
  app.add_option("--splat-radius", splat, "The builder's --splat-radius");
  std::string warp = "mesh";
  app.add_option("--warp", warp, "The builder's --warp: points or mesh");
  BuildDatasetOptions options;
  app.add_option("--hidden-tolerance", options.ground_truth.hidden_tolerance,
                 "The builder's --hidden-tolerance");
  app.add_option("--occluder-clearance", options.ground_truth.occluder_clearance,
                 "The builder's --occluder-clearance");
  app.add_option("--hidden-gap-radius", options.ground_truth.hidden_gap_radius,
                 "The builder's --hidden-gap-radius");
  std::string scene = "default";
  app.add_option("--scene", scene, "The simulator's --scene (default or gaps)");
  app.add_option("--hq-edge-jump", options.ground_truth.hq_edge_jump,
                 "The builder's --hq-edge-jump");
  double max_gap_ms = 15.0;
  app.add_option("--max-gap-ms", max_gap_ms, "The builder's --max-gap-ms");
  app.add_option("--time-blend", options.ground_truth.time_blend_tolerance,
                 "The builder's --time-blend (0 = the nearer HQ frame alone)");
  CLI11_PARSE(app, argc, argv);
  bench::InitBenchProcess(threads);

  std::vector<DatasetPair> found, truth_pairs;
  std::vector<fs::path> seqs;
  for (int k = 0; k < seeds; ++k) {
    const int seed = first_seed + k;
    const fs::path dir =
        fs::path(work) / ((scene == "default" ? "" : scene + "-") + "seed" + std::to_string(seed));
    const fs::path seq = dir / "seq000";
    if (!fs::exists(seq / "truth.json")) {
      SimulateOptions sim;
      sim.seed = seed;
      sim.seconds = seconds;
      sim.scene = scene;
      std::fprintf(stderr, "simulating seed %d...\n", seed);
      Simulate(dir, sim);
    }
    const fs::path found_json = dir / "alignment.json";
    if (!fs::exists(found_json)) {
      std::fprintf(stderr, "aligning seed %d...\n", seed);
      const AlignOptions options;
      const AlignmentResult r = AlignRecordings(ReadNativeRecording(seq / "lq"),
                                                ReadNativeRecording(seq / "hq"), options);
      WriteJsonFile(found_json, AlignmentToJson(r, options), true);
    }
    WriteTrueAlignment(seq, dir / "alignment_true.json");
    found.push_back({seq / "lq", seq / "hq", found_json, seq / "truth" / "mask"});
    truth_pairs.push_back(
        {seq / "lq", seq / "hq", dir / "alignment_true.json", seq / "truth" / "mask"});
    seqs.push_back(seq);
  }

  options.mask_source = MaskSource::kFolder;
  options.max_gap_s = max_gap_ms * 1e-3;
  options.force = true;
  options.ground_truth.warp.splat_radius = splat;
  options.ground_truth.warp.method = ParseWarpMethod(warp);
  const std::string tag = (scene == "default" ? "" : scene + "-") + warp;
  const fs::path out_found = fs::path(work) / ("dataset-found-" + tag);
  const fs::path out_true = fs::path(work) / ("dataset-true-" + tag);
  const BuildDatasetReport built = BuildDataset(found, out_found, options);
  const BuildDatasetReport built_true = BuildDataset(truth_pairs, out_true, options);
  const double rate = built.built / built.seconds;

  const HqDepthNoise hq_noise{HqDepthNoiseOptions{}};
  const auto sigma = [&](double z) { return hq_noise.AxialSigmaM(z); };
  // Gross errors: target off the clean depth by more than 10 % of it, as a share of the
  // pixels with both, over the whole frame and on the person.
  std::printf("%-6s %7s %8s | %-44s | %-44s\n", "", "", "", "found alignment", "true alignment");
  std::printf("%-6s %7s %8s | %7s %6s %4s %4s %6s %6s | %7s %6s %4s %4s %6s %6s\n", "seed",
              "samples", "over gap", "median", "bound", "ok", "tgt", "gross", "gross", "median",
              "bound", "ok", "tgt", "gross", "gross");
  std::printf("%-6s %7s %8s | %7s %6s %4s %4s %6s %6s | %7s %6s %4s %4s %6s %6s\n", "", "", "",
              "RMSE mm", "mm", "%", "%", "‰ all", "‰ pers", "RMSE mm", "mm", "%", "%", "‰ all",
              "‰ pers");
  double med_found = 0, med_true = 0, ok_found = 0, ok_true = 0, tgt = 0, ok5_found = 0;
  double gross_found = 0, gross_true = 0, gross_mask_found = 0, gross_mask_true = 0;
  double gross_5ms_true = 0;
  size_t compared_found = 0, compared_true = 0, compared_mask_found = 0, compared_mask_true = 0;
  for (int k = 0; k < seeds; ++k) {
    const SimulationTruth truth = ReadSimulationTruth(seqs[k]);
    const auto clean = [&](const DatasetSample& s) { return truth.ReadCleanDepth(s.lq_frame); };
    auto subset = [&](const DatasetManifest& m) {
      DatasetManifest one = m;
      one.samples.clear();
      for (const DatasetSample& s : m.samples) {
        if (s.sequence == m.sequences[k].name) one.samples.push_back(s);
      }
      return one;
    };
    const DatasetManifest mf = subset(built.manifest), mt = subset(built_true.manifest);
    const TargetAccuracy af = MeasureTargetAccuracy(out_found, mf, clean, sigma);
    const TargetAccuracy at = MeasureTargetAccuracy(out_true, mt, clean, sigma);
    std::printf(
        "%-6d %7zu %8zu | %7.2f %6.2f %4.0f %4.0f %6.3f %6.3f | %7.2f %6.2f %4.0f %4.0f %6.3f "
        "%6.3f\n",
        first_seed + k, mf.samples.size(), built.manifest.sequences[k].over_gap,
        af.median_rmse_m * 1e3, af.median_bound_m * 1e3, 100 * af.share_within,
        100 * af.valid_share, 1e3 * af.gross_share, 1e3 * af.gross_share_mask,
        at.median_rmse_m * 1e3, at.median_bound_m * 1e3, 100 * at.share_within,
        100 * at.valid_share, 1e3 * at.gross_share, 1e3 * at.gross_share_mask);
    med_found += af.median_rmse_m / seeds;
    med_true += at.median_rmse_m / seeds;
    ok_found += af.share_within / seeds;
    ok_true += at.share_within / seeds;
    tgt += af.valid_share / seeds;
    ok5_found += af.share_within_5ms / seeds;
    gross_found += af.gross_share * af.compared_pixels;
    gross_true += at.gross_share * at.compared_pixels;
    gross_5ms_true += at.gross_share_5ms / seeds;
    gross_mask_found += af.gross_share_mask * af.compared_mask_pixels;
    gross_mask_true += at.gross_share_mask * at.compared_mask_pixels;
    compared_found += af.compared_pixels;
    compared_true += at.compared_pixels;
    compared_mask_found += af.compared_mask_pixels;
    compared_mask_true += at.compared_mask_pixels;
  }
  std::printf(
      "mean over takes: median per-frame RMSE %.2f mm (true alignment %.2f mm); frames "
      "within bound %.0f %% (%.0f %%), of those within 5 ms of their HQ frame %.0f %%; person "
      "pixels with a target %.0f %%\n",
      med_found * 1e3, med_true * 1e3, 100 * ok_found, 100 * ok_true, 100 * ok5_found, 100 * tgt);
  std::printf("the builder's check (target pixels > 30 %% off the LQ depth, no truth needed):");
  for (const DatasetSequence& q : built.manifest.sequences) {
    std::printf(" %s %.3f %%", q.name.c_str(), 100 * q.DisagreeingShare());
  }
  std::printf("\n");
  std::printf(
      "gross target errors (> 10 %% of the clean depth), pooled: %.4f %% of target pixels "
      "(true alignment %.4f %%; %.4f %% of those of the frames within 5 ms of their HQ frame), "
      "%.4f %% of the person's (%.4f %%)\n",
      100 * gross_found / std::max<size_t>(1, compared_found),
      100 * gross_true / std::max<size_t>(1, compared_true), 100 * gross_5ms_true,
      100 * gross_mask_found / std::max<size_t>(1, compared_mask_found),
      100 * gross_mask_true / std::max<size_t>(1, compared_mask_true));
  std::printf("builder: %zu samples in %.1f s, %.1f samples/s on %d threads\n", built.built,
              built.seconds, rate, GetNumThreads());
  return 0;
}
