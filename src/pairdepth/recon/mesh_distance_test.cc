#include "pairdepth/recon/mesh_distance.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <opencv2/imgproc.hpp>

#include "pairdepth/recon/testing.h"
#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

// A grid of nx x ny cells over [x0, x0 + sx] x [y0, y0 + sy] at height z(x, y).
template <typename Height>
TriangleMesh Grid(int nx, int ny, double x0, double y0, double sx, double sy, Height z) {
  return GridMesh(nx, ny, x0, x0 + sx, y0, y0 + sy,
                  [&z](double x, double y) { return Eigen::Vector3d(x, y, z(x, y)); });
}

TriangleMesh FlatGrid(int n, double x0, double size, double z) {
  return Grid(n, n, x0, x0, size, size, [z](double, double) { return z; });
}

// An icosphere: the icosahedron subdivided `levels` times, vertices on the sphere.
TriangleMesh Sphere(double radius, int levels) {
  const double g = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Eigen::Vector3d> v = {{-1, g, 0}, {1, g, 0}, {-1, -g, 0}, {1, -g, 0},
                                    {0, -1, g}, {0, 1, g}, {0, -1, -g}, {0, 1, -g},
                                    {g, 0, -1}, {g, 0, 1}, {-g, 0, -1}, {-g, 0, 1}};
  std::vector<Eigen::Vector3i> f = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                    {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                    {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                    {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  for (int level = 0; level < levels; ++level) {
    std::map<std::pair<int, int>, int> middle;
    auto mid = [&](int a, int b) {
      const std::pair<int, int> key(std::min(a, b), std::max(a, b));
      auto it = middle.find(key);
      if (it != middle.end()) return it->second;
      v.push_back(0.5 * (v[a] + v[b]));
      return middle[key] = static_cast<int>(v.size()) - 1;
    };
    std::vector<Eigen::Vector3i> next;
    for (const Eigen::Vector3i& t : f) {
      const int ab = mid(t[0], t[1]), bc = mid(t[1], t[2]), ca = mid(t[2], t[0]);
      next.emplace_back(t[0], ab, ca);
      next.emplace_back(t[1], bc, ab);
      next.emplace_back(t[2], ca, bc);
      next.emplace_back(ab, bc, ca);
    }
    f = next;
  }
  TriangleMesh mesh;
  for (const Eigen::Vector3d& p : v) mesh.vertices.push_back(radius * p.normalized());
  mesh.triangles = f;
  return mesh;
}

TriangleMesh Translated(TriangleMesh mesh, const Eigen::Vector3d& shift) {
  for (Eigen::Vector3d& v : mesh.vertices) v += shift;
  return mesh;
}

constexpr double kMm = 1e-3;

TEST(MeshDistanceTest, ParallelPlanesFiveMillimetresApart) {
  const TriangleMesh a = FlatGrid(40, -0.5, 1.0, 1.0);
  const TriangleMesh b = FlatGrid(25, -0.5, 1.0, 1.005);
  for (const size_t samples : {size_t{0}, size_t{5000}}) {
    MeshDistanceOptions options;
    options.samples = samples;
    const MeshDistanceResult r = ComputeMeshDistance(a, b, options);
    for (const DistanceSummary& s : {r.a_to_b, r.b_to_a}) {
      EXPECT_NEAR(s.mean_m, 5 * kMm, 0.01 * kMm);
      EXPECT_NEAR(s.median_m, 5 * kMm, 0.01 * kMm);
      EXPECT_NEAR(s.p95_m, 5 * kMm, 0.01 * kMm);
      EXPECT_NEAR(s.rms_m, 5 * kMm, 0.01 * kMm);
      EXPECT_EQ(s.share_beyond, 0.0);
      EXPECT_EQ(s.outliers, 0u);
    }
    EXPECT_EQ(r.a_to_b.points, samples > 0 ? samples : a.vertices.size());
    EXPECT_EQ(r.b_to_a.points, samples > 0 ? samples : b.vertices.size());
    ASSERT_EQ(r.a_vertex_distance_m.size(), a.vertices.size());
    EXPECT_NEAR(r.a_vertex_distance_m.front(), 5 * kMm, 0.01 * kMm);
  }
}

// Embree computes in float32: far from the origin (a georeferenced scan) that alone would
// cost 0.06 mm per coordinate at 1 km; the shift to A's centre keeps the precision.
TEST(MeshDistanceTest, KeepsPrecisionFarFromTheOrigin) {
  const Eigen::Vector3d far(1000.0, -2000.0, 500.0);
  const TriangleMesh a = Translated(FlatGrid(20, -0.5, 1.0, 1.0), far);
  const TriangleMesh b = Translated(FlatGrid(15, -0.5, 1.0, 1.005), far);
  const MeshDistanceResult r = ComputeMeshDistance(a, b);
  EXPECT_NEAR(r.a_to_b.mean_m, 5 * kMm, 0.01 * kMm);
  EXPECT_NEAR(r.b_to_a.max_m, 5 * kMm, 0.01 * kMm);
}

TEST(MeshDistanceTest, SpheresOneCentimetreApart) {
  const MeshDistanceResult r = ComputeMeshDistance(Sphere(1.0, 4), Sphere(1.01, 4));
  EXPECT_NEAR(r.a_to_b.mean_m, 10 * kMm, 0.02 * kMm);
  EXPECT_NEAR(r.b_to_a.mean_m, 10 * kMm, 0.02 * kMm);
  EXPECT_NEAR(r.a_to_b.max_m, 10 * kMm, 0.02 * kMm);
  // Every vertex is about 10 mm away: all beyond 9.9 mm.
  MeshDistanceOptions options;
  options.beyond_m = 0.0099;
  EXPECT_EQ(ComputeMeshDistance(Sphere(1.0, 3), Sphere(1.01, 3), options).a_to_b.share_beyond, 1.0);
}

// The distance is to the triangles, not to the other mesh's vertices: a coarse B whose
// vertices are 0.5 m apart is still at 5 mm everywhere.
TEST(MeshDistanceTest, DistanceIsToTrianglesNotVertices) {
  const MeshDistanceResult r =
      ComputeMeshDistance(FlatGrid(30, -0.5, 1.0, 0.0), FlatGrid(2, -0.5, 1.0, 0.005));
  EXPECT_NEAR(r.a_to_b.max_m, 5 * kMm, 0.01 * kMm);
}

// Marching cubes leaves triangles of zero area (two vertices at one place); Open3D's
// closest-point routine divides by the area and, built with assertions as Debian's is,
// aborts on them. They are left out, and the distances are those without them.
TEST(MeshDistanceTest, PointsToSurfaceDistanceIsTheVertexDistance) {
  const TriangleMesh plane = FlatGrid(6, -0.5, 1.0, 1.0);
  const std::vector<double> d =
      PointsToSurfaceDistance({{0.0, 0.0, 1.02}, {0.1, -0.2, 0.99}, {2.5, 0.0, 1.0}}, plane);
  ASSERT_EQ(d.size(), 3u);
  EXPECT_NEAR(d[0], 0.02, 1e-6);
  EXPECT_NEAR(d[1], 0.01, 1e-6);
  EXPECT_NEAR(d[2], 2.0, 1e-5);  // beyond the edge x = 0.5
}

TEST(MeshDistanceTest, ZeroAreaTrianglesChangeNothing) {
  const TriangleMesh a = FlatGrid(10, -0.5, 1.0, 0.0);
  TriangleMesh b = FlatGrid(8, -0.5, 1.0, 0.005);
  const MeshDistanceResult clean = ComputeMeshDistance(a, b);
  const int n = static_cast<int>(b.vertices.size());
  b.vertices.push_back(b.vertices[0]);           // a copy of vertex 0
  b.vertices.push_back({0.1, 0.1, 0.005});       // and a point on the plane
  b.triangles.push_back({0, n, n + 1});          // two corners at one place
  b.triangles.push_back({n + 1, n + 1, n + 1});  // a point
  const MeshDistanceResult r = ComputeMeshDistance(a, b);
  EXPECT_NEAR(r.a_to_b.mean_m, clean.a_to_b.mean_m, 1e-9);
  EXPECT_NEAR(r.a_to_b.max_m, 5 * kMm, 0.01 * kMm);
  TriangleMesh only_degenerate;
  only_degenerate.vertices = {{0, 0, 0}, {0, 0, 0}, {1, 0, 0}};
  only_degenerate.triangles = {{0, 1, 2}};
  EXPECT_THROW(ComputeMeshDistance(a, only_degenerate), CheckError);
}

TEST(MeshDistanceTest, MeshAgainstASubsetOfItself) {
  // A: the unit square in 20 x 20 cells; B: its triangles over x <= 0.5 (vertices compacted).
  const TriangleMesh a = FlatGrid(20, 0.0, 1.0, 2.0);
  TriangleMesh b;
  std::map<int, int> index;
  for (const Eigen::Vector3i& t : a.triangles) {
    bool left = true;
    for (int k = 0; k < 3; ++k) left = left && a.vertices[t[k]].x() <= 0.5 + 1e-12;
    if (!left) continue;
    Eigen::Vector3i mapped;
    for (int k = 0; k < 3; ++k) {
      auto [it, inserted] = index.emplace(t[k], static_cast<int>(b.vertices.size()));
      if (inserted) b.vertices.push_back(a.vertices[t[k]]);
      mapped[k] = it->second;
    }
    b.triangles.push_back(mapped);
  }
  ASSERT_EQ(b.triangles.size(), a.triangles.size() / 2);
  const MeshDistanceResult r = ComputeMeshDistance(a, b);
  EXPECT_LT(r.b_to_a.max_m, 1e-6);
  EXPECT_EQ(r.b_to_a.points, b.vertices.size());
  for (size_t i = 0; i < a.vertices.size(); ++i) {
    const double x = a.vertices[i].x();
    // Where B exists the distance is 0; beyond it, the distance to B's edge at x = 0.5.
    EXPECT_NEAR(r.a_vertex_distance_m[i], std::max(0.0, x - 0.5), 1e-6) << "x = " << x;
  }
  EXPECT_NEAR(r.a_to_b.median_m, 0.0, 1e-6);  // 231 of the 441 vertices have x <= 0.5
  EXPECT_NEAR(r.a_to_b.max_m, 0.5, 1e-6);
}

TEST(MeshDistanceTest, ShareBeyondAndOutliers) {
  // A: two equal patches, one 2 mm above the plane B, the other 50 mm above it.
  const TriangleMesh a = JoinMeshes(FlatGrid(10, 0.0, 0.4, 0.002),
                                    Translated(FlatGrid(10, 0.0, 0.4, 0.050), {0.5, 0, 0}));
  const TriangleMesh b = FlatGrid(4, -0.5, 2.0, 0.0);
  const MeshDistanceResult r = ComputeMeshDistance(a, b);
  EXPECT_EQ(r.a_to_b.points, a.vertices.size());
  EXPECT_DOUBLE_EQ(r.a_to_b.share_beyond, 0.5);
  EXPECT_NEAR(r.a_to_b.mean_m, 26 * kMm, 0.01 * kMm);
  EXPECT_NEAR(r.a_to_b.max_m, 50 * kMm, 0.01 * kMm);
  MeshDistanceOptions options;
  options.beyond_m = 0.060;
  EXPECT_EQ(ComputeMeshDistance(a, b, options).a_to_b.share_beyond, 0.0);

  // With max_distance_m = 30 mm the far patch is outliers, counted apart.
  options = {};
  options.max_distance_m = 0.030;
  const MeshDistanceResult cut = ComputeMeshDistance(a, b, options);
  EXPECT_EQ(cut.a_to_b.outliers, a.vertices.size() / 2);
  EXPECT_EQ(cut.a_to_b.points, a.vertices.size() / 2);
  EXPECT_NEAR(cut.a_to_b.mean_m, 2 * kMm, 0.01 * kMm);
  EXPECT_NEAR(cut.a_to_b.max_m, 2 * kMm, 0.01 * kMm);
  EXPECT_EQ(cut.a_to_b.share_beyond, 0.0);
  EXPECT_EQ(cut.a_vertex_distance_m.size(), a.vertices.size());  // the heat-map keeps them all
  EXPECT_NEAR(cut.a_vertex_distance_m.back(), 50 * kMm, 0.01 * kMm);
}

TEST(MeshDistanceTest, AreaSamplingDoesNotDependOnTheTriangulation) {
  // The same unit square, coarsely triangulated, and with its left half 40 times finer.
  auto flat = [](double, double) { return 0.0; };
  const TriangleMesh coarse = Grid(2, 2, 0.0, 0.0, 1.0, 1.0, flat);
  const TriangleMesh fine =
      JoinMeshes(Grid(40, 80, 0.0, 0.0, 0.5, 1.0, flat), Grid(1, 2, 0.5, 0.0, 0.5, 1.0, flat));
  EXPECT_NEAR(coarse.Area(), fine.Area(), 1e-12);
  // B: a slope, so the distance grows with x: 0.1 + 0.1 x (over the plane's normal length).
  const TriangleMesh b =
      Grid(4, 4, -1.0, -1.0, 3.0, 3.0, [](double x, double) { return 0.1 + 0.1 * x; });
  const double truth = 0.15 / std::sqrt(1.01);  // the area mean over the square
  MeshDistanceOptions options;
  options.samples = 20000;
  const double mean_coarse = ComputeMeshDistance(coarse, b, options).a_to_b.mean_m;
  const double mean_fine = ComputeMeshDistance(fine, b, options).a_to_b.mean_m;
  EXPECT_NEAR(mean_coarse / truth, 1.0, 0.01);
  EXPECT_NEAR(mean_fine / mean_coarse, 1.0, 0.02);
  // At the vertices the fine left half outweighs the right: the figure is off by > 10 %.
  const double vertex_coarse = ComputeMeshDistance(coarse, b).a_to_b.mean_m;
  const double vertex_fine = ComputeMeshDistance(fine, b).a_to_b.mean_m;
  EXPECT_GT(std::abs(vertex_fine / vertex_coarse - 1.0), 0.1);
}

TEST(MeshDistanceTest, SamplesAreOnTheSurfaceAndRepeatable) {
  const TriangleMesh sphere = Sphere(0.5, 2);
  const std::vector<Eigen::Vector3d> p = SampleSurface(sphere, 1000, 7);
  const std::vector<Eigen::Vector3d> q = SampleSurface(sphere, 1000, 7);
  const std::vector<Eigen::Vector3d> other = SampleSurface(sphere, 1000, 8);
  ASSERT_EQ(p.size(), 1000u);
  EXPECT_EQ(p[123], q[123]);
  EXPECT_NE(p[123], other[123]);
  for (const Eigen::Vector3d& point : p) {
    EXPECT_LE(point.norm(), 0.5 + 1e-12);
    EXPECT_GT(point.norm(), 0.48);  // inside the chords of a level-2 icosphere
  }
}

TEST(MeshDistanceTest, RefusesMeshesWithoutTriangles) {
  TriangleMesh empty;
  empty.vertices = {{0, 0, 0}, {1, 0, 0}};
  const TriangleMesh plane = FlatGrid(2, 0.0, 1.0, 0.0);
  EXPECT_TRUE(Contains(CheckErrorMessage([&] { ComputeMeshDistance(empty, plane); }),
                       "mesh A has no triangles"));
  EXPECT_TRUE(Contains(CheckErrorMessage([&] { ComputeMeshDistance(plane, empty); }),
                       "mesh B has no triangles"));
}

TEST(SummarizeDistancesTest, KnownFigures) {
  const DistanceSummary s = SummarizeDistances({0.001, 0.002, 0.003, 0.004, 0.020}, {});
  EXPECT_EQ(s.points, 5u);
  EXPECT_NEAR(s.mean_m, 0.006, 1e-12);
  EXPECT_NEAR(s.median_m, 0.003, 1e-12);
  EXPECT_NEAR(s.p95_m, 0.020, 1e-12);
  EXPECT_NEAR(s.rms_m, std::sqrt((1 + 4 + 9 + 16 + 400) / 5.0) * 1e-3, 1e-12);
  EXPECT_NEAR(s.max_m, 0.020, 1e-12);
  EXPECT_NEAR(s.share_beyond, 0.2, 1e-12);
}

TEST(ColorByDistanceTest, EndsOfTheErrorColourMap) {
  TriangleMesh mesh = FlatGrid(1, 0.0, 1.0, 0.0);  // 4 vertices
  const double max_m = 0.044;
  const TriangleMesh colored = ColorByDistance(mesh, {0.0, max_m, 2 * max_m, 0.5 * max_m}, max_m);
  ASSERT_EQ(colored.colors.size(), 4u);
  EXPECT_EQ(colored.triangles, mesh.triangles);
  // The ends of OpenCV's Inferno, as ColorizeError and ColorBar draw them.
  cv::Mat ends(1, 3, CV_8UC1);
  ends.at<uint8_t>(0, 0) = 0;
  ends.at<uint8_t>(0, 1) = 255;
  ends.at<uint8_t>(0, 2) = 128;
  cv::Mat bgr;
  cv::applyColorMap(ends, bgr, cv::COLORMAP_INFERNO);
  auto rgb = [&](int k) -> Eigen::Vector3d {
    const cv::Vec3b c = bgr.at<cv::Vec3b>(0, k);
    return Eigen::Vector3d(c[2], c[1], c[0]) / 255.0;
  };
  EXPECT_LT((colored.colors[0] - rgb(0)).norm(), 1e-12);
  EXPECT_LT((colored.colors[1] - rgb(1)).norm(), 1e-12);
  EXPECT_LT((colored.colors[2] - rgb(1)).norm(), 1e-12);  // beyond max saturates
  EXPECT_LT((colored.colors[3] - rgb(2)).norm(), 1e-12);
  EXPECT_LT(colored.colors[0].sum(), 0.1);  // dark at 0
  EXPECT_GT(colored.colors[1].sum(), 2.0);  // bright at the maximum
  EXPECT_FALSE(CheckErrorMessage([&] { ColorByDistance(mesh, {0.0}, max_m); }).empty());
}

}  // namespace
}  // namespace pairdepth
