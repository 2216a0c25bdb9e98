// pairdepth eval --dataset DIR --methods raw,bf,jbf,rgf --out REPORT_DIR: the paper's
// Table 1 for a dataset split, as report.json, report.md and a self-contained report.html.

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>

#include "pairdepth/eval/methods.h"
#include "pairdepth/infer/denoiser.h"
#include "pairdepth/eval/report.h"
#include "pairdepth/exe/command.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/strings.h"

namespace pairdepth {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// Methods beyond the built-in raw/bf/jbf/rgf: the network methods (unet:MODEL,
// lstm:MODELS) are registered here from exe/, which may link the inference library;
// eval/ itself stays free of LibTorch.
class UNetMethod : public DepthMethod {
 public:
  explicit UNetMethod(const fs::path& model) : denoiser_(model) {}
  std::string Name() const override { return "unet"; }
  cv::Mat Predict(const SampleImages& images, const DatasetSample&) override {
    // The sample's mask is the one the dataset (and so the model) was made with.
    return denoiser_.Denoise(images.lq_color, images.lq_depth_m, images.mask, true);
  }
  // One frame at a time: LibTorch already uses every thread inside a frame.
  bool Concurrent() const override { return false; }
  Json Info() const override { return denoiser_.ModelSummary(); }
  fs::path ModelDir() const override { return denoiser_.model_folder(); }

 private:
  Denoiser denoiser_;
};

void RegisterModelMethods(MethodRegistry* registry) {
  registry->Register("unet", "unet:MODEL_DIR", MethodArgument::kRequired,
                     [](const std::string& argument, const MethodContext&) {
                       return std::make_unique<UNetMethod>(argument);
                     });
}

class EvalCommand : public Command {
 public:
  std::string Name() const override { return "eval"; }
  std::string Description() const override {
    return "Evaluate depth methods (raw LQ depth, tuned BF/JBF/RGF, ...) on a dataset split "
           "against the HQ target: RMSE (the paper's Table 1), MAE, median, error bands, "
           "coverage, flicker, RMSE by distance; writes report.json/.md/.html";
  }
  void Register(CLI::App* app) override {
    app->add_option("--dataset", dataset_, "Dataset folder (pairdepth build-dataset)")->required();
    app->add_option("--out", out_, "Report folder (refused if it exists)")->required();
    app->add_flag("--force", force_, "Replace the report folder if it exists");
    app->add_option("--model", model_dirs_,
                    "Model folder whose training_log.csv the report plots (repeatable)");
    OptionsBinder& b = NewBinder(app);
    b.Add("split", &split_, "Evaluated folds: test (Ptest), P1, P2, validation (P1+P2) or all");
    b.Add("methods", &methods_,
          "Comma-separated methods: raw, bf, jbf, rgf (tuned unless given parameters: "
          "bf:PARAMS or --params-bf)");
    b.Add("frames", &options_.max_frames,
          "Cap on evaluated samples, as contiguous runs from every sequence (0 = all)");
    b.Add("tune-split", &tune_split_, "Folds the filter parameters are tuned on");
    b.Add("tune-frames", &tuning_.frames,
          "Validation samples the filter search uses, spread over the tuning folds");
    b.Add("tune-crop-margin", &tuning_.crop_margin_px,
          "Tune on each validation frame cropped to its scored pixels grown by this many "
          "pixels (0 = whole frames)");
    b.Add("tune-scale", &tuning_.scale,
          "Tune on frames resized by this factor (<= 1; spatial sigmas are rescaled for full "
          "resolution); 0 = to about --tune-width pixels wide, never enlarged");
    b.Add("tune-width", &tuning_.auto_width_px, "Frame width --tune-scale 0 tunes at, pixels");
    b.Add("tune-max-evaluations", &tuning_.search.max_evaluations,
          "Budget of parameter sets per filter search (grid included)");
    b.Add("params-bf", &params_bf_, "BF parameters (inline JSON or a file): no tuning");
    b.Add("params-jbf", &params_jbf_, "JBF parameters (inline JSON or a file): no tuning");
    b.Add("params-rgf", &params_rgf_, "RGF parameters (inline JSON or a file): no tuning");
    b.Add("show-frames", &options_.visual_frames,
          "Frames pictured in report.html, spread over the evaluated samples");
    b.Add("error-max-mm", &report_.error_max_mm,
          "Top of the error heat-maps' shared scale, mm (0 = from raw's 95th percentile)");
    b.Add("static-threshold-mm", &static_threshold_mm_,
          "Flicker: a pixel is static when the target moved less than this between frames");
    b.Add("distance-bin-m", &options_.metrics.distance_bin_m,
          "Width of the target-depth bins of the RMSE by distance, m");
  }

