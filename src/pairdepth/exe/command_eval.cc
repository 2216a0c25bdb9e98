// pairdepth eval --dataset DIR --methods raw,bf,jbf,rgf --out REPORT_DIR: the paper's
// Table 1 for a dataset split, as report.json, report.md and a self-contained report.html.

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <memory>

#include "pairdepth/eval/methods.h"
#include "pairdepth/eval/report.h"
#include "pairdepth/exe/command.h"
#include "pairdepth/exe/output.h"
#include "pairdepth/pipeline/evaluation.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/strings.h"

namespace pairdepth {
namespace {

namespace fs = std::filesystem;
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
    b.Add("run-frames", &options_.run_frames,
          "Under --frames, the longest run of consecutive samples: each sequence's share is "
          "cut into runs spread over the whole take (0 = one run from its middle)");
    b.Add("filter-region", &filter_region_radii_,
          "The filters run on the scored pixels' bounding box grown by this many of their "
          "kernel radii (exact for bf/jbf from 1; rgf, whose passes each reach one radius "
          "further, within a micrometre at 2); 0 = whole frames");
    b.Add("tune-split", &tune_split_, "Folds the filter parameters are tuned on");
    b.Add("rgf-max-iterations", &tuning_.rgf_max_iterations,
          "Tuned RGF: at most this many iterations (1-16); lower where the iteration is "
          "known to converge sooner (the demo's simulated takes: 8)");
    b.Add("tune-frames", &tuning_.frames,
          "Validation samples the filter search uses, spread over the tuning folds");
    b.Add("tune-crop-margin", &tuning_.crop_margin_px,
          "Tune on each validation frame cropped to its scored pixels grown by this many "
          "pixels (0 = whole frames)");
    b.Add("tune-scale", &tuning_.scale,
          "Tune on frames resized by this factor (<= 1; spatial sigmas are rescaled for full "
          "resolution); 0 = to about --tune-width pixels wide, never enlarged");
    b.Add("tune-width", &tuning_.auto_width_px, "Frame width --tune-scale 0 tunes at, pixels");
    b.Add("tune-gross-bound", &tuning_.gross_bound,
          "Tune on the LQ pixels whose target is within this x the LQ depth (other surfaces "
          "left out; 0 = every pixel)");
    b.Add("gross-error", &options_.metrics.gross_relative,
          "A gross error: off the target by more than this x its depth");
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
    // Everything the user typed is checked before any work.
    EvaluationRunOptions run_options;
    run_options.dataset = dataset_;
    run_options.out = out_;
    run_options.force = force_;
    run_options.split = split_;
    run_options.tune_split = tune_split_;
    options_.metrics.static_threshold_m = static_threshold_mm_ * 1e-3;
    run_options.evaluate = options_;
    run_options.tuning = tuning_;
    run_options.filter_region_radii = filter_region_radii_;
    report_.model_dirs.assign(model_dirs_.begin(), model_dirs_.end());
    run_options.report = report_;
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
    run_options.methods = specs;
    const EvaluationRun run = RunEvaluation(run_options);
    const EvaluationResult& result = run.result;

    Print("\n%s: %zu samples of %zu (%s), %zu consecutive pairs\n\n%s\n", dataset_.c_str(),
          result.samples.size(), run.split_samples, FoldsText(result.folds).c_str(),
          result.consecutive_pairs, MarkdownTables(result).c_str());
    Print("time:");
    for (size_t k = 0; k < run.stage_s.size(); ++k) {
      Print("%s %s %.2f s", k ? "," : "", run.stage_s[k].first.c_str(), run.stage_s[k].second);
    }
    Print("\nwrote %s\n", (fs::path(out_) / "report.html").c_str());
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
  int filter_region_radii_ = kDefaultFilterRegionRadii;
  EvaluateOptions options_;
  FilterTuningOptions tuning_;
  ReportOptions report_;
};

}  // namespace

std::unique_ptr<Command> MakeEvalCommand() { return std::make_unique<EvalCommand>(); }

}  // namespace pairdepth
