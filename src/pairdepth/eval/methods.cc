#include "pairdepth/eval/methods.h"

#include <opencv2/imgproc.hpp>

#include "pairdepth/util/check.h"
#include "pairdepth/util/parallel.h"
#include "pairdepth/util/strings.h"

namespace pairdepth {
namespace {

class RawMethod : public DepthMethod {
 public:
  std::string Name() const override { return "raw"; }
  cv::Mat Predict(const SampleImages& images, const DatasetSample&) override {
    return images.lq_depth_m;
  }
  bool Concurrent() const override { return true; }
  Json Info() const override { return Json{{"description", "the LQ depth as it is"}}; }
};

class FilterDepthMethod : public DepthMethod {
 public:
  FilterDepthMethod(const FilterParams& params, Json info, int region_radii)
      : params_(params), info_(std::move(info)), region_radii_(region_radii) {
    params_.Check();
    THROW_CHECK_GE(region_radii_, 0);
    if (info_.is_null()) info_ = Json::object();
    info_["params"] = FilterParamsToJson(params_);
    if (region_radii_ > 0) {
      info_["region"] = "the scored pixels' bounding box grown by " +
                        std::to_string(region_radii_) + " kernel radii (" +
                        std::to_string(MarginPx()) + " px)";
    }
  }
  std::string Name() const override { return FilterMethodName(params_.method); }
  cv::Mat Predict(const SampleImages& images, const DatasetSample&) override {
    if (region_radii_ == 0) {
      return Filter(images, cv::Rect(0, 0, images.lq_depth_m.cols, images.lq_depth_m.rows));
    }
    cv::Mat out = cv::Mat::zeros(images.lq_depth_m.size(), CV_32FC1);
    const cv::Rect roi = ScoredRegion(images, MarginPx());
    if (roi.area() > 0) Filter(images, roi).copyTo(out(roi));
    return out;
  }
  bool Concurrent() const override { return true; }
  Json Info() const override { return info_; }

 private:
  int MarginPx() const { return region_radii_ * FilterKernelRadiusPx(params_); }
  // The filter of `roi` of the sample.
  cv::Mat Filter(const SampleImages& images, const cv::Rect& roi) const {
    const bool guided = FilterMethodNeedsGuide(params_.method);
    return FilterDepth(images.lq_depth_m(roi), guided ? images.lq_color(roi) : cv::Mat(), params_);
  }

