#include "pairdepth/filters/filters.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <opencv2/ximgproc/edge_filter.hpp>
#include <sstream>
#include <vector>

#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"

namespace pairdepth {
namespace {

constexpr int kBorder = cv::BORDER_REFLECT_101;

// The depth of one frame prepared for normalised filtering.
struct DepthLayers {
  size_t valid_count = 0;
  // Mean valid depth: depth is filtered as an offset from it, so that the float sums in
  // OpenCV stay small (a 2 m plane with 1 mm noise is summed as ±1 mm, not as 2 m).
  float ref_m = 0.0f;
  float min_m = 0.0f, max_m = 0.0f;  // valid depth range
  // CV_32FC3: ((D − ref)·v, v, 0). OpenCV's joint bilateral filter takes 1- or 3-channel
  // sources and applies the same weights to every channel, so one call yields both the
  // numerator and the denominator of the normalised convolution. The third channel is
  // padding (2-channel sources are not supported).
  cv::Mat packed;
  // CV_32FC1: D with holes set to ref. Used as a guide: guide values at holes never
  // matter (holes carry no weight in the sums, and their own output is 0), but a 0 there
  // would stretch the range of OpenCV's exp lookup table (minMaxLoc of the guide, 4096
  // bins) from [min, max] to [0, max] and coarsen its bins.
  cv::Mat filled;
};

void CheckDepthImage(const cv::Mat& depth_m) {
  THROW_CHECK(!depth_m.empty());
  THROW_CHECK_EQ(depth_m.type(), CV_32FC1);
}

DepthLayers MakeLayers(const cv::Mat& depth_m) {
  CheckDepthImage(depth_m);
  DepthLayers layers;
  double sum = 0.0;
  float lo = std::numeric_limits<float>::max(), hi = 0.0f;
  for (int y = 0; y < depth_m.rows; ++y) {
    const float* d = depth_m.ptr<float>(y);
    for (int x = 0; x < depth_m.cols; ++x) {
      if (d[x] > 0.0f) {
        sum += d[x];
        lo = std::min(lo, d[x]);
        hi = std::max(hi, d[x]);
        ++layers.valid_count;
      }
    }
  }
  if (layers.valid_count == 0) return layers;
  layers.ref_m = static_cast<float>(sum / static_cast<double>(layers.valid_count));
  layers.min_m = lo;
  layers.max_m = hi;
  layers.packed.create(depth_m.size(), CV_32FC3);
  layers.filled.create(depth_m.size(), CV_32FC1);
  for (int y = 0; y < depth_m.rows; ++y) {
    const float* d = depth_m.ptr<float>(y);
    cv::Vec3f* p = layers.packed.ptr<cv::Vec3f>(y);
    float* f = layers.filled.ptr<float>(y);
    for (int x = 0; x < depth_m.cols; ++x) {
      const bool valid = d[x] > 0.0f;
      p[x] = valid ? cv::Vec3f(d[x] - layers.ref_m, 1.0f, 0.0f) : cv::Vec3f(0.0f, 0.0f, 0.0f);
      f[x] = valid ? d[x] : layers.ref_m;
    }
  }
  return layers;
}

// One normalised joint bilateral pass: OpenCV's jointBilateralFilter with `joint` as the
// guide over the packed layers, then numerator / denominator. Holes get `hole_value`.
// The result lies within the valid depth range: each output is a weighted mean of
// valid depths (the clamp only guards against float rounding).
cv::Mat NormalisedJointBilateral(const cv::Mat& joint, const cv::Mat& depth_m,
                                 const DepthLayers& layers, int diameter, double sigma_color,
                                 double sigma_space, float hole_value) {
  cv::Mat sums;
  cv::ximgproc::jointBilateralFilter(joint, layers.packed, sums, diameter, sigma_color, sigma_space,
                                     kBorder);
  cv::Mat out(depth_m.size(), CV_32FC1);
  for (int y = 0; y < depth_m.rows; ++y) {
    const float* d = depth_m.ptr<float>(y);
    const cv::Vec3f* s = sums.ptr<cv::Vec3f>(y);
    float* o = out.ptr<float>(y);
    for (int x = 0; x < depth_m.cols; ++x) {
      if (d[x] > 0.0f && s[x][1] > 0.0f) {
        o[x] = std::clamp(layers.ref_m + s[x][0] / s[x][1], layers.min_m, layers.max_m);
      } else {
        // A valid pixel always has weight (its own, exp(0) = 1) in the denominator; a
        // zero denominator can only come from a hole.
        o[x] = d[x] > 0.0f ? d[x] : hole_value;
      }
    }
  }
  return out;
}

std::string Lower(std::string text) {
  for (char& c : text) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return text;
}

// "" or "<key>: <problem>" for the first bad parameter.
std::string DiameterProblem(int diameter) {
  if (diameter == 0 || (diameter >= 3 && diameter <= 151 && diameter % 2 == 1)) return "";
  return "diameter: must be 0 (from sigma_space_px) or an odd number in [3, 151], got " +
         std::to_string(diameter);
}

std::string SigmaProblem(const std::string& key, double value, double max_value) {
  if (std::isfinite(value) && value > 0.0 && value <= max_value) return "";
  std::ostringstream out;
  out << key << ": must be a positive number <= " << max_value << ", got " << value;
  return out.str();
}

std::string ParamsProblem(const FilterParams& p) {
  std::string problem;
  auto first = [&problem](const std::string& candidate) {
    if (problem.empty()) problem = candidate;
  };
  switch (p.method) {
    case FilterMethod::kBilateral:
      first(DiameterProblem(p.bf.diameter));
      first(SigmaProblem("sigma_color_m", p.bf.sigma_color_m, 100.0));
      first(SigmaProblem("sigma_space_px", p.bf.sigma_space_px, 50.0));
      break;
    case FilterMethod::kJointBilateral:
      first(DiameterProblem(p.jbf.diameter));
      first(SigmaProblem("sigma_color", p.jbf.sigma_color, 1e5));
      first(SigmaProblem("sigma_space_px", p.jbf.sigma_space_px, 50.0));
      break;
    case FilterMethod::kRollingGuidance:
      first(DiameterProblem(p.rgf.diameter));
      first(SigmaProblem("sigma_color_m", p.rgf.sigma_color_m, 100.0));
      first(SigmaProblem("sigma_space_px", p.rgf.sigma_space_px, 50.0));
      if (p.rgf.iterations < 1 || p.rgf.iterations > 32) {
        first("iterations: must be an integer in [1, 32], got " + std::to_string(p.rgf.iterations));
      }
      break;
  }
  return problem;
}

std::vector<std::string> ParamKeys(FilterMethod method) {
  switch (method) {
    case FilterMethod::kBilateral:
      return {"diameter", "sigma_color_m", "sigma_space_px"};
    case FilterMethod::kJointBilateral:
      return {"diameter", "sigma_color", "sigma_space_px"};
    case FilterMethod::kRollingGuidance:
      return {"diameter", "sigma_color_m", "sigma_space_px", "iterations"};
  }
  return {};
}

}  // namespace

std::string FilterMethodName(FilterMethod method) {
  switch (method) {
    case FilterMethod::kBilateral:
      return "bf";
    case FilterMethod::kJointBilateral:
      return "jbf";
    case FilterMethod::kRollingGuidance:
      return "rgf";
  }
  return "?";
}

FilterMethod ParseFilterMethod(const std::string& name, const std::string& what) {
  const std::string lower = Lower(name);
  if (lower == "bf") return FilterMethod::kBilateral;
  if (lower == "jbf") return FilterMethod::kJointBilateral;
  if (lower == "rgf") return FilterMethod::kRollingGuidance;
  THROW_INPUT_ERROR << what << ": unknown filter method '" << name << "' (expected bf, jbf or rgf)";
}

bool FilterMethodNeedsGuide(FilterMethod method) { return method == FilterMethod::kJointBilateral; }

void FilterParams::Check() const {
  const std::string problem = ParamsProblem(*this);
  if (!problem.empty()) {
    THROW_INPUT_ERROR << FilterMethodName(method) << " parameters: " << problem;
  }
}

// BF goes through ximgproc::jointBilateralFilter with the depth as its own guide rather
// than through cv::bilateralFilter: bilateralFilter takes its range weights from the image
// it filters, so the numerator (D·v) and denominator (v) images of the normalised
// convolution would get different weights. With an explicit guide both share one set of
// weights and the result is the bilateral filter of the valid pixels alone. (The guide is
// a separate buffer: jointBilateralFilter falls back to bilateralFilter when guide and
// source share data.)
cv::Mat BilateralFilterDepth(const cv::Mat& depth_m, const BilateralParams& params) {
  FilterParams all;
  all.method = FilterMethod::kBilateral;
  all.bf = params;
  all.Check();
  const DepthLayers layers = MakeLayers(depth_m);
  if (layers.valid_count == 0) return cv::Mat::zeros(depth_m.size(), CV_32FC1);
  return NormalisedJointBilateral(layers.filled, depth_m, layers, params.diameter,
                                  params.sigma_color_m, params.sigma_space_px, 0.0f);
}

cv::Mat JointBilateralFilterDepth(const cv::Mat& depth_m, const cv::Mat& guide,
                                  const JointBilateralParams& params) {
  FilterParams all;
  all.method = FilterMethod::kJointBilateral;
  all.jbf = params;
  all.Check();
  CheckDepthImage(depth_m);
  THROW_CHECK_MSG(!guide.empty(), "jbf needs a guide image");
  THROW_CHECK_MSG(guide.type() == CV_8UC3 || guide.type() == CV_8UC1,
                  "the guide must be CV_8UC3 or CV_8UC1");
  THROW_CHECK_EQ(guide.size(), depth_m.size());
  const DepthLayers layers = MakeLayers(depth_m);
  if (layers.valid_count == 0) return cv::Mat::zeros(depth_m.size(), CV_32FC1);
  // jointBilateralFilter needs guide and source of the same depth (CV_8U or CV_32F); the
  // 8-bit levels are kept as float values, so sigma_color stays in 0..255 units.
  cv::Mat guide_f;
  guide.convertTo(guide_f, CV_32F);
  return NormalisedJointBilateral(guide_f, depth_m, layers, params.diameter, params.sigma_color,
                                  params.sigma_space_px, 0.0f);
}

// OpenCV's ximgproc::rollingGuidanceFilter runs J_t = jointBilateralFilter(J_{t-1}, src)
// from J_0 = src on the raw image, so the zeros of the holes enter every iteration (as
// source values and as guide values). The same iteration is written here around the
// hole-aware joint bilateral pass: each step is OpenCV's filter, only normalised.
cv::Mat RollingGuidanceFilterDepth(const cv::Mat& depth_m, const RollingGuidanceParams& params) {
  FilterParams all;
  all.method = FilterMethod::kRollingGuidance;
  all.rgf = params;
  all.Check();
  const DepthLayers layers = MakeLayers(depth_m);
  if (layers.valid_count == 0) return cv::Mat::zeros(depth_m.size(), CV_32FC1);
  cv::Mat guide = layers.filled;
  for (int i = 0; i < params.iterations; ++i) {
    // Holes of the intermediate guides take ref, as in layers.filled.
    guide = NormalisedJointBilateral(guide, depth_m, layers, params.diameter, params.sigma_color_m,
                                     params.sigma_space_px, layers.ref_m);
  }
  cv::Mat out = guide;
  out.setTo(0.0f, depth_m <= 0.0f);
  return out;
}

int FilterKernelRadiusPx(const FilterParams& params) {
  int diameter = 0;
  double sigma_space_px = 0.0;
  switch (params.method) {
    case FilterMethod::kBilateral:
      diameter = params.bf.diameter;
      sigma_space_px = params.bf.sigma_space_px;
      break;
    case FilterMethod::kJointBilateral:
      diameter = params.jbf.diameter;
      sigma_space_px = params.jbf.sigma_space_px;
      break;
    case FilterMethod::kRollingGuidance:
      diameter = params.rgf.diameter;
      sigma_space_px = params.rgf.sigma_space_px;
      break;
  }
  // OpenCV's jointBilateralFilter: radius d / 2, or cvRound(1.5 sigma_space) for d <= 0.
  return std::max(1, diameter > 0 ? diameter / 2 : cvRound(1.5 * sigma_space_px));
}

cv::Mat FilterDepth(const cv::Mat& depth_m, const cv::Mat& guide, const FilterParams& params) {
  params.Check();
  switch (params.method) {
    case FilterMethod::kBilateral:
      return BilateralFilterDepth(depth_m, params.bf);
    case FilterMethod::kJointBilateral:
      return JointBilateralFilterDepth(depth_m, guide, params.jbf);
    case FilterMethod::kRollingGuidance:
      return RollingGuidanceFilterDepth(depth_m, params.rgf);
  }
  THROW_CHECK_MSG(false, "unknown filter method");
  return {};
}

Json FilterParamsToJson(const FilterParams& params) {
  Json json = {{"method", FilterMethodName(params.method)}};
  switch (params.method) {
    case FilterMethod::kBilateral:
      json["diameter"] = params.bf.diameter;
      json["sigma_color_m"] = params.bf.sigma_color_m;
      json["sigma_space_px"] = params.bf.sigma_space_px;
      break;
    case FilterMethod::kJointBilateral:
      json["diameter"] = params.jbf.diameter;
      json["sigma_color"] = params.jbf.sigma_color;
      json["sigma_space_px"] = params.jbf.sigma_space_px;
      break;
    case FilterMethod::kRollingGuidance:
      json["diameter"] = params.rgf.diameter;
      json["sigma_color_m"] = params.rgf.sigma_color_m;
      json["sigma_space_px"] = params.rgf.sigma_space_px;
      json["iterations"] = params.rgf.iterations;
      break;
  }
  return json;
}

FilterParams ParseFilterParamsJson(const Json& json, const std::string& name,
                                   std::optional<FilterMethod> method) {
  const JsonField root(name, &json);
  if (!json.is_object()) root.Fail("filter parameters must be a JSON object");
  FilterParams params;
  if (root.Has("method")) {
    const FilterMethod named = ParseFilterMethod(root["method"].String(), name + ": method");
    if (method && named != *method) {
      root["method"].Fail("'" + FilterMethodName(named) +
                          "' does not match the requested method '" + FilterMethodName(*method) +
                          "'");
    }
    params.method = named;
  } else if (method) {
    params.method = *method;
  } else {
    root["method"];  // throws "missing field"
  }
  const std::vector<std::string> keys = ParamKeys(params.method);
  for (const auto& item : json.items()) {
    if (item.key() == "method") continue;
    if (std::find(keys.begin(), keys.end(), item.key()) == keys.end()) {
      std::string expected;
      for (const std::string& key : keys) expected += (expected.empty() ? "" : ", ") + key;
      THROW_INPUT_ERROR << name << ": unknown parameter \"" << item.key() << "\" for "
                        << FilterMethodName(params.method) << " (expected " << expected << ")";
    }
  }
  auto get_double = [&](const std::string& key, double* value) {
    if (root.Has(key)) *value = root[key].FiniteDouble();
  };
  auto get_int = [&](const std::string& key, int* value) {
    if (!root.Has(key)) return;
    const long long v = root[key].Integer();
    if (v < -1000000 || v > 1000000) root[key].Fail("integer out of range");
    *value = static_cast<int>(v);
  };
  switch (params.method) {
    case FilterMethod::kBilateral:
      get_int("diameter", &params.bf.diameter);
      get_double("sigma_color_m", &params.bf.sigma_color_m);
      get_double("sigma_space_px", &params.bf.sigma_space_px);
      break;
    case FilterMethod::kJointBilateral:
      get_int("diameter", &params.jbf.diameter);
      get_double("sigma_color", &params.jbf.sigma_color);
      get_double("sigma_space_px", &params.jbf.sigma_space_px);
      break;
    case FilterMethod::kRollingGuidance:
      get_int("diameter", &params.rgf.diameter);
      get_double("sigma_color_m", &params.rgf.sigma_color_m);
      get_double("sigma_space_px", &params.rgf.sigma_space_px);
      get_int("iterations", &params.rgf.iterations);
      break;
  }
  const std::string problem = ParamsProblem(params);
  if (!problem.empty()) THROW_INPUT_ERROR << name << ": " << problem;
  return params;
}

FilterParams LoadFilterParams(const std::string& file_or_inline, FilterMethod method) {
  const size_t start = file_or_inline.find_first_not_of(" \t\r\n");
  if (start == std::string::npos) {
    FilterParams params;
    params.method = method;
    return params;
  }
  if (file_or_inline[start] == '{') {
    return ParseFilterParamsJson(ParseJson(file_or_inline, "--params"), "--params", method);
  }
  const Json json = ReadJsonFile(file_or_inline);
  // A search result file ({"params": {...}, "objective_m": ...}) gives its best parameters.
  if (json.is_object() && json.contains("params") && json["params"].is_object()) {
    return ParseFilterParamsJson(json["params"], file_or_inline + ": params", method);
  }
  return ParseFilterParamsJson(json, file_or_inline, method);
}

}  // namespace pairdepth
