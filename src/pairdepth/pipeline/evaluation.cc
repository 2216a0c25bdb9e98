#include "pairdepth/pipeline/evaluation.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <memory>

#include "pairdepth/pipeline/model_methods.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/timer.h"

namespace pairdepth {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

}  // namespace

MethodRegistry DefaultMethodRegistry() {
  MethodRegistry registry;
  RegisterModelMethods(&registry);
  return registry;
}

void EvaluationRunOptions::Check() const {
  ParseSplit(split, "--split");
  ParseSplit(tune_split, "--tune-split");
  evaluate.Check();
  tuning.Check();
  if (filter_region_radii < 0 || filter_region_radii > 64) {
    THROW_INPUT_ERROR << "--filter-region: must be in [0, 64] kernel radii (0 = whole frames), got "
                      << filter_region_radii;
  }
  report.Check();
  if (methods.empty()) THROW_INPUT_ERROR << "--methods: give at least one method";
  const MethodRegistry registry = DefaultMethodRegistry();
  for (const std::string& spec : methods) registry.CheckSpec(spec, "--methods");
}

EvaluationRun RunEvaluation(const EvaluationRunOptions& options) {
  const Clock::time_point start = Clock::now();
  options.Check();
  const std::vector<Fold> folds = ParseSplit(options.split, "--split");
  const std::vector<Fold> tune_folds = ParseSplit(options.tune_split, "--tune-split");
  CheckOutputPathFree(options.out, options.force);
  const DatasetManifest manifest = ReadManifest(options.dataset);
  EvaluationRun run;
  run.split_samples = SelectSamples(manifest, folds, "--split").size();

  // Methods; the filter baselines are tuned here.
  const MethodRegistry registry = DefaultMethodRegistry();
  MethodContext context;
  context.dataset_dir = options.dataset;
  context.manifest = &manifest;
  context.tune_folds = tune_folds;
  context.tuning = options.tuning;
  context.filter_region_radii = options.filter_region_radii;
  std::vector<std::unique_ptr<DepthMethod>> methods;
  bool tuned_any = false;
  for (const std::string& spec : options.methods) {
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
      std::fflush(stdout);
      run.stage_s.push_back({"tune " + methods.back()->Name(), seconds});
    }
  }
  bool overlap = false;
  for (const Fold f : folds) {
    overlap |= std::find(tune_folds.begin(), tune_folds.end(), f) != tune_folds.end();
  }
  if (overlap && tuned_any) {
    run.note = "the tuning folds " + FoldsText(tune_folds) + " overlap the evaluated folds " +
               FoldsText(folds) + ": tuned filters are scored on sequences they were tuned on";
    std::printf("note: %s\n", run.note.c_str());
  }

  std::vector<DepthMethod*> pointers;
  for (const auto& m : methods) pointers.push_back(m.get());
  run.result = Evaluate(options.dataset, manifest, folds, pointers, options.evaluate);
  run.stage_s.push_back({"read samples", run.result.load_s});
  for (const MethodEvaluation& m : run.result.methods) {
    run.stage_s.push_back({"predict " + m.name, m.predict_s});
  }
  run.stage_s.push_back({"evaluation (all of it)", run.result.elapsed_s});
  Json stage_s = Json::object();
  for (const auto& [stage, seconds] : run.stage_s) stage_s[stage] = seconds;

  const Clock::time_point report_start = Clock::now();
  ReportOptions report = options.report;
  if (!report.run.is_object()) report.run = Json::object();
  report.run.update(Json{{"dataset", fs::absolute(options.dataset).lexically_normal().string()},
                         {"split", options.split},
                         {"tune_split", FoldsText(tune_folds)},
                         {"methods", options.methods},
                         {"tune_frames", options.tuning.frames},
                         {"rgf_max_iterations", options.tuning.rgf_max_iterations},
                         {"frames_cap", options.evaluate.max_frames},
                         {"filter_region_radii", options.filter_region_radii},
                         {"stage_s", stage_s}});
  if (!run.note.empty()) report.run["note"] = run.note;
  WriteReport(run.result, report, options.out, options.force);
  run.stage_s.push_back({"report", SecondsSince(report_start)});
  run.stage_s.push_back({"total", SecondsSince(start)});
  return run;
}

}  // namespace pairdepth
