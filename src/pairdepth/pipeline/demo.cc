#include "pairdepth/pipeline/demo.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <optional>

#include "pairdepth/eval/report.h"
#include "pairdepth/infer/denoiser.h"
#include "pairdepth/io/image_io.h"
#include "pairdepth/io/readers.h"
#include "pairdepth/pipeline/evaluation.h"
#include "pairdepth/sim/noise_json.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/digest.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/progress.h"
#include "pairdepth/util/timer.h"

namespace pairdepth {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

constexpr const char* kPlanFile = "demo-plan.json";
constexpr const char* kPlanFormat = "pairdepth-demo-plan";
// Bumped whenever the stages change what they write, so an old folder is not resumed.
constexpr int kPlanVersion = 5;

// The one display across stages: a header line per stage with the time so far and an
// estimate of the time left (the plan's estimates, scaled by how the finished stages
// compared with theirs), and the stage's name as the prefix of every progress bar inside.
class StageDisplay {
 public:
  StageDisplay(std::vector<std::pair<std::string, double>> estimate_s, std::vector<bool> fixed)
      : estimate_s_(std::move(estimate_s)), fixed_(std::move(fixed)), start_(Clock::now()) {
    fixed_.resize(estimate_s_.size(), false);
  }

  void Begin(size_t index, const std::string& what) {
    const double elapsed = SecondsSince(start_);
    // Stages finished earlier (resumed) took no time now: scale by the ones run here, and
    // only the stages whose length depends on the machine.
    double scale = 1.0;
    if (ran_planned_s_ > 30.0) scale = std::clamp(ran_actual_s_ / ran_planned_s_, 0.5, 3.0);
    double planned_left = 0;
    for (size_t k = index; k < estimate_s_.size(); ++k) {
      planned_left += estimate_s_[k].second * (fixed_[k] ? 1.0 : scale);
    }
    std::printf("\n== [%zu/%zu] %s — %s elapsed, about %s left\n", index + 1, estimate_s_.size(),
                what.c_str(), FormatDuration(elapsed).c_str(),
                FormatDuration(planned_left).c_str());
    std::fflush(stdout);
    prefix_.reset();
    prefix_.emplace("[" + std::to_string(index + 1) + "/" + std::to_string(estimate_s_.size()) +
                    " " + estimate_s_[index].first + "] ");
    stage_start_ = Clock::now();
    index_ = index;
  }

  // Ends the current stage; `ran` = it did work (not found finished). Returns its seconds.
  double End(bool ran) {
    prefix_.reset();
    const double seconds = SecondsSince(stage_start_);
    if (ran && !fixed_[index_]) {
      ran_actual_s_ += seconds;
      ran_planned_s_ += estimate_s_[index_].second;
    }
    return ran ? seconds : 0.0;
  }

  double Elapsed() const { return SecondsSince(start_); }

 private:
  std::vector<std::pair<std::string, double>> estimate_s_;
  std::vector<bool> fixed_;
  Clock::time_point start_, stage_start_;
  size_t index_ = 0;
  double ran_actual_s_ = 0, ran_planned_s_ = 0;
  std::optional<ScopedProgressPrefix> prefix_;
};

// The Markdown tables of report.md (everything before its definitions).
std::string TablesOfReportMd(const fs::path& report_md) {
  const std::string md = ReadTextFile(report_md);
  size_t begin = md.find("| method");
  size_t end = md.find("## Definitions");
  if (begin == std::string::npos) return md;
  if (end == std::string::npos || end < begin) end = md.size();
  return md.substr(begin, end - begin);
}

std::optional<double> MethodRmse(const Json& report, const std::string& name, const char* key) {
  for (const Json& m : report.at("methods")) {
    if (m.at("name").get<std::string>() != name) continue;
    const Json& v = std::string(key) == "common_rmse_mm" ? m.at(key) : m.at("metrics").at(key);
    if (v.is_number()) return v.get<double>();
  }
  return std::nullopt;
}

}  // namespace

void DemoOptions::Check() const {
  if (preset != "default" && preset != "tiny") {
    THROW_INPUT_ERROR << "--preset: unknown preset '" << preset << "' (default or tiny)";
  }
  if (sequences != 0 && sequences < 3) {
    THROW_INPUT_ERROR << "--sequences: need at least 3 takes (P1, P2 and the test fold Ptest), got "
                      << sequences;
  }
  if (sequences > 100) THROW_INPUT_ERROR << "--sequences: at most 100, got " << sequences;
  if (!(seconds >= 0.0) || seconds > 600.0) {
    THROW_INPUT_ERROR << "--seconds: need 0 (the preset's) or a length up to 600 s";
  }
  if (seconds != 0.0 && seconds < 1.0) THROW_INPUT_ERROR << "--seconds: need at least 1 s";
  if (!(train_minutes >= 0.0) || train_minutes > 24 * 60) {
    THROW_INPUT_ERROR << "--train-minutes: need 0 (the preset's) or a positive time";
  }
  if (train_steps < 0 || train_steps > 10000000) {
    THROW_INPUT_ERROR << "--train-steps: need 0 (the preset's) or a positive number of steps";
  }
  if (train_steps > 0 && train_minutes > 0) {
    THROW_INPUT_ERROR << "--train-steps and --train-minutes: give one (a number of steps, or a "
                         "time limit)";
  }
  if (width < 0 || width > 128) THROW_INPUT_ERROR << "--width: need 0 (the preset's) to 128";
  if (eval_frames < 0) THROW_INPUT_ERROR << "--eval-frames: need >= 0";
}

