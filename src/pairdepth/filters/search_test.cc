#include "pairdepth/filters/search.h"

#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "pairdepth/metrics/depth_error.h"
#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

// Validation frames of a small scene: two planes at different depths with a slanted
// band, 4 mm noise and 5 % holes; the target is `clean` (or whatever the caller sets).
std::vector<ValidationFrame> MakeFrames(int count, bool with_guide) {
  std::vector<ValidationFrame> frames;
  for (int i = 0; i < count; ++i) {
    cv::Mat clean(48, 64, CV_32FC1);
    cv::Mat guide(48, 64, CV_8UC3);
    for (int y = 0; y < clean.rows; ++y) {
      for (int x = 0; x < clean.cols; ++x) {
        const bool front = x > 20 + 3 * i && x < 44 + 2 * i && y > 10;
        clean.at<float>(y, x) = front ? 1.0f + 0.002f * y : 1.6f + 0.001f * x;
        guide.at<cv::Vec3b>(y, x) = front ? cv::Vec3b(200, 180, 160) : cv::Vec3b(50, 60, 70);
      }
    }
    cv::RNG rng(100 + i);
    cv::Mat noise(clean.size(), CV_32FC1);
    rng.fill(noise, cv::RNG::NORMAL, 0.0, 0.004);
    cv::Mat depth = clean + noise;
    for (int y = 0; y < depth.rows; ++y) {
      for (int x = 0; x < depth.cols; ++x) {
        if (rng.uniform(0.0, 1.0) < 0.05) depth.at<float>(y, x) = 0.0f;
      }
    }
    cv::Mat mask(clean.size(), CV_8UC1, cv::Scalar(255));
    mask(cv::Rect(0, 0, 8, 8)).setTo(0);
    frames.push_back({depth, with_guide ? guide : cv::Mat(), clean, mask});
  }
  return frames;
}

FilterSearchOptions Quiet(const FilterParams& base) {
  FilterSearchOptions options;
  options.base = base;
  options.progress = false;
  return options;
}

TEST(MinimizeGridThenDescent, FindsTheMinimumOfASmoothObjective) {
  // f = log²(a / 0.037) + log²(b / 2.7) + 0.1 (k − 3)²: minimum at (0.037, 2.7, 3), off
  // every grid point.
  const std::vector<SearchDimension> space = {
      {"a", {0.01, 0.02, 0.04, 0.08}, 1e-4, 1.0, false},
      {"b", {1.0, 2.0, 4.0}, 0.1, 50.0, false},
      {"k", {1.0, 2.0, 8.0}, 1.0, 16.0, true},
  };
  int calls = 0;
  const auto f = [&calls](const std::vector<double>& v) {
    ++calls;
    return std::pow(std::log(v[0] / 0.037), 2) + std::pow(std::log(v[1] / 2.7), 2) +
           0.1 * std::pow(v[2] - 3.0, 2);
  };
  SearchOptions options;
  const SearchResult r = MinimizeGridThenDescent(space, f, options);
  // Within one final step (2^(1/8) ≈ 1.09) of the optimum, on each axis.
  EXPECT_LT(std::abs(std::log(r.values[0] / 0.037)), std::log(1.1)) << r.values[0];
  EXPECT_LT(std::abs(std::log(r.values[1] / 2.7)), std::log(1.1)) << r.values[1];
  EXPECT_EQ(r.values[2], 3.0);
  EXPECT_LT(r.final_step, 1.1);
  EXPECT_GE(r.final_step, options.min_step);
  // The grid first, whole; each point once; the result is the best of the trace.
  ASSERT_GT(r.trace.size(), 36u);
  for (size_t i = 0; i < r.trace.size(); ++i) {
    EXPECT_EQ(r.trace[i].stage, i < 36 ? "grid" : "descent");
    EXPECT_EQ(r.trace[i].values.size(), 3u);
    EXPECT_LE(r.objective, r.trace[i].objective);
  }
  std::set<std::vector<double>> distinct;
  for (const auto& e : r.trace) distinct.insert(e.values);
  EXPECT_EQ(distinct.size(), r.trace.size());
  EXPECT_EQ(calls, static_cast<int>(r.trace.size()));
  EXPECT_LE(r.trace.size(), static_cast<size_t>(options.max_evaluations));
}

