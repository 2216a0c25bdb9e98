#include "pairdepth/filters/filters.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <opencv2/ximgproc/edge_filter.hpp>

#include "pairdepth/metrics/depth_error.h"
#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

constexpr int kWidth = 64;
constexpr int kHeight = 48;

cv::Mat Plane(float depth_m, int width = kWidth, int height = kHeight) {
  return cv::Mat(height, width, CV_32FC1, cv::Scalar(depth_m));
}

// Clean depth plus Gaussian noise (fixed seed), never below 1 cm.
cv::Mat AddNoise(const cv::Mat& clean_m, double sigma_m, uint64_t seed) {
  cv::RNG rng(seed);
  cv::Mat noise(clean_m.size(), CV_32FC1);
  rng.fill(noise, cv::RNG::NORMAL, 0.0, sigma_m);
  cv::Mat noisy = clean_m + noise;
  cv::max(noisy, 0.01f, noisy);
  noisy.setTo(0.0f, clean_m <= 0.0f);
  return noisy;
}

// Knocks out a block and a share of random pixels.
cv::Mat AddHoles(cv::Mat depth_m, double share, uint64_t seed) {
  depth_m = depth_m.clone();
  depth_m(cv::Rect(20, 14, 12, 10)).setTo(0.0f);
  cv::RNG rng(seed);
  for (int y = 0; y < depth_m.rows; ++y) {
    for (int x = 0; x < depth_m.cols; ++x) {
      if (rng.uniform(0.0, 1.0) < share) depth_m.at<float>(y, x) = 0.0f;
    }
  }
  return depth_m;
}

cv::Mat GreyGuide(int value = 128) {
  return cv::Mat(kHeight, kWidth, CV_8UC3, cv::Scalar(value, value, value));
}

// One parameter set per method, with a wide range sigma (bleeding would show).
std::vector<FilterParams> AllMethods(double sigma_color_m, double sigma_color_levels) {
  FilterParams bf;
  bf.method = FilterMethod::kBilateral;
  bf.bf.sigma_color_m = sigma_color_m;
  bf.bf.sigma_space_px = 3.0;
  FilterParams jbf;
  jbf.method = FilterMethod::kJointBilateral;
  jbf.jbf.sigma_color = sigma_color_levels;
  jbf.jbf.sigma_space_px = 3.0;
  FilterParams rgf;
  rgf.method = FilterMethod::kRollingGuidance;
  rgf.rgf.sigma_color_m = sigma_color_m;
  rgf.rgf.sigma_space_px = 3.0;
  rgf.rgf.iterations = 4;
  return {bf, jbf, rgf};
}

double MaxAbsDiff(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask = cv::Mat()) {
  double max_diff = 0.0;
  cv::minMaxLoc(cv::abs(a - b), nullptr, &max_diff, nullptr, nullptr, mask);
  return max_diff;
}

TEST(Filters, MethodNames) {
  for (FilterMethod m :
       {FilterMethod::kBilateral, FilterMethod::kJointBilateral, FilterMethod::kRollingGuidance}) {
    EXPECT_EQ(ParseFilterMethod(FilterMethodName(m)), m);
  }
  EXPECT_EQ(ParseFilterMethod("RGF"), FilterMethod::kRollingGuidance);
  EXPECT_TRUE(FilterMethodNeedsGuide(FilterMethod::kJointBilateral));
  EXPECT_FALSE(FilterMethodNeedsGuide(FilterMethod::kBilateral));
  const std::string message = InputErrorMessage([] { ParseFilterMethod("gauss", "--method"); });
  EXPECT_EQ(message, "--method: unknown filter method 'gauss' (expected bf, jbf or rgf)");
}