Json DemoPlan::ToJson() const {
  Json sim{
      {"sequences", simulate.sequences}, {"seconds", simulate.seconds}, {"seed", simulate.seed}};
  // The noise model only when it is not the default, so that plans written before it was
  // an option still resume.
  if (LqNoiseToJson(simulate.lq_noise) != LqNoiseToJson(LqDepthNoiseOptions())) {
    sim["lq_noise"] = LqNoiseToJson(simulate.lq_noise);
  }
  Json train_json = train.ToJson();
  if (train.time_limit_s > 0) train_json["time_limit_s"] = train.time_limit_s;
  Json plan{{"format", kPlanFormat},
            {"version", kPlanVersion},
            {"preset", preset},
            {"seed", seed},
            {"simulate", sim},
            {"align",
             {{"frames", align.frames},
              {"rematch_iterations", align.rematch_iterations},
              {"max_offset_s", align.max_offset_s}}},
            {"dataset", dataset.ToJson()},
            {"train", train_json},
            {"eval",
             {{"frames", eval_frames},
              {"run_frames", eval_run_frames},
              {"filter_region_radii", filter_region_radii},
              {"tune_frames", tune_frames},
              {"rgf_max_iterations", rgf_max_iterations},
              {"baselines", baselines}}},
            {"reconstruct", {{"seconds", recon_seconds}, {"frames", recon_frames}}}};
  if (temporal) {
    plan["temporal"] = {{"L", stack.temporal.ToJson()},
                        {"finetune_steps", stack.finetune_steps},
                        {"finetune_max_gap_s", stack.finetune_max_gap_s},
                        {"finetune_learning_rate", stack.finetune_learning_rate}};
  }
  return plan;
}

