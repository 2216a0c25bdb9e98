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
#include "pairdepth/util/check.h"
#include "pairdepth/util/digest.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/progress.h"

namespace pairdepth {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

constexpr const char* kPlanFile = "demo-plan.json";
constexpr const char* kPlanFormat = "pairdepth-demo-plan";
// Bumped whenever the stages change what they write, so an old folder is not resumed.
constexpr int kPlanVersion = 1;

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

std::string Duration(double seconds) {
  const long long s = std::llround(std::max(0.0, seconds));
  char text[32];
  if (s >= 60) {
    std::snprintf(text, sizeof(text), "%lldm%02llds", s / 60, s % 60);
  } else {
    std::snprintf(text, sizeof(text), "%llds", s);
  }
  return text;
}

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
                what.c_str(), Duration(elapsed).c_str(), Duration(planned_left).c_str());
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

double RotationAngleDeg(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  return a.angularDistance(b) * 180.0 / M_PI;
}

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
  return Json{
      {"format", kPlanFormat},
      {"version", kPlanVersion},
      {"preset", preset},
      {"seed", seed},
      {"simulate", sim},
      {"align",
       {{"frames", align.frames},
        {"rematch_iterations", align.rematch_iterations},
        {"max_offset_s", align.max_offset_s}}},
      {"dataset", dataset.ToJson()},
      {"train", train.ToJson()},
      {"eval", {{"frames", eval_frames}, {"tune_frames", tune_frames}, {"baselines", baselines}}}};
}

DemoPlan MakeDemoPlan(const DemoOptions& options) {
  options.Check();
  const bool tiny = options.preset == "tiny";
  DemoPlan p;
  p.preset = options.preset;
  p.seed = options.seed;
  // The simulator's default preset: the real sensor resolutions (LQ 640x480, Kinect v2-like
  // HQ). Even the tiny demo uses it: the simulator's tiny preset (80x60) has too few
  // keypoints to align, and the demo aligns for real.
  p.simulate.preset = "default";
  p.simulate.seed = options.seed;
  p.simulate.sequences = options.sequences ? options.sequences : (tiny ? 3 : 6);
  p.simulate.seconds = options.seconds > 0 ? options.seconds : (tiny ? 4.0 : 10.0);
  p.simulate.preview = true;
  p.simulate.lq_noise = LoadLqNoise(options.lq_noise);
  // Fewer frames than `pairdepth align`'s 128: a 10 s take aligns to about a millisecond
  // with 64 (docs/demo.md), in half the time. (Takes of 2 s are too short: the first two
  // seconds of seed 1's first take, the person turning on the spot in front of a floor and
  // a wall out of the HQ's range, align 14 cm off; 4 s align to millimetres.)
  p.align.frames = tiny ? 32 : 64;
  p.align.rematch_iterations = 2;
  // The simulator's person masks stand in for the segmentation network the paper used.
  p.dataset.mask_source = MaskSource::kFolder;
  // The mesh warp: a target exact at pixel centres on 70 % of the figure instead of 30 %,
  // more accurate (docs/dataset.md), at the same build speed.
  p.dataset.ground_truth.warp.method = WarpMethod::kMesh;
  p.dataset.frame_stride = 2;
  p.dataset.folds.seed = options.seed;
  p.train.architecture.width = options.width ? options.width : 8;
  if (tiny && options.train_minutes == 0) {
    // A fixed number of steps, not a time: the tiny demo is CI's end-to-end test, and its
    // result must not depend on how loaded the machine is (about 45 s on 2 cores).
    p.train.steps = 160;
  } else {
    p.train.time_limit_s = 60.0 * (options.train_minutes > 0 ? options.train_minutes : 6.5);
    p.train.steps = 1000000;  // the time limit ends the run
  }
  p.train.steps_per_epoch = tiny ? 20 : 50;
  p.train.val_frames = tiny ? 4 : 8;
  p.train.seed = options.seed;
  p.train.cache_bytes = size_t{4} << 30;
  // The tuned RGF dominates the evaluation's time (it tunes to up to 16 iterations of a
  // joint bilateral filter: 7-12 s per 640x480 frame on 2 cores), hence 24 frames.
  p.eval_frames = options.eval_frames ? options.eval_frames : (tiny ? 12 : 24);
  p.tune_frames = tiny ? 4 : 6;
  p.baselines = {"raw", "bf", "jbf", "rgf"};

  // Expected seconds on the 2-core development machine (docs/demo.md has the measured ones).
  const double take_s = p.simulate.seconds;
  const int n = p.simulate.sequences;
  const double lq_frames = take_s * 30.0;
  p.estimate_s = {
      {"simulate", 1.5 * take_s * n + 2.0},
      {"align", n * (2.0 + 0.17 * std::min<double>(p.align.frames, lq_frames))},
      {"build-dataset", n * lq_frames / p.dataset.frame_stride / 15.0 + 2.0},
      {"train", (p.train.time_limit_s > 0 ? p.train.time_limit_s : 0.28 * p.train.steps) + 15.0},
      {"denoise", lq_frames * 0.12 + 3.0},
      {"eval", p.eval_frames * (tiny ? 1.7 : 12.0) + 5.0 * p.tune_frames + 5.0},
  };
  p.estimate_fixed.assign(p.estimate_s.size(), false);
  p.estimate_fixed[3] = p.train.time_limit_s > 0;
  return p;
}

