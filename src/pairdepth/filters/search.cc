#include "pairdepth/filters/search.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <memory>

#include "pairdepth/metrics/depth_error.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/parallel.h"
#include "pairdepth/util/progress.h"

namespace pairdepth {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

void CheckSpace(const std::vector<SearchDimension>& space) {
  if (space.empty()) THROW_INPUT_ERROR << "search space: no parameter to search";
  for (const SearchDimension& d : space) {
    if (!(d.min_value > 0.0) || !(d.max_value >= d.min_value) || !std::isfinite(d.max_value)) {
      THROW_INPUT_ERROR << "search space: " << d.key << ": need 0 < min_value <= max_value, got ["
                        << d.min_value << ", " << d.max_value << "]";
    }
    if (d.grid.empty()) THROW_INPUT_ERROR << "search space: " << d.key << ": empty grid";
    for (double v : d.grid) {
      if (!(v >= d.min_value && v <= d.max_value)) {
        THROW_INPUT_ERROR << "search space: " << d.key << ": grid value " << v << " is outside ["
                          << d.min_value << ", " << d.max_value << "]";
      }
    }
  }
}

// Clamps into the dimension's range and rounds integer dimensions.
double Normalise(const SearchDimension& d, double value) {
  value = std::clamp(value, d.min_value, d.max_value);
  if (d.integer) {
    value = std::round(value);
    if (value < d.min_value) value += 1.0;
    if (value > d.max_value) value -= 1.0;
  }
  return value;
}

// The parameters with the searched keys set to `values`, through the JSON form so that
// every key is validated like user input.
FilterParams WithValues(const FilterParams& base, const std::vector<SearchDimension>& space,
                        const std::vector<double>& values) {
  Json json = FilterParamsToJson(base);
  for (size_t i = 0; i < space.size(); ++i) {
    if (space[i].integer) {
      json[space[i].key] = static_cast<long long>(std::llround(values[i]));
    } else {
      json[space[i].key] = values[i];
    }
  }
  return ParseFilterParamsJson(json, "search space", base.method);
}

}  // namespace

std::vector<SearchDimension> DefaultFilterSearchSpace(FilterMethod method) {
  const SearchDimension space_px{"sigma_space_px", {1.0, 2.0, 3.5, 6.0}, 0.3, 20.0, false};
  switch (method) {
    case FilterMethod::kBilateral:
      return {{"sigma_color_m", {0.0025, 0.005, 0.01, 0.02, 0.04, 0.08, 0.16}, 1e-4, 2.0, false},
              space_px};
    case FilterMethod::kJointBilateral:
      return {{"sigma_color", {4.0, 8.0, 16.0, 32.0, 64.0, 128.0}, 0.5, 2000.0, false}, space_px};
    case FilterMethod::kRollingGuidance:
      return {{"sigma_color_m", {0.005, 0.01, 0.02, 0.04, 0.08}, 1e-4, 2.0, false},
              space_px,
              // Up to 16. On the simulator's takes the iteration has converged by 8, but on
              // real depth it has not (docs/filters.md); FilterTuningOptions's
              // rgf_max_iterations lowers the bound where it is measured to be converged.
              {"iterations", {1.0, 2.0, 4.0}, 1.0, 16.0, true}};
  }
  return {};
}

void SearchOptions::Check() const {
  if (!(initial_step > 1.0) || !std::isfinite(initial_step)) {
    THROW_INPUT_ERROR << "search: initial_step must be > 1, got " << initial_step;
  }
  if (!(min_step > 1.0) || !std::isfinite(min_step)) {
    THROW_INPUT_ERROR << "search: min_step must be > 1, got " << min_step;
  }
  if (max_evaluations < 1) {
    THROW_INPUT_ERROR << "search: max_evaluations must be >= 1, got " << max_evaluations;
  }
}

SearchResult MinimizeGridThenDescent(
    const std::vector<SearchDimension>& space,
    const std::function<double(const std::vector<double>&)>& objective,
    const SearchOptions& options) {
  options.Check();
  CheckSpace(space);
  SearchResult result;
  std::map<std::vector<double>, double> cache;
  auto evaluate = [&](const std::vector<double>& values, const char* stage) {
    const auto it = cache.find(values);
    if (it != cache.end()) return it->second;
    double value = objective(values);
    if (!std::isfinite(value)) value = kInf;  // an unusable point never wins
    cache.emplace(values, value);
    result.trace.push_back({values, value, stage});
    return value;
  };

  // The grid, odometer order (the last dimension varies fastest).
  const size_t n = space.size();
  std::vector<size_t> index(n, 0);
  double best = kInf;
  std::vector<double> best_values;
  for (bool done = false; !done;) {
    std::vector<double> values(n);
    for (size_t d = 0; d < n; ++d) values[d] = Normalise(space[d], space[d].grid[index[d]]);
    const double value = evaluate(values, "grid");
    if (best_values.empty() || value < best) {
      best = value;
      best_values = values;
    }
    done = true;
    for (size_t d = n; d-- > 0;) {
      if (++index[d] < space[d].grid.size()) {
        done = false;
        break;
      }
      index[d] = 0;
    }
  }

  // Coordinate descent: from the best point, try each parameter times and divided by the
  // step; move on the first improvement; after a sweep with none, shrink the step.
  double step = options.initial_step;
  auto budget_left = [&]() {
    return static_cast<int>(result.trace.size()) < options.max_evaluations;
  };
  while (budget_left()) {
    bool improved = false;
    for (size_t d = 0; d < n && budget_left(); ++d) {
      for (int direction : {+1, -1}) {
        if (!budget_left()) break;
        std::vector<double> candidate = best_values;
        const double current = candidate[d];
        double moved = Normalise(space[d], direction > 0 ? current * step : current / step);
        if (space[d].integer && moved == current) {
          moved = Normalise(space[d], current + direction);
        }
        if (moved == current) continue;  // at a bound
        candidate[d] = moved;
        const double value = evaluate(candidate, "descent");
        if (value < best) {
          best = value;
          best_values = candidate;
          improved = true;
          break;
        }
      }
    }
    if (!improved) {
      const double next = std::sqrt(step);
      if (next < options.min_step) break;
      step = next;
    }
  }
  result.values = best_values;
  result.objective = best;
  result.final_step = step;
  return result;
}