  int Run() override {
    const Clock::time_point start = Clock::now();
    // Everything the user typed is checked before any work.
    const std::vector<Fold> folds = ParseSplit(split_, "--split");
    const std::vector<Fold> tune_folds = ParseSplit(tune_split_, "--tune-split");
    options_.metrics.static_threshold_m = static_threshold_mm_ * 1e-3;
    options_.Check();
    tuning_.Check();
    report_.model_dirs.assign(model_dirs_.begin(), model_dirs_.end());
    report_.Check();
    MethodRegistry registry;
    RegisterModelMethods(&registry);
    std::vector<std::string> specs = SplitMethodList(methods_, "--methods");
    const std::pair<std::string, const std::string*> given[] = {
        {"bf", &params_bf_}, {"jbf", &params_jbf_}, {"rgf", &params_rgf_}};
    for (const auto& [name, params] : given) {
      if (params->empty()) continue;
      auto it = std::find_if(specs.begin(), specs.end(),
                             [&](const std::string& s) { return ToLower(s) == name; });
      if (it == specs.end()) {
        THROW_INPUT_ERROR << "--params-" << name << ": '" << name
                          << "' is not among --methods (or already has parameters there)";
      }
      *it = name + ":" + *params;
    }
    for (const std::string& spec : specs) registry.CheckSpec(spec, "--methods");
    CheckOutputPathFree(out_, force_);
    const DatasetManifest manifest = ReadManifest(dataset_);
    const std::vector<const DatasetSample*> split = SelectSamples(manifest, folds, "--split");

    // Methods; the filter baselines are tuned here.
    MethodContext context;
    context.dataset_dir = dataset_;
    context.manifest = &manifest;
    context.tune_folds = tune_folds;
    context.tuning = tuning_;
    std::vector<std::pair<std::string, double>> stages;  // in the order they ran
    std::vector<std::unique_ptr<DepthMethod>> methods;
    bool tuned_any = false;
    for (const std::string& spec : specs) {
      const Clock::time_point method_start = Clock::now();
      methods.push_back(registry.Create(spec, context, "--methods"));
      const double seconds = SecondsSince(method_start);
      const Json info = methods.back()->Info();
      if (info.value("tuned", false)) {
        tuned_any = true;
        std::printf(
            "tuned %s in %.1f s on %zu frames of %s: %s, validation RMSE %.2f mm (raw "
            "%.2f mm)\n",
            methods.back()->Name().c_str(), seconds, info["tune_samples"].size(),
            info["tune_folds"].get<std::string>().c_str(), info["params"].dump().c_str(),
            info["objective_mm"].get<double>(), info["raw_objective_mm"].get<double>());
        stages.push_back({"tune " + methods.back()->Name(), seconds});
      }
    }
    bool overlap = false;
    for (const Fold f : folds) {
      overlap |= std::find(tune_folds.begin(), tune_folds.end(), f) != tune_folds.end();
    }
    std::string overlap_note;
    if (overlap && tuned_any) {
      overlap_note = "the tuning folds " + FoldsText(tune_folds) + " overlap the evaluated folds " +
                     FoldsText(folds) +
                     ": tuned filters are scored on sequences they were tuned on";
      std::printf("note: %s\n", overlap_note.c_str());
    }

    std::vector<DepthMethod*> pointers;
    for (const auto& m : methods) pointers.push_back(m.get());
    const EvaluationResult result = Evaluate(dataset_, manifest, folds, pointers, options_);
    stages.push_back({"read samples", result.load_s});
    for (const MethodEvaluation& m : result.methods) {
      stages.push_back({"predict " + m.name, m.predict_s});
    }
    stages.push_back({"evaluation (all of it)", result.elapsed_s});
    Json stage_s = Json::object();
    for (const auto& [stage, seconds] : stages) stage_s[stage] = seconds;

    const Clock::time_point report_start = Clock::now();
    report_.run = Json{{"dataset", fs::absolute(dataset_).lexically_normal().string()},
                       {"split", split_},
                       {"tune_split", FoldsText(tune_folds)},
                       {"methods", specs},
                       {"tune_frames", tuning_.frames},
                       {"frames_cap", options_.max_frames},
                       {"stage_s", stage_s}};
    if (!overlap_note.empty()) report_.run["note"] = overlap_note;
    WriteReport(result, report_, out_, force_);
    stages.push_back({"report", SecondsSince(report_start)});

    std::printf("\n%s: %zu samples of %zu (%s), %zu consecutive pairs\n\n%s\n", dataset_.c_str(),
                result.samples.size(), split.size(), FoldsText(folds).c_str(),
                result.consecutive_pairs, MarkdownTables(result).c_str());
    std::printf("time:");
    for (const auto& [stage, seconds] : stages) std::printf(" %s %.2f s,", stage.c_str(), seconds);
    std::printf(" total %.1f s\nwrote %s\n", SecondsSince(start),
                (fs::path(out_) / "report.html").c_str());
    return 0;
  }

 private:
  std::string dataset_, out_;
  bool force_ = false;
  std::vector<std::string> model_dirs_;
  std::string split_ = "test";
  std::string tune_split_ = "validation";
  std::string methods_ = "raw,bf,jbf,rgf";
  std::string params_bf_, params_jbf_, params_rgf_;
  double static_threshold_mm_ = 5.0;
  EvaluateOptions options_;
  FilterTuningOptions tuning_;
  ReportOptions report_;
};

}  // namespace

std::unique_ptr<Command> MakeEvalCommand() { return std::make_unique<EvalCommand>(); }

}  // namespace pairdepth