namespace {

// A JSON file's text without its wall-clock fields (so a digest compares results, not
// timings).
std::string WithoutTimings(const std::string& bytes) {
  Json json = Json::parse(bytes);
  for (const char* key : {"timing", "cpu_timing", "seconds", "stage_seconds"}) json.erase(key);
  return json.dump();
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
  out.push_back({"simulate", DigestFolder(sim_dir, [&](const std::string& r) {
                   return !is_alignment(r);
                 })});
  out.push_back({"align", DigestFolder(
                              sim_dir,
                              [](const std::string& r) { return EndsWith(r, "/alignment.json"); },
                              [](const std::string&, std::string b) { return WithoutTimings(b); })});
  out.push_back({"build-dataset", DigestFolder(dataset_dir, [](const std::string& r) {
                   return r != "build.json";
                 })});
  out.push_back({"train", DigestFolder(model_dir, [](const std::string& r) {
                   return r == "weights.pt";
                 })});
  out.push_back({"denoise", DigestFolder(denoised_dir, [](const std::string& r) {
                   return !EndsWith(r, "denoise.json");
                 })});
  out.push_back({"eval", DigestFolder(report_dir, [](const std::string& r) {
                   return r == "per_frame.csv";
                 })});
  return out;
}

Json DigestsToJson(const std::vector<std::pair<std::string, std::string>>& digests) {
  Json out = Json::object();
  for (const auto& [stage, digest] : digests) out[stage] = digest;
  return out;
}

DemoResult RunDemo(const fs::path& out, const DemoOptions& options) {
  const DemoPlan plan = MakeDemoPlan(options);
  const Json plan_json = plan.ToJson();
  const fs::path plan_path = out / kPlanFile;

  // The output folder: new, or a demo folder of the same plan (resume), or with --force a
  // demo folder to start over in. Anything else is refused before any work.
  DemoResult result;
  result.out = out;
  std::error_code ec;
  if (fs::exists(out)) {
    if (!fs::is_directory(out)) THROW_INPUT_ERROR << out << ": exists and is not a folder";
    const bool empty = fs::is_empty(out, ec);
    const bool is_demo = fs::exists(plan_path);
    if (!empty && !is_demo) {
      THROW_INPUT_ERROR << out << ": exists and is not a demo folder (no " << kPlanFile
                        << "); choose another --out";
    }
    if (is_demo && !options.force) {
      Json old;
      try {
        old = ReadJsonFile(plan_path);
      } catch (const InputError&) {
        old = Json();
      }
      if (old != plan_json) {
        THROW_INPUT_ERROR << out << ": holds a demo run with other settings (" << plan_path.string()
                          << "); pass --force to start over, or choose another --out";
      }
      result.resumed = true;
    }
    if (is_demo && options.force) {
      for (const auto& entry : fs::directory_iterator(out)) fs::remove_all(entry.path());
    }
  }
  fs::create_directories(out);
  if (!result.resumed) WriteJsonFile(plan_path, plan_json, true);
  if (result.resumed) std::printf("resuming the demo in %s\n", out.string().c_str());

  StageDisplay display(plan.estimate_s, plan.estimate_fixed);
  const fs::path sim_dir = out / "sim";
  const fs::path dataset_dir = out / "dataset";
  const fs::path model_dir = out / "model";
  const fs::path report_dir = out / "report";

  // 1. Simulate.
  display.Begin(0, "simulate " + std::to_string(plan.simulate.sequences) + " LQ/HQ takes of " +
                       Duration(plan.simulate.seconds) + " (" + sim_dir.string() + ")");
  bool ran = !fs::exists(sim_dir / "simulation.json");
  if (ran) {
    const SimulateResult sim = Simulate(sim_dir, plan.simulate);
    std::printf("%zu frames in %.1f s\n", sim.frames_written, sim.elapsed_s);
  }
  result.stage_s.push_back({"simulate", display.End(ran)});
  std::vector<std::string> names;
  for (int k = 0; k < plan.simulate.sequences; ++k) {
    char name[16];
    std::snprintf(name, sizeof(name), "seq%03d", k);
    names.push_back(name);
  }

  // 2. Align every pair; compare with the simulator's truth.
  display.Begin(1, "align each pair: clock offset Δ and rig extrinsic from the recordings");
  bool any_aligned = false;
  for (const std::string& name : names) {
    const fs::path seq = sim_dir / name;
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
    a.rotation_error_deg = RotationAngleDeg(found.lq_from_hq.rotation, truth.lq_from_hq.rotation);
    a.translation_error_mm =
        (found.lq_from_hq.translation - truth.lq_from_hq.translation).norm() * 1e3;
    std::printf(
        "%s: Δ = %+8.3f ms (true %+8.3f, error %.3f ms), rotation error %.3f°, translation "
        "error %.2f mm%s\n",
        name.c_str(), a.time_offset_ms, a.true_time_offset_ms,
        std::abs(a.time_offset_ms - a.true_time_offset_ms), a.rotation_error_deg,
        a.translation_error_mm,
        a.seconds > 0 ? (", " + Duration(a.seconds)).c_str() : " (aligned before)");
    std::fflush(stdout);
    result.alignments.push_back(a);
  }
  result.stage_s.push_back({"align", display.End(any_aligned)});

  // 3. The dataset.
  display.Begin(
      2, "build the dataset: HQ depth reprojected into the LQ view (" + dataset_dir.string() + ")");
  ran = !fs::exists(dataset_dir / "manifest.json");
  if (ran) {
    std::vector<DatasetPair> pairs;
    for (const std::string& name : names) {
      const fs::path seq = sim_dir / name;
      pairs.push_back({seq / "lq", seq / "hq", seq / "alignment.json", seq / "truth" / "mask"});
    }
    const BuildDatasetReport r = BuildDataset(pairs, dataset_dir, plan.dataset);
    THROW_CHECK(r.complete);
    WriteImage(out / "dataset-check.png", MakeDatasetContactSheet(dataset_dir, r.manifest), true);
    std::printf("%zu samples (%zu resumed) in %.1f s\n", r.manifest.samples.size(), r.resumed,
                r.seconds);
  }
  const DatasetManifest manifest = ReadManifest(dataset_dir);
  std::string test_sequence;
  std::map<Fold, std::vector<std::string>> by_fold;
  for (const DatasetSequence& s : manifest.sequences) {
    by_fold[s.fold].push_back(s.name);
    if (s.fold == Fold::kTest && test_sequence.empty()) test_sequence = s.name;
  }
  for (const auto& [fold, seqs] : by_fold) {
    std::string list;
    for (const std::string& s : seqs) list += (list.empty() ? "" : ", ") + s;
    std::printf("%s: %s\n", FoldName(fold).c_str(), list.c_str());
  }
  THROW_CHECK(!test_sequence.empty());
  result.stage_s.push_back({"build-dataset", display.End(ran)});

  // 4. Train.
  display.Begin(
      3, "train the UNet on P1+P2 " +
             (plan.train.time_limit_s > 0 ? "for " + Duration(plan.train.time_limit_s)
                                          : "for " + std::to_string(plan.train.steps) + " steps") +
             " (" + model_dir.string() + ")");
  ran = !fs::exists(model_dir / "model.json");
  if (ran) {
    TrainOptions train = plan.train;
    train.resume = fs::exists(fs::path(model_dir.string() + ".partial"));
    const TrainReport r = TrainUNet(dataset_dir, model_dir, train);
    THROW_CHECK(r.complete);
    std::printf("%d steps in %.1f s (%.1f crops/s); best validation RMSE %.2f mm (epoch %d)\n",
                r.steps, r.seconds, r.samples_per_s, r.best_val_rmse_mm, r.best_epoch);
  }
  result.stage_s.push_back({"train", display.End(ran)});

  // 5. Denoise a held-out take, as a user would their own recording.
  const fs::path denoised_dir = out / "denoised" / test_sequence;
  display.Begin(4, "denoise the test take " + test_sequence + " (" + denoised_dir.string() + ")");
  ran = !fs::exists(denoised_dir);
  if (ran) {
    fs::create_directories(denoised_dir.parent_path());
    DenoiseOptions d;
    d.model = model_dir;
    d.mask_dir = sim_dir / test_sequence / "truth" / "mask";
    const Recording lq = OpenRecording(sim_dir / test_sequence / "lq", RecordingReaderOptions{});
    const DenoiseReport r = DenoiseRecording(lq, denoised_dir, d);
    std::printf("%zu frames in %.1f s (%.2f frames/s)\n", r.frames, r.seconds, r.frames_per_s);
  }
  result.stage_s.push_back({"denoise", display.End(ran)});

  // 6. Evaluate on Ptest and write the report.
  display.Begin(5, "evaluate raw, BF, JBF, RGF (tuned on P1+P2) and the UNet on Ptest (" +
                       report_dir.string() + ")");
  ran = !fs::exists(report_dir / "report.json");
  if (ran) {
    EvaluationRunOptions e;
    e.dataset = dataset_dir;
    e.out = report_dir;
    e.methods = plan.baselines;
    e.methods.push_back("unet:" + model_dir.string());
    e.evaluate.max_frames = static_cast<size_t>(plan.eval_frames);
    e.tuning.frames = static_cast<size_t>(plan.tune_frames);
    e.report.run = Json{{"demo", plan_json}};
    RunEvaluation(e);
  }
  result.stage_s.push_back({"eval", display.End(ran)});

  // The summary, from the report as written (the same whether this run made it or not).
  result.report = ReadJsonFile(report_dir / "report.json");
  result.tables = TablesOfReportMd(report_dir / "report.md");
  const auto raw = MethodRmse(result.report, "raw", "rmse_mm");
  const auto unet = MethodRmse(result.report, "unet", "rmse_mm");
  const auto unet_same = MethodRmse(result.report, "unet", "common_rmse_mm");
  THROW_CHECK(raw && unet && unet_same);
  result.unet_to_raw = *unet / *raw;
  for (const std::string& f : plan.baselines) {
    if (f == "raw") continue;
    const auto own = MethodRmse(result.report, f, "rmse_mm");
    const auto same = MethodRmse(result.report, f, "common_rmse_mm");
    if (own) result.unet_to_filter.push_back({f, *unet / *own});
    if (same) result.unet_to_filter_same_pixels.push_back({f, *unet_same / *same});
  }
  result.seed = plan.seed;
  result.digests = StageDigests(sim_dir, dataset_dir, model_dir, out / "denoised", report_dir);
  result.seconds = display.Elapsed();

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
  WriteJsonFile(out / "demo.json",
                Json{{"format", "pairdepth-demo"},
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
                     {"report", (report_dir / "report.html").string()}},
                true);
  return result;
}

}  // namespace pairdepth