TEST(Filters, ConstantPlaneIsUnchanged) {
  // A depth that is not a round number in binary, at several distances.
  for (float depth : {0.4321f, 1.2345f, 3.9871f}) {
    const cv::Mat plane = Plane(depth);
    for (const FilterParams& p : AllMethods(0.05, 20.0)) {
      const cv::Mat out = FilterDepth(plane, GreyGuide(), p);
      EXPECT_LE(MaxAbsDiff(out, plane), 1e-6) << FilterMethodName(p.method) << " at " << depth;
    }
  }
}

TEST(Filters, HolesStayHolesAndDoNotBleed) {
  // A constant plane with a block hole and 20 % random holes. With a range sigma of 1 m
  // (far above the 2 m plane / 0 hole contrast) a filter that averaged the zeros in would
  // pull the pixels around each hole far towards 0.
  const cv::Mat depth = AddHoles(Plane(2.0f), 0.2, 7);
  const cv::Mat holes = depth == 0.0f;
  const cv::Mat valid = depth > 0.0f;
  // Pixels with a hole among their 8 neighbours.
  cv::Mat near_hole;
  cv::dilate(holes, near_hole, cv::Mat::ones(3, 3, CV_8U));
  near_hole &= valid;
  ASSERT_GT(cv::countNonZero(near_hole), 200);

  cv::Mat textured_guide = GreyGuide();
  cv::randu(textured_guide, 0, 256);  // a noisy guide: JBF weights vary per pixel
  for (const FilterParams& p : AllMethods(1.0, 200.0)) {
    for (const cv::Mat& guide : {GreyGuide(), textured_guide}) {
      const cv::Mat out = FilterDepth(depth, guide, p);
      const std::string name = FilterMethodName(p.method);
      EXPECT_EQ(cv::countNonZero((out != 0.0f) & holes), 0) << name << ": a hole was filled";
      EXPECT_EQ(cv::countNonZero(out > 0.0f), cv::countNonZero(valid)) << name;
      EXPECT_LE(MaxAbsDiff(out, depth, valid), 1e-6) << name << ": valid depth changed";
      double min_near_hole = 0.0;
      cv::minMaxLoc(out, &min_near_hole, nullptr, nullptr, nullptr, near_hole);
      EXPECT_GE(min_near_hole, 2.0 - 1e-6) << name << ": a pixel next to a hole moved towards 0";
    }
  }

  // The control: OpenCV's filters on the raw image do pull those pixels towards 0, which
  // is what the normalisation above prevents.
  cv::Mat raw_bf;
  cv::bilateralFilter(depth, raw_bf, 0, 1.0, 3.0);
  double raw_min = 0.0;
  cv::minMaxLoc(raw_bf, &raw_min, nullptr, nullptr, nullptr, near_hole);
  EXPECT_LT(raw_min, 1.8);
  cv::Mat raw_rgf;
  cv::ximgproc::rollingGuidanceFilter(depth, raw_rgf, 0, 1.0, 3.0, 4);
  EXPECT_GT(cv::countNonZero((raw_rgf > 0.1f) & holes), 0) << "OpenCV's RGF fills holes";
}

TEST(Filters, ValidRegionBesideHoleKeepsItsDepthAcrossAStep) {
  // Left half at 1 m, right half at 3 m, a hole column between them; range sigma 5 cm.
  cv::Mat depth = Plane(1.0f);
  depth(cv::Rect(kWidth / 2, 0, kWidth / 2, kHeight)).setTo(3.0f);
  depth(cv::Rect(kWidth / 2 - 1, 0, 2, kHeight)).setTo(0.0f);
  // JBF sees the step through its guide only: a colour edge at the same place.
  cv::Mat guide = GreyGuide(40);
  guide(cv::Rect(kWidth / 2, 0, kWidth / 2, kHeight)).setTo(cv::Scalar(220, 200, 180));
  for (const FilterParams& p : AllMethods(0.05, 20.0)) {
    const cv::Mat out = FilterDepth(depth, guide, p);
    EXPECT_LE(MaxAbsDiff(out, depth, depth > 0.0f), 1e-6) << FilterMethodName(p.method);
  }
}

