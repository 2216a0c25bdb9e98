#include "pairdepth/eval/evaluate.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/core.hpp>

#include "pairdepth/eval/methods.h"
#include "pairdepth/eval/test_dataset.h"
#include "pairdepth/filters/filters.h"
#include "pairdepth/metrics/depth_error.h"
#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

using testing_dataset::WriteTestDataset;

// Sequence b (Ptest): 5 samples of 15 scored rows × 22 scored columns; the reference has
// one column more (the LQ hole in column 0), so coverage 330 / 345.
constexpr double kCoverage = 330.0 / 345.0;

EvaluateOptions Quiet() {
  EvaluateOptions options;
  options.progress = false;
  return options;
}

TEST(Evaluate, RawMetricsOnTheTestSplit) {
  ScopedTempDir dir;
  const DatasetManifest manifest = WriteTestDataset(dir.path());
  std::unique_ptr<DepthMethod> raw = MakeRawMethod();
  std::unique_ptr<DepthMethod> perfect = MakeFunctionMethod(
      "perfect", [](const SampleImages& im, const DatasetSample&) { return im.target_depth_m; });
  const EvaluationResult r =
      Evaluate(dir.path(), manifest, {Fold::kTest}, {raw.get(), perfect.get()}, Quiet());
  ASSERT_EQ(r.samples.size(), 5u);
  EXPECT_EQ(r.split_samples, 5u);
  EXPECT_EQ(r.consecutive_pairs, 3u);  // 0-1, 1-2, 4-5 (frame 3 missing)
  ASSERT_EQ(r.methods.size(), 2u);
  const AggregateMetrics& a = r.methods[0].metrics;
  EXPECT_EQ(r.methods[0].name, "raw");
  EXPECT_EQ(a.scored_frames, 5u);
  EXPECT_EQ(a.pixels, 5u * 330u);
  EXPECT_NEAR(*a.rmse_m, 0.012, 1e-6);  // every error is the ±12 mm noise
  EXPECT_NEAR(*a.mae_m, 0.012, 1e-6);
  EXPECT_NEAR(*a.median_m, 0.012, 1e-6);
  EXPECT_NEAR(a.coverage, kCoverage, 1e-12);
  EXPECT_NEAR(a.band_shares[1], 1.0, 1e-12);  // all in [10, 20) mm
  // The noise flips sign every frame on a static target: 24 mm of flicker per pair.
  EXPECT_EQ(a.flicker_pairs, 3u);
  EXPECT_EQ(a.flicker_pixels, 3u * 330u);
  EXPECT_NEAR(*a.flicker_m, 0.024, 1e-6);
  // Distance bins: [1.0, 1.5) and [2.0, 2.5) m hold pixels, [1.5, 2.0) none.
  ASSERT_EQ(a.distance_bins.size(), 3u);
  EXPECT_EQ(a.distance_bins[0].pixels, 5u * 15u * 11u);
  EXPECT_FALSE(a.distance_bins[1].rmse_m);
  const AggregateMetrics& p = r.methods[1].metrics;
  EXPECT_NEAR(*p.rmse_m, 0.0, 1e-9);
  EXPECT_NEAR(p.coverage, 1.0, 1e-12);
  EXPECT_NEAR(*p.flicker_m, 0.0, 1e-9);
  // Pictures: up to 4 samples spread over the 5.
  EXPECT_EQ(r.visuals.size(), 4u);
  EXPECT_EQ(r.visuals[0].predictions_m.size(), 2u);
}

