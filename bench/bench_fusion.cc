// pairdepth fuse's speed: FuseFrames on 7 simulated 640x480 frames 15 degrees apart (the
// paper's section 6: a subject seen from 7 sides over a 90-degree turn), in three modes:
//   static  - the masked figure, tracked (the paper's case: a person on a chair),
//   given   - the same frames with their true poses (integration and meshing alone),
//   tracked - the whole scene up to 3.5 m, tracked (a moving camera in a room).
// Plain program: prints the median wall time of --reps runs per mode, the triangles and
// the tracking error against the true poses.
//   ./build/bin/bench_fusion [--reps 3] [--threads 2] [--open3d-threads 1]

#include <CLI/CLI.hpp>
#include <cstdio>

#include "bench_util.h"
#include "pairdepth/recon/fusion.h"
#include "pairdepth/sim/scene.h"
#include "pairdepth/util/parallel.h"

namespace pairdepth {
namespace {

struct Orbit {
  PinholeCamera camera = PinholeCamera::FromIntrinsics(640, 480, 525, 525, 319.5, 239.5);
  std::vector<Rigid3d> world_from_camera;
  std::vector<FusionFrame> frames;
};

// The camera 1.5 m from the figure, turning about it by 15 degrees a frame.
Orbit MakeOrbit(const Scene& scene, bool figure_mask) {
  Orbit orbit;
  const Eigen::Vector3d target = scene.FigureRootAt(0.0);
  Eigen::Vector3d away = scene.SuggestedWorldFromCamera().translation - target;
  away.y() = 0;
  const Eigen::Vector3d position = target + 1.5 * away.normalized() + Eigen::Vector3d(0, 0.3, 0);
  const Eigen::Vector3d z = (target - position).normalized();
  const Eigen::Vector3d x = Eigen::Vector3d(0, -1, 0).cross(z).normalized();
  Eigen::Matrix3d rotation;
  rotation << x, z.cross(x), z;
  const Rigid3d first(Eigen::Quaterniond(rotation), position);
  for (int i = 0; i < 7; ++i) {
    const Eigen::Matrix3d turn =
        Eigen::AngleAxisd(15.0 * i * M_PI / 180, Eigen::Vector3d::UnitY()).toRotationMatrix();
    orbit.world_from_camera.push_back(Rigid3d(Eigen::Quaterniond(turn), target - turn * target) *
                                      first);
    RenderBuffers buffers;
    scene.Render(0.0, orbit.camera, orbit.world_from_camera.back(), &buffers,
                 kRenderDepth | kRenderColor | kRenderObjectId);
    FusionFrame frame;
    frame.timestamp_s = i / 30.0;
    frame.depth_m = buffers.depth_m;
    buffers.color.convertTo(frame.color_bgr, CV_8UC3, 255.0);
    if (figure_mask) frame.mask = buffers.object_id == kObjectFigure;
    orbit.frames.push_back(frame);
  }
  return orbit;
}

void Run(const char* name, const Orbit& orbit, const FusionOptions& options, int reps) {
  FusionResult result;
  const double seconds = bench::MedianSeconds(reps, [&] {
    result = FuseFrames(orbit.camera, orbit.frames, orbit.world_from_camera, options);
  });
  double worst_deg = 0, worst_mm = 0;
  const Rigid3d first_inverse = orbit.world_from_camera[0].Inverse();
  for (size_t i = 0; i < orbit.frames.size(); ++i) {
    const Rigid3d truth = first_inverse * orbit.world_from_camera[i];
    worst_deg = std::max(worst_deg, RotationDifferenceDeg(result.world_from_camera[i], truth));
    worst_mm =
        std::max(worst_mm, 1000 * TranslationDifferenceM(result.world_from_camera[i], truth));
  }
  std::printf(
      "%-8s 7 frames 640x480: %6.3f s (median of %d), voxel %.1f mm, %8zu triangles, "
      "worst pose error %.3f deg / %.2f mm, tracking %s\n",
      name, seconds, reps, 1000 * result.voxel_m, result.mesh.triangles.size(), worst_deg, worst_mm,
      result.tracking_converged ? "converged" : "NOT converged");
}

}  // namespace
}  // namespace pairdepth

int main(int argc, char** argv) {
  using namespace pairdepth;
  CLI::App app{"FuseFrames speed on 7 simulated 640x480 frames", "bench_fusion"};
  int reps = 3;
  app.add_option("--reps", reps, "Timed runs per mode (after one warm-up)")->capture_default_str();
  int threads = 0, open3d_threads = 1;
  app.add_option("--open3d-threads", open3d_threads,
                 "Open3D's OpenMP threads (FusionOptions::open3d_threads; 0 = --threads)")
      ->capture_default_str();
  app.add_option("--threads", threads, "Threads, OpenMP's included (0 = all cores)")
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  bench::InitBenchProcess(threads);
  SceneOptions scene_options;
  scene_options.texture_size = 256;
  const Scene scene = Scene::Random(7, scene_options);
  const Orbit masked = MakeOrbit(scene, true);
  const Orbit full = MakeOrbit(scene, false);
  std::printf("bench_fusion: %d threads, Open3D %d, load average %s\n", GetNumThreads(),
              open3d_threads > 0 ? open3d_threads : GetNumThreads(), bench::LoadAverage().c_str());
  FusionOptions options;
  options.open3d_threads = open3d_threads;
  options.poses = PoseMode::kStatic;
  Run("static", masked, options, reps);
  options.poses = PoseMode::kGiven;
  Run("given", masked, options, reps);
  options.poses = PoseMode::kTrack;
  options.max_depth_m = 3.5;
  Run("tracked", full, options, reps);
  std::printf("peak memory %.0f MiB\n", bench::PeakRssMiB());
  return 0;
}
