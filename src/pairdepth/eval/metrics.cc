#include "pairdepth/eval/metrics.h"

#include <algorithm>
#include <cmath>

#include "pairdepth/metrics/depth_error.h"
#include "pairdepth/util/check.h"

namespace pairdepth {
namespace {

void CheckDepth(const cv::Mat& depth_m, const cv::Mat& like, const char* name) {
  THROW_CHECK_MSG(depth_m.type() == CV_32FC1, name << " must be CV_32FC1");
  THROW_CHECK_MSG(depth_m.size() == like.size(), name << " has another size than the target");
}

void CheckMask(const cv::Mat& mask, const cv::Mat& like) {
  if (mask.empty()) return;
  THROW_CHECK_MSG(mask.type() == CV_8UC1, "mask must be CV_8UC1");
  THROW_CHECK_MSG(mask.size() == like.size(), "mask has another size than the target");
}

Json OptionalMm(const std::optional<double>& value_m) {
  return value_m ? Json(*value_m * 1e3) : Json(nullptr);
}

}  // namespace

void MetricsOptions::Check() const {
  if (band_edges_mm.empty()) THROW_INPUT_ERROR << "band_edges_mm: give at least one edge";
  for (size_t i = 0; i < band_edges_mm.size(); ++i) {
    if (!std::isfinite(band_edges_mm[i]) || band_edges_mm[i] <= 0 ||
        (i > 0 && band_edges_mm[i] <= band_edges_mm[i - 1])) {
      THROW_INPUT_ERROR << "band_edges_mm: edges must be positive and increasing";
    }
  }
  if (!std::isfinite(distance_bin_m) || distance_bin_m <= 0) {
    THROW_INPUT_ERROR << "distance_bin_m: must be a positive number, got " << distance_bin_m;
  }
  if (!(gross_relative > 0.0 && gross_relative < 10.0)) {
    THROW_INPUT_ERROR << "gross_relative: must be in (0, 10), got " << gross_relative;
  }
  if (!std::isfinite(static_threshold_m) || static_threshold_m <= 0) {
    THROW_INPUT_ERROR << "static_threshold_m: must be a positive number, got "
                      << static_threshold_m;
  }
}

FrameMetrics ComputeFrameMetrics(const cv::Mat& pred_m, const cv::Mat& target_m,
                                 const cv::Mat& mask, const MetricsOptions& options) {
  THROW_CHECK_EQ(target_m.type(), CV_32FC1);
  CheckDepth(pred_m, target_m, "prediction");
  CheckMask(mask, target_m);
  FrameMetrics m;
  m.band_pixels.assign(options.band_edges_mm.size() + 1, 0);
  // The RMSE is the one the filter search minimises, from one place.
  m.rmse_m = FrameRmseM(pred_m, target_m, mask, &m.pixels);
  std::vector<float> errors;
  errors.reserve(m.pixels);
  double sum_abs = 0.0;
  for (int y = 0; y < target_m.rows; ++y) {
    const float* t = target_m.ptr<float>(y);
    const float* p = pred_m.ptr<float>(y);
    const uchar* k = mask.empty() ? nullptr : mask.ptr<uchar>(y);
    for (int x = 0; x < target_m.cols; ++x) {
      if (!(t[x] > 0.0f) || (k != nullptr && k[x] == 0)) continue;
      ++m.reference_pixels;
      if (!(p[x] > 0.0f)) continue;
      const double e = std::abs(static_cast<double>(p[x]) - static_cast<double>(t[x]));
      errors.push_back(static_cast<float>(e));
      sum_abs += e;
      m.sum_sq_m2 += e * e;
      const double e_mm = e * 1e3;
      size_t band = 0;
      while (band < options.band_edges_mm.size() && e_mm >= options.band_edges_mm[band]) ++band;
      ++m.band_pixels[band];
      const bool gross = e > options.gross_relative * t[x];
      m.gross_pixels += gross;
      const size_t bin = static_cast<size_t>(t[x] / options.distance_bin_m);
      if (bin >= m.bin_pixels.size()) {
        m.bin_pixels.resize(bin + 1, 0);
        m.bin_sum_sq_m2.resize(bin + 1, 0.0);
        m.bin_gross_pixels.resize(bin + 1, 0);
      }
      ++m.bin_pixels[bin];
      m.bin_sum_sq_m2[bin] += e * e;
      m.bin_gross_pixels[bin] += gross;
    }
  }
  THROW_CHECK_EQ(errors.size(), m.pixels);
  if (m.reference_pixels > 0) {
    m.coverage = static_cast<double>(m.pixels) / static_cast<double>(m.reference_pixels);
  }
  if (!errors.empty()) {
    m.mae_m = sum_abs / static_cast<double>(errors.size());
    // The median of an even count is the mean of the two middle values.
    const size_t half = errors.size() / 2;
    std::nth_element(errors.begin(), errors.begin() + half, errors.end());
    double median = errors[half];
    if (errors.size() % 2 == 0) {
      median = 0.5 * (median + *std::max_element(errors.begin(), errors.begin() + half));
    }
    m.median_m = median;
  }
  return m;
}

std::optional<double> FrameFlickerM(const cv::Mat& prev_pred_m, const cv::Mat& pred_m,
                                    const cv::Mat& prev_target_m, const cv::Mat& target_m,
                                    const cv::Mat& prev_mask, const cv::Mat& mask,
                                    const MetricsOptions& options, size_t* pixel_count) {
  THROW_CHECK_EQ(target_m.type(), CV_32FC1);
  CheckDepth(prev_target_m, target_m, "previous target");
  CheckDepth(pred_m, target_m, "prediction");
  CheckDepth(prev_pred_m, target_m, "previous prediction");
  CheckMask(mask, target_m);
  CheckMask(prev_mask, target_m);
  const float threshold = static_cast<float>(options.static_threshold_m);
  double sum = 0.0;
  size_t count = 0;
  for (int y = 0; y < target_m.rows; ++y) {
    const float* t0 = prev_target_m.ptr<float>(y);
    const float* t1 = target_m.ptr<float>(y);
    const float* p0 = prev_pred_m.ptr<float>(y);
    const float* p1 = pred_m.ptr<float>(y);
    const uchar* k0 = prev_mask.empty() ? nullptr : prev_mask.ptr<uchar>(y);
    const uchar* k1 = mask.empty() ? nullptr : mask.ptr<uchar>(y);
    for (int x = 0; x < target_m.cols; ++x) {
      if (!(t0[x] > 0.0f) || !(t1[x] > 0.0f) || !(p0[x] > 0.0f) || !(p1[x] > 0.0f)) continue;
      if ((k0 != nullptr && k0[x] == 0) || (k1 != nullptr && k1[x] == 0)) continue;
      if (!(std::abs(t1[x] - t0[x]) < threshold)) continue;
      sum += std::abs(static_cast<double>(p1[x]) - static_cast<double>(p0[x]));
      ++count;
    }
  }
  if (pixel_count != nullptr) *pixel_count = count;
  if (count == 0) return std::nullopt;
  return sum / static_cast<double>(count);
}

namespace {

// The distance bins pooled over frames, from the first to the last that holds a pixel:
// pixels, gross pixels and the RMSE of each bin_m-wide bin of target depth.
std::vector<DistanceBin> PoolDistanceBins(const std::vector<FrameMetrics>& frames, double bin_m) {
  std::vector<size_t> bin_pixels, bin_gross;
  std::vector<double> bin_sum_sq;
  for (const FrameMetrics& f : frames) {
    if (f.bin_pixels.size() > bin_pixels.size()) {
      bin_pixels.resize(f.bin_pixels.size(), 0);
      bin_sum_sq.resize(f.bin_pixels.size(), 0.0);
      bin_gross.resize(f.bin_pixels.size(), 0);
    }
    for (size_t b = 0; b < f.bin_pixels.size(); ++b) {
      bin_pixels[b] += f.bin_pixels[b];
      bin_sum_sq[b] += f.bin_sum_sq_m2[b];
      if (b < f.bin_gross_pixels.size()) bin_gross[b] += f.bin_gross_pixels[b];
    }
  }
  std::vector<DistanceBin> bins;
  size_t first = 0;
  while (first < bin_pixels.size() && bin_pixels[first] == 0) ++first;
  for (size_t b = first; b < bin_pixels.size(); ++b) {
    DistanceBin bin;
    bin.min_m = static_cast<double>(b) * bin_m;
    bin.max_m = static_cast<double>(b + 1) * bin_m;
    bin.pixels = bin_pixels[b];
    bin.gross_pixels = bin_gross[b];
    if (bin.pixels > 0) bin.rmse_m = std::sqrt(bin_sum_sq[b] / static_cast<double>(bin.pixels));
    bins.push_back(bin);
  }
  return bins;
}

// The mean flicker over the pairs that have one, their count and their pixels, into `a`.
void MeanFlicker(const std::vector<std::optional<double>>& flicker_m,
                 const std::vector<size_t>& flicker_pixels, AggregateMetrics* a) {
  double sum_flicker = 0.0;
  for (size_t i = 0; i < flicker_m.size(); ++i) {
    if (!flicker_m[i]) continue;
    sum_flicker += *flicker_m[i];
    ++a->flicker_pairs;
    a->flicker_pixels += flicker_pixels[i];
  }
  if (a->flicker_pairs > 0) a->flicker_m = sum_flicker / static_cast<double>(a->flicker_pairs);
}

}  // namespace

AggregateMetrics AggregateFrameMetrics(const std::vector<FrameMetrics>& frames,
                                       const std::vector<std::optional<double>>& flicker_m,
                                       const std::vector<size_t>& flicker_pixels,
                                       const MetricsOptions& options) {
  THROW_CHECK_EQ(flicker_m.size(), flicker_pixels.size());
  AggregateMetrics a;
  a.frames = frames.size();
  const size_t bands = options.band_edges_mm.size() + 1;
  std::vector<size_t> band_pixels(bands, 0);
  std::vector<std::optional<double>> rmse;
  double sum_mae = 0, sum_median = 0, sum_coverage = 0, sum_sq = 0;
  size_t coverage_frames = 0;
  for (const FrameMetrics& f : frames) {
    THROW_CHECK_EQ(f.band_pixels.size(), bands);
    a.pixels += f.pixels;
    a.reference_pixels += f.reference_pixels;
    sum_sq += f.sum_sq_m2;
    if (f.reference_pixels > 0) {
      sum_coverage += f.coverage;
      ++coverage_frames;
    }
    rmse.push_back(f.rmse_m);
    if (f.pixels > 0) {
      ++a.scored_frames;
      sum_mae += f.mae_m;
      sum_median += f.median_m;
    }
    for (size_t b = 0; b < bands; ++b) band_pixels[b] += f.band_pixels[b];
    a.gross_pixels += f.gross_pixels;
  }
  a.rmse_m = MeanFrameRmseM(rmse);
  if (a.scored_frames > 0) {
    a.mae_m = sum_mae / static_cast<double>(a.scored_frames);
    a.median_m = sum_median / static_cast<double>(a.scored_frames);
  }
  if (coverage_frames > 0) a.coverage = sum_coverage / static_cast<double>(coverage_frames);
  if (a.reference_pixels > 0) {
    a.pooled_coverage = static_cast<double>(a.pixels) / static_cast<double>(a.reference_pixels);
  }
  a.band_shares.assign(bands, 0.0);
  if (a.pixels > 0) {
    a.pooled_rmse_m = std::sqrt(sum_sq / static_cast<double>(a.pixels));
    for (size_t b = 0; b < bands; ++b) {
      a.band_shares[b] = static_cast<double>(band_pixels[b]) / static_cast<double>(a.pixels);
    }
    a.gross_share = static_cast<double>(a.gross_pixels) / static_cast<double>(a.pixels);
  }
  a.distance_bins = PoolDistanceBins(frames, options.distance_bin_m);
  MeanFlicker(flicker_m, flicker_pixels, &a);
  return a;
}

Json AggregateMetricsToJson(const AggregateMetrics& a, const MetricsOptions& options) {
  Json bands = Json::array();
  for (size_t b = 0; b < a.band_shares.size(); ++b) {
    bands.push_back({{"min_mm", b == 0 ? 0.0 : options.band_edges_mm[b - 1]},
                     {"max_mm", b < options.band_edges_mm.size() ? Json(options.band_edges_mm[b])
                                                                 : Json(nullptr)},
                     {"share", a.band_shares[b]}});
  }
  Json bins = Json::array();
  for (const DistanceBin& bin : a.distance_bins) {
    bins.push_back({{"min_m", bin.min_m},
                    {"max_m", bin.max_m},
                    {"pixels", bin.pixels},
                    {"rmse_mm", OptionalMm(bin.rmse_m)},
                    {"gross_share", bin.pixels ? Json(static_cast<double>(bin.gross_pixels) /
                                                      static_cast<double>(bin.pixels))
                                               : Json(nullptr)}});
  }
  return Json{{"frames", a.frames},
              {"scored_frames", a.scored_frames},
              {"pixels", a.pixels},
              {"reference_pixels", a.reference_pixels},
              {"rmse_mm", OptionalMm(a.rmse_m)},
              {"mae_mm", OptionalMm(a.mae_m)},
              {"median_mm", OptionalMm(a.median_m)},
              {"coverage", a.coverage},
              {"pooled_coverage", a.pooled_coverage},
              {"pooled_rmse_mm", OptionalMm(a.pooled_rmse_m)},
              {"bands", bands},
              {"gross_pixels", a.gross_pixels},
              {"gross_share", a.gross_share},
              {"distance_bins", bins},
              {"flicker_mm", OptionalMm(a.flicker_m)},
              {"flicker_pairs", a.flicker_pairs},
              {"flicker_pixels", a.flicker_pixels}};
}

}  // namespace pairdepth
