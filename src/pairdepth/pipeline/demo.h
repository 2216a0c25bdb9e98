#pragma once
// `pairdepth demo`: the whole pipeline on the built-in simulator, end to end, in minutes on
// a laptop CPU — simulate several LQ/HQ pairs → align each pair (clock offset and rig
// extrinsic, compared with the simulator's truth) → build the dataset (HQ depth
// reprojected into the LQ view, the simulator's person masks standing in for a
// segmentation network, folds P1/P2/Ptest) → train the UNet → denoise a held-out take →
// evaluate raw, the tuned filters and the UNet on Ptest → the report. With `temporal` the
// train stage trains the paper's whole two-level model instead (U1, U2, U, the out-of-fold
// predictions, L; train/stages.h) and the evaluation scores the stack U → L beside U, so
// the report shows what L does to the error and the flicker (a longer run).
//
// Every stage trains and evaluates a fixed amount of work (steps, frames), never "as much
// as fits in a time", so the same options and --threads give byte-identical outputs
// (docs/demo.md, "Reproducible"); --train-minutes is the exception, and says so.
//
// OUT/ holds every stage's output under the names the commands would give it:
//   demo-plan.json   the resolved settings (a rerun with the same settings resumes)
//   sim/             the simulated takes (pairdepth simulate), with per take
//                    alignment.json, alignment-loss.png, alignment-check.png
//   dataset/         the dataset (pairdepth build-dataset), dataset-check.png beside it
//   model/           the UNet (pairdepth train); with `temporal` models/ instead, the
//                    stack (pairdepth train --stage all), whose U is the UNet
//   denoised/<seq>/  the first test take's LQ recording denoised (pairdepth denoise)
//   report/          report.html, report.md, report.json, per_frame.csv (pairdepth eval)
//   recon-sim/       a chair-turn take (pairdepth simulate --scene chair-turn)
//   recon/           its meshes fused from raw, RGF and UNet (and U → L) depth and the HQ's,
//                    their distances to the true surface and the renderings
//                    (pipeline/recon_experiment.h, bench/eval_recon); report.html gains a
//                    section with them
//   demo.json        the summary: stage times, alignment errors, the ratios to raw
//
// Every stage writes its output atomically (staged, then renamed), so after a kill the
// same command skips the finished stages and resumes the unfinished one where it can
// (the dataset build and the training resume mid-way).

#include <cstdint>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "pairdepth/align/aligner.h"
#include "pairdepth/dataset/dataset.h"
#include "pairdepth/pipeline/recon_experiment.h"
#include "pairdepth/sim/simulator.h"
#include "pairdepth/train/stages.h"
#include "pairdepth/train/trainer.h"
#include "pairdepth/util/json.h"