// A method that fills the LQ holes badly and is exact elsewhere is charged for the holes
// in its own RMSE, but scored on the same pixels as raw in the same-pixel RMSE.
TEST(Evaluate, SamePixelRmseScoresEveryMethodOnThePixelsAllAnswered) {
  ScopedTempDir dir;
  const DatasetManifest manifest = WriteTestDataset(dir.path());
  std::unique_ptr<DepthMethod> raw = MakeRawMethod();
  std::unique_ptr<DepthMethod> filler =
      MakeFunctionMethod("filler", [](const SampleImages& im, const DatasetSample&) {
        cv::Mat out = im.target_depth_m.clone();
        out.setTo(cv::Scalar(0.0), im.target_depth_m <= 0.0f);
        cv::Mat holes = (im.lq_depth_m <= 0.0f) & (im.target_depth_m > 0.0f);
        cv::add(out, cv::Scalar(0.03), out, holes);  // 30 mm wrong where raw has no depth
        return out;
      });
  const EvaluationResult r =
      Evaluate(dir.path(), manifest, {Fold::kTest}, {raw.get(), filler.get()}, Quiet());
  ASSERT_EQ(r.methods.size(), 2u);
  // Own pixels: 15 hole pixels of 345 at 30 mm.
  EXPECT_NEAR(*r.methods[1].metrics.rmse_m, 0.03 * std::sqrt(15.0 / 345.0), 1e-6);
  EXPECT_NEAR(r.methods[1].metrics.coverage, 1.0, 1e-12);
  // Same pixels: the 330 where raw answered.
  for (const MethodEvaluation& e : r.methods) {
    EXPECT_EQ(e.common_frames, 5u) << e.name;
    EXPECT_EQ(e.common_pixels, 5u * 330u) << e.name;
  }
  EXPECT_NEAR(*r.methods[0].common_rmse_m, 0.012, 1e-6);
  EXPECT_NEAR(*r.methods[1].common_rmse_m, 0.0, 1e-9);
  // The same-pixel metrics are whole: MAE, bands, gross errors and flicker on those pixels.
  EXPECT_NEAR(*r.methods[1].same_pixels.mae_m, 0.0, 1e-9);
  EXPECT_EQ(r.methods[1].same_pixels.gross_pixels, 0u);
  EXPECT_NEAR(*r.methods[0].same_pixels.flicker_m, 0.024, 1e-6);
  EXPECT_NEAR(*r.methods[1].same_pixels.flicker_m, 0.0, 1e-9);
}

// A method that paints the far half of every frame (2.2 m) with the near one (1.2 m) has a
// gross error there (off by more than 10 % of the depth), counted per method, pooled and
// per distance bin; raw's 12 mm noise is not gross.
TEST(Evaluate, GrossErrorsAreCountedPerMethodAndPerDistance) {
  ScopedTempDir dir;
  const DatasetManifest manifest = WriteTestDataset(dir.path());
  std::unique_ptr<DepthMethod> raw = MakeRawMethod();
  std::unique_ptr<DepthMethod> painter =
      MakeFunctionMethod("painter", [](const SampleImages& im, const DatasetSample&) {
        cv::Mat out = im.target_depth_m.clone();
        out.setTo(cv::Scalar(1.2), im.target_depth_m > 2.0f);
        return out;
      });
  const EvaluationResult r =
      Evaluate(dir.path(), manifest, {Fold::kTest}, {raw.get(), painter.get()}, Quiet());
  EXPECT_EQ(r.methods[0].metrics.gross_pixels, 0u);
  // Right half: columns 12..22 (the last has no target), rows 1..15: 165 a frame of 345.
  EXPECT_EQ(r.methods[1].metrics.gross_pixels, 5u * 165u);
  EXPECT_NEAR(r.methods[1].metrics.gross_share, 165.0 / 345.0, 1e-12);
  bool far_bin = false;
  for (const DistanceBin& bin : r.methods[1].metrics.distance_bins) {
    if (bin.min_m == 2.0) {
      far_bin = true;
      EXPECT_EQ(bin.gross_pixels, bin.pixels);
    } else {
      EXPECT_EQ(bin.gross_pixels, 0u);
    }
  }
  EXPECT_TRUE(far_bin);
}

// When most scored target pixels have no LQ measurement, the scores over all target
// pixels are decided by hole filling: the evaluation says so, and more so without a mask.
TEST(Evaluate, WarnsWhenMostTargetPixelsHaveNoLqMeasurement) {
  ScopedTempDir dir;
  DatasetManifest manifest = WriteTestDataset(dir.path());
  std::unique_ptr<DepthMethod> raw = MakeRawMethod();
  EXPECT_TRUE(Evaluate(dir.path(), manifest, {Fold::kTest}, {raw.get()}, Quiet()).warnings.empty());
  // The LQ sees only the near half, and has its hole in the first column: of the 23
  // columns with a target, 12 have no LQ depth.
  for (const DatasetSample& s : manifest.samples) {
    cv::Mat lq = ReadDepthMeters(dir.path() / s.lq_depth, testing_dataset::kUnitM);
    lq.colRange(testing_dataset::kWidth / 2, testing_dataset::kWidth).setTo(0.0f);
    WriteDepthMetersPng16(dir.path() / s.lq_depth, lq, testing_dataset::kUnitM, true);
  }
  manifest.mask_source = "none";
  const EvaluationResult r = Evaluate(dir.path(), manifest, {Fold::kTest}, {raw.get()}, Quiet());
  EXPECT_NEAR(r.ReferenceWithoutLqShare(), 12.0 / 23.0, 1e-9);
  ASSERT_EQ(r.warnings.size(), 1u);
  EXPECT_TRUE(Contains(r.warnings[0], "52 % of the scored target pixels have no LQ measurement"))
      << r.warnings[0];
  EXPECT_TRUE(Contains(r.warnings[0], "--mask none")) << r.warnings[0];
}

