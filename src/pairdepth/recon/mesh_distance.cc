#include "pairdepth/recon/mesh_distance.h"

#include <open3d/core/Tensor.h>
#include <open3d/t/geometry/RaycastingScene.h>
#include <open3d/utility/Logging.h>

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>

#include "pairdepth/util/check.h"
#include "pairdepth/util/parallel.h"
#include "pairdepth/util/stats.h"
#include "pairdepth/util/timer.h"

namespace pairdepth {
namespace {

namespace core = open3d::core;

// Centre of the axis-aligned bounding box of the vertices.
Eigen::Vector3d BoxCentre(const TriangleMesh& mesh) {
  Eigen::Vector3d low = mesh.vertices.front(), high = mesh.vertices.front();
  for (const Eigen::Vector3d& v : mesh.vertices) {
    low = low.cwiseMin(v);
    high = high.cwiseMax(v);
  }
  return 0.5 * (low + high);
}

// Embree's closest-point queries against one mesh's triangles, in coordinates relative to
// `origin` (float32 inside Embree: relative coordinates keep sub-micrometre precision for
// meshes kilometres from the origin).
class SurfaceDistance {
 public:
  SurfaceDistance(const TriangleMesh& mesh, const Eigen::Vector3d& origin)
      : origin_(origin), threads_(std::max(1, GetNumThreads())), scene_(threads_) {
    std::vector<float> positions(3 * mesh.vertices.size());
    for (size_t i = 0; i < mesh.vertices.size(); ++i) {
      const Eigen::Vector3d p = mesh.vertices[i] - origin_;
      for (int k = 0; k < 3; ++k) positions[3 * i + k] = static_cast<float>(p[k]);
    }
    // Triangles of (near) zero area are left out: they add no surface, and Open3D 0.16's
    // closest-point routine divides by the area, so one of them makes its Eigen
    // AlignedVector3 assertion abort the process (Debian builds libOpen3D with assertions).
    // Marching cubes (fused meshes) makes such triangles routinely.
    std::vector<uint32_t> indices;
    indices.reserve(3 * mesh.triangles.size());
    const auto at = [&](int i) {
      return Eigen::Vector3f(positions[3 * i], positions[3 * i + 1], positions[3 * i + 2]);
    };
    for (const Eigen::Vector3i& t : mesh.triangles) {
      const Eigen::Vector3f a = at(t[0]), ab = at(t[1]) - a, ac = at(t[2]) - a;
      const float scale = std::max(ab.squaredNorm(), ac.squaredNorm());
      if (!(ab.cross(ac).squaredNorm() > 1e-12f * scale * scale)) continue;
      for (int k = 0; k < 3; ++k) indices.push_back(static_cast<uint32_t>(t[k]));
    }
    THROW_CHECK_MSG(!indices.empty(), "every triangle of the mesh has zero area");
    const int64_t n = static_cast<int64_t>(mesh.vertices.size());
    const int64_t m = static_cast<int64_t>(indices.size() / 3);
    scene_.AddTriangles(core::Tensor(std::move(positions), {n, 3}),
                        core::Tensor(std::move(indices), {m, 3}));
  }

  std::vector<double> Distances(const std::vector<Eigen::Vector3d>& points) {
    if (points.empty()) return {};
    std::vector<float> query(3 * points.size());
    for (size_t i = 0; i < points.size(); ++i) {
      const Eigen::Vector3d p = points[i] - origin_;
      for (int k = 0; k < 3; ++k) query[3 * i + k] = static_cast<float>(p[k]);
    }
    const int64_t n = static_cast<int64_t>(points.size());
    const core::Tensor distance =
        scene_.ComputeDistance(core::Tensor(std::move(query), {n, 3}), threads_).Contiguous();
    THROW_CHECK(distance.GetDtype() == core::Float32);
    THROW_CHECK_EQ(distance.NumElements(), n);
    const float* values = distance.GetDataPtr<float>();
    return std::vector<double>(values, values + n);
  }