namespace pairdepth {

struct DemoOptions {
  // "default": 10 takes of 6 s at the real sensor resolutions, about 15 minutes on a
  // 2-core CPU; "tiny": 3 takes of 4 s and a short training, about 3.5 minutes (CI).
  std::string preset = "default";
  uint64_t seed = 1;
  // Overrides of the preset; 0 = the preset's value.
  int sequences = 0;           // simulated takes (>= 3: Ptest needs one)
  double seconds = 0.0;        // length of each take
  int train_steps = 0;         // UNet optimiser steps (each member's, with `temporal`)
  double train_minutes = 0.0;  // a training time limit instead of steps (not reproducible)
  bool temporal = false;       // train and evaluate the stack U → L too (a longer run)
  int width = 0;               // UNet width
  int eval_frames = 0;         // test samples evaluated
  // The simulated LQ sensor's noise model (--lq-noise: simulate's LoadLqNoise argument;
  // "" = the simulator's defaults).
  std::string lq_noise;
  bool force = false;  // start over in an existing demo folder (never a folder of other files)
  void Check() const;  // InputError naming the flag
};

// Everything the demo will do, resolved from the options.
struct DemoPlan {
  std::string preset;
  uint64_t seed = 1;
  SimulateOptions simulate;
  AlignOptions align;
  BuildDatasetOptions dataset;
  TrainOptions train;  // the UNet's (with `temporal`: every first-level member's)
  bool temporal = false;
  StackOptions stack;  // with `temporal`: the stack (stack.unet is `train`)
  int eval_frames = 0;
  // The evaluated samples come as runs of at most this many consecutive ones, spread over
  // the test take (EvaluateOptions::run_frames).
  int eval_run_frames = 0;
  // The filters run on the scored region grown by this many kernel radii
  // (MethodContext::filter_region_radii).
  int filter_region_radii = 0;
  int tune_frames = 0;
  int rgf_max_iterations = 16;         // the tuned RGF's bound (FilterTuningOptions)
  std::vector<std::string> baselines;  // evaluated besides the UNet
  // The reconstruction stage: a chair-turn take of recon_seconds (simulated with the demo's
  // seed and noise), recon_frames of it fused per method.
  double recon_seconds = 4.0;
  int recon_frames = 7;
  // Expected seconds of each stage on a 2-core CPU, for the overall ETA, and whether the
  // stage's length is fixed (a time-limited training) rather than machine-dependent.
  std::vector<std::pair<std::string, double>> estimate_s;
  std::vector<bool> estimate_fixed;
  Json ToJson() const;  // what demo-plan.json holds; equal plans resume
};

DemoPlan MakeDemoPlan(const DemoOptions& options);

struct DemoAlignment {
  std::string sequence;
  double time_offset_ms = 0, true_time_offset_ms = 0;
  double rotation_error_deg = 0, translation_error_mm = 0;
  double seconds = 0;  // 0 when resumed
};

struct DemoResult {
  std::filesystem::path out;
  bool resumed = false;  // some stages were found finished
  std::vector<DemoAlignment> alignments;
  std::vector<std::pair<std::string, double>> stage_s;  // wall seconds per stage (0 = skipped)
  Json report;                                          // report/report.json
  std::string tables;                                   // the report's tables as Markdown
  double unet_to_raw = 0;  // ratios of the mean per-frame RMSE on Ptest
  // With `temporal`: the stack's RMSE over the UNet's (own pixels, and the pixels every
  // method answered), and both flickers (mm; report.json's "flicker (mm)").
  // Every method's flicker (mm, on static pixels; report.json's metrics.flicker_mm), in the
  // report's order: the single-frame UNet flickers more than the filters on these takes.
  std::vector<std::pair<std::string, double>> flicker_mm;
  bool temporal = false;
  double temporal_to_unet = 0, temporal_to_unet_same_pixels = 0;
  double unet_flicker_mm = 0, temporal_flicker_mm = 0;
  // Per baseline filter: unet RMSE / filter RMSE, on each method's own pixels and on the
  // pixels every method answered (below 1 = the UNet is better).
  std::vector<std::pair<std::string, double>> unet_to_filter, unet_to_filter_same_pixels;
  // The reconstruction stage's table (recon/recon.json): per mesh, its distance to the
  // chair-turn take's true surface.
  std::vector<ReconRow> recon;
  double seconds = 0;
  uint64_t seed = 0;
  // Per stage, the FNV-1a digest of its output (simulate: the recordings and truth; align:
  // the alignment.json files without timings; build-dataset: every sample file and the
  // manifest; train: the weights; denoise: the denoised recording; eval: the per-frame
  // scores), so that two runs can be compared in one look.
  std::vector<std::pair<std::string, std::string>> digests;
};

// The digests of DemoResult::digests, of a demo folder's stage outputs.
std::vector<std::pair<std::string, std::string>> StageDigests(
    const std::filesystem::path& sim_dir, const std::filesystem::path& dataset_dir,
    const std::filesystem::path& model_dir, const std::filesystem::path& denoised_dir,
    const std::filesystem::path& report_dir);
Json DigestsToJson(const std::vector<std::pair<std::string, std::string>>& digests);

// Runs (or resumes) the demo in `out`. `out` may not exist, or be a demo folder made with
// the same plan (resumed); with options.force an existing demo folder is emptied first.
// Any other existing path is refused (InputError) before any work.
DemoResult RunDemo(const std::filesystem::path& out, const DemoOptions& options);

}  // namespace pairdepth