// Records Reset() calls and the order of Predict calls.
class RecordingMethod : public DepthMethod {
 public:
  std::string Name() const override { return "recorder"; }
  cv::Mat Predict(const SampleImages& im, const DatasetSample& s) override {
    calls.push_back(s.sequence + std::to_string(s.lq_frame));
    // A running mean of the LQ depth since the last reset: temporal smoothing.
    if (state.empty()) {
      state = im.lq_depth_m.clone();
      count = 1;
    } else {
      state = (state * count + im.lq_depth_m) / (count + 1);
      ++count;
    }
    return state.clone();
  }
  void Reset() override {
    resets.push_back(calls.size());
    state.release();
  }
  std::vector<std::string> calls;
  std::vector<size_t> resets;  // the number of calls before each reset
  cv::Mat state;
  int count = 0;
};

TEST(Evaluate, TemporalMethodsRunInOrderAndResetAtSequencesAndGaps) {
  ScopedTempDir dir;
  const DatasetManifest manifest = WriteTestDataset(dir.path());
  RecordingMethod recorder;
  EvaluateOptions options = Quiet();
  const EvaluationResult r =
      Evaluate(dir.path(), manifest, ParseSplit("all"), {&recorder}, options);
  EXPECT_EQ(recorder.calls, (std::vector<std::string>{"a0", "a1", "a2", "a3", "a4", "a5", "b0",
                                                      "b1", "b2", "b4", "b5"}));
  EXPECT_EQ(recorder.resets, (std::vector<size_t>{0, 6, 9}));
  // The running mean of alternating ±12 mm: frames 1, 3, 5 of a run average to 0 error.
  EXPECT_LT(*r.methods[0].metrics.rmse_m, 0.012);
}

TEST(Evaluate, CapKeepsContiguousRunsFromEverySequence) {
  ScopedTempDir dir;
  const DatasetManifest manifest = WriteTestDataset(dir.path());
  const std::vector<const DatasetSample*> all = manifest.SamplesIn(ParseSplit("all"));
  const std::vector<const DatasetSample*> capped = CapContiguous(all, 4);
  ASSERT_EQ(capped.size(), 4u);
  std::vector<std::string> names;
  for (const DatasetSample* s : capped) names.push_back(s->sequence + std::to_string(s->lq_frame));
  // a: 6 samples -> 2 from the middle; b: 5 -> 2 (the larger remainder).
  EXPECT_EQ(names, (std::vector<std::string>{"a2", "a3", "b1", "b2"}));
  EXPECT_EQ(CapContiguous(all, 0).size(), all.size());
  EXPECT_EQ(SpreadSamples(all, 2).size(), 2u);
  EXPECT_EQ(SpreadSamples(all, 2)[0]->lq_frame, 2u);  // the middle of the first half

  RecordingMethod recorder;
  EvaluateOptions options = Quiet();
  options.max_frames = 4;
  const EvaluationResult r =
      Evaluate(dir.path(), manifest, ParseSplit("all"), {&recorder}, options);
  EXPECT_EQ(r.samples.size(), 4u);
  EXPECT_EQ(r.split_samples, 11u);
  EXPECT_EQ(r.consecutive_pairs, 2u);
}