 private:
  Eigen::Vector3d origin_;
  int threads_;
  open3d::t::geometry::RaycastingScene scene_;
};

void CheckSurface(const TriangleMesh& mesh, const char* name) {
  THROW_CHECK_MSG(!mesh.triangles.empty(), "mesh " << name << " has no triangles");
  mesh.Check();
}

// The 256 BGR entries of OpenCV's Inferno map (the one ColorizeError and ColorBar draw).
const cv::Mat& InfernoTable() {
  static const cv::Mat table = [] {
    cv::Mat ramp(256, 1, CV_8UC1);
    for (int i = 0; i < 256; ++i) ramp.at<uint8_t>(i, 0) = static_cast<uint8_t>(i);
    cv::Mat colored;
    cv::applyColorMap(ramp, colored, cv::COLORMAP_INFERNO);
    return colored;
  }();
  return table;
}

}  // namespace

void MeshDistanceOptions::Check() const {
  THROW_CHECK_MSG(std::isfinite(beyond_m) && beyond_m >= 0.0, "beyond_m = " << beyond_m);
  THROW_CHECK_MSG(std::isfinite(max_distance_m) && max_distance_m >= 0.0,
                  "max_distance_m = " << max_distance_m);
}

DistanceSummary SummarizeDistances(std::vector<double> distance_m,
                                   const MeshDistanceOptions& options) {
  DistanceSummary summary;
  if (options.max_distance_m > 0.0) {
    const auto kept = std::partition(distance_m.begin(), distance_m.end(),
                                     [&](double d) { return d <= options.max_distance_m; });
    summary.outliers = static_cast<size_t>(distance_m.end() - kept);
    distance_m.erase(kept, distance_m.end());
  }
  summary.points = distance_m.size();
  if (distance_m.empty()) return summary;
  double sum = 0.0, sum_squares = 0.0;
  size_t beyond = 0;
  for (const double d : distance_m) {
    sum += d;
    sum_squares += d * d;
    summary.max_m = std::max(summary.max_m, d);
    if (d > options.beyond_m) ++beyond;
  }
  const double n = static_cast<double>(distance_m.size());
  summary.mean_m = sum / n;
  summary.rms_m = std::sqrt(sum_squares / n);
  summary.share_beyond = static_cast<double>(beyond) / n;
  summary.p95_m = Quantile(distance_m, 0.95);
  summary.median_m = Median(std::move(distance_m));
  return summary;
}

std::vector<Eigen::Vector3d> SampleSurface(const TriangleMesh& mesh, size_t count, uint64_t seed) {
  CheckSurface(mesh, "to sample");
  std::vector<double> cumulative(mesh.triangles.size());
  double total = 0.0;
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const Eigen::Vector3i& f = mesh.triangles[t];
    const Eigen::Vector3d& p0 = mesh.vertices[f[0]];
    total += 0.5 * (mesh.vertices[f[1]] - p0).cross(mesh.vertices[f[2]] - p0).norm();
    cumulative[t] = total;
  }
  THROW_CHECK_MSG(total > 0.0, "the mesh to sample has zero area");
  std::mt19937_64 random(seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  // The positions along the cumulative area, sorted: the points then come in the mesh's
  // triangle order, which is spatially coherent in most meshes, and closest-point queries in
  // that order run about a quarter faster than in random order (bench_mesh_distance).
  std::vector<double> at(count);
  for (double& a : at) a = uniform(random) * total;
  std::sort(at.begin(), at.end());
  std::vector<Eigen::Vector3d> points;
  points.reserve(count);
  size_t t = 0;
  for (size_t i = 0; i < count; ++i) {
    while (t + 1 < cumulative.size() && cumulative[t] <= at[i]) ++t;
    // Uniform in the triangle: (1 - √r1, √r1 (1 - r2), √r1 r2).
    const double s = std::sqrt(uniform(random)), r2 = uniform(random);
    const Eigen::Vector3i& f = mesh.triangles[t];
    points.push_back((1.0 - s) * mesh.vertices[f[0]] + s * (1.0 - r2) * mesh.vertices[f[1]] +
                     s * r2 * mesh.vertices[f[2]]);
  }
  return points;
}

std::vector<double> PointsToSurfaceDistance(const std::vector<Eigen::Vector3d>& points,
                                            const TriangleMesh& mesh) {
  CheckSurface(mesh, "B");
  if (points.empty()) return {};
  open3d::utility::SetVerbosityLevel(open3d::utility::VerbosityLevel::Error);
  SurfaceDistance to_mesh(mesh, BoxCentre(mesh));
  return to_mesh.Distances(points);
}

MeshDistanceResult ComputeMeshDistance(const TriangleMesh& a, const TriangleMesh& b,
                                       const MeshDistanceOptions& options) {
  const SteadyClock::time_point start = SteadyClock::now();
  CheckSurface(a, "A");
  CheckSurface(b, "B");
  options.Check();
  open3d::utility::SetVerbosityLevel(open3d::utility::VerbosityLevel::Error);
  const Eigen::Vector3d origin = BoxCentre(a);

  MeshDistanceResult result;
  {
    SurfaceDistance to_b(b, origin);
    result.a_vertex_distance_m = to_b.Distances(a.vertices);
    result.a_to_b = SummarizeDistances(
        options.samples > 0 ? to_b.Distances(SampleSurface(a, options.samples, options.seed))
                            : result.a_vertex_distance_m,
        options);
  }
  {
    SurfaceDistance to_a(a, origin);
    // Another stream of the same seed for B, so A's and B's samples are not correlated.
    result.b_to_a = SummarizeDistances(
        to_a.Distances(options.samples > 0
                           ? SampleSurface(b, options.samples, options.seed ^ 0x9e3779b97f4a7c15ull)
                           : b.vertices),
        options);
  }
  result.seconds = SecondsSince(start);
  return result;
}

TriangleMesh ColorByDistance(const TriangleMesh& mesh, const std::vector<double>& distance_m,
                             double max_m) {
  THROW_CHECK_EQ(distance_m.size(), mesh.vertices.size());
  THROW_CHECK_MSG(std::isfinite(max_m) && max_m > 0.0, "max_m = " << max_m);
  const cv::Mat& table = InfernoTable();
  TriangleMesh colored = mesh;
  colored.colors.resize(mesh.vertices.size());
  for (size_t i = 0; i < distance_m.size(); ++i) {
    // As ColorizeError's convertTo: round, saturate at both ends (NaN -> 0).
    const double scaled = std::isfinite(distance_m[i]) ? 255.0 * distance_m[i] / max_m : 0.0;
    const int index = static_cast<int>(std::lround(std::clamp(scaled, 0.0, 255.0)));
    const cv::Vec3b bgr = table.at<cv::Vec3b>(index, 0);
    colored.colors[i] = Eigen::Vector3d(bgr[2], bgr[1], bgr[0]) / 255.0;
  }
  return colored;
}

}  // namespace pairdepth
