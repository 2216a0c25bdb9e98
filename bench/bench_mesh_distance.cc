// Speed of the reconstruction figures (recon/mesh_distance.h, recon/render.h):
//
//   ./build/bin/bench_mesh_distance [--threads 2] [--triangles 200000] [--reps 3] [--png F]
//
// Prints the time of ComputeMeshDistance both ways between two noisy spheres of --triangles
// triangles each (vertices, and 200k area samples), against the figure issue sets (<= 2 s on
// 2 threads), and of RenderMesh / RenderMeshDepth of one of them at 640x480, with the load
// average and peak memory.

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <string>

#include "bench_util.h"
#include "pairdepth/recon/mesh_distance.h"
#include "pairdepth/recon/render.h"
#include "pairdepth/util/parallel.h"

namespace {

using namespace pairdepth;  // NOLINT: a bench program

// A sphere of about `triangles` triangles (a latitude-longitude grid) whose radius carries
// Gaussian noise of `noise_m`: the surface a TSDF gives of a ball.
TriangleMesh NoisySphere(int triangles, double radius, double noise_m, uint64_t seed) {
  const int rings = static_cast<int>(std::lround(std::sqrt(triangles / 3.2)));
  const int segments = triangles / (2 * rings);
  std::mt19937_64 random(seed);
  std::normal_distribution<double> noise(0.0, noise_m);
  TriangleMesh mesh;
  for (int j = 0; j <= rings; ++j) {
    const double theta = M_PI * j / rings;
    for (int i = 0; i <= segments; ++i) {
      const double phi = 2 * M_PI * i / segments;
      const double r = radius + noise(random);
      mesh.vertices.emplace_back(r * std::sin(theta) * std::cos(phi),
                                 r * std::sin(theta) * std::sin(phi), r * std::cos(theta));
    }
  }
  for (int j = 0; j < rings; ++j) {
    for (int i = 0; i < segments; ++i) {
      const int a = j * (segments + 1) + i, b = a + 1, c = a + segments + 1, d = c + 1;
      mesh.triangles.emplace_back(a, d, b);
      mesh.triangles.emplace_back(a, c, d);
    }
  }
  return mesh;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Speed of ComputeMeshDistance and RenderMesh"};
  int threads = 2, triangles = 200000, reps = 3;
  app.add_option("--threads", threads, "Worker threads")->capture_default_str();
  app.add_option("--triangles", triangles, "Triangles per mesh")->capture_default_str();
  app.add_option("--reps", reps, "Timed repetitions (the upper median is printed)")
      ->capture_default_str();
  std::string png;
  app.add_option("--png", png, "Also write the RenderMesh picture there (to look at)");
  CLI11_PARSE(app, argc, argv);
  bench::InitBenchProcess(threads);

  const TriangleMesh a = NoisySphere(triangles, 0.5, 0.002, 1);
  const TriangleMesh b = NoisySphere(triangles, 0.505, 0.002, 2);
  std::printf("meshes: %zu and %zu triangles (%zu, %zu vertices); %d threads; load %s\n",
              a.triangles.size(), b.triangles.size(), a.vertices.size(), b.vertices.size(),
              GetNumThreads(), bench::LoadAverage().c_str());

  MeshDistanceResult result;
  const double vertices_s = bench::MedianSeconds(reps, [&] { result = ComputeMeshDistance(a, b); });
  std::printf(
      "ComputeMeshDistance both ways, at the vertices:   %.3f s (target <= 2 s on 2 threads)  "
      "mean %.2f / %.2f mm\n",
      vertices_s, 1e3 * result.a_to_b.mean_m, 1e3 * result.b_to_a.mean_m);
  MeshDistanceOptions sampled;
  sampled.samples = 200000;
  const double samples_s =
      bench::MedianSeconds(reps, [&] { result = ComputeMeshDistance(a, b, sampled); });
  std::printf(
      "ComputeMeshDistance both ways, 200k area samples: %.3f s (target <= 2 s on 2 threads)  "
      "mean %.2f / %.2f mm\n",
      samples_s, 1e3 * result.a_to_b.mean_m, 1e3 * result.b_to_a.mean_m);

  Rigid3d pose;
  const PinholeCamera camera = DefaultMeshView(a, &pose);
  cv::Mat image;
  const double render_s = bench::MedianSeconds(reps, [&] { image = RenderMesh(a, camera, pose); });
  const double depth_s =
      bench::MedianSeconds(reps, [&] { image = RenderMeshDepth(a, camera, pose); });
  std::printf("RenderMesh %zu triangles at %dx%d:      %.1f ms (RenderMeshDepth %.1f ms)\n",
              a.triangles.size(), camera.width, camera.height, 1e3 * render_s, 1e3 * depth_s);
  if (!png.empty()) cv::imwrite(png, RenderMesh(a, camera, pose));
  std::printf("peak memory %.0f MiB\n", bench::PeakRssMiB());
  return 0;
}