namespace {

// The takes: how many, how long, which sensors.
void PlanSimulate(const DemoOptions& options, bool tiny, DemoPlan* plan) {
  DemoPlan& p = *plan;
  // The simulator's default preset: the real sensor resolutions (LQ 640x480, Kinect v2-like
  // HQ). Even the tiny demo uses it: the simulator's tiny preset (80x60) has too few
  // keypoints to align, and the demo aligns for real.
  p.simulate.preset = "default";
  p.simulate.seed = options.seed;
  // Ten takes of 6 s rather than six of 10 s, the same minute of frames: eight people and
  // rooms to train on instead of five, and two test takes instead of one. With five, a test
  // person unlike them decided the verdict (seed 3's UNet came out at 0.97 x the tuned RGF;
  // 0.79 with ten takes, docs/demo.md). 6 s still align to about a millisecond.
  p.simulate.sequences = options.sequences ? options.sequences : (tiny ? 3 : 10);
  p.simulate.seconds = options.seconds > 0 ? options.seconds : (tiny ? 4.0 : 6.0);
  p.simulate.preview = true;
  p.simulate.lq_noise = LoadLqNoise(options.lq_noise);
}

// The alignment of each pair.
void PlanAlign(bool tiny, DemoPlan* plan) {
  DemoPlan& p = *plan;
  // Fewer frames than `pairdepth align`'s 128: a 6-10 s take aligns to about a millisecond
  // with 64 (docs/demo.md), in half the time. (Takes of 2 s are too short: the first two
  // seconds of seed 1's first take, the person turning on the spot in front of a floor and
  // a wall out of the HQ's range, align 14 cm off; 4 s align to millimetres.)
  p.align.frames = tiny ? 32 : 64;
  p.align.rematch_iterations = 2;
}

// The dataset: masks, warp, stride, folds.
void PlanDataset(const DemoOptions& options, DemoPlan* plan) {
  DemoPlan& p = *plan;
  // The simulator's person masks stand in for the segmentation network the paper used.
  p.dataset.mask_source = MaskSource::kFolder;
  // The mesh warp: a target exact at pixel centres on 70 % of the figure instead of 30 %,
  // more accurate (docs/dataset.md), at the same build speed.
  p.dataset.ground_truth.warp.method = WarpMethod::kMesh;
  p.dataset.frame_stride = 2;
  p.dataset.folds.seed = options.seed;
}

// The UNet's training, by steps (or a time limit).
void PlanTraining(const DemoOptions& options, bool tiny, DemoPlan* plan) {
  DemoPlan& p = *plan;
  p.train.architecture.width = options.width ? options.width : 8;
  // A number of steps, not a time, so that the model (and all after it) does not depend on
  // how loaded the machine is: the same options and --threads give the same weights. The
  // default's 2400 steps are what 8.5 minutes give on the 2-core development machine (4.7
  // steps/s): the validation was still falling at 1800 (3000 steps scored 0.71 and 0.86 x
  // the tuned RGF on seeds 3 and 2 against 0.84 and 0.87 at 1800), and capping RGF's
  // iterations (rgf_max_iterations below) paid for the time. The tiny demo is CI's end-to-end test
  // (about 45 s on 2 cores).
  if (options.train_minutes > 0) {
    p.train.time_limit_s = 60.0 * options.train_minutes;
    p.train.steps = 10000000;  // the time limit ends the run
  } else {
    p.train.steps = options.train_steps ? options.train_steps : (tiny ? 160 : 2400);
  }
  // Half a cosine after a warm-up of a ninth of the run (266 of 2400 steps), not the
  // plateau rule: with it demo seed 3's UNet never left its start (the identity: 10.7 mm
  // validation RMSE from the first epoch to the last, the rate halved down to 1e-5 meanwhile)
  // and scored 1.71 × the best filter; warmed up and annealed it learns, and seeds 1 and 2
  // end lower too (docs/demo.md).
  p.train.lr_schedule = "cosine";
  // Unflipped crops: the simulated LQ sensor's shadows fall on one side and its
  // fixed-pattern error sits at fixed pixels (the three-seed figures of docs/demo.md).
  p.train.flip = false;
  p.train.warmup_steps = p.train.time_limit_s > 0 ? 0 : p.train.steps / 9;
  if (p.train.time_limit_s > 0) p.train.lr_schedule = "plateau";  // a cosine needs its length
  // The run keeps its best validated model, so the validation picks the model: on 8
  // frames it picked epoch 19 or 20 of 36 (mid-run, at a high rate) on two of three seeds.
  // 16 frames every 100 steps cost what 8 every 50 did.
  p.train.steps_per_epoch = tiny ? 20 : 100;
  p.train.val_frames = tiny ? 4 : 16;
  p.train.seed = options.seed;
  p.train.cache_bytes = size_t{4} << 30;
}

// The temporal stack (--temporal): U1, U2, U, then L and its fine-tuning.
void PlanTemporal(const DemoOptions& options, bool tiny, DemoPlan* plan) {
  DemoPlan& p = *plan;
  p.temporal = options.temporal;
  if (p.temporal) {
    // The stack of docs/training.md's measurements ("What a temporal model can win"):
    // three UNets of the demo's (U1 on P1, U2 on P2, U on P1+P2), then L and its
    // fine-tuning on pairs within 5 ms, all by steps.
    p.stack.unet = p.train;
    p.stack.temporal.steps = tiny ? 40 : 1000;
    p.stack.temporal.steps_per_epoch = tiny ? 20 : 50;
    p.stack.temporal.val_frames = tiny ? 4 : 16;
    p.stack.temporal.seed = options.seed;
    p.stack.temporal.flip = false;  // as the UNet's
    p.stack.temporal.cache_bytes = p.train.cache_bytes;
    p.stack.finetune_steps = tiny ? 20 : 300;
    if (p.train.time_limit_s > 0) {
      // --train-minutes with the stack: the time for each first-level member; L gets twice
      // that, its fine-tuning half.
      p.stack.temporal.steps = p.stack.finetune_steps = 10000000;
      p.stack.temporal.time_limit_s = 2.0 * p.train.time_limit_s;
      p.stack.finetune_time_limit_s = 0.5 * p.train.time_limit_s;
    }
  }
}

// The evaluation: frames, the filters' tuning and bounds.
void PlanEvaluation(const DemoOptions& options, bool tiny, DemoPlan* plan) {
  DemoPlan& p = *plan;
  // The tuned RGF dominates the evaluation's time (it tunes to up to 8 iterations of a
  // joint bilateral filter: 0.3 s each per frame on the scored region the evaluation
  // filters, 2 cores), hence 48 frames, as runs of 8 over the take.
  p.eval_frames = options.eval_frames ? options.eval_frames : (tiny ? 12 : 48);
  p.eval_run_frames = tiny ? 4 : 8;
  p.filter_region_radii = kDefaultFilterRegionRadii;
  p.tune_frames = tiny ? 4 : 6;
  // On these simulated takes the rolling guidance has converged by 8 iterations: on seed 1's
  // test frames at its tuned σ (34 mm, 13 px) 4 / 6 / 8 / 11 / 16 gave 16.54 / 16.45 / 16.44
  // / 16.45 / 16.45 mm, yet a descent allowed 16 went to 14-16 for gains under 0.01 mm on
  // its tuning frames, at twice the cost. (Not so on real depth: docs/filters.md.)
  p.rgf_max_iterations = 8;
  p.baselines = {"raw", "bf", "jbf", "rgf"};
  // The reconstruction's chair-turn take: 4 s as the paper's 90° turn (tiny: 2 s).
  p.recon_seconds = tiny ? 2.0 : 4.0;
  p.recon_frames = 7;
}

// Expected seconds of each stage on the 2-core development machine (docs/demo.md has
// the measured ones).
void EstimateStageSeconds(bool tiny, DemoPlan* plan) {
  DemoPlan& p = *plan;
  const double take_s = p.simulate.seconds;
  const int n = p.simulate.sequences;
  const double lq_frames = take_s * 30.0;
  const double unet_s =
      p.train.time_limit_s > 0 ? p.train.time_limit_s : (tiny ? 0.28 : 0.18) * p.train.steps + 10.0;
  double train_s = unet_s + 5.0;
  if (p.temporal) {
    const double l_s = p.stack.temporal.time_limit_s > 0
                           ? p.stack.temporal.time_limit_s + p.stack.finetune_time_limit_s
                           : 0.6 * (p.stack.temporal.steps + p.stack.finetune_steps);
    // Three UNets, the out-of-fold predictions of P1+P2 (as a denoise of their samples), L.
    train_s = 3.0 * unet_s + n * lq_frames / p.dataset.frame_stride * 0.1 + l_s + 15.0;
  }
  p.estimate_s = {
      {"simulate", 1.3 * take_s * n + 2.0},
      {"align", n * (2.0 + 0.15 * std::min<double>(p.align.frames, lq_frames))},
      {"build-dataset", n * lq_frames / p.dataset.frame_stride / (tiny ? 15.0 : 45.0) + 2.0},
      {"train", train_s},
      {"denoise", lq_frames * 0.12 + 3.0},
      {"eval",
       p.eval_frames * (tiny ? 1.7 : 2.2) * (p.temporal ? 1.05 : 1.0) + 5.0 * p.tune_frames + 5.0},
      // The chair-turn take's simulation (2.4 s a second of take), RGF on 7 frames and 7
      // fusions and distances per mesh.
      {"reconstruct", 2.4 * p.recon_seconds + (tiny ? 25.0 : 35.0)},
  };
  p.estimate_fixed.assign(p.estimate_s.size(), false);
  p.estimate_fixed[3] = p.train.time_limit_s > 0;
}

}  // namespace