TEST(Evaluate, EmptySplitNamesTheFoldsPresent) {
  ScopedTempDir dir;
  const DatasetManifest manifest = WriteTestDataset(dir.path());
  std::unique_ptr<DepthMethod> raw = MakeRawMethod();
  const std::string message = InputErrorMessage(
      [&] { Evaluate(dir.path(), manifest, ParseSplit("P2"), {raw.get()}, Quiet()); });
  EXPECT_TRUE(Contains(message,
                       "--split: the dataset has no samples in P2; it has P1 (6 "
                       "samples), Ptest (5 samples)"))
      << message;
  EXPECT_TRUE(Contains(InputErrorMessage([] { ParseSplit("train"); }), "unknown split 'train'"));
  EXPECT_EQ(ParseSplit("validation"), (std::vector<Fold>{Fold::kP1, Fold::kP2}));
}

TEST(Evaluate, BadPredictionNamesTheMethod) {
  ScopedTempDir dir;
  const DatasetManifest manifest = WriteTestDataset(dir.path());
  std::unique_ptr<DepthMethod> bad = MakeFunctionMethod(
      "half", [](const SampleImages&, const DatasetSample&) { return cv::Mat(2, 2, CV_32FC1); });
  const std::string message = CheckErrorMessage(
      [&] { Evaluate(dir.path(), manifest, {Fold::kTest}, {bad.get()}, Quiet()); });
  EXPECT_TRUE(Contains(message, "method 'half' on b frame 0 returned 2x2")) << message;
}

MethodContext Context(const std::filesystem::path& dir, const DatasetManifest& manifest) {
  MethodContext context;
  context.dataset_dir = dir;
  context.manifest = &manifest;
  context.tuning.progress = false;
  context.tuning.frames = 3;
  context.tuning.search.max_evaluations = 40;
  return context;
}

TEST(Methods, TunedBilateralBeatsRawOnTheHeldOutSequence) {
  ScopedTempDir dir;
  const DatasetManifest manifest = WriteTestDataset(dir.path());
  const MethodContext context = Context(dir.path(), manifest);
  const MethodRegistry registry;
  std::unique_ptr<DepthMethod> raw = registry.Create("raw", context);
  std::unique_ptr<DepthMethod> bf = registry.Create("bf", context);  // tuned on P1 (sequence a)
  EXPECT_EQ(bf->Name(), "bf");
  const Json info = bf->Info();
  EXPECT_TRUE(info["tuned"].get<bool>());
  EXPECT_EQ(info["tune_folds"], "P1+P2");
  EXPECT_EQ(info["tune_samples"].size(), 3u);
  EXPECT_LT(info["objective_mm"].get<double>(), 0.5 * info["raw_objective_mm"].get<double>());
  const EvaluationResult r =
      Evaluate(dir.path(), manifest, {Fold::kTest}, {raw.get(), bf.get()}, Quiet());
  // Averaging the ±12 mm checkerboard within each plane: far below raw, holes kept.
  EXPECT_LT(*r.methods[1].metrics.rmse_m, 0.3 * *r.methods[0].metrics.rmse_m);
  EXPECT_NEAR(r.methods[1].metrics.coverage, kCoverage, 1e-12);

  // Given parameters are used as they are.
  std::unique_ptr<DepthMethod> fixed =
      registry.Create("bf:{\"sigma_color_m\": 0.05, \"sigma_space_px\": 3}", context);
  EXPECT_FALSE(fixed->Info()["tuned"].get<bool>());
  EXPECT_EQ(fixed->Info()["params"]["sigma_color_m"].get<double>(), 0.05);
}

// A few target pixels of another surface (a wall 2 m behind, where the HQ saw through a
// gap) decide a per-frame RMSE: tuned on every pixel, the search finds nothing much better
// than raw; tuned on the pixels where the LQ and the target see one surface, it removes
// the LQ's noise.
TEST(Methods, TuningLeavesOutTargetsOfAnotherSurface) {
  ScopedTempDir dir;
  const DatasetManifest manifest = WriteTestDataset(dir.path());
  for (const DatasetSample& s : manifest.samples) {
    cv::Mat target = ReadDepthMeters(dir.path() / s.target_depth, testing_dataset::kUnitM);
    for (int y = 2; y < testing_dataset::kHeight; y += 5) target.at<float>(y, 5) = 4.2f;
    WriteDepthMetersPng16(dir.path() / s.target_depth, target, testing_dataset::kUnitM, true);
  }
  MethodContext context = Context(dir.path(), manifest);
  context.tuning.gross_bound = 0.0;
  const Json every = TuneFilterMethod(FilterMethod::kBilateral, context)->Info();
  context.tuning.gross_bound = 0.3;
  const Json one_surface = TuneFilterMethod(FilterMethod::kBilateral, context)->Info();
  const double every_ratio =
      every["objective_mm"].get<double>() / every["raw_objective_mm"].get<double>();
  const double one_ratio =
      one_surface["objective_mm"].get<double>() / one_surface["raw_objective_mm"].get<double>();
  EXPECT_GT(every_ratio, 0.9) << every.dump();
  EXPECT_LT(one_ratio, 0.3) << one_surface.dump();
  EXPECT_TRUE(Contains(one_surface["objective"].get<std::string>(), "within 30 %"));
}