TEST(Filters, EdgesArePreserved) {
  // A noisy 1 m / 1.5 m step: BF and RGF (range sigma 2 cm on depth) and JBF (guided by a
  // colour edge at the same place) keep the step; no pixel crosses towards the other side.
  const cv::Mat clean = Plane(1.0f);
  clean(cv::Rect(kWidth / 2, 0, kWidth / 2, kHeight)).setTo(1.5f);
  const cv::Mat noisy = AddNoise(clean, 0.003, 3);
  cv::Mat guide = GreyGuide(40);
  guide(cv::Rect(kWidth / 2, 0, kWidth / 2, kHeight)).setTo(cv::Scalar(220, 200, 180));
  for (const FilterParams& p : AllMethods(0.02, 20.0)) {
    const cv::Mat out = FilterDepth(noisy, guide, p);
    EXPECT_LE(MaxAbsDiff(out, clean), 0.02) << FilterMethodName(p.method);
  }
}

TEST(Filters, NoiseIsReducedOnANoisyPlane) {
  // A 1.5 m plane tilted 0.5 mm per pixel, 5 mm noise, 10 % holes. Every method cuts the
  // RMSE to the clean plane by at least 4x (measured: BF 6.1x, JBF 7.3x, RGF 6.3x).
  cv::Mat clean(kHeight, kWidth, CV_32FC1);
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) clean.at<float>(y, x) = 1.5f + 0.0005f * x;
  }
  const cv::Mat noisy = AddHoles(AddNoise(clean, 0.005, 11), 0.1, 12);
  const double raw = *FrameRmseM(noisy, clean);
  EXPECT_NEAR(raw, 0.005, 0.0005);
  for (const FilterParams& p : AllMethods(0.03, 20.0)) {
    const cv::Mat out = FilterDepth(noisy, GreyGuide(), p);
    const double filtered = *FrameRmseM(out, clean);
    EXPECT_LT(filtered, raw / 4.0)
        << FilterMethodName(p.method) << ": " << raw << " -> " << filtered;
  }
}

TEST(Filters, MatchOpenCvWhereThereAreNoHoles) {
  // Without holes the normalisation changes nothing: the results are OpenCV's.
  cv::Mat clean = Plane(1.0f);
  clean(cv::Rect(0, kHeight / 2, kWidth, kHeight / 2)).setTo(1.3f);
  const cv::Mat noisy = AddNoise(clean, 0.01, 5);
  cv::Mat guide = GreyGuide();
  cv::randu(guide, 0, 256);
  cv::GaussianBlur(guide, guide, cv::Size(5, 5), 1.5);

  BilateralParams bf;
  bf.sigma_color_m = 0.03;
  bf.sigma_space_px = 2.0;
  cv::Mat expected;
  cv::bilateralFilter(noisy, expected, 0, bf.sigma_color_m, bf.sigma_space_px,
                      cv::BORDER_REFLECT_101);
  EXPECT_LE(MaxAbsDiff(BilateralFilterDepth(noisy, bf), expected), 2e-5);

  JointBilateralParams jbf;
  jbf.sigma_color = 25.0;
  jbf.sigma_space_px = 2.0;
  cv::Mat guide_f;
  guide.convertTo(guide_f, CV_32F);
  cv::ximgproc::jointBilateralFilter(guide_f, noisy, expected, 0, jbf.sigma_color,
                                     jbf.sigma_space_px, cv::BORDER_REFLECT_101);
  EXPECT_LE(MaxAbsDiff(JointBilateralFilterDepth(noisy, guide, jbf), expected), 2e-5);

  RollingGuidanceParams rgf;
  rgf.sigma_color_m = 0.03;
  rgf.sigma_space_px = 2.0;
  rgf.iterations = 3;
  cv::ximgproc::rollingGuidanceFilter(noisy, expected, 0, rgf.sigma_color_m, rgf.sigma_space_px,
                                      rgf.iterations, cv::BORDER_REFLECT_101);
  EXPECT_LE(MaxAbsDiff(RollingGuidanceFilterDepth(noisy, rgf), expected), 2e-5);
}