TEST(MinimizeGridThenDescent, RespectsBoundsAndBudget) {
  // The minimum lies beyond the upper bound: the search stops at the bound.
  const std::vector<SearchDimension> space = {{"a", {1.0, 2.0}, 0.5, 5.0, false}};
  SearchOptions options;
  options.max_evaluations = 6;
  const SearchResult r = MinimizeGridThenDescent(
      space, [](const std::vector<double>& v) { return -v[0]; }, options);
  EXPECT_LE(r.trace.size(), 6u);
  EXPECT_LE(r.values[0], 5.0);
  for (const auto& e : r.trace) EXPECT_LE(e.values[0], 5.0);

  const SearchResult unbounded = MinimizeGridThenDescent(
      space, [](const std::vector<double>& v) { return -v[0]; }, SearchOptions{});
  EXPECT_EQ(unbounded.values[0], 5.0);
}

TEST(MinimizeGridThenDescent, BadSpaceOrOptionsAreRefused) {
  const auto f = [](const std::vector<double>&) { return 0.0; };
  EXPECT_EQ(InputErrorMessage([&] {
              MinimizeGridThenDescent({{"a", {9.0}, 0.5, 5.0, false}}, f);
            }),
            "search space: a: grid value 9 is outside [0.5, 5]");
  EXPECT_TRUE(Contains(InputErrorMessage([&] {
                         MinimizeGridThenDescent({{"a", {1.0}, 0.0, 5.0, false}}, f);
                       }),
                       "need 0 < min_value"));
  SearchOptions bad;
  bad.min_step = 1.0;
  EXPECT_EQ(InputErrorMessage([&] {
              MinimizeGridThenDescent({{"a", {1.0}, 0.5, 5.0, false}}, f, bad);
            }),
            "search: min_step must be > 1, got 1");
}

TEST(FilterSearch, RecoversAPlantedBilateralOptimum) {
  // The target is the BF output at known parameters: the objective is 0 there, and the
  // search must land within one step of them.
  FilterParams planted;
  planted.method = FilterMethod::kBilateral;
  planted.bf = {9, 0.03, 2.5};
  std::vector<ValidationFrame> frames = MakeFrames(4, false);
  for (ValidationFrame& f : frames) f.target_m = FilterDepth(f.depth_m, f.guide, planted);

  FilterParams base = planted;
  base.bf.sigma_color_m = 0.2;
  base.bf.sigma_space_px = 1.0;
  const FilterSearchResult r = SearchFilterParams(frames, Quiet(base));
  EXPECT_EQ(r.params.method, FilterMethod::kBilateral);
  EXPECT_EQ(r.params.bf.diameter, 9);  // not searched: kept from the base
  EXPECT_LT(std::abs(std::log(r.params.bf.sigma_color_m / 0.03)), std::log(1.1))
      << r.params.bf.sigma_color_m;
  EXPECT_LT(std::abs(std::log(r.params.bf.sigma_space_px / 2.5)), std::log(1.1))
      << r.params.bf.sigma_space_px;
  EXPECT_LT(r.objective_m, 2e-4);
  EXPECT_GT(r.raw_objective_m, 0.003);
  EXPECT_EQ(r.frames_used, 4u);
  EXPECT_EQ(r.trace.front().stage, "grid");
  EXPECT_EQ(r.trace.back().stage, "descent");
  EXPECT_NEAR(*FilterObjectiveM(frames, r.params), r.objective_m, 1e-12);
}

// RGF's iterations stay in the space's bounds ([1, 16] by default; the evaluation lowers the
// bound with --rgf-max-iterations): an objective that keeps falling by hair's breadths
// drives the descent to the bound and not past it.
TEST(FilterSearch, RollingGuidanceIterationsStopAtTheBound) {
  const std::vector<SearchDimension> space =
      DefaultFilterSearchSpace(FilterMethod::kRollingGuidance);
  ASSERT_EQ(space.size(), 3u);
  EXPECT_EQ(space[2].key, "iterations");
  EXPECT_TRUE(space[2].integer);
  EXPECT_EQ(space[2].max_value, 16.0);
  // Better with every iteration, best σ at 0.02 m and 2 px.
  const auto objective = [](const std::vector<double>& v) {
    return std::pow(std::log(v[0] / 0.02), 2) + std::pow(std::log(v[1] / 2.0), 2) - 1e-4 * v[2];
  };
  EXPECT_EQ(MinimizeGridThenDescent(space, objective).values[2], 16.0);
  std::vector<SearchDimension> capped = space;
  capped[2].max_value = 8.0;
  const SearchResult r = MinimizeGridThenDescent(capped, objective);
  EXPECT_EQ(r.values[2], 8.0);
  for (const SearchEvaluation& e : r.trace) EXPECT_LE(e.values[2], 8.0);
}