DemoPlan MakeDemoPlan(const DemoOptions& options) {
  options.Check();
  const bool tiny = options.preset == "tiny";
  DemoPlan p;
  p.preset = options.preset;
  p.seed = options.seed;
  PlanSimulate(options, tiny, &p);
  PlanAlign(tiny, &p);
  PlanDataset(options, &p);
  PlanTraining(options, tiny, &p);
  PlanTemporal(options, tiny, &p);
  PlanEvaluation(options, tiny, &p);
  EstimateStageSeconds(tiny, &p);
  return p;
}

namespace {

// A JSON file's text without its wall-clock fields and with `root` (the demo folder) cut
// from the paths it records, so that a digest compares results, not timings or where the
// demo ran.
// For the dataset's manifest also without what the stack's predict stage adds to it (the
// first-level section and each sample's prediction), which is the train stage's output.
std::string Portable(const std::string& bytes, const std::string& root, bool manifest = false) {
  Json json = Json::parse(bytes);
  for (const char* key :
       {"timing", "cpu_timing", "timing_s", "cpu_timing_s", "seconds", "stage_seconds"}) {
    json.erase(key);
  }
  if (manifest) {
    json.erase("first_level");
    if (json.contains("samples") && json["samples"].is_array()) {
      for (Json& sample : json["samples"]) {
        sample.erase("first_level_model");
        sample.erase("first_level_depth");
      }
    }
  }
  std::string text = json.dump();
  if (root.empty()) return text;
  // The folder as given and as an absolute path (the manifest records absolute paths, so a
  // demo run with a relative --out would otherwise keep its parent in the digest).
  for (const std::string& form : {fs::absolute(root).lexically_normal().string(), root}) {
    const std::string prefix = form + "/";
    for (size_t at = text.find(prefix); at != std::string::npos; at = text.find(prefix, at)) {
      text.erase(at, prefix.size());
    }
  }
  return text;
}

bool EndsWith(const std::string& text, const std::string& suffix) {
  return text.size() >= suffix.size() &&
         text.compare(text.size() - suffix.size(), suffix.size(), suffix) == 0;
}

}  // namespace

std::vector<std::pair<std::string, std::string>> StageDigests(const fs::path& sim_dir,
                                                              const fs::path& dataset_dir,
                                                              const fs::path& model_dir,
                                                              const fs::path& denoised_dir,
                                                              const fs::path& report_dir) {
  const auto is_alignment = [](const std::string& r) {
    return fs::path(r).filename().string().rfind("alignment", 0) == 0;
  };
  std::vector<std::pair<std::string, std::string>> out;
  out.push_back(
      {"simulate", DigestFolder(sim_dir, [&](const std::string& r) { return !is_alignment(r); })});
  const std::string root = sim_dir.parent_path().string();
  out.push_back(
      {"align", DigestFolder(
                    sim_dir, [](const std::string& r) { return EndsWith(r, "/alignment.json"); },
                    [&](const std::string&, std::string b) { return Portable(b, root); })});
  // The samples as built (a stack's first-level predictions, written into the dataset by
  // its predict stage, are left out).
  out.push_back({"build-dataset", DigestFolder(
                                      dataset_dir,
                                      [](const std::string& r) {
                                        return r != "build.json" &&
                                               r.find("/first_level/") == std::string::npos;
                                      },
                                      [&](const std::string& r, std::string b) {
                                        return r == "manifest.json" ? Portable(b, root, true) : b;
                                      })});
  // The weights (of every model of a stack: U1/weights.pt, …).
  out.push_back({"train", DigestFolder(model_dir, [](const std::string& r) {
                   return r == "weights.pt" || EndsWith(r, "/weights.pt");
                 })});
  out.push_back({"denoise", DigestFolder(denoised_dir, [](const std::string& r) {
                   return !EndsWith(r, "denoise.json");
                 })});
  out.push_back({"eval", DigestFolder(report_dir,
                                      [](const std::string& r) { return r == "per_frame.csv"; })});
  return out;
}

