#pragma once
// The methods `pairdepth eval` compares, made from "name" or "name:argument" strings by a
// registry: built in are raw (the LQ depth as it is) and the filter baselines bf, jbf and
// rgf (filters/), their parameters tuned on validation frames or given as JSON. Commands
// register more factories (pipeline/ adds unet:MODEL and temporal:MODELS), so eval/ never links
// LibTorch.
//
// Depth is CV_32FC1 metres, 0 = no prediction.

#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "pairdepth/dataset/dataset.h"
#include "pairdepth/eval/evaluate.h"
#include "pairdepth/filters/search.h"

namespace pairdepth {

// How a filter baseline is tuned when no parameters are given (paper section 6: the
// parameters that minimise the error against the ground truth, here the mean per-frame
// RMSE of filters/search.h on validation samples).
struct FilterTuningOptions {
  // Validation samples, spread evenly over the tuning folds (SpreadSamples).
  size_t frames = 6;
  // Each validation frame is cropped to the bounding box of its scored pixels (target and
  // mask) grown by this margin, in pixels. Pixels farther than the margin from the box
  // never reach a scored pixel through a kernel of radius <= margin, so the crop changes no
  // scored value while the kernels stay that small (round(1.5 σs) <= margin, i.e. σs <= 10
  // px for 16) and saves the time of filtering the rest. 0 = no crop.
  int crop_margin_px = 16;
  // Tune on frames resized by this factor (0 < scale <= 1; depth, target and mask by
  // nearest neighbour so no depth is blended with a hole, the guide by area), then divide
  // the spatial sigma found by it for use at full resolution. Faster by about 1/scale², at
  // some cost in how well the parameters transfer (docs/eval.md has a measurement).
  // 0 = automatic: min(1, auto_width_px / the LQ width of the first tuning sample).
  double scale = 0.0;
  int auto_width_px = 320;
  // The objective leaves out the pixels where the LQ depth and the target differ by more
  // than this x the LQ depth (0 = none left out): there the target is another surface than
  // the LQ's (background through a gap, a limb that moved), no smoothing can bring the
  // two together, and a handful of such pixels would decide the per-frame RMSE -- the
  // search would then find "no filter" best. So the filters are tuned on the pixels where
  // the LQ and the target see one surface, where the LQ's noise is what there is to remove.
  double gross_bound = 0.3;
  // The descent keeps RGF's iterations at most this (1..16; the default space's bound).
  // Each iteration is a full joint bilateral pass, so where the iteration has converged (the
  // demo's simulated takes: 8) a lower bound halves RGF's cost at no loss.
  int rgf_max_iterations = 16;
  SearchOptions search;
  bool progress = true;
  void Check() const;  // InputError naming the field
};

// Evaluated filters run on the scored region grown by this many kernel radii. BF and JBF
// outputs there equal the whole frame's from 1 radius on (a pixel's kernel lies inside);
// an RGF pass widens the reach by one radius, and 2 radii keep its values on the scored
// pixels within a micrometre of the whole frame's (per-frame RMSE equal to 0.001 mm on the
// demo's frames, docs/eval.md) at a third of the time.
inline constexpr int kDefaultFilterRegionRadii = 2;

// What a factory gets besides its argument.
struct MethodContext {
  std::filesystem::path dataset_dir;
  const DatasetManifest* manifest = nullptr;
  // The folds tuning draws from (P1+P2 by default: the validation split).
  std::vector<Fold> tune_folds = {Fold::kP1, Fold::kP2};
  FilterTuningOptions tuning;
  // The filters run on the bounding box of a sample's scored pixels (target > 0 in the
  // mask) grown by this many of their kernel radii, not on the whole frame
  // (MakeFilterMethod); 0 = whole frames.
  int filter_region_radii = kDefaultFilterRegionRadii;
};

// Makes a method from the text after "name:" ("" when there is none).
using MethodFactory = std::function<std::unique_ptr<DepthMethod>(const std::string& argument,
                                                                 const MethodContext& context)>;

enum class MethodArgument { kNone, kOptional, kRequired };

class MethodRegistry {
 public:
  // With the built-in methods raw, bf, jbf and rgf.
  MethodRegistry();

  // Adds (or replaces) the factory of `name` (lower case, no ':' or ','). `usage` is shown
  // in help and errors ("unet:MODEL_DIR").
  void Register(const std::string& name, const std::string& usage, MethodArgument argument,
                MethodFactory factory);

  // Checks a spec without building anything: a known name, and an argument where one is
  // required (none where none is taken). InputError naming `what` and the known methods.
  void CheckSpec(const std::string& spec, const std::string& what = "--methods") const;
  // Builds the method of "name" or "name:argument" (CheckSpec first).
  std::unique_ptr<DepthMethod> Create(const std::string& spec, const MethodContext& context,
                                      const std::string& what = "--methods") const;

  // "raw, bf[:PARAMS], jbf[:PARAMS], rgf[:PARAMS], unet:MODEL_DIR".
  std::string UsageList() const;

 private:
  struct Entry {
    std::string usage;
    MethodArgument argument = MethodArgument::kNone;
    MethodFactory factory;
  };
  std::vector<std::string> order_;
  std::map<std::string, Entry> entries_;
};

// Splits a --methods list on the commas outside braces and brackets, so an inline JSON
// argument ("bf:{\"sigma_color_m\": 0.03, \"sigma_space_px\": 2}") stays whole. Empty items
// and repeated specs are an InputError naming `what`.
std::vector<std::string> SplitMethodList(const std::string& list,
                                         const std::string& what = "--methods");

// The LQ depth as it is.
std::unique_ptr<DepthMethod> MakeRawMethod();

// A filter baseline with fixed parameters (the JBF guide is the sample's LQ colour, which
// the dataset stores in the LQ depth view). `info` goes into the report. With
// region_radii > 0 it filters only ScoredRegion(images, region_radii x its kernel radius)
// and answers 0 outside it (so the report pictures it there only); 0 = whole frames.
std::unique_ptr<DepthMethod> MakeFilterMethod(const FilterParams& params, Json info = {},
                                              int region_radii = 0);

// The bounding box of the sample's scored pixels (target > 0, in the mask when there is
// one) grown by `margin_px` and clipped to the frame; an empty rect when nothing is scored.
cv::Rect ScoredRegion(const SampleImages& images, int margin_px);

// The validation frames of `samples` (cropped, then resized by `scale`, as
// FilterTuningOptions says) for the search; with gross_bound > 0 their masks leave out the
// pixels where the LQ and the target differ by more than gross_bound x the LQ depth.
std::vector<ValidationFrame> LoadValidationFrames(const std::filesystem::path& dataset_dir,
                                                  const DatasetManifest& manifest,
                                                  const std::vector<const DatasetSample*>& samples,
                                                  bool with_guide, int crop_margin_px,
                                                  double scale = 1.0, double gross_bound = 0.0);

// The scale FilterTuningOptions::scale resolves to for frames `width` pixels wide.
double ResolveTuneScale(const FilterTuningOptions& tuning, int width);

// Tunes `method` on `tuning.frames` samples of the context's tuning folds and returns the
// filter method with the best parameters; its Info() holds the parameters and the search
// summary. InputError when the tuning folds are empty (naming the folds present).
std::unique_ptr<DepthMethod> TuneFilterMethod(FilterMethod method, const MethodContext& context);

}  // namespace pairdepth