TEST(FilterSearch, RecoversAPlantedRollingGuidanceOptimumWithIterationsOffTheGrid) {
  FilterParams planted;
  planted.method = FilterMethod::kRollingGuidance;
  planted.rgf = {7, 0.02, 2.0, 3};  // 3 iterations: not on the {1, 2, 4} grid
  std::vector<ValidationFrame> frames = MakeFrames(3, false);
  for (ValidationFrame& f : frames) f.target_m = FilterDepth(f.depth_m, f.guide, planted);
  FilterParams base = planted;
  base.rgf.iterations = 1;
  const FilterSearchResult r = SearchFilterParams(frames, Quiet(base));
  EXPECT_EQ(r.params.rgf.iterations, 3);
  EXPECT_LT(std::abs(std::log(r.params.rgf.sigma_color_m / 0.02)), std::log(1.1))
      << r.params.rgf.sigma_color_m;
  EXPECT_LT(std::abs(std::log(r.params.rgf.sigma_space_px / 2.0)), std::log(1.1))
      << r.params.rgf.sigma_space_px;
  EXPECT_LT(r.objective_m, 2e-4);
}

TEST(FilterSearch, TunedFiltersBeatRawAgainstCleanDepth) {
  // Target = the clean scene: every tuned method at least halves the raw 4 mm RMSE.
  const std::vector<ValidationFrame> frames = MakeFrames(3, true);
  for (FilterMethod m :
       {FilterMethod::kBilateral, FilterMethod::kJointBilateral, FilterMethod::kRollingGuidance}) {
    FilterParams base;
    base.method = m;
    FilterSearchOptions options = Quiet(base);
    options.search.max_evaluations = 80;
    const FilterSearchResult r = SearchFilterParams(frames, options);
    EXPECT_NEAR(r.raw_objective_m, 0.004, 0.0004);
    EXPECT_LT(r.objective_m, r.raw_objective_m / 2.0)
        << FilterMethodName(m) << ": " << r.objective_m;
    EXPECT_LE(r.trace.size(), 80u);
  }
}

TEST(FilterSearch, ResultJsonFeedsLoadFilterParams) {
  FilterParams base;
  base.method = FilterMethod::kBilateral;
  FilterSearchOptions options = Quiet(base);
  options.space = {{"sigma_color_m", {0.01, 0.02}, 0.001, 1.0, false}};
  options.search.max_evaluations = 5;
  const FilterSearchResult r = SearchFilterParams(MakeFrames(2, false), options);
  const Json json = FilterSearchResultToJson(r);
  EXPECT_EQ(json["method"], "bf");
  EXPECT_EQ(json["evaluations"], r.trace.size());
  EXPECT_EQ(json["trace"].size(), r.trace.size());
  EXPECT_DOUBLE_EQ(json["objective_m"].get<double>(), r.objective_m);
  ScopedTempDir dir;
  WriteJsonFile(dir / "search.json", json, false);
  const FilterParams loaded =
      LoadFilterParams((dir / "search.json").string(), FilterMethod::kBilateral);
  EXPECT_EQ(FilterParamsToJson(loaded), FilterParamsToJson(r.params));
}

TEST(FilterSearch, RefusesUnusableInput) {
  FilterParams jbf;
  jbf.method = FilterMethod::kJointBilateral;
  EXPECT_EQ(InputErrorMessage([&] { SearchFilterParams(MakeFrames(1, false), Quiet(jbf)); }),
            "filter search: jbf needs a colour guide, validation frame 0 has none");

  std::vector<ValidationFrame> frames = MakeFrames(2, false);
  for (ValidationFrame& f : frames) f.mask.setTo(0);
  FilterParams bf;
  EXPECT_TRUE(Contains(InputErrorMessage([&] { SearchFilterParams(frames, Quiet(bf)); }),
                       "none of the 2 validation frames has a pixel"));
  EXPECT_EQ(InputErrorMessage([&] { SearchFilterParams({}, Quiet(bf)); }),
            "filter search: no validation frames");

  FilterSearchOptions typo = Quiet(bf);
  typo.space = {{"sigma_colour_m", {0.01}, 0.001, 1.0, false}};
  EXPECT_TRUE(Contains(InputErrorMessage([&] { SearchFilterParams(MakeFrames(1, false), typo); }),
                       "unknown parameter \"sigma_colour_m\" for bf"));
}

}  // namespace
}  // namespace pairdepth
