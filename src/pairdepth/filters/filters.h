#pragma once
// The classic edge-preserving filters the paper compares against (section 6, Table 1):
// bilateral (BF, Tomasi & Manduchi 1998), colour-guided joint bilateral (JBF, Kopf et al.
// 2007) and rolling guidance (RGF, Zhang et al. 2014), from OpenCV (ximgproc), made
// hole-aware.
//
// All depth here is CV_32FC1 metres, NaN-free, 0 = no measurement.
//
// Holes. OpenCV's filters treat 0 as a depth like any other: a valid pixel next to a hole
// is averaged with zeros (pulled towards the camera) and a hole is filled with a blend of
// its neighbours and 0. Here every filter is a normalised convolution: with the
// weights w(p, q) of the method (spatial Gaussian × range Gaussian on the method's guide),
//   out(p) = Σ_q w(p,q) v(q) D(q) / Σ_q w(p,q) v(q)    for valid p (v = 1 where D > 0),
//   out(p) = 0                                         for holes.
// So holes never contribute, valid pixels stay valid, holes stay holes, and a constant
// plane is returned unchanged whatever the holes. Depth is filtered as an offset from the
// frame's mean valid depth, which keeps float rounding far below 1 µm.
//
// Kernel (OpenCV's convention): a disc of radius r = diameter / 2, or round(1.5 ·
// sigma_space_px) when diameter is 0 (at least 1); spatial weight exp(−|p−q|² / 2σs²);
// range weight exp(−Δ² / 2σc²), where Δ is the guide difference (for a 3-channel guide
// OpenCV uses the L1 sum over the channels). Borders reflect (BORDER_REFLECT_101).

#include <opencv2/core.hpp>
#include <optional>
#include <string>

#include "pairdepth/util/json.h"

namespace pairdepth {

enum class FilterMethod {
  kBilateral,        // "bf": range weight on the depth itself
  kJointBilateral,   // "jbf": range weight on a colour guide registered to the depth
  kRollingGuidance,  // "rgf": bilateral iterations, each guided by the previous result
};

// "bf", "jbf", "rgf".
std::string FilterMethodName(FilterMethod method);
// Parses "bf", "jbf" or "rgf" (case-insensitive); throws InputError naming `what` (e.g.
// "--method") and the accepted names otherwise.
FilterMethod ParseFilterMethod(const std::string& name, const std::string& what = "method");
// Whether the method needs a guide image (JBF).
bool FilterMethodNeedsGuide(FilterMethod method);

struct BilateralParams {
  // Kernel diameter in pixels: 0 = from sigma_space_px (OpenCV's round(1.5 σ) radius), else
  // an odd number >= 3.
  int diameter = 0;
  // Range sigma, metres of depth difference.
  double sigma_color_m = 0.02;
  // Spatial sigma, pixels.
  double sigma_space_px = 2.0;
};

struct JointBilateralParams {
  int diameter = 0;  // as BilateralParams::diameter
  // Range sigma on the guide, in 8-bit intensity levels (0..255). For a colour guide the
  // difference is the L1 sum over B, G and R (OpenCV's definition), so a grey step of 10
  // levels counts 30.
  double sigma_color = 20.0;
  double sigma_space_px = 2.0;
};

struct RollingGuidanceParams {
  int diameter = 0;  // as BilateralParams::diameter
  // Range sigma, metres of depth difference between guide values.
  double sigma_color_m = 0.02;
  double sigma_space_px = 2.0;
  // Joint bilateral iterations; the first is guided by the input depth itself (OpenCV's
  // rollingGuidanceFilter: J0 = input, J_t = JBF(guide J_{t-1}, input)), so 1 iteration
  // is the bilateral filter.
  int iterations = 4;
};

// One method and its parameters (only the struct of `method` is used).
struct FilterParams {
  FilterMethod method = FilterMethod::kBilateral;
  BilateralParams bf;
  JointBilateralParams jbf;
  RollingGuidanceParams rgf;

  // Throws InputError "<field>: <problem>" for a bad value of the method's parameters:
  // sigmas positive and finite (space <= 50 px), diameter 0 or odd in [3, 151],
  // iterations in [1, 32].
  void Check() const;
};

// Hole-aware bilateral filter of `depth_m` (CV_32FC1). Returns CV_32FC1, 0 where the
// input is 0.
cv::Mat BilateralFilterDepth(const cv::Mat& depth_m, const BilateralParams& params);

// Hole-aware joint bilateral filter of `depth_m` guided by `guide`: CV_8UC3 (BGR) or
// CV_8UC1 of the depth image's size, already registered to the depth view (pixel (u, v) of
// the guide sees the surface of depth pixel (u, v); see warp/warp.h SampleColorIntoView).
cv::Mat JointBilateralFilterDepth(const cv::Mat& depth_m, const cv::Mat& guide,
                                  const JointBilateralParams& params);

// Hole-aware rolling guidance filter of `depth_m`.
cv::Mat RollingGuidanceFilterDepth(const cv::Mat& depth_m, const RollingGuidanceParams& params);

// The kernel radius of one pass of the method, pixels (the Kernel rule above). A BF or JBF
// output pixel depends on the input within this radius only; an RGF output of n iterations
// on the input within n radii (each pass widens the guide's reach by one).
int FilterKernelRadiusPx(const FilterParams& params);

// Dispatches on params.method (after params.Check()); `guide` is used by JBF only and may
// be empty for the others.
cv::Mat FilterDepth(const cv::Mat& depth_m, const cv::Mat& guide, const FilterParams& params);

// --- Parameters as JSON ---
// {"method": "bf", "diameter": 0, "sigma_color_m": 0.02, "sigma_space_px": 2}
// {"method": "jbf", "diameter": 0, "sigma_color": 20, "sigma_space_px": 2}
// {"method": "rgf", "diameter": 0, "sigma_color_m": 0.02, "sigma_space_px": 2, "iterations": 4}

Json FilterParamsToJson(const FilterParams& params);

// Parses a parameter object; `name` names the source in messages (a file or "--params").
// With `method` given, "method" may be omitted and must match when present; without it
// "method" is required. Missing parameters keep their defaults; unknown keys (typos),
// wrong types and bad values throw InputError "<name>: <key>: <problem>".
FilterParams ParseFilterParamsJson(const Json& json, const std::string& name,
                                   std::optional<FilterMethod> method = std::nullopt);

// `file_or_inline`: a JSON object written inline (text starting with '{') or the path of a
// JSON file; empty = the method's defaults.
FilterParams LoadFilterParams(const std::string& file_or_inline, FilterMethod method);

}  // namespace pairdepth
