#pragma once
// One evaluation run as `pairdepth eval` and `pairdepth demo` do it: build the methods
// (tuning the filter baselines on the tuning folds), evaluate them on the split, write the
// report folder. Prints one line per tuned filter and a note when the tuning folds overlap
// the evaluated ones.

#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "pairdepth/eval/evaluate.h"
#include "pairdepth/eval/methods.h"
#include "pairdepth/eval/report.h"

namespace pairdepth {

struct EvaluationRunOptions {
  std::filesystem::path dataset;
  std::filesystem::path out;  // the report folder
  bool force = false;         // replace an existing report folder
  std::string split = "test";
  std::string tune_split = "validation";
  // Method specs ("raw", "rgf", "bf:{...}", "unet:MODEL"), checked before any work.
  std::vector<std::string> methods = {"raw", "bf", "jbf", "rgf"};
  EvaluateOptions evaluate;
  FilterTuningOptions tuning;
  // MethodContext::filter_region_radii: the filters run on the scored region grown by this
  // many kernel radii (0 = whole frames).
  int filter_region_radii = kDefaultFilterRegionRadii;
  ReportOptions report;  // report.run gets the run's settings and timings added
  // Checks the split names, the options and every method spec (InputError naming the
  // flag); the dataset and the output are checked by RunEvaluation before any work.
  void Check() const;
};

struct EvaluationRun {
  EvaluationResult result;
  size_t split_samples = 0;                             // samples in the split before any cap
  std::vector<std::pair<std::string, double>> stage_s;  // in the order they ran
  std::string note;                                     // tuning/evaluation overlap, or ""
};

// The registry `pairdepth eval` uses: the built-in methods and the model methods.
MethodRegistry DefaultMethodRegistry();

EvaluationRun RunEvaluation(const EvaluationRunOptions& options);

}  // namespace pairdepth
