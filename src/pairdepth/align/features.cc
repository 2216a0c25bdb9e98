#include "pairdepth/align/features.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/features2d.hpp>

#include "pairdepth/util/check.h"

namespace pairdepth {

int DecodeReduction(int width, int min_width) {
  int reduction = 1;
  while (reduction < 8 && width / (reduction * 2) >= min_width) reduction *= 2;
  return reduction;
}

void FeatureOptions::Check() const {
  if (type != "sift" && type != "orb" && type != "akaze") {
    THROW_INPUT_ERROR << "--features: unknown feature type '" << type
                      << "'; expected sift, orb or akaze";
  }
  if (max_features < 0) THROW_INPUT_ERROR << "--max-features: must be >= 0";
  if (!(ratio > 0.0 && ratio <= 1.0)) THROW_INPUT_ERROR << "--ratio: must be in (0, 1]";
}

void Features::Select(const std::vector<bool>& keep) {
  THROW_CHECK_EQ(keep.size(), pixels.size());
  std::vector<Eigen::Vector2d> new_pixels;
  std::vector<Eigen::Vector3d> new_points;
  cv::Mat new_descriptors;
  for (size_t i = 0; i < keep.size(); ++i) {
    if (!keep[i]) continue;
    new_pixels.push_back(pixels[i]);
    if (!points.empty()) new_points.push_back(points[i]);
    new_descriptors.push_back(descriptors.row(static_cast<int>(i)));
  }
  pixels = std::move(new_pixels);
  points = std::move(new_points);
  descriptors = new_descriptors;
}

Features ExtractFeatures(const cv::Mat& gray, double scale, const FeatureOptions& options,
                         const cv::Mat& mask) {
  THROW_CHECK_EQ(gray.type(), CV_8UC1);
  THROW_CHECK_GT(scale, 0.0);
  cv::Ptr<cv::Feature2D> detector;
  Features features;
  if (options.type == "sift") {
    detector = cv::SIFT::create(options.max_features);
  } else if (options.type == "orb") {
    detector = cv::ORB::create(options.max_features > 0 ? options.max_features : 10000);
    features.binary = true;
  } else if (options.type == "akaze") {
    detector = cv::AKAZE::create();
    features.binary = true;
  } else {
    options.Check();
  }
  std::vector<cv::KeyPoint> keypoints;
  if (mask.empty()) {
    detector->detectAndCompute(gray, cv::noArray(), keypoints, features.descriptors);
  } else {
    THROW_CHECK_EQ(mask.type(), CV_8UC1);
    THROW_CHECK(mask.size() == gray.size());
    detector->detectAndCompute(gray, mask, keypoints, features.descriptors);
  }
  if (options.type == "akaze" && options.max_features > 0 &&
      keypoints.size() > static_cast<size_t>(options.max_features)) {
    // AKAZE has no count limit of its own: keep the strongest responses.
    std::vector<int> order(keypoints.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
    std::stable_sort(order.begin(), order.end(),
                     [&](int a, int b) { return keypoints[a].response > keypoints[b].response; });
    order.resize(options.max_features);
    std::sort(order.begin(), order.end());
    std::vector<cv::KeyPoint> kept;
    cv::Mat kept_descriptors;
    for (int i : order) {
      kept.push_back(keypoints[i]);
      kept_descriptors.push_back(features.descriptors.row(i));
    }
    keypoints = std::move(kept);
    features.descriptors = kept_descriptors;
  }
  features.pixels.reserve(keypoints.size());
  for (const cv::KeyPoint& k : keypoints) {
    // Reduced-image pixel centre -> full-resolution pixel centre.
    features.pixels.emplace_back((k.pt.x + 0.5) / scale - 0.5, (k.pt.y + 0.5) / scale - 0.5);
  }
  if (features.descriptors.empty()) {
    features.descriptors = cv::Mat(0, features.binary ? 32 : 128, features.binary ? CV_8U : CV_32F);
  }
  return features;
}

namespace {

// Full descriptor distance matrix (rows: a, cols: b). One pass shared by both directions
// of the mutual check, instead of two BFMatcher runs.
cv::Mat DistanceMatrix(const Features& a, const Features& b) {
  cv::Mat distances;
  cv::batchDistance(a.descriptors, b.descriptors, distances, a.binary ? CV_32S : CV_32F,
                    cv::noArray(), a.binary ? cv::NORM_HAMMING : cv::NORM_L2, 0);
  if (a.binary) distances.convertTo(distances, CV_32F);
  return distances;
}

}  // namespace

std::vector<std::pair<int, int>> MatchFeatures(const Features& a, const Features& b,
                                               const FeatureOptions& options) {
  std::vector<std::pair<int, int>> matches;
  if (a.size() < 1 || b.size() < 2) return matches;
  THROW_CHECK_EQ(a.binary, b.binary);
  const cv::Mat d = DistanceMatrix(a, b);
  std::vector<int> best_of_b;
  if (options.mutual) {
    best_of_b.assign(b.size(), -1);
    std::vector<float> best(b.size(), std::numeric_limits<float>::max());
    for (int i = 0; i < d.rows; ++i) {
      const float* row = d.ptr<float>(i);
      for (int j = 0; j < d.cols; ++j) {
        if (row[j] < best[j]) {
          best[j] = row[j];
          best_of_b[j] = i;
        }
      }
    }
  }
  const float ratio = static_cast<float>(options.ratio);
  for (int i = 0; i < d.rows; ++i) {
    const float* row = d.ptr<float>(i);
    float best = std::numeric_limits<float>::max(), second = best;
    int best_j = -1;
    for (int j = 0; j < d.cols; ++j) {
      if (row[j] < best) {
        second = best;
        best = row[j];
        best_j = j;
      } else if (row[j] < second) {
        second = row[j];
      }
    }
    if (best_j < 0 || !(best < ratio * second)) continue;
    if (options.mutual && best_of_b[best_j] != i) continue;
    matches.emplace_back(i, best_j);
  }
  return matches;
}

std::vector<std::pair<int, int>> MatchFeaturesNear(const Features& a, const Features& b,
                                                   double radius_px,
                                                   const FeatureOptions& options) {
  std::vector<std::pair<int, int>> matches;
  if (a.size() < 1 || b.size() < 1) return matches;
  THROW_CHECK_EQ(a.binary, b.binary);
  const int norm = a.binary ? cv::NORM_HAMMING : cv::NORM_L2;
  const double r2 = radius_px * radius_px;
  // Bucket b's keypoints on a grid of radius-sized cells.
  const double cell = std::max(radius_px, 1.0);
  std::vector<std::pair<long long, int>> keyed;
  keyed.reserve(b.size());
  auto key = [&](long long cx, long long cy) { return cx * 1000003LL + cy; };
  for (size_t j = 0; j < b.size(); ++j) {
    keyed.emplace_back(key(static_cast<long long>(std::floor(b.pixels[j].x() / cell)),
                           static_cast<long long>(std::floor(b.pixels[j].y() / cell))),
                       static_cast<int>(j));
  }
  std::sort(keyed.begin(), keyed.end());
  // best[j]: best a-candidate of b's feature j (for the mutual check).
  std::vector<float> best_a_distance(b.size(), std::numeric_limits<float>::max());
  std::vector<int> best_a(b.size(), -1);
  std::vector<std::pair<int, int>> candidates;  // (a, best b) passing the ratio test
  std::vector<std::pair<float, int>> near;
  for (size_t i = 0; i < a.size(); ++i) {
    near.clear();
    const long long cx = static_cast<long long>(std::floor(a.pixels[i].x() / cell));
    const long long cy = static_cast<long long>(std::floor(a.pixels[i].y() / cell));
    for (long long dx = -1; dx <= 1; ++dx) {
      for (long long dy = -1; dy <= 1; ++dy) {
        const long long k = key(cx + dx, cy + dy);
        auto it = std::lower_bound(keyed.begin(), keyed.end(), std::make_pair(k, -1));
        for (; it != keyed.end() && it->first == k; ++it) {
          const int j = it->second;
          if ((b.pixels[j] - a.pixels[i]).squaredNorm() > r2) continue;
          const float distance = static_cast<float>(
              cv::norm(a.descriptors.row(static_cast<int>(i)), b.descriptors.row(j), norm));
          near.emplace_back(distance, j);
          if (distance < best_a_distance[j]) {
            best_a_distance[j] = distance;
            best_a[j] = static_cast<int>(i);
          }
        }
      }
    }
    if (near.empty()) continue;
    std::partial_sort(near.begin(), near.begin() + std::min<size_t>(2, near.size()), near.end());
    if (near.size() >= 2 && !(near[0].first < options.ratio * near[1].first)) continue;
    candidates.emplace_back(static_cast<int>(i), near[0].second);
  }
  for (const auto& [i, j] : candidates) {
    if (options.mutual && best_a[j] != i) continue;
    matches.emplace_back(i, j);
  }
  return matches;
}

}  // namespace pairdepth