TEST(Filters, EmptyDepthStaysEmpty) {
  const cv::Mat none = Plane(0.0f);
  for (const FilterParams& p : AllMethods(0.05, 20.0)) {
    EXPECT_EQ(cv::countNonZero(FilterDepth(none, GreyGuide(), p)), 0);
  }
}

TEST(Filters, GreyGuideWorksToo) {
  const cv::Mat depth = AddHoles(Plane(1.7f), 0.1, 3);
  JointBilateralParams p;
  const cv::Mat grey(kHeight, kWidth, CV_8UC1, cv::Scalar(90));
  EXPECT_LE(MaxAbsDiff(JointBilateralFilterDepth(depth, grey, p), depth), 1e-6);
}

TEST(Filters, BadInputsAreRefused) {
  const cv::Mat depth = Plane(1.0f);
  JointBilateralParams p;
  EXPECT_TRUE(Contains(CheckErrorMessage([&] { JointBilateralFilterDepth(depth, cv::Mat(), p); }),
                       "needs a guide"));
  EXPECT_FALSE(CheckErrorMessage([&] {
                 JointBilateralFilterDepth(depth, GreyGuide()(cv::Rect(0, 0, 8, 8)), p);
               }).empty());
  cv::Mat depth16(kHeight, kWidth, CV_16UC1, cv::Scalar(1000));
  EXPECT_FALSE(CheckErrorMessage([&] { BilateralFilterDepth(depth16, {}); }).empty());
  BilateralParams bad;
  bad.sigma_color_m = -1.0;
  EXPECT_EQ(InputErrorMessage([&] { BilateralFilterDepth(depth, bad); }),
            "bf parameters: sigma_color_m: must be a positive number <= 100, got -1");
}

TEST(FilterParamsJson, RoundTrip) {
  FilterParams bf;
  bf.method = FilterMethod::kBilateral;
  bf.bf = {7, 0.0125, 1.75};
  FilterParams jbf;
  jbf.method = FilterMethod::kJointBilateral;
  jbf.jbf = {0, 33.5, 4.25};
  FilterParams rgf;
  rgf.method = FilterMethod::kRollingGuidance;
  rgf.rgf = {11, 0.031, 2.5, 6};
  for (const FilterParams& p : {bf, jbf, rgf}) {
    const Json json = FilterParamsToJson(p);
    // Through text, as a file would be.
    const FilterParams back = ParseFilterParamsJson(ParseJson(json.dump(), "t"), "t");
    EXPECT_EQ(FilterParamsToJson(back), json);
    EXPECT_EQ(back.method, p.method);
  }
  const FilterParams back = ParseFilterParamsJson(FilterParamsToJson(rgf), "t");
  EXPECT_EQ(back.rgf.diameter, 11);
  EXPECT_DOUBLE_EQ(back.rgf.sigma_color_m, 0.031);
  EXPECT_DOUBLE_EQ(back.rgf.sigma_space_px, 2.5);
  EXPECT_EQ(back.rgf.iterations, 6);
}

TEST(FilterParamsJson, MissingKeysKeepDefaultsAndMethodMayBeImplied) {
  const FilterParams p =
      ParseFilterParamsJson(Json{{"sigma_space_px", 4}}, "p.json", FilterMethod::kRollingGuidance);
  EXPECT_EQ(p.method, FilterMethod::kRollingGuidance);
  EXPECT_DOUBLE_EQ(p.rgf.sigma_space_px, 4.0);
  EXPECT_EQ(p.rgf.iterations, RollingGuidanceParams{}.iterations);
  EXPECT_DOUBLE_EQ(p.rgf.sigma_color_m, RollingGuidanceParams{}.sigma_color_m);
}

