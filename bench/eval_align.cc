// Accuracy, honesty and speed of `pairdepth align` on simulated pairs with known truth.
//
//   eval_align --seeds 10 --seconds 30            each seed one take: |Δ error|, rotation and
//                                                 translation error, each over its σ, time
//   eval_align --seeds 10 --given-offset          also with Δ given (the truth): extrinsic
//                                                 error and time against the full solve
//   eval_align --joint 6 --seconds 10             6 takes of one rig: each alone, then jointly
//   eval_align --stills 10                        10 still captures (one instant each) of one
//                                                 rig nudged <= 1° / 10 mm between them,
//                                                 aligned with Δ = 0
//
// Targets (issues 4 and 26): median |Δ error| <= 1 ms, worst <= 3 ms; errors within 3σ;
// median rotation error <= 0.1°, translation <= 3 mm; with Δ given the extrinsic at least
// as good and <= 0.7× the time; joint at least as good as the median take alone; stills
// median <= 0.1°, <= 3 mm.

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <vector>

#include "bench_util.h"
#include "pairdepth/align/aligner.h"
#include "pairdepth/align/rig.h"
#include "pairdepth/io/recording.h"
#include "pairdepth/sim/simulator.h"
#include "pairdepth/util/logging.h"
#include "pairdepth/util/parallel.h"
#include "pairdepth/util/stats.h"
#include "pairdepth/util/timer.h"

namespace fs = std::filesystem;
using namespace pairdepth;