TEST(Methods, TuningAtHalfScaleRescalesTheSpatialSigma) {
  ScopedTempDir dir;
  const DatasetManifest manifest = WriteTestDataset(dir.path());
  MethodContext context = Context(dir.path(), manifest);
  // Automatic: about 320 pixels wide, never enlarged.
  EXPECT_DOUBLE_EQ(ResolveTuneScale(context.tuning, 640), 0.5);
  EXPECT_DOUBLE_EQ(ResolveTuneScale(context.tuning, 24), 1.0);
  EXPECT_EQ(TuneFilterMethod(FilterMethod::kBilateral, context)->Info()["tune_scale"], 1.0);
  context.tuning.scale = 0.5;
  EXPECT_DOUBLE_EQ(ResolveTuneScale(context.tuning, 24), 0.5);
  const std::vector<ValidationFrame> frames = LoadValidationFrames(
      dir.path(), manifest, {&manifest.samples[0]}, false, 0, context.tuning.scale);
  EXPECT_EQ(frames[0].depth_m.size(), cv::Size(12, 8));
  EXPECT_EQ(cv::countNonZero(frames[0].depth_m == 0.0f), 8);  // the hole column, not blended
  const Json info = TuneFilterMethod(FilterMethod::kBilateral, context)->Info();
  EXPECT_EQ(info["tune_scale"].get<double>(), 0.5);
  EXPECT_NEAR(info["params"]["sigma_space_px"].get<double>(),
              2.0 * info["params_at_tune_scale"]["sigma_space_px"].get<double>(), 1e-9);
  EXPECT_EQ(info["params"]["sigma_color_m"], info["params_at_tune_scale"]["sigma_color_m"]);
}

// --rgf-max-iterations bounds the tuned RGF's iterations (grid and descent) and is checked.
TEST(Methods, TunedRollingGuidanceKeepsItsIterationBound) {
  ScopedTempDir dir;
  const DatasetManifest manifest = WriteTestDataset(dir.path());
  MethodContext context = Context(dir.path(), manifest);
  context.tuning.rgf_max_iterations = 2;
  const Json info = TuneFilterMethod(FilterMethod::kRollingGuidance, context)->Info();
  EXPECT_LE(info["params"]["iterations"].get<int>(), 2) << info.dump();
  context.tuning.rgf_max_iterations = 17;
  EXPECT_TRUE(Contains(InputErrorMessage([&] { context.tuning.Check(); }), "--rgf-max-iterations"));
}

TEST(Methods, TuningOnAnEmptyFoldFailsClearly) {
  ScopedTempDir dir;
  const DatasetManifest manifest = WriteTestDataset(dir.path());
  MethodContext context = Context(dir.path(), manifest);
  context.tune_folds = {Fold::kP2};
  const std::string message = InputErrorMessage([&] { MethodRegistry().Create("rgf", context); });
  EXPECT_TRUE(Contains(message,
                       "tuning rgf (--tune-split; or give --params-rgf): the dataset "
                       "has no samples in P2"))
      << message;
}

