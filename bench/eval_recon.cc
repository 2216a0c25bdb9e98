// The paper's section 6 on a simulated chair-turn take (pipeline/recon_experiment.h):
// fuses 7 evenly spaced LQ frames of raw depth, each tuned filter, the UNet, the stack
// U → L and the HQ depth, with the true poses and with tracking of the masked subject,
// and prints each mesh's distance to the true surface and to the HQ mesh.
//
//   ./build/bin/eval_recon --model out/demo/model [--stack out/demo/models]
//       [--filters-from out/demo/report/report.json] [--seed 1] [--arc-deg 90] [--frames 7]
//       [--take DIR] [--out out/recon] [--force]
//
// Without --take it simulates the take (default preset, 4 s, `--seed`, `--arc-deg`) into
// OUT/sim. The filters' parameters come from a `pairdepth eval` report (the demo's, tuned
// on its training takes against HQ targets); without --filters-from each filter is tuned
// on this take's frames between the fused ones against the clean depth (an oracle tuning,
// the most a filter can do here).

#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "bench_util.h"
#include "pairdepth/filters/search.h"
#include "pairdepth/io/recording.h"
#include "pairdepth/pipeline/recon_experiment.h"
#include "pairdepth/sim/simulator.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/json.h"

namespace fs = std::filesystem;
using namespace pairdepth;

namespace {

// Each filter tuned on every 6th LQ frame of the take that is not fused, against its clean
// depth, inside the subject's mask.
std::vector<FilterParams> TuneOnTake(const fs::path& take, int fused_frames) {
  const SimulationTruth truth = ReadSimulationTruth(take);
  const Recording lq = ReadNativeRecording(take / "lq");
  std::vector<ValidationFrame> frames;
  const size_t step = std::max<size_t>(1, lq.NumFrames() / std::max(1, fused_frames));
  for (size_t i = step / 2; i < lq.NumFrames(); i += 6) {
    if (i % step == 0) continue;
    frames.push_back(
        {lq.ReadDepthMeters(i), lq.ReadColor(i), truth.ReadCleanDepth(i), truth.ReadMask(i)});
  }
  std::vector<FilterParams> filters;
  for (const FilterMethod method :
       {FilterMethod::kBilateral, FilterMethod::kJointBilateral, FilterMethod::kRollingGuidance}) {
    FilterSearchOptions search;
    search.base.method = method;
    search.progress = false;
    filters.push_back(SearchFilterParams(frames, search).params);
  }
  return filters;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"The paper's reconstruction experiment (section 6) on a simulated chair-turn take"};
  fs::path take, model, stack, filters_from, out = "out/recon";
  uint64_t seed = 1;
  double arc_deg = 90.0, seconds = 4.0;
  int frames = 7, threads = 0;
  bool force = false, no_track = false, fuse_hole_fill = false;
  int edge_margin_px = FusionOptions{}.edge_margin_px;
  int hole_margin_px = DenoiseOptions{}.hole_margin_px;
  app.add_option("--take", take, "A chair-turn take (else one is simulated into OUT/sim)");
  app.add_option("--model", model, "UNet folder")->required();
  app.add_option("--stack", stack, "U → L stack folder (pairdepth train --stage all)");
  app.add_option("--filters-from", filters_from, "A pairdepth eval report.json with tuned filters");
  app.add_option("--seed", seed, "Seed of the simulated take");
  app.add_option("--arc-deg", arc_deg, "Arc the subject turns through, degrees");
  app.add_option("--seconds", seconds, "Length of the simulated take");
  app.add_option("--frames", frames, "Frames fused, evenly spaced");
  app.add_option("--out", out, "Output folder (meshes, heat-maps, recon.md, recon.json)");
  app.add_option("--threads", threads, "Threads (0 = all cores)");
  app.add_flag("--force", force, "Replace an existing output folder");
  app.add_flag("--no-track", no_track, "Only the true poses");
  app.add_option("--edge-margin", edge_margin_px,
                 "Pixels this close to an edge are not fused (0 = all)");
  app.add_option("--hole-margin", hole_margin_px,
                 "The networks' depth is fused this far or farther from the LQ's holes");
  app.add_flag("--fuse-hole-fill", fuse_hole_fill,
               "Fuse the networks' hole fill too (default: their depth where the LQ measured)");
  CLI11_PARSE(app, argc, argv);
  try {
    bench::InitBenchProcess(threads);
    if (fs::exists(out) && !force) {
      THROW_INPUT_ERROR << out.string() << " already exists; pass --force to replace it";
    }
    const fs::path sim_dir = out.string() + ".sim";
    if (take.empty()) {
      SimulateOptions sim;
      sim.scene = "chair-turn";
      sim.seed = seed;
      sim.seconds = seconds;
      sim.turn_arc_deg = arc_deg;
      sim.force = true;
      Simulate(sim_dir, sim);
      take = sim_dir / SimulatedSequenceName(0);
    }
    ReconExperimentOptions options;
    options.take = take;
    options.model = model;
    options.stack = stack;
    options.frames = frames;
    options.track = !no_track;
    options.edge_margin_px = edge_margin_px;
    options.fuse_hole_fill = fuse_hole_fill;
    options.hole_margin_px = hole_margin_px;
    options.out = out;
    options.force = force;
    options.filters = filters_from.empty()
                          ? TuneOnTake(take, frames)
                          : TunedFiltersFromReport(filters_from, {"bf", "jbf", "rgf"});
    const ReconExperimentResult result = RunReconExperiment(options);
    std::printf("chair-turn take %s, %d frames fused (", take.string().c_str(), frames);
    for (size_t k = 0; k < result.frames.size(); ++k) {
      std::printf("%s%zu", k ? " " : "", result.frames[k]);
    }
    std::printf("), filters %s; %.1f s; load %s\n\n",
                filters_from.empty() ? "tuned on this take against clean depth (oracle)"
                                     : ("from " + filters_from.string()).c_str(),
                result.seconds, bench::LoadAverage().c_str());
    std::printf("%s\n\n%s\n", FusedPixelsText(result).c_str(), ReconTableMarkdown(result).c_str());
    for (const ReconRow& r : result.rows) {
      std::printf("%-7s %-7s fused in %.2f s\n", r.method.c_str(), r.poses.c_str(), r.fuse_seconds);
    }
    std::printf("\nwritten: %s/{recon.md, recon.json, %s, %s, <method>_<poses>.ply}\n",
                out.string().c_str(), result.sheet_file.c_str(), result.renderings_file.c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return 0;
}
