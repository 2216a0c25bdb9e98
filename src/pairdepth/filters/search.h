#pragma once
// Parameter search for the filter baselines, as the paper tuned them (section 6): pick the
// parameters that minimise the mean per-frame RMSE against the target depth on a
// validation split. A coarse grid over each searched parameter, then coordinate descent
// from the grid's best point with multiplicative steps (x·s, x/s) that shrink
// (s → √s) whenever a full sweep finds no improvement, until s < min_step.
//
// Depth is CV_32FC1 metres, 0 = missing. The filters keep the input's valid pixels valid
// and its holes holes (filters.h), so every parameter set is scored on the same pixels.

#include <functional>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "pairdepth/filters/filters.h"
#include "pairdepth/util/json.h"

namespace pairdepth {

// One searched parameter: a key of the method's parameter JSON (filters.h).
struct SearchDimension {
  std::string key;           // e.g. "sigma_color_m"
  std::vector<double> grid;  // coarse grid values, within [min_value, max_value]
  double min_value = 0.0;    // the descent stays in [min_value, max_value]; min_value > 0
  double max_value = 0.0;
  bool integer = false;  // values are rounded; a step that rounds to no change moves by 1
};

// The default space of each method:
//  bf:  sigma_color_m {2.5, 5, 10, 20, 40, 80, 160} mm × sigma_space_px {1, 2, 3.5, 6}
//  jbf: sigma_color {4, 8, 16, 32, 64, 128} levels × sigma_space_px {1, 2, 3.5, 6}
//  rgf: sigma_color_m {5, 10, 20, 40, 80} mm × sigma_space_px {1, 2, 3.5, 6} × iterations
//       {1, 2, 4} (the descent keeps iterations ≤ 16)
// (the diameter is not searched: it follows sigma_space_px unless the base fixes it).
std::vector<SearchDimension> DefaultFilterSearchSpace(FilterMethod method);

struct SearchOptions {
  // First multiplicative step of the coordinate descent (> 1).
  double initial_step = 2.0;
  // The descent ends when the step, shrunk to its square root after a sweep without
  // improvement, falls below this (> 1). With 2 and 1.05 the last step is 2^(1/8) ≈ 1.09.
  double min_step = 1.05;
  // Budget of objective evaluations, grid included (the grid is always evaluated whole).
  int max_evaluations = 300;

  // Throws InputError naming the bad field.
  void Check() const;
};

// One evaluated point.
struct SearchEvaluation {
  std::vector<double> values;  // one per dimension
  double objective = 0.0;
  std::string stage;  // "grid" or "descent"
};

struct SearchResult {
  std::vector<double> values;           // the best point
  double objective = 0.0;               // its objective
  std::vector<SearchEvaluation> trace;  // every distinct point evaluated, in order
  double final_step = 0.0;              // the descent's last step
};

// Minimises `objective` over `space`: every point of the grid (Cartesian product of the
// dimensions' grids), then coordinate descent from the best of them. Points are evaluated
// once (cached). Used by SearchFilterParams; exposed for tests and other searches.
SearchResult MinimizeGridThenDescent(
    const std::vector<SearchDimension>& space,
    const std::function<double(const std::vector<double>&)>& objective,
    const SearchOptions& options = {});

// One validation frame.
struct ValidationFrame {
  cv::Mat depth_m;   // CV_32FC1: the depth to filter (LQ)
  cv::Mat guide;     // CV_8UC3/CV_8UC1 colour registered to depth_m (JBF only; else empty)
  cv::Mat target_m;  // CV_32FC1: the reference depth (HQ in the LQ view), 0 = none
  cv::Mat mask;      // CV_8UC1, non-zero = scored; empty = every pixel
};

struct FilterSearchOptions {
  // The method to tune and the values of the parameters that are not searched.
  FilterParams base;
  // Empty: DefaultFilterSearchSpace(base.method). Keys must be parameters of the method.
  std::vector<SearchDimension> space;
  SearchOptions search;
  // Show a progress bar over evaluations (util/progress.h; silent under --quiet).
  bool progress = true;
};

struct FilterSearchEvaluation {
  FilterParams params;
  double objective_m = 0.0;  // mean per-frame RMSE, metres
  std::string stage;         // "grid" or "descent"
};

struct FilterSearchResult {
  FilterParams params;           // the best parameters
  double objective_m = 0.0;      // their mean per-frame RMSE, metres
  double raw_objective_m = 0.0;  // the unfiltered input's, on the same pixels
  size_t frames_used = 0;        // frames with at least one scored pixel
  std::vector<FilterSearchEvaluation> trace;
  double final_step = 0.0;
  double elapsed_s = 0.0;
};

// The mean over frames of FrameRmseM(filter(depth), target, mask) (metrics/depth_error.h),
// frames filtered in parallel (util/parallel.h); frames without a scored pixel are skipped;
// nullopt when every frame is.
std::optional<double> FilterObjectiveM(const std::vector<ValidationFrame>& frames,
                                       const FilterParams& params);

// Tunes options.base.method on `frames`. Throws InputError when no frame has a pixel where
// depth, target and mask are all valid, or when JBF frames lack a guide.
FilterSearchResult SearchFilterParams(const std::vector<ValidationFrame>& frames,
                                      const FilterSearchOptions& options);

// {"method", "params": {...}, "objective_m", "raw_objective_m", "frames_used",
//  "evaluations", "final_step", "elapsed_s", "trace": [{"stage", "params", "objective_m"}]}.
// Its "params" object is what LoadFilterParams / `pairdepth filter --params` read.
Json FilterSearchResultToJson(const FilterSearchResult& result);

}  // namespace pairdepth