  FilterParams params_;
  Json info_;
  int region_radii_ = 0;
};

std::string SampleLabel(const DatasetSample& s) {
  return s.sequence + "#" + std::to_string(s.lq_index);
}

}  // namespace

void FilterTuningOptions::Check() const {
  if (frames == 0) THROW_INPUT_ERROR << "tune frames: must be at least 1";
  if (crop_margin_px < 0) {
    THROW_INPUT_ERROR << "tune crop margin: must be >= 0, got " << crop_margin_px;
  }
  if (!(scale >= 0.0 && scale <= 1.0)) {
    THROW_INPUT_ERROR << "tune scale: must be in (0, 1] or 0 (automatic), got " << scale;
  }
  if (!(gross_bound >= 0.0 && gross_bound <= 10.0)) {
    THROW_INPUT_ERROR << "tune gross bound: must be in [0, 10] (0 = off), got " << gross_bound;
  }
  if (rgf_max_iterations < 1 || rgf_max_iterations > 16) {
    THROW_INPUT_ERROR << "--rgf-max-iterations: must be in [1, 16], got " << rgf_max_iterations;
  }
  if (auto_width_px < 16) {
    THROW_INPUT_ERROR << "tune auto width: must be >= 16 pixels, got " << auto_width_px;
  }
  search.Check();
}

MethodRegistry::MethodRegistry() {
  Register("raw", "raw", MethodArgument::kNone,
           [](const std::string&, const MethodContext&) { return MakeRawMethod(); });
  for (const FilterMethod method :
       {FilterMethod::kBilateral, FilterMethod::kJointBilateral, FilterMethod::kRollingGuidance}) {
    const std::string name = FilterMethodName(method);
    Register(name, name + "[:PARAMS]", MethodArgument::kOptional,
             [method, name](const std::string& argument, const MethodContext& context) {
               if (argument.empty()) return TuneFilterMethod(method, context);
               const FilterParams params = LoadFilterParams(argument, method);
               return MakeFilterMethod(params, Json{{"tuned", false}, {"source", argument}},
                                       context.filter_region_radii);
             });
  }
}

void MethodRegistry::Register(const std::string& name, const std::string& usage,
                              MethodArgument argument, MethodFactory factory) {
  THROW_CHECK(!name.empty() && name == ToLower(name));
  THROW_CHECK(name.find_first_of(":,") == std::string::npos);
  THROW_CHECK(factory);
  if (entries_.find(name) == entries_.end()) order_.push_back(name);
  entries_[name] = Entry{usage, argument, std::move(factory)};
}

std::string MethodRegistry::UsageList() const {
  std::string text;
  for (const std::string& name : order_) {
    text += (text.empty() ? "" : ", ") + entries_.at(name).usage;
  }
  return text;
}

void MethodRegistry::CheckSpec(const std::string& spec, const std::string& what) const {
  const size_t colon = spec.find(':');
  const std::string name = ToLower(std::string(Trim(spec.substr(0, colon))));
  const auto it = entries_.find(name);
  if (it == entries_.end()) {
    THROW_INPUT_ERROR << what << ": unknown method '" << spec.substr(0, colon)
                      << "' (known: " << UsageList() << ")";
  }
  const bool has_argument = colon != std::string::npos;
  if (it->second.argument == MethodArgument::kRequired &&
      (!has_argument || Trim(spec.substr(colon + 1)).empty())) {
    THROW_INPUT_ERROR << what << ": method '" << name
                      << "' needs an argument: " << it->second.usage;
  }
  if (it->second.argument == MethodArgument::kNone && has_argument) {
    THROW_INPUT_ERROR << what << ": method '" << name << "' takes no argument, got '" << spec
                      << "'";
  }
}

std::unique_ptr<DepthMethod> MethodRegistry::Create(const std::string& spec,
                                                    const MethodContext& context,
                                                    const std::string& what) const {
  CheckSpec(spec, what);
  const size_t colon = spec.find(':');
  const std::string name = ToLower(std::string(Trim(spec.substr(0, colon))));
  const std::string argument =
      colon == std::string::npos ? "" : std::string(Trim(spec.substr(colon + 1)));
  std::unique_ptr<DepthMethod> method = entries_.at(name).factory(argument, context);
  THROW_CHECK_NOTNULL(method.get());
  return method;
}

std::vector<std::string> SplitMethodList(const std::string& list, const std::string& what) {
  std::vector<std::string> items;
  std::string current;
  int depth = 0;
  auto flush = [&]() {
    const std::string item(Trim(current));
    if (item.empty()) THROW_INPUT_ERROR << what << ": empty method name in '" << list << "'";
    for (const std::string& other : items) {
      if (ToLower(other) == ToLower(item)) {
        THROW_INPUT_ERROR << what << ": method '" << item << "' is listed twice";
      }
    }
    items.push_back(item);
    current.clear();
  };
  for (const char c : list) {
    if (c == '{' || c == '[') ++depth;
    if (c == '}' || c == ']') depth = std::max(0, depth - 1);
    if (c == ',' && depth == 0) {
      flush();
    } else {
      current += c;
    }
  }
  flush();
  return items;
}

std::unique_ptr<DepthMethod> MakeRawMethod() { return std::make_unique<RawMethod>(); }

std::unique_ptr<DepthMethod> MakeFilterMethod(const FilterParams& params, Json info,
                                              int region_radii) {
  return std::make_unique<FilterDepthMethod>(params, std::move(info), region_radii);
}

cv::Rect ScoredRegion(const SampleImages& images, int margin_px) {
  THROW_CHECK_GE(margin_px, 0);
  cv::Mat scored = images.target_depth_m > 0.0f;
  if (!images.mask.empty()) scored &= images.mask > 0;
  const cv::Rect box = cv::boundingRect(scored);
  if (box.area() == 0) return {};
  const cv::Rect grown(box.x - margin_px, box.y - margin_px, box.width + 2 * margin_px,
                       box.height + 2 * margin_px);
  return grown & cv::Rect(0, 0, scored.cols, scored.rows);
}

std::vector<ValidationFrame> LoadValidationFrames(const std::filesystem::path& dataset_dir,
                                                  const DatasetManifest& manifest,
                                                  const std::vector<const DatasetSample*>& samples,
                                                  bool with_guide, int crop_margin_px, double scale,
                                                  double gross_bound) {
  THROW_CHECK(scale > 0.0 && scale <= 1.0);
  THROW_CHECK(gross_bound >= 0.0);
  std::vector<ValidationFrame> frames(samples.size());
  ParallelFor(0, samples.size(), [&](size_t i) {
    const SampleImages im = LoadSample(dataset_dir, manifest, *samples[i]);
    cv::Rect roi(0, 0, im.target_depth_m.cols, im.target_depth_m.rows);
    if (crop_margin_px > 0) {
      const cv::Rect scored = ScoredRegion(im, crop_margin_px);
      if (scored.area() > 0) roi = scored;
    }
    ValidationFrame& f = frames[i];
    f.depth_m = im.lq_depth_m(roi).clone();
    f.target_m = im.target_depth_m(roi).clone();
    f.mask = im.mask.empty() ? cv::Mat() : im.mask(roi).clone();
    if (gross_bound > 0.0) {
      cv::Mat off;
      cv::absdiff(f.depth_m, f.target_m, off);
      const cv::Mat other_surface =
          (f.depth_m > 0.0f) & (f.target_m > 0.0f) & (off > f.depth_m * gross_bound);
      if (f.mask.empty()) f.mask = cv::Mat(f.depth_m.size(), CV_8UC1, cv::Scalar(255));
      f.mask.setTo(0, other_surface);
    }
    if (with_guide) f.guide = im.lq_color(roi).clone();
    if (scale < 1.0) {
      const cv::Size size(std::max(1, static_cast<int>(std::lround(roi.width * scale))),
                          std::max(1, static_cast<int>(std::lround(roi.height * scale))));
      for (cv::Mat* image : {&f.depth_m, &f.target_m, &f.mask}) {
        if (!image->empty()) cv::resize(*image, *image, size, 0, 0, cv::INTER_NEAREST);
      }
      if (!f.guide.empty()) cv::resize(f.guide, f.guide, size, 0, 0, cv::INTER_AREA);
    }
  });
  return frames;
}

double ResolveTuneScale(const FilterTuningOptions& tuning, int width) {
  if (tuning.scale > 0.0) return tuning.scale;
  THROW_CHECK_GT(width, 0);
  return std::min(1.0, static_cast<double>(tuning.auto_width_px) / width);
}

std::unique_ptr<DepthMethod> TuneFilterMethod(FilterMethod method, const MethodContext& context) {
  THROW_CHECK_NOTNULL(context.manifest);
  context.tuning.Check();
  const std::string name = FilterMethodName(method);
  const std::vector<const DatasetSample*> pool =
      SelectSamples(*context.manifest, context.tune_folds,
                    "tuning " + name + " (--tune-split; or give --params-" + name + ")");
  const std::vector<const DatasetSample*> samples = SpreadSamples(pool, context.tuning.frames);
  const double scale = ResolveTuneScale(
      context.tuning, context.manifest->Sequence(samples.front()->sequence).lq_camera.width);
  const std::vector<ValidationFrame> frames = LoadValidationFrames(
      context.dataset_dir, *context.manifest, samples, FilterMethodNeedsGuide(method),
      context.tuning.crop_margin_px, scale, context.tuning.gross_bound);
  FilterSearchOptions search;
  search.base.method = method;
  search.space = DefaultFilterSearchSpace(method);
  for (SearchDimension& d : search.space) {
    if (method == FilterMethod::kRollingGuidance && d.key == "iterations") {
      d.max_value = context.tuning.rgf_max_iterations;
      for (double& g : d.grid) g = std::min(g, d.max_value);
    }
  }
  search.search = context.tuning.search;
  search.progress = context.tuning.progress;
  const FilterSearchResult result = SearchFilterParams(frames, search);
  // Spatial sigmas found on resized frames, in full-resolution pixels.
  FilterParams params = result.params;
  const double to_full = 1.0 / scale;
  params.bf.sigma_space_px = std::min(50.0, params.bf.sigma_space_px * to_full);
  params.jbf.sigma_space_px = std::min(50.0, params.jbf.sigma_space_px * to_full);
  params.rgf.sigma_space_px = std::min(50.0, params.rgf.sigma_space_px * to_full);
  Json used = Json::array();
  for (const DatasetSample* s : samples) used.push_back(SampleLabel(*s));
  size_t pixels = 0;
  for (const ValidationFrame& f : frames) pixels += f.depth_m.total();
  Json info{
      {"tuned", true},
      {"tune_folds", FoldsText(context.tune_folds)},
      {"tune_samples", used},
      {"tune_pixels_per_frame", frames.empty() ? 0 : pixels / frames.size()},
      {"tune_scale", scale},
      {"objective", context.tuning.gross_bound > 0.0
                        ? "mean per-frame RMSE over the LQ's pixels whose target is within " +
                              FormatDouble(100 * context.tuning.gross_bound) +
                              " % of the LQ depth (pixels where the target is another surface left "
                              "out)"
                        : std::string("mean per-frame RMSE over the LQ's pixels with a target")},
      {"objective_mm", result.objective_m * 1e3},
      {"raw_objective_mm", result.raw_objective_m * 1e3},
      {"evaluations", result.trace.size()},
      {"tune_s", result.elapsed_s}};
  if (scale < 1.0) info["params_at_tune_scale"] = FilterParamsToJson(result.params);
  return MakeFilterMethod(params, std::move(info), context.filter_region_radii);
}

}  // namespace pairdepth
