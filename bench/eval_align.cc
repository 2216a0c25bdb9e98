// Accuracy and speed of `pairdepth align` on simulated pairs with known truth: the issue's
// figures. For each seed it simulates one default take (or reuses --sim DIR/seedN), aligns
// it, and prints a table of |Δ error|, rotation and translation error, and time per stage,
// then the medians and worst cases.
//
//   ./build/bin/eval_align --seeds 10 --seconds 30 --work /tmp/eval-align
//
// Targets (issue): median |Δ error| <= 1 ms, worst <= 3 ms; median rotation error <= 0.1°,
// median translation error <= 3 mm; <= 60 s per 30 s pair on a 2-core machine.

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <vector>

#include "pairdepth/align/aligner.h"
#include "pairdepth/io/recording.h"
#include "pairdepth/sim/simulator.h"
#include "pairdepth/util/logging.h"
#include "pairdepth/util/parallel.h"

namespace fs = std::filesystem;
using namespace pairdepth;

namespace {

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty()
             ? 0.0
             : (v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]));
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("Accuracy and speed of pairdepth align on simulated pairs");
  int seeds = 10, first_seed = 1, threads = 0;
  double seconds = 30.0;
  std::string work = (fs::temp_directory_path() / "pairdepth-eval-align").string();
  std::string preset = "default";
  bool keep = false;
  app.add_option("--seeds", seeds, "Number of simulated pairs");
  app.add_option("--first-seed", first_seed, "Seed of the first pair");
  app.add_option("--seconds", seconds, "Length of each take");
  app.add_option("--preset", preset, "Simulator preset");
  app.add_option("--work", work, "Folder for the simulated pairs (reused when present)");
  app.add_option("--threads", threads, "Worker threads (0 = all cores)");
  app.add_flag("--keep", keep, "Keep the simulated pairs for another run");
  CLI11_PARSE(app, argc, argv);
  InitLogging("warn", true);
  SetProgressEnabled(false);
  SetNumThreads(threads);

  std::printf("%-5s %9s %9s %9s %8s %8s %7s %7s %8s %8s\n", "seed", "Δ true", "Δ error", "Δ σ",
              "rot err", "trans", "inliers", "moving", "sim s", "align s");
  std::printf("%-5s %9s %9s %9s %8s %8s %7s %7s %8s %8s\n", "", "(ms)", "(ms)", "(ms)", "(deg)",
              "(mm)", "", "", "", "");
  std::vector<double> dt_err, rot_err, trans_err, align_s;
  std::vector<std::pair<std::string, double>> stage_total, stage_cpu_total;
  int refused = 0;
  for (int k = 0; k < seeds; ++k) {
    const int seed = first_seed + k;
    const fs::path folder = fs::path(work) / ("seed" + std::to_string(seed));
    double sim_s = 0.0;
    if (!fs::exists(folder / "simulation.json")) {
      SimulateOptions options;
      options.preset = preset;
      options.seed = static_cast<uint64_t>(seed);
      options.seconds = seconds;
      options.force = true;
      sim_s = Simulate(folder, options).elapsed_s;
    }
    const fs::path sequence = folder / "seq000";
    const SimulationTruth truth = ReadSimulationTruth(sequence);
    const Recording lq = ReadNativeRecording(sequence / "lq");
    const Recording hq = ReadNativeRecording(sequence / "hq");
    const auto start = std::chrono::steady_clock::now();
    AlignmentResult r;
    try {
      r = AlignRecordings(lq, hq, AlignOptions());
    } catch (const AlignmentRefused& e) {
      std::printf("%-5d refused: %s\n", seed, e.what());
      ++refused;
      continue;
    }
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const double e = (r.time_offset_s - truth.time_offset_s) * 1e3;

    const double er = RotationDifferenceDeg(r.lq_from_hq, truth.lq_from_hq);
    const double et = TranslationDifferenceM(r.lq_from_hq, truth.lq_from_hq) * 1e3;
    dt_err.push_back(std::abs(e));
    rot_err.push_back(er);
    trans_err.push_back(et);
    align_s.push_back(elapsed);
    for (const auto& [stages, total] : {std::pair(&r.stage_seconds, &stage_total),
                                        std::pair(&r.stage_cpu_seconds, &stage_cpu_total)}) {
      for (const auto& [name, s] : *stages) {
        auto it = std::find_if(total->begin(), total->end(),
                               [&, &name = name](const auto& p) { return p.first == name; });
        if (it == total->end()) {
          total->emplace_back(name, s);
        } else {
          it->second += s;
        }
      }
    }
    std::printf("%-5d %+9.3f %+9.3f %9.3f %8.4f %8.2f %7d %7d %8.1f %8.1f\n", seed,
                truth.time_offset_s * 1e3, e, r.time_offset_std_s * 1e3, er, et, r.inliers,
                r.moving_correspondences, sim_s, elapsed);
    std::fflush(stdout);
    if (!keep) fs::remove_all(folder);
  }
  if (dt_err.empty()) return 1;
  std::printf("\n%zu pairs aligned, %d refused\n", dt_err.size(), refused);
  std::printf("|Δ error|      median %.3f ms, worst %.3f ms   (target <= 1 ms, <= 3 ms)\n",
              Median(dt_err), *std::max_element(dt_err.begin(), dt_err.end()));
  std::printf("rotation error median %.4f deg, worst %.4f deg (target <= 0.1 deg)\n",
              Median(rot_err), *std::max_element(rot_err.begin(), rot_err.end()));
  std::printf("translation    median %.2f mm, worst %.2f mm (target <= 3 mm)\n", Median(trans_err),
              *std::max_element(trans_err.begin(), trans_err.end()));
  std::printf("align time     median %.1f s, worst %.1f s per pair (target <= 60 s for 30 s)\n",
              Median(align_s), *std::max_element(align_s.begin(), align_s.end()));
  std::printf("mean time per stage:");
  for (const auto& [name, s] : stage_total)
    std::printf(" %s %.1f s;", name.c_str(), s / dt_err.size());
  std::printf("\nmean CPU per stage: ");
  for (const auto& [name, s] : stage_cpu_total)
    std::printf(" %s %.1f s;", name.c_str(), s / dt_err.size());
  std::printf("\n");
  return 0;
}