namespace {

double Worst(const std::vector<double>& v) {
  return v.empty() ? 0.0 : *std::max_element(v.begin(), v.end());
}
double Ratio(double error, double sigma) { return sigma > 0 ? error / sigma : 0.0; }

struct SimSettings {
  std::string preset = "default", scene = "default";
  double seconds = 30.0, jitter_min_ms = 1.0, jitter_max_ms = 3.0, drop = 0.01;
};

SimulateOptions MakeSimOptions(const SimSettings& s, int seed) {
  SimulateOptions options;
  options.preset = s.preset;
  options.scene = s.scene;
  options.seed = static_cast<uint64_t>(seed);
  options.seconds = s.seconds;
  options.jitter_min_ms = s.jitter_min_ms;
  options.jitter_max_ms = s.jitter_max_ms;
  options.drop_probability = s.drop;
  options.force = true;
  return options;
}

struct Errors {
  std::vector<double> dt, dt_sigma, rot, rot_sigma, trans, trans_sigma, seconds;
  int refused = 0;
  void Add(const AlignmentResult& r, const SimulationTruth& truth, double s) {
    const double e = std::abs(r.time_offset_s - truth.time_offset_s);
    const double er = RotationDifferenceDeg(r.lq_from_hq, truth.lq_from_hq);
    const double et = TranslationDifferenceM(r.lq_from_hq, truth.lq_from_hq);
    dt.push_back(e * 1e3);
    if (r.time_offset_std_s > 0) dt_sigma.push_back(Ratio(e, r.time_offset_std_s));
    rot.push_back(er);
    rot_sigma.push_back(Ratio(er, r.rotation_std_deg));
    trans.push_back(et * 1e3);
    trans_sigma.push_back(Ratio(et, r.translation_std_m));
    seconds.push_back(s);
  }
  void Print(const char* label) const {
    std::printf("%s: %zu aligned, %d refused\n", label, rot.size(), refused);
    if (rot.empty()) return;
    if (!dt_sigma.empty()) {
      std::printf("  |Δ error|    median %.3f ms, worst %.3f ms; error/σ median %.2f, worst %.2f\n",
                  Median(dt), Worst(dt), Median(dt_sigma), Worst(dt_sigma));
    }
    std::printf("  rotation     median %.4f°, worst %.4f°; error/σ median %.2f, worst %.2f\n",
                Median(rot), Worst(rot), Median(rot_sigma), Worst(rot_sigma));
    std::printf("  translation  median %.2f mm, worst %.2f mm; error/σ median %.2f, worst %.2f\n",
                Median(trans), Worst(trans), Median(trans_sigma), Worst(trans_sigma));
    std::printf("  align time   median %.1f s, worst %.1f s\n", Median(seconds), Worst(seconds));
  }
};

void PrintHeader() {
  std::printf("%-8s %9s %9s %8s %7s %8s %7s %8s %7s %7s %7s %8s\n", "take", "Δ true", "Δ error",
              "Δ σ", "err/σ", "rot err", "err/σ", "trans", "err/σ", "inliers", "moving", "align s");
  std::printf("%-8s %9s %9s %8s %7s %8s %7s %8s %7s %7s %7s %8s\n", "", "(ms)", "(ms)", "(ms)", "",
              "(deg)", "", "(mm)", "", "", "", "");
}

void PrintRow(const std::string& name, const AlignmentResult& r, const SimulationTruth& truth,
              double seconds) {
  const double e = r.time_offset_s - truth.time_offset_s;
  const double er = RotationDifferenceDeg(r.lq_from_hq, truth.lq_from_hq);
  const double et = TranslationDifferenceM(r.lq_from_hq, truth.lq_from_hq);
  std::printf("%-8s %+9.3f %+9.3f %8.3f %7.2f %8.4f %7.2f %8.2f %7.2f %7d %7d %8.1f\n",
              name.c_str(), truth.time_offset_s * 1e3, e * 1e3, r.time_offset_std_s * 1e3,
              Ratio(std::abs(e), r.time_offset_std_s), er, Ratio(er, r.rotation_std_deg), et * 1e3,
              Ratio(et, r.translation_std_m), r.inliers, r.moving_correspondences, seconds);
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("Accuracy, honesty and speed of pairdepth align on simulated pairs");
  int seeds = 10, first_seed = 1, threads = 0, joint = 0, stills = 0;
  SimSettings sim;
  std::string work = (fs::temp_directory_path() / "pairdepth-eval-align").string();
  bool keep = false, given_offset = false;
  double nudge_deg = 1.0, nudge_mm = 10.0;
  int frames = 0;
  app.add_option("--seeds", seeds, "Number of simulated pairs");
  app.add_option("--first-seed", first_seed, "Seed of the first pair");
  app.add_option("--seconds", sim.seconds, "Length of each take");
  app.add_option("--preset", sim.preset, "Simulator preset");
  app.add_option("--scene", sim.scene, "Simulator scene");
  app.add_option("--jitter-min-ms", sim.jitter_min_ms, "Smallest timestamp jitter of a take");
  app.add_option("--jitter-max-ms", sim.jitter_max_ms, "Largest timestamp jitter of a take");
  app.add_option("--drop-probability", sim.drop, "Share of frames each sensor drops");
  app.add_option("--frames", frames, "align --frames (0 = its default)");
  app.add_flag("--given-offset", given_offset,
               "Also align each pair with Δ given (the truth) and compare with the full solve");
  app.add_option("--joint", joint, "Takes of one rig: each alone, then the joint solve");
  app.add_option("--stills", stills, "Still captures of one rig nudged between them");
  app.add_option("--nudge-deg", nudge_deg, "--stills: rig rotation nudge, degrees");
  app.add_option("--nudge-mm", nudge_mm, "--stills: rig translation nudge, millimetres");
  app.add_option("--work", work, "Folder for the simulated pairs (reused when present)");
  app.add_option("--threads", threads, "Worker threads (0 = all cores)");
  app.add_flag("--keep", keep, "Keep the simulated pairs for another run");
  int feature_width = 0;
  bool fixed_width = false;
  app.add_flag("--fixed-feature-width", fixed_width,
               "align --short-take-features false: short takes' features at --feature-width");
  app.add_option("--feature-width", feature_width, "align --feature-width (0 = its default)");
  bool quadratic_motion = false, raw_stamps = false;
  double regular_jitter_ms = -1;
  app.add_option("--regular-clock-jitter-ms", regular_jitter_ms,
                 "align --regular-clock-jitter, in ms (default: align's)");
  app.add_flag("--raw-stamps", raw_stamps,
               "align --regular-clocks false: the stamps as recorded, not the fitted clocks");
  app.add_flag("--quadratic-motion", quadratic_motion,
               "align --quadratic-motion: moving points on the parabola through three HQ frames");
  int rematch_iterations = -1, start_stride = 0;
  app.add_option("--rematch-iterations", rematch_iterations,
                 "align --rematch-iterations (default: align's)");
  app.add_option("--start-stride", start_stride, "align --start-stride (0 = its default)");
  CLI11_PARSE(app, argc, argv);
  bench::InitBenchProcess(threads);
  AlignOptions align;
  if (frames > 0) align.frames = frames;
  if (feature_width > 0) align.feature_width = feature_width;
  if (fixed_width) align.short_take_features = false;
  if (quadratic_motion) align.quadratic_motion = true;
  if (raw_stamps) align.regular_clocks = false;
  if (regular_jitter_ms >= 0) align.regular_clock_jitter_s = regular_jitter_ms * 1e-3;
  if (rematch_iterations >= 0) align.rematch_iterations = rematch_iterations;
  if (start_stride > 0) align.start_stride = start_stride;

  auto simulate = [&](const fs::path& folder, SimulateOptions options) {
    double s = 0.0;
    if (!fs::exists(folder / "simulation.json")) s = Simulate(folder, options).elapsed_s;
    return s;
  };

  if (joint > 0 || stills > 0) {
    const bool still_mode = stills > 0;
    const int n = still_mode ? stills : joint;
    const fs::path folder = fs::path(work) / (still_mode ? "stills" : "joint");
    SimulateOptions options = MakeSimOptions(sim, first_seed);
    options.sequences = n;
    options.rig = "shared";
    if (still_mode) {
      options.still = true;
      options.time_offset = "0";
      options.rig_nudge_deg = nudge_deg;
      options.rig_nudge_m = nudge_mm * 1e-3;
    }
    const double sim_s = simulate(folder, options);
    std::printf("%d %s simulated in %.1f s\n", n, still_mode ? "still captures" : "takes", sim_s);
    std::vector<Recording> recordings;
    std::vector<SimulationTruth> truths;
    for (int k = 0; k < n; ++k) {
      const std::string name = SimulatedSequenceName(k);
      truths.push_back(ReadSimulationTruth(folder / name));
      recordings.push_back(ReadNativeRecording(folder / name / "lq"));
      recordings.push_back(ReadNativeRecording(folder / name / "hq"));
    }
    PrintHeader();
    Errors alone;
    AlignOptions o = align;
    if (still_mode) {
      o.time_offset_given = true;
      o.time_offset_s = 0.0;
    }
    std::vector<RigTake> takes;
    for (int k = 0; k < n; ++k) {
      const auto start = std::chrono::steady_clock::now();
      try {
        const AlignmentResult r = AlignRecordings(recordings[2 * k], recordings[2 * k + 1], o);
        const double s = SecondsSince(start);
        PrintRow(truths[k].folder.filename().string(), r, truths[k], s);
        alone.Add(r, truths[k], s);
      } catch (const AlignmentRefused& e) {
        std::printf("%-8s refused: %s\n", truths[k].folder.filename().string().c_str(), e.what());
        ++alone.refused;
      }
      takes.push_back(
          {&recordings[2 * k], &recordings[2 * k + 1], truths[k].folder.filename().string()});
    }
    alone.Print(still_mode ? "each capture alone" : "each take alone");
    if (!still_mode) {
      const auto start = std::chrono::steady_clock::now();
      const RigResult rig = AlignRig(takes, o);
      const double s = SecondsSince(start);
      const double er = RotationDifferenceDeg(rig.lq_from_hq, truths[0].lq_from_hq);
      const double et = TranslationDifferenceM(rig.lq_from_hq, truths[0].lq_from_hq);
      std::vector<double> dt;
      for (size_t k = 0; k < rig.takes.size(); ++k) {
        if (rig.takes[k].in_joint)
          dt.push_back(std::abs(rig.takes[k].joint_time_offset_s - truths[k].time_offset_s) * 1e3);
      }
      std::printf(
          "joint over %d takes: rotation error %.4f° (σ %.4f°, err/σ %.2f), translation %.2f mm "
          "(σ %.2f mm, err/σ %.2f); |Δ error| median %.3f ms, worst %.3f ms; %.1f s in all\n",
          rig.JointTakes(), er, rig.rotation_std_deg, Ratio(er, rig.rotation_std_deg), et * 1e3,
          rig.translation_std_m * 1e3, Ratio(et, rig.translation_std_m), Median(dt), Worst(dt), s);
      std::printf(
          "median take alone: rotation %.4f°, translation %.2f mm -> joint/median %.2f, %.2f\n",
          Median(alone.rot), Median(alone.trans), er / std::max(1e-12, Median(alone.rot)),
          et * 1e3 / std::max(1e-12, Median(alone.trans)));
      // Each take's own solution against the truth and against the others' joint one
      // (the "rig moved" test), in units of its σ: shows whether that test's σ is honest.
      for (size_t k = 0; k < rig.takes.size(); ++k) {
        const RigTakeResult& t = rig.takes[k];
        if (!t.aligned) continue;
        const double tr = RotationDifferenceDeg(t.own.lq_from_hq, truths[k].lq_from_hq);
        const double tt = TranslationDifferenceM(t.own.lq_from_hq, truths[k].lq_from_hq);
        std::printf(
            "  %-8s own vs truth %.4f° (%.2fσ) %.2f mm (%.2fσ); vs the others %.4f° %.2f mm = "
            "%.2fσ%s\n",
            t.name.c_str(), tr, Ratio(tr, t.own.rotation_std_deg), tt * 1e3,
            Ratio(tt, t.own.translation_std_m), t.rotation_distance_deg,
            t.translation_distance_m * 1e3, t.distance_sigma, t.in_joint ? "" : " (left out)");
      }
      for (const std::string& w : rig.warnings) std::printf("warning: %s\n", w.c_str());
    }
    if (!keep) fs::remove_all(folder);
    return 0;
  }

  PrintHeader();
  Errors full, given;
  std::vector<double> given_rot_ratio, given_time_ratio;
  for (int k = 0; k < seeds; ++k) {
    const int seed = first_seed + k;
    const fs::path folder = fs::path(work) / ("seed" + std::to_string(seed));
    simulate(folder, MakeSimOptions(sim, seed));
    const fs::path sequence = folder / "seq000";
    const SimulationTruth truth = ReadSimulationTruth(sequence);
    const Recording lq = ReadNativeRecording(sequence / "lq");
    const Recording hq = ReadNativeRecording(sequence / "hq");
    const std::string name = "seed" + std::to_string(seed);
    auto start = std::chrono::steady_clock::now();
    try {
      const AlignmentResult r = AlignRecordings(lq, hq, align);
      const double s = SecondsSince(start);
      PrintRow(name, r, truth, s);
      full.Add(r, truth, s);
    } catch (const AlignmentRefused& e) {
      std::printf("%-8s refused: %s\n", name.c_str(), e.what());
      ++full.refused;
    }
    if (given_offset) {
      AlignOptions o = align;
      o.time_offset_given = true;
      o.time_offset_s = truth.time_offset_s;
      start = std::chrono::steady_clock::now();
      try {
        const AlignmentResult r = AlignRecordings(lq, hq, o);
        const double s = SecondsSince(start);
        PrintRow(name + "/Δ", r, truth, s);
        given.Add(r, truth, s);
      } catch (const AlignmentRefused& e) {
        std::printf("%-8s refused with Δ given: %s\n", name.c_str(), e.what());
        ++given.refused;
      }
    }
    if (!keep) fs::remove_all(folder);
  }
  full.Print("full solve");
  if (given_offset) {
    given.Print("Δ given");
    if (!full.seconds.empty() && !given.seconds.empty()) {
      double a = 0, b = 0;
      for (double s : full.seconds) a += s;
      for (double s : given.seconds) b += s;
      std::printf("time with Δ given / full solve: %.2f (total %.1f s / %.1f s)\n", b / a, b, a);
    }
  }
  return full.rot.empty() ? 1 : 0;
}