Json DigestsToJson(const std::vector<std::pair<std::string, std::string>>& digests) {
  Json out = Json::object();
  for (const auto& [stage, digest] : digests) out[stage] = digest;
  return out;
}

namespace {

// The demo folder's layout.
struct DemoPaths {
  fs::path out, plan, sim, dataset, models, model, denoised, report, recon_sim, recon;
  explicit DemoPaths(const fs::path& root, bool temporal)
      : out(root),
        plan(root / kPlanFile),
        sim(root / "sim"),
        dataset(root / "dataset"),
        // With the stack, the UNet is its U (trained on the same P1+P2 with the same options).
        models(root / "models"),
        model(temporal ? root / "models" / "U" : root / "model"),
        denoised(root / "denoised"),
        report(root / "report"),
        recon_sim(root / "recon-sim"),
        recon(root / "recon") {}
};

// A new folder, a demo folder of the same plan (returns true: resume), or with --force a
// demo folder emptied to start over in. Anything else is refused before any work.
bool PrepareDemoFolder(const DemoPaths& paths, const Json& plan_json, bool force) {
  bool resumed = false;
  std::error_code ec;
  if (fs::exists(paths.out)) {
    if (!fs::is_directory(paths.out))
      THROW_INPUT_ERROR << paths.out << ": exists and is not a folder";
    const bool empty = fs::is_empty(paths.out, ec);
    const bool is_demo = fs::exists(paths.plan);
    if (!empty && !is_demo) {
      THROW_INPUT_ERROR << paths.out << ": exists and is not a demo folder (no " << kPlanFile
                        << "); choose another --out";
    }
    if (is_demo && !force) {
      Json old;
      try {
        old = ReadJsonFile(paths.plan);
      } catch (const InputError&) {
        old = Json();
      }
      if (old != plan_json) {
        THROW_INPUT_ERROR << paths.out << ": holds a demo run with other settings ("
                          << paths.plan.string()
                          << "); pass --force to start over, or choose another --out";
      }
      resumed = true;
    }
    if (is_demo && force) {
      for (const auto& entry : fs::directory_iterator(paths.out)) fs::remove_all(entry.path());
    }
  }
  fs::create_directories(paths.out);
  if (!resumed) WriteJsonFile(paths.plan, plan_json, true);
  if (resumed) std::printf("resuming the demo in %s\n", paths.out.string().c_str());
  return resumed;
}

std::vector<std::string> SequenceNames(int sequences) {
  std::vector<std::string> names;
  for (int k = 0; k < sequences; ++k) names.push_back(SimulatedSequenceName(k));
  return names;
}

// Stage 1. Returns whether it ran (false: found finished).
bool SimulateStage(const DemoPlan& plan, const DemoPaths& paths) {
  if (fs::exists(paths.sim / "simulation.json")) return false;
  const SimulateResult sim = Simulate(paths.sim, plan.simulate);
  std::printf("%zu frames in %.1f s\n", sim.frames_written, sim.elapsed_s);
  return true;
}

// Stage 2: each pair aligned (or read back) and compared with the simulator's truth.
bool AlignStage(const DemoPlan& plan, const DemoPaths& paths, const std::vector<std::string>& names,
                std::vector<DemoAlignment>* alignments) {
  bool any_aligned = false;
  for (const std::string& name : names) {
    const fs::path seq = paths.sim / name;
    const fs::path alignment_path = seq / "alignment.json";
    DemoAlignment a;
    a.sequence = name;
    AlignmentResult found;
    if (!fs::exists(alignment_path)) {
      any_aligned = true;
      const Clock::time_point start = Clock::now();
      const Recording lq = OpenRecording(seq / "lq", RecordingReaderOptions{});
      const Recording hq = OpenRecording(seq / "hq", RecordingReaderOptions{});
      ScopedProgressPrefix prefix(ProgressPrefix() + name + " ");
      found = AlignRecordings(lq, hq, plan.align);
      WriteImage(seq / "alignment-loss.png", PlotLossCurve(found), true);
      WriteImage(seq / "alignment-check.png", MakeAlignmentOverlay(lq, hq, found), true);
      WriteJsonFile(alignment_path, AlignmentToJson(found, plan.align), true);
      a.seconds = SecondsSince(start);
    } else {
      found = ReadAlignment(alignment_path);
    }
    const SimulationTruth truth = ReadSimulationTruth(seq);
    a.time_offset_ms = found.time_offset_s * 1e3;
    a.true_time_offset_ms = truth.time_offset_s * 1e3;
    a.rotation_error_deg = RotationDifferenceDeg(found.lq_from_hq, truth.lq_from_hq);
    a.translation_error_mm =
        (found.lq_from_hq.translation - truth.lq_from_hq.translation).norm() * 1e3;
    std::printf(
        "%s: Δ = %+8.3f ms (true %+8.3f, error %.3f ms), rotation error %.3f°, translation "
        "error %.2f mm%s\n",
        name.c_str(), a.time_offset_ms, a.true_time_offset_ms,
        std::abs(a.time_offset_ms - a.true_time_offset_ms), a.rotation_error_deg,
        a.translation_error_mm,
        a.seconds > 0 ? (", " + FormatDuration(a.seconds)).c_str() : " (aligned before)");
    std::fflush(stdout);
    alignments->push_back(a);
  }
  return any_aligned;
}

// Stage 3. Sets the first test take's name.
bool DatasetStage(const DemoPlan& plan, const DemoPaths& paths,
                  const std::vector<std::string>& names, std::string* test_sequence) {
  const bool ran = !fs::exists(paths.dataset / "manifest.json");
  if (ran) {
    std::vector<DatasetPair> pairs;
    for (const std::string& name : names) {
      const fs::path seq = paths.sim / name;
      pairs.push_back({seq / "lq", seq / "hq", seq / "alignment.json", seq / "truth" / "mask"});
    }
    const BuildDatasetReport r = BuildDataset(pairs, paths.dataset, plan.dataset);
    THROW_CHECK(r.complete);
    WriteImage(paths.out / "dataset-check.png", MakeDatasetContactSheet(paths.dataset, r.manifest),
               true);
    std::printf("%zu samples (%zu resumed) in %.1f s\n", r.manifest.samples.size(), r.resumed,
                r.seconds);
  }
  const DatasetManifest manifest = ReadManifest(paths.dataset);
  std::map<Fold, std::vector<std::string>> by_fold;
  test_sequence->clear();
  for (const DatasetSequence& s : manifest.sequences) {
    by_fold[s.fold].push_back(s.name);
    if (s.fold == Fold::kTest && test_sequence->empty()) *test_sequence = s.name;
  }
  for (const auto& [fold, seqs] : by_fold) {
    std::string list;
    for (const std::string& s : seqs) list += (list.empty() ? "" : ", ") + s;
    std::printf("%s: %s\n", FoldName(fold).c_str(), list.c_str());
  }
  THROW_CHECK(!test_sequence->empty());
  return ran;
}

std::string TrainStageTitle(const DemoPlan& plan, const DemoPaths& paths) {
  const std::string length = plan.train.time_limit_s > 0
                                 ? "for " + FormatDuration(plan.train.time_limit_s)
                                 : "for " + std::to_string(plan.train.steps) + " steps";
  if (!plan.temporal) {
    return "train the UNet on P1+P2 " + length + " (" + paths.model.string() + ")";
  }
  return "train the stack: UNets U1 (P1), U2 (P2), U (P1+P2) " + length +
         " each, their out-of-fold predictions, then L (" + paths.models.string() + ")";
}

// Stage 4: the UNet, or with `temporal` the whole stack (resumable either way).
bool TrainModelsStage(const DemoPlan& plan, const DemoPaths& paths) {
  if (!plan.temporal) {
    if (fs::exists(paths.model / "model.json")) return false;
    TrainOptions train = plan.train;
    train.resume = fs::exists(fs::path(paths.model.string() + ".partial"));
    const TrainReport r = TrainUNet(paths.dataset, paths.model, train);
    THROW_CHECK(r.complete);
    std::printf("%d steps in %.1f s (%.1f crops/s); best validation RMSE %.2f mm (epoch %d)\n",
                r.steps, r.seconds, r.samples_per_s, r.best_val_rmse_mm, r.best_epoch);
    if (!r.warning.empty()) std::printf("WARNING: %s\n", r.warning.c_str());
    return true;
  }
  if (fs::exists(paths.models / "L" / "model.json")) return false;
  // TrainStack skips (and resumes) the members already trained with the same options.
  const StackReport r = TrainStack(paths.dataset, paths.models, TrainStage::kAll, plan.stack);
  std::printf(
      "first level: %zu UNets trained (%zu found trained) in %.1f s; L: %d + %d "
      "fine-tuning steps, best validation RMSE %.2f mm (the out-of-fold first level "
      "%.2f mm)\n",
      r.first_level.trained.size(), r.first_level.skipped.size(), r.first_level.seconds,
      r.temporal.steps, r.finetune.steps,
      r.finetune_trained ? r.finetune.best_val_rmse_mm : r.temporal.best_val_rmse_mm,
      r.temporal.first_level_val_rmse_mm);
  return true;
}

// Stage 5: the first test take denoised by the UNet, as a user would their own recording.
// (With the stack too: L learnt on the dataset's every second frame, and a recording at
// its full rate is not what it was trained for; the evaluation streams the test fold.)
bool DenoiseStage(const DemoPaths& paths, const std::string& test_sequence) {
  const fs::path denoised_dir = paths.denoised / test_sequence;
  if (fs::exists(denoised_dir)) return false;
  fs::create_directories(denoised_dir.parent_path());
  DenoiseOptions d;
  d.model = paths.model;
  d.mask_dir = paths.sim / test_sequence / "truth" / "mask";
  const Recording lq = OpenRecording(paths.sim / test_sequence / "lq", RecordingReaderOptions{});
  const DenoiseReport r = DenoiseRecording(lq, denoised_dir, d);
  std::printf("%zu frames in %.1f s (%.2f frames/s)\n", r.frames, r.seconds, r.frames_per_s);
  return true;
}

std::string EvalStageTitle(const DemoPlan& plan, const DemoPaths& paths) {
  return std::string("evaluate raw, BF, JBF, RGF (tuned on P1+P2) and the UNet") +
         (plan.temporal ? " and the stack U → L" : "") + " on Ptest (" + paths.report.string() +
         ")";
}

// Stage 6: raw, the tuned filters and the model(s) on Ptest; the report.
bool EvalStage(const DemoPlan& plan, const DemoPaths& paths, const Json& plan_json) {
  if (fs::exists(paths.report / "report.json")) return false;
  EvaluationRunOptions e;
  e.dataset = paths.dataset;
  e.out = paths.report;
  e.methods = plan.baselines;
  e.methods.push_back("unet:" + paths.model.string());
  if (plan.temporal) e.methods.push_back("temporal:" + paths.models.string());
  e.evaluate.max_frames = static_cast<size_t>(plan.eval_frames);
  e.evaluate.run_frames = static_cast<size_t>(plan.eval_run_frames);
  e.filter_region_radii = plan.filter_region_radii;
  e.tuning.frames = static_cast<size_t>(plan.tune_frames);
  e.tuning.rgf_max_iterations = plan.rgf_max_iterations;
  e.report.run = Json{{"demo", plan_json}};
  RunEvaluation(e);
  return true;
}

// Stage 7: the paper's section 6 on a chair-turn take (pipeline/recon_experiment.h): raw,
// RGF and the UNet (and the stack) fused, with true and tracked poses; the report gains
// the section. Meshes are not digested: Open3D's threaded reductions (ICP, the TSDF) are
// not promised to be bit-identical from run to run.
bool ReconstructStage(const DemoPlan& plan, const DemoPaths& paths) {
  const bool ran = !fs::exists(paths.recon / "recon.json");
  if (ran) {
    if (!fs::exists(paths.recon_sim / "simulation.json")) {
      SimulateOptions sim = plan.simulate;
      sim.scene = "chair-turn";
      sim.sequences = 1;
      sim.seconds = plan.recon_seconds;
      sim.force = true;
      Simulate(paths.recon_sim, sim);
    }
    ReconExperimentOptions r;
    r.take = paths.recon_sim / SimulatedSequenceName(0);
    r.model = paths.model;
    if (plan.temporal) r.stack = paths.models;
    // RGF, the best of the tuned filters on the demo's takes (tuned on P1+P2).
    r.filters = TunedFiltersFromReport(paths.report / "report.json", {"rgf"});
    r.frames = plan.recon_frames;
    r.out = paths.recon;
    r.force = true;  // a partial folder of an interrupted run
    const ReconExperimentResult result = RunReconExperiment(r);
    std::printf("%s", ReconTableMarkdown(result).c_str());
  }
  // Also when resumed between the experiment and the report's new section.
  if (ReadTextFile(paths.report / "report.html").find("id=\"reconstruction\"") ==
      std::string::npos) {
    AddReportSection(paths.report, ReconSectionHtml(ReadReconExperiment(paths.recon / "recon.json"),
                                                    paths.recon));
  }
  return ran;
}

// The ratios of DemoResult, from the report as written (the same whether this run made it
// or not).
void SummariseReport(const DemoPlan& plan, const DemoPaths& paths, DemoResult* result) {
  result->report = ReadJsonFile(paths.report / "report.json");
  result->tables = TablesOfReportMd(paths.report / "report.md");
  const Json& report = result->report;
  const auto raw = MethodRmse(report, "raw", "rmse_mm");
  const auto unet = MethodRmse(report, "unet", "rmse_mm");
  const auto unet_same = MethodRmse(report, "unet", "common_rmse_mm");
  THROW_CHECK(raw && unet && unet_same);
  result->unet_to_raw = *unet / *raw;
  for (const std::string& f : plan.baselines) {
    if (f == "raw") continue;
    const auto own = MethodRmse(report, f, "rmse_mm");
    const auto same = MethodRmse(report, f, "common_rmse_mm");
    if (own) result->unet_to_filter.push_back({f, *unet / *own});
    if (same) result->unet_to_filter_same_pixels.push_back({f, *unet_same / *same});
  }
  for (const Json& m : report.at("methods")) {
    const Json& f = m.at("metrics").at("flicker_mm");
    if (f.is_number())
      result->flicker_mm.push_back({m.at("name").get<std::string>(), f.get<double>()});
  }
  result->temporal = plan.temporal;
  if (plan.temporal) {
    const auto l = MethodRmse(report, "temporal", "rmse_mm");
    const auto l_same = MethodRmse(report, "temporal", "common_rmse_mm");
    THROW_CHECK(l && l_same);
    result->temporal_to_unet = *l / *unet;
    result->temporal_to_unet_same_pixels = *l_same / *unet_same;
    result->unet_flicker_mm = MethodRmse(report, "unet", "flicker_mm").value_or(0.0);
    result->temporal_flicker_mm = MethodRmse(report, "temporal", "flicker_mm").value_or(0.0);
  }
}

void WriteDemoJson(const DemoPaths& paths, const Json& plan_json, const DemoResult& result) {
  Json alignments = Json::array();
  for (const DemoAlignment& a : result.alignments) {
    alignments.push_back(
        {{"sequence", a.sequence},
         {"time_offset_ms", a.time_offset_ms},
         {"true_time_offset_ms", a.true_time_offset_ms},
         {"time_offset_error_ms", std::abs(a.time_offset_ms - a.true_time_offset_ms)},
         {"rotation_error_deg", a.rotation_error_deg},
         {"translation_error_mm", a.translation_error_mm},
         {"seconds", a.seconds}});
  }
  Json stages = Json::object();
  for (const auto& [stage, seconds] : result.stage_s) stages[stage] = seconds;
  Json to_filter = Json::object(), to_filter_same = Json::object();
  for (const auto& [f, r] : result.unet_to_filter) to_filter[f] = r;
  for (const auto& [f, r] : result.unet_to_filter_same_pixels) to_filter_same[f] = r;
  Json summary{{"format", "pairdepth-demo"},
               {"version", 1},
               {"plan", plan_json},
               {"resumed", result.resumed},
               {"stage_s", stages},
               {"seconds", result.seconds},
               {"alignments", alignments},
               {"unet_to_raw", result.unet_to_raw},
               {"unet_to_filter", to_filter},
               {"unet_to_filter_same_pixels", to_filter_same},
               {"seed", result.seed},
               {"digests", DigestsToJson(result.digests)},
               {"report", (paths.report / "report.html").string()}};
  Json recon = Json::array();
  for (const ReconRow& r : result.recon) {
    recon.push_back({{"method", r.method},
                     {"poses", r.poses},
                     {"mean_to_truth_mm", 1e3 * r.to_truth.mean_m},
                     {"median_to_truth_mm", 1e3 * r.to_truth.median_m},
                     {"tracking_converged", r.tracking_converged}});
  }
  summary["reconstruction"] = recon;
  if (result.temporal) {
    summary["temporal"] = {{"temporal_to_unet", result.temporal_to_unet},
                           {"temporal_to_unet_same_pixels", result.temporal_to_unet_same_pixels},
                           {"unet_flicker_mm", result.unet_flicker_mm},
                           {"temporal_flicker_mm", result.temporal_flicker_mm}};
  }
  WriteJsonFile(paths.out / "demo.json", summary, true);
}

}  // namespace

