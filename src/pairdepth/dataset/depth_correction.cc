#include "pairdepth/dataset/depth_correction.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "pairdepth/util/check.h"
#include "pairdepth/util/stats.h"

namespace pairdepth {

void DepthCorrectionOptions::Check() const {
  if (cell_px < 2 || cell_px > 1024) {
    THROW_INPUT_ERROR << "depth correction cell " << cell_px << " px: need 2..1024";
  }
  if (pixel_stride < 1) THROW_INPUT_ERROR << "depth correction pixel stride must be >= 1";
  if (!(max_residual_per_m > 0)) {
    THROW_INPUT_ERROR << "depth correction residual gate must be > 0 (1/m)";
  }
  if (max_values_per_cell < 16) THROW_INPUT_ERROR << "depth correction needs >= 16 values a cell";
  if (!(prior_values >= 0)) THROW_INPUT_ERROR << "depth correction prior must be >= 0";
}

cv::Size DepthCorrectionGrid(const cv::Size& frame, int cell_px) {
  THROW_CHECK_GT(cell_px, 0);
  THROW_CHECK_GT(frame.area(), 0);
  return {(frame.width + cell_px - 1) / cell_px, (frame.height + cell_px - 1) / cell_px};
}

double DepthCorrection::RmsChangeAtM(double z_m) const {
  if (empty()) return 0;
  double sum = 0;
  for (int r = 0; r < rows(); ++r) {
    for (int c = 0; c < cols(); ++c) {
      const double k = inverse_offset_per_m.at<float>(r, c);
      const double dz = z_m / std::max(0.5, 1.0 + k * z_m) - z_m;
      sum += dz * dz;
    }
  }
  return std::sqrt(sum / static_cast<double>(rows() * cols()));
}

Json DepthCorrection::Summary() const {
  if (empty()) return nullptr;
  cv::Scalar mean, stddev;
  cv::meanStdDev(inverse_offset_per_m, mean, stddev);
  return Json{{"cols", cols()},
              {"rows", rows()},
              {"pairs", pairs},
              {"values", values},
              {"global_offset_per_m", global_offset_per_m},
              {"spread_per_m", stddev[0]},
              {"rms_change_mm_at_1m", 1e3 * RmsChangeAtM(1.0)},
              {"rms_change_mm_at_2m", 1e3 * RmsChangeAtM(2.0)},
              {"rms_change_mm_at_3m", 1e3 * RmsChangeAtM(3.0)}};
}

DepthCorrectionFitter::DepthCorrectionFitter(const DepthCorrectionOptions& options,
                                             const cv::Size& grid)
    : options_(options), grid_(grid), rng_(options.seed) {
  options_.Check();
  THROW_CHECK_GT(grid.area(), 0);
  cells_.resize(static_cast<size_t>(grid.area()));
  seen_.assign(cells_.size(), 0);
}

void DepthCorrectionFitter::Add(const cv::Mat& lq_depth_m, const cv::Mat& target_depth_m) {
  THROW_CHECK_EQ(lq_depth_m.type(), CV_32FC1);
  THROW_CHECK_EQ(target_depth_m.type(), CV_32FC1);
  THROW_CHECK(lq_depth_m.size() == target_depth_m.size());
  const int h = lq_depth_m.rows, w = lq_depth_m.cols;
  const size_t cap = static_cast<size_t>(options_.max_values_per_cell);
  for (int y = 0; y < h; y += options_.pixel_stride) {
    const int row = std::min(grid_.height - 1, (2 * y + 1) * grid_.height / (2 * h));
    const float* lq = lq_depth_m.ptr<float>(y);
    const float* target = target_depth_m.ptr<float>(y);
    for (int x = 0; x < w; x += options_.pixel_stride) {
      if (!(lq[x] > 0) || !(target[x] > 0)) continue;
      const double residual = 1.0 / target[x] - 1.0 / lq[x];
      if (!(std::abs(residual) < options_.max_residual_per_m)) continue;
      const int col = std::min(grid_.width - 1, (2 * x + 1) * grid_.width / (2 * w));
      const size_t k = static_cast<size_t>(row) * grid_.width + col;
      std::vector<float>& cell = cells_[k];
      // Reservoir sampling (Vitter's algorithm R): every residual offered to the cell has
      // the same chance to be kept.
      const uint64_t n = seen_[k]++;
      if (cell.size() < cap) {
        cell.push_back(static_cast<float>(residual));
      } else {
        const uint64_t j = rng_() % (n + 1);
        if (j < cap) cell[j] = static_cast<float>(residual);
      }
      ++values_;
    }
  }
  ++pairs_;
}

DepthCorrection DepthCorrectionFitter::Fit() const {
  DepthCorrection out;
  out.pairs = pairs_;
  out.values = values_;
  std::vector<float> all;
  for (const auto& cell : cells_) all.insert(all.end(), cell.begin(), cell.end());
  if (all.empty()) return out;
  const double global = QuantileInPlace(&all, 0.5);
  out.global_offset_per_m = global;
  out.inverse_offset_per_m = cv::Mat(grid_, CV_32FC1, cv::Scalar(global));
  for (size_t k = 0; k < cells_.size(); ++k) {
    std::vector<float> v = cells_[k];
    if (v.empty()) continue;
    const double median = QuantileInPlace(&v, 0.5);
    for (float& x : v) x = static_cast<float>(std::abs(x - median));
    const double mad = 1.4826 * QuantileInPlace(&v, 0.5) + 1e-9;
    double sum = 0, n = 0;
    for (const float x : cells_[k]) {
      if (std::abs(x - median) <= 2.5 * mad) {
        sum += x;
        n += 1;
      }
    }
    if (n == 0) continue;
    // The cell's robust mean, shrunk towards the frame's by its evidence; n counts the kept
    // residuals scaled back to all that were offered (the reservoir holds a sample).
    const double offered =
        n * static_cast<double>(seen_[k]) / static_cast<double>(cells_[k].size());
    const double weight = offered / (offered + options_.prior_values);
    out.inverse_offset_per_m.at<float>(static_cast<int>(k) / grid_.width,
                                       static_cast<int>(k) % grid_.width) =
        static_cast<float>(global + weight * (sum / n - global));
  }
  return out;
}

cv::Mat DepthCorrectionField(const DepthCorrection& correction, const cv::Size& frame) {
  THROW_CHECK(!correction.empty());
  cv::Mat field;
  // INTER_LINEAR maps destination pixel centres to (x + 0.5) * scale - 0.5 in the grid and
  // clamps at its border: PyTorch's grid_sample(align_corners=false, padding border).
  cv::resize(correction.inverse_offset_per_m, field, frame, 0, 0, cv::INTER_LINEAR);
  return field;
}

cv::Mat ApplyDepthCorrection(const cv::Mat& depth_m, const DepthCorrection& correction) {
  THROW_CHECK_EQ(depth_m.type(), CV_32FC1);
  if (correction.empty()) return depth_m.clone();
  const cv::Mat field = DepthCorrectionField(correction, depth_m.size());
  cv::Mat out(depth_m.size(), CV_32FC1);
  for (int y = 0; y < depth_m.rows; ++y) {
    const float* z = depth_m.ptr<float>(y);
    const float* c = field.ptr<float>(y);
    float* o = out.ptr<float>(y);
    for (int x = 0; x < depth_m.cols; ++x) {
      o[x] = z[x] > 0 ? z[x] / std::max(0.5f, 1.0f + c[x] * z[x]) : 0.0f;
    }
  }
  return out;
}

}  // namespace pairdepth