TEST(Methods, RegistryTakesExtraFactoriesAndChecksSpecs) {
  MethodRegistry registry;
  std::string seen;
  registry.Register("unet", "unet:MODEL_DIR", MethodArgument::kRequired,
                    [&seen](const std::string& argument, const MethodContext&) {
                      seen = argument;
                      return MakeRawMethod();
                    });
  EXPECT_EQ(registry.UsageList(), "raw, bf[:PARAMS], jbf[:PARAMS], rgf[:PARAMS], unet:MODEL_DIR");
  registry.Create("unet:models/u1", MethodContext{});
  EXPECT_EQ(seen, "models/u1");
  EXPECT_TRUE(Contains(InputErrorMessage([&] { registry.CheckSpec("median"); }),
                       "--methods: unknown method 'median' (known: raw, bf[:PARAMS]"));
  EXPECT_TRUE(Contains(InputErrorMessage([&] { registry.CheckSpec("unet"); }),
                       "method 'unet' needs an argument: unet:MODEL_DIR"));
  EXPECT_TRUE(Contains(InputErrorMessage([&] { registry.CheckSpec("raw:x"); }),
                       "method 'raw' takes no argument"));
  EXPECT_EQ(SplitMethodList("raw, bf:{\"sigma_color_m\": 0.03, \"sigma_space_px\": 2},rgf"),
            (std::vector<std::string>{"raw", "bf:{\"sigma_color_m\": 0.03, \"sigma_space_px\": 2}",
                                      "rgf"}));
  EXPECT_TRUE(Contains(InputErrorMessage([] { SplitMethodList("raw,,bf"); }), "empty method"));
  EXPECT_TRUE(Contains(InputErrorMessage([] { SplitMethodList("raw,RAW"); }), "listed twice"));
}

TEST(Methods, CropKeepsEveryScoredPixel) {
  ScopedTempDir dir;
  DatasetManifest manifest = WriteTestDataset(dir.path());
  // Score only a 5x5 square at (6, 5).
  cv::Mat mask = cv::Mat::zeros(testing_dataset::kHeight, testing_dataset::kWidth, CV_8UC1);
  mask(cv::Rect(6, 5, 5, 5)).setTo(255);
  WriteImage(dir / manifest.samples[0].mask, mask, true);
  const std::vector<const DatasetSample*> one = {&manifest.samples[0]};
  const std::vector<ValidationFrame> full =
      LoadValidationFrames(dir.path(), manifest, one, true, 0);
  const std::vector<ValidationFrame> crop =
      LoadValidationFrames(dir.path(), manifest, one, true, 3);
  EXPECT_EQ(full[0].depth_m.size(), cv::Size(24, 16));
  EXPECT_EQ(crop[0].depth_m.size(), cv::Size(11, 11));  // the square grown by 3
  EXPECT_EQ(crop[0].guide.size(), cv::Size(11, 11));
  EXPECT_EQ(crop[0].mask.size(), cv::Size(11, 11));
  // A kernel of radius 3 (sigma_space 2 px) sees the same pixels in both.
  FilterParams params;
  params.bf.sigma_color_m = 0.05;
  EXPECT_NEAR(*FilterObjectiveM(full, params), *FilterObjectiveM(crop, params), 1e-7);
  EXPECT_LT(*FilterObjectiveM(crop, params), 0.006);
}