DemoResult RunDemo(const fs::path& out, const DemoOptions& options) {
  const DemoPlan plan = MakeDemoPlan(options);
  const Json plan_json = plan.ToJson();
  const DemoPaths paths(out, plan.temporal);
  DemoResult result;
  result.out = out;
  result.resumed = PrepareDemoFolder(paths, plan_json, options.force);

  StageDisplay display(plan.estimate_s, plan.estimate_fixed);
  const std::vector<std::string> names = SequenceNames(plan.simulate.sequences);
  display.Begin(0, "simulate " + std::to_string(plan.simulate.sequences) + " LQ/HQ takes of " +
                       FormatDuration(plan.simulate.seconds) + " (" + paths.sim.string() + ")");
  result.stage_s.push_back({"simulate", display.End(SimulateStage(plan, paths))});
  display.Begin(1, "align each pair: clock offset Δ and rig extrinsic from the recordings");
  result.stage_s.push_back(
      {"align", display.End(AlignStage(plan, paths, names, &result.alignments))});
  display.Begin(2, "build the dataset: HQ depth reprojected into the LQ view (" +
                       paths.dataset.string() + ")");
  std::string test_sequence;
  result.stage_s.push_back(
      {"build-dataset", display.End(DatasetStage(plan, paths, names, &test_sequence))});
  display.Begin(3, TrainStageTitle(plan, paths));
  result.stage_s.push_back({"train", display.End(TrainModelsStage(plan, paths))});
  display.Begin(4, "denoise the test take " + test_sequence + " (" +
                       (paths.denoised / test_sequence).string() + ")");
  result.stage_s.push_back({"denoise", display.End(DenoiseStage(paths, test_sequence))});
  display.Begin(5, EvalStageTitle(plan, paths));
  result.stage_s.push_back({"eval", display.End(EvalStage(plan, paths, plan_json))});
  display.Begin(6, "reconstruct a chair-turn take from raw, RGF and UNet depth (" +
                       paths.recon.string() + ")");
  result.stage_s.push_back({"reconstruct", display.End(ReconstructStage(plan, paths))});
  result.recon = ReadReconExperiment(paths.recon / "recon.json").rows;

  SummariseReport(plan, paths, &result);
  result.seed = plan.seed;
  result.digests =
      StageDigests(paths.sim, paths.dataset, plan.temporal ? paths.models : paths.model,
                   paths.denoised, paths.report);
  result.seconds = display.Elapsed();
  WriteDemoJson(paths, plan_json, result);
  return result;
}

}  // namespace pairdepth