std::optional<double> FilterObjectiveM(const std::vector<ValidationFrame>& frames,
                                       const FilterParams& params) {
  params.Check();
  std::vector<std::optional<double>> rmse(frames.size());
  ParallelFor(0, frames.size(), [&](size_t i) {
    const ValidationFrame& f = frames[i];
    rmse[i] = FrameRmseM(FilterDepth(f.depth_m, f.guide, params), f.target_m, f.mask);
  });
  return MeanFrameRmseM(rmse);
}

FilterSearchResult SearchFilterParams(const std::vector<ValidationFrame>& frames,
                                      const FilterSearchOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  const FilterMethod method = options.base.method;
  options.base.Check();
  const std::vector<SearchDimension> space =
      options.space.empty() ? DefaultFilterSearchSpace(method) : options.space;
  CheckSpace(space);
  if (frames.empty()) THROW_INPUT_ERROR << "filter search: no validation frames";

  FilterSearchResult out;
  std::vector<std::optional<double>> raw(frames.size());
  for (size_t i = 0; i < frames.size(); ++i) {
    const ValidationFrame& f = frames[i];
    THROW_CHECK_EQ(f.depth_m.type(), CV_32FC1);
    THROW_CHECK_EQ(f.target_m.size(), f.depth_m.size());
    if (FilterMethodNeedsGuide(method) && f.guide.empty()) {
      THROW_INPUT_ERROR << "filter search: " << FilterMethodName(method)
                        << " needs a colour guide, validation frame " << i << " has none";
    }
    raw[i] = FrameRmseM(f.depth_m, f.target_m, f.mask);
    if (raw[i]) ++out.frames_used;
  }
  const std::optional<double> raw_mean = MeanFrameRmseM(raw);
  if (!raw_mean) {
    THROW_INPUT_ERROR << "filter search: none of the " << frames.size()
                      << " validation frames has a pixel where depth, target and mask are all "
                         "valid";
  }
  out.raw_objective_m = *raw_mean;

  // Check every key before the first evaluation (a typo in a custom space fails at once).
  std::vector<double> first(space.size());
  for (size_t d = 0; d < space.size(); ++d) first[d] = space[d].grid.front();
  WithValues(options.base, space, first);

  std::unique_ptr<ProgressBar> progress;
  if (options.progress) {
    progress =
        std::make_unique<ProgressBar>("tuning " + FilterMethodName(method), 0, "evaluations");
  }
  const SearchResult found = MinimizeGridThenDescent(
      space,
      [&](const std::vector<double>& values) {
        const std::optional<double> value =
            FilterObjectiveM(frames, WithValues(options.base, space, values));
        if (progress) progress->Advance();
        return value ? *value : kInf;
      },
      options.search);
  if (progress) progress->Finish();

  out.params = WithValues(options.base, space, found.values);
  out.objective_m = found.objective;
  out.final_step = found.final_step;
  for (const SearchEvaluation& e : found.trace) {
    out.trace.push_back({WithValues(options.base, space, e.values), e.objective, e.stage});
  }
  out.elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return out;
}

Json FilterSearchResultToJson(const FilterSearchResult& result) {
  Json trace = Json::array();
  for (const FilterSearchEvaluation& e : result.trace) {
    Json params = FilterParamsToJson(e.params);
    params.erase("method");
    trace.push_back({{"stage", e.stage},
                     {"params", params},
                     {"objective_m", std::isfinite(e.objective_m) ? Json(e.objective_m) : Json()}});
  }
  return {{"method", FilterMethodName(result.params.method)},
          {"params", FilterParamsToJson(result.params)},
          {"objective_m", result.objective_m},
          {"raw_objective_m", result.raw_objective_m},
          {"frames_used", result.frames_used},
          {"evaluations", result.trace.size()},
          {"final_step", result.final_step},
          {"elapsed_s", result.elapsed_s},
          {"trace", trace}};
}

}  // namespace pairdepth