// Evaluated filters run on the scored region grown by a few kernel radii: the same answer
// on every scored pixel as the whole frame (exact for BF and JBF, whose kernels lie inside;
// RGF's passes reach one radius further each, and 2 radii keep it within a micrometre or
// so), and 0 outside the region.
TEST(Methods, FiltersOnTheScoredRegionMatchTheWholeFrame) {
  const int w = 120, h = 90;
  SampleImages im;
  im.lq_depth_m.create(h, w, CV_32FC1);
  im.target_depth_m.create(h, w, CV_32FC1);
  im.lq_color.create(h, w, CV_8UC3);
  im.mask = cv::Mat::zeros(h, w, CV_8UC1);
  const cv::Rect person(45, 20, 30, 50);
  im.mask(person).setTo(255);
  cv::RNG rng(7);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const bool in = person.contains(cv::Point(x, y));
      const float truth = in ? 1.5f + 0.002f * static_cast<float>(x - 45) : 2.6f;  // a slope
      im.target_depth_m.at<float>(y, x) = truth;
      im.lq_depth_m.at<float>(y, x) =
          (x + y) % 23 == 0 ? 0.0f : truth + static_cast<float>(rng.gaussian(0.015));
      im.lq_color.at<cv::Vec3b>(y, x) = in ? cv::Vec3b(40, 90, 200) : cv::Vec3b(120, 120, 120);
    }
  }
  const DatasetSample sample;
  FilterParams bf, jbf, rgf;
  bf.method = FilterMethod::kBilateral;
  bf.bf.sigma_color_m = 0.05;
  bf.bf.sigma_space_px = 4.0;
  jbf.method = FilterMethod::kJointBilateral;
  jbf.jbf.sigma_color = 30.0;
  jbf.jbf.sigma_space_px = 4.0;
  rgf.method = FilterMethod::kRollingGuidance;
  rgf.rgf.sigma_color_m = 0.04;
  rgf.rgf.sigma_space_px = 5.0;
  rgf.rgf.iterations = 6;
  EXPECT_EQ(FilterKernelRadiusPx(bf), 6);  // OpenCV's round(1.5 sigma)
  EXPECT_EQ(FilterKernelRadiusPx(rgf), 8);
  EXPECT_EQ(ScoredRegion(im, 10), cv::Rect(35, 10, 50, 70));
  EXPECT_EQ(ScoredRegion(im, 100), cv::Rect(0, 0, w, h));  // clipped to the frame
  for (const FilterParams& params : {bf, jbf, rgf}) {
    const std::string name = FilterMethodName(params.method);
    const cv::Mat whole = FilterDepth(im.lq_depth_m, im.lq_color, params);
    std::unique_ptr<DepthMethod> region = MakeFilterMethod(params, {}, 2);
    const cv::Mat out = region->Predict(im, sample);
    const cv::Rect roi = ScoredRegion(im, 2 * FilterKernelRadiusPx(params));
    EXPECT_EQ(cv::countNonZero(out), cv::countNonZero(out(roi))) << name;  // 0 outside
    cv::Mat diff;
    cv::absdiff(out, whole, diff);
    double worst = 0.0;
    cv::minMaxLoc(diff, nullptr, &worst, nullptr, nullptr, im.mask);
    EXPECT_LT(worst, params.method == FilterMethod::kRollingGuidance ? 2e-6 : 1e-6) << name;
    const std::optional<double> rmse_whole = FrameRmseM(whole, im.target_depth_m, im.mask);
    EXPECT_LT(*rmse_whole, 0.006) << name;  // the filter does its job: 15 mm of noise is gone
    EXPECT_NEAR(*FrameRmseM(out, im.target_depth_m, im.mask), *rmse_whole, 1e-7) << name;
    EXPECT_TRUE(Contains(region->Info()["region"].get<std::string>(), "2 kernel radii")) << name;
    // 0 radii: the whole frame.
    EXPECT_EQ(cv::countNonZero(MakeFilterMethod(params, {}, 0)->Predict(im, sample) != whole), 0)
        << name;
  }
}

TEST(Evaluate, CapSpreadsShortRunsOverEachSequence) {
  ScopedTempDir dir;
  const DatasetManifest manifest = WriteTestDataset(dir.path());
  const std::vector<const DatasetSample*> all = manifest.SamplesIn(ParseSplit("all"));
  std::vector<std::string> names;
  for (const DatasetSample* s : CapContiguous(all, 8, 2)) {
    names.push_back(s->sequence + std::to_string(s->lq_frame));
  }
  // a: 4 of its 6 as 2 runs, one in the middle of each half; b (frames 0 1 2 4 5): 4 of 5,
  // runs from its slices [0, 2) and [2, 5).
  EXPECT_EQ(names, (std::vector<std::string>{"a0", "a1", "a3", "a4", "b0", "b1", "b2", "b4"}));
  EXPECT_EQ(CapContiguous(all, 8, 0).size(), 8u);
  EXPECT_EQ(CapContiguous(all, 8, 0)[0]->lq_frame, 1u);  // one run from the middle of a

  RecordingMethod recorder;
  EvaluateOptions options = Quiet();
  options.max_frames = 8;
  options.run_frames = 2;
  const EvaluationResult r =
      Evaluate(dir.path(), manifest, ParseSplit("all"), {&recorder}, options);
  EXPECT_EQ(r.samples.size(), 8u);
  // Pairs a0-a1, a3-a4, b0-b1, b1-b2; b2-b4 is not consecutive (frame 3 is missing).
  EXPECT_EQ(r.consecutive_pairs, 4u);
  EXPECT_EQ(recorder.resets, (std::vector<size_t>{0, 2, 4, 7}));
}

}  // namespace
}  // namespace pairdepth