TEST(FilterParamsJson, BadParametersGiveAClearError) {
  auto message = [](const std::string& text, std::optional<FilterMethod> method) {
    return InputErrorMessage(
        [&] { ParseFilterParamsJson(ParseJson(text, "p.json"), "p.json", method); });
  };
  const auto bf = FilterMethod::kBilateral;
  EXPECT_EQ(message(R"({"sigma_colour_m": 0.01})", bf),
            "p.json: unknown parameter \"sigma_colour_m\" for bf (expected diameter, "
            "sigma_color_m, sigma_space_px)");
  EXPECT_EQ(message(R"({"sigma_color_m": "big"})", bf),
            "p.json: sigma_color_m: expected a number, got \"big\"");
  EXPECT_EQ(message(R"({"sigma_color_m": 0})", bf),
            "p.json: sigma_color_m: must be a positive number <= 100, got 0");
  EXPECT_EQ(message(R"({"diameter": 4})", bf),
            "p.json: diameter: must be 0 (from sigma_space_px) or an odd number in [3, 151], "
            "got 4");
  EXPECT_EQ(message(R"({"diameter": 2.5})", bf), "p.json: diameter: expected an integer, got 2.5");
  EXPECT_EQ(message(R"({"iterations": 0})", FilterMethod::kRollingGuidance),
            "p.json: iterations: must be an integer in [1, 32], got 0");
  EXPECT_EQ(message(R"({"method": "rgf"})", bf),
            "p.json: method: 'rgf' does not match the requested method 'bf'");
  EXPECT_EQ(message(R"({"method": "median"})", std::nullopt),
            "p.json: method: unknown filter method 'median' (expected bf, jbf or rgf)");
  EXPECT_EQ(message(R"({"sigma_space_px": 2})", std::nullopt), "p.json: missing field \"method\"");
  EXPECT_EQ(message(R"([1, 2])", bf), "p.json: filter parameters must be a JSON object");
  // jbf has no sigma_color_m: its range sigma is on the guide.
  EXPECT_TRUE(Contains(message(R"({"sigma_color_m": 0.01})", FilterMethod::kJointBilateral),
                       "unknown parameter \"sigma_color_m\" for jbf"));
}

TEST(FilterParamsJson, LoadFromInlineTextOrFile) {
  const FilterParams inline_params =
      LoadFilterParams(R"( {"sigma_color": 12.5} )", FilterMethod::kJointBilateral);
  EXPECT_DOUBLE_EQ(inline_params.jbf.sigma_color, 12.5);
  EXPECT_EQ(LoadFilterParams("", FilterMethod::kBilateral).method, FilterMethod::kBilateral);
  EXPECT_TRUE(
      Contains(InputErrorMessage([] { LoadFilterParams("{\"sigma", FilterMethod::kBilateral); }),
               "--params line 1 column"));

  ScopedTempDir dir;
  WriteTestFile(dir / "bf.json", R"({"method": "bf", "sigma_space_px": 5})");
  EXPECT_DOUBLE_EQ(
      LoadFilterParams((dir / "bf.json").string(), FilterMethod::kBilateral).bf.sigma_space_px,
      5.0);
  // A search result file: its "params" are used, and errors name that object.
  WriteTestFile(
      dir / "search.json",
      R"({"method": "bf", "objective_m": 0.01, "params": {"method": "bf", "diameter": 6}})");
  EXPECT_TRUE(Contains(InputErrorMessage([&] {
                         LoadFilterParams((dir / "search.json").string(), FilterMethod::kBilateral);
                       }),
                       "search.json: params: diameter: must be 0"));
  EXPECT_TRUE(Contains(InputErrorMessage([&] {
                         LoadFilterParams((dir / "nope.json").string(), FilterMethod::kBilateral);
                       }),
                       "nope.json"));
}

}  // namespace
}  // namespace pairdepth
