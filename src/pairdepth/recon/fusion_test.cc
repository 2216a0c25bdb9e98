#include "pairdepth/recon/fusion.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "pairdepth/geometry/testing.h"
#include "pairdepth/sim/scene.h"
#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

PinholeCamera Camera640() {
  return PinholeCamera::FromIntrinsics(640, 480, 525, 525, 319.5, 239.5);
}

FusionFrame RenderFrame(const Scene& scene, const PinholeCamera& camera,
                        const Rigid3d& world_from_camera, double timestamp_s,
                        bool figure_mask = false) {
  RenderBuffers buffers;
  scene.Render(0.0, camera, world_from_camera, &buffers,
               kRenderDepth | kRenderColor | kRenderObjectId);
  FusionFrame frame;
  frame.timestamp_s = timestamp_s;
  frame.depth_m = buffers.depth_m;
  buffers.color.convertTo(frame.color_bgr, CV_8UC3, 255.0);
  if (figure_mask) frame.mask = buffers.object_id == kObjectFigure;
  return frame;
}

Rigid3d Shift(double x, double y, double z) {
  return Rigid3d(Eigen::Quaterniond::Identity(), {x, y, z});
}

double MeanAbsZError(const TriangleMesh& mesh, double z) {
  double sum = 0;
  for (const Eigen::Vector3d& v : mesh.vertices) sum += std::abs(v.z() - z);
  return sum / static_cast<double>(mesh.vertices.size());
}

// (1) Given the true poses, the fused plane lies on the plane and covers what was seen.
TEST(FuseFrames, GivenPosesPutAPlaneAt1500MmAndCoverItsArea) {
  const Scene scene = Scene::Plane(1.5);
  const PinholeCamera camera = Camera640();
  std::vector<FusionFrame> frames;
  std::vector<Rigid3d> poses;
  for (int i = 0; i < 3; ++i) {
    // Camera i is 0.1 m * i to the right of camera 0 (in its frame), on the trajectory's world.
    poses.push_back(Scene::PlaneCameraPose() * Shift(0.1 * i, 0, 0));
    frames.push_back(RenderFrame(scene, camera, poses.back(), 0.1 * i));
  }
  FusionOptions options;
  options.poses = PoseMode::kGiven;
  const FusionResult result = FuseFrames(camera, frames, poses, options);
  EXPECT_NEAR(result.voxel_m, 1.4 * 1.5 / 525, 1e-9);  // 4 mm
  EXPECT_NEAR(result.truncation_m, 5 * result.voxel_m, 1e-12);
  EXPECT_TRUE(result.tracking.empty());
  ASSERT_EQ(result.world_from_camera.size(), 3u);
  EXPECT_NEAR_RIGID(result.world_from_camera[0], Rigid3d(), 1e-9, 1e-12);
  EXPECT_NEAR_RIGID(result.world_from_camera[2], Shift(0.2, 0, 0), 1e-9, 1e-12);
  EXPECT_LT(MeanAbsZError(result.mesh, 1.5), 0.002);
  // Seen: the image's footprint at 1.5 m, widened by the 0.2 m the camera moved.
  const double expected_area = (640 * 1.5 / 525 + 0.2) * (480 * 1.5 / 525);
  EXPECT_NEAR(result.mesh.Area(), expected_area, 0.1 * expected_area);
  ASSERT_EQ(result.mesh.colors.size(), result.mesh.vertices.size());
  double spread = 0;  // the plane's texture reaches the vertex colours
  for (const Eigen::Vector3d& c : result.mesh.colors)
    spread = std::max(spread, std::abs(c.x() - 0.5));
  EXPECT_GT(spread, 0.1);
  std::printf("plane: %zu triangles, mean |z - 1.5| %.3f mm, area %.3f of %.3f m^2, %.2f s\n",
              result.mesh.triangles.size(), 1000 * MeanAbsZError(result.mesh, 1.5),
              result.mesh.Area(), expected_area, result.seconds);
}

TEST(FuseFrames, WithoutColourTheMeshIsGrey) {
  const Scene scene = Scene::Plane(1.5);
  FusionFrame frame = RenderFrame(scene, Camera640(), Scene::PlaneCameraPose(), 0);
  frame.color_bgr.release();
  FusionOptions options;
  options.poses = PoseMode::kGiven;
  const FusionResult result = FuseFrames(Camera640(), {frame}, {Rigid3d()}, options);
  ASSERT_FALSE(result.mesh.colors.empty());
  for (const Eigen::Vector3d& c : result.mesh.colors) ASSERT_EQ(c, Eigen::Vector3d(0.5, 0.5, 0.5));
}

// A lens with strong barrel distortion, a plane slanted by 30 degrees: each frame is
// resampled into the pinhole camera, so the plane stays flat; ignoring the distortion (the
// pinhole part alone) bends it by centimetres.
TEST(FuseFrames, UndistortsBeforeIntegrating) {
  const Scene scene = Scene::Plane(1.5);
  PinholeCamera camera = Camera640();
  camera.distortion = {-0.25, 0.08, 0.001, -0.001, 0.0, 0, 0, 0};
  const Rigid3d pose =
      Scene::PlaneCameraPose() *
      Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(30 * M_PI / 180, Eigen::Vector3d::UnitY())),
              Eigen::Vector3d::Zero());
  const FusionFrame frame = RenderFrame(scene, camera, pose, 0);
  FusionOptions options;
  options.poses = PoseMode::kGiven;
  auto plane_error = [&](const FusionResult& result) {
    double sum = 0;
    for (const Eigen::Vector3d& v : result.mesh.vertices) sum += std::abs((pose * v).z() - 1.5);
    return sum / static_cast<double>(result.mesh.vertices.size());
  };
  const double exact = plane_error(FuseFrames(camera, {frame}, {pose}, options));
  PinholeCamera pinhole_part = camera;
  pinhole_part.distortion = {};
  const double ignored = plane_error(FuseFrames(pinhole_part, {frame}, {pose}, options));
  std::printf("slanted plane through a distorted lens: %.2f mm undistorted, %.2f mm ignoring it\n",
              1000 * exact, 1000 * ignored);
  EXPECT_LT(exact, 0.002);
  EXPECT_GT(ignored, 0.01);
}

// The camera orbits a point 1.5 m ahead (the figure) by 15 degrees a frame, 90 degrees in
// all, as the paper's 7 frames of a person turning on a chair.
struct Orbit {
  Scene scene;
  PinholeCamera camera = Camera640();
  std::vector<Rigid3d> world_from_camera;
  std::vector<FusionFrame> frames;
};

Orbit MakeOrbit(int count, double step_deg, bool figure_mask) {
  SceneOptions scene_options;
  scene_options.texture_size = 256;
  Orbit orbit;
  orbit.scene = Scene::Random(7, scene_options);
  const Eigen::Vector3d target = orbit.scene.FigureRootAt(0.0);
  Eigen::Vector3d away = orbit.scene.SuggestedWorldFromCamera().translation - target;
  away.y() = 0;
  const Eigen::Vector3d position = target + 1.5 * away.normalized() + Eigen::Vector3d(0, 0.3, 0);
  const Eigen::Vector3d z = (target - position).normalized();
  const Eigen::Vector3d x = Eigen::Vector3d(0, -1, 0).cross(z).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d rotation;
  rotation << x, y, z;
  const Rigid3d first(Eigen::Quaterniond(rotation), position);
  for (int i = 0; i < count; ++i) {
    const Eigen::Matrix3d turn =
        Eigen::AngleAxisd(step_deg * i * M_PI / 180, Eigen::Vector3d::UnitY()).toRotationMatrix();
    const Rigid3d about_target(Eigen::Quaterniond(turn), target - turn * target);
    orbit.world_from_camera.push_back(about_target * first);
    orbit.frames.push_back(RenderFrame(orbit.scene, orbit.camera, orbit.world_from_camera.back(),
                                       i / 30.0, figure_mask));
  }
  return orbit;
}

void ExpectTrackedPoses(const Orbit& orbit, const FusionResult& result) {
  ASSERT_EQ(result.world_from_camera.size(), orbit.frames.size());
  ASSERT_EQ(result.tracking.size(), orbit.frames.size());
  const Rigid3d first_inverse = orbit.world_from_camera[0].Inverse();
  for (size_t i = 0; i < orbit.frames.size(); ++i) {
    const Rigid3d truth = first_inverse * orbit.world_from_camera[i];
    EXPECT_NEAR_RIGID(result.world_from_camera[i], truth, 1.0, 0.010) << "frame " << i;
    EXPECT_TRUE(result.tracking[i].converged) << "frame " << i;
    std::printf("  frame %zu: %.3f deg, %.1f mm off; fitness %.3f, rmse %.2f mm\n", i,
                RotationDifferenceDeg(result.world_from_camera[i], truth),
                1000 * TranslationDifferenceM(result.world_from_camera[i], truth),
                result.tracking[i].fitness, 1000 * result.tracking[i].inlier_rmse_m);
  }
  EXPECT_TRUE(result.tracking_converged);
}

// (2) Tracking recovers 15-degree steps frame to model.
TEST(FuseFrames, TracksSevenFramesFifteenDegreesApart) {
  const Orbit orbit = MakeOrbit(7, 15.0, false);
  FusionOptions options;
  options.max_depth_m = 3.5;
  const FusionResult result = FuseFrames(orbit.camera, orbit.frames, {}, options);
  std::printf("track: %zu triangles, voxel %.1f mm, %.2f s\n", result.mesh.triangles.size(),
              1000 * result.voxel_m, result.seconds);
  ExpectTrackedPoses(orbit, result);
}

// kStatic: only the masked subject is tracked (the camera poses in its frame).
TEST(FuseFrames, StaticCameraTracksTheMaskedSubject) {
  const Orbit orbit = MakeOrbit(7, 15.0, true);
  FusionOptions options;
  options.poses = PoseMode::kStatic;
  const FusionResult result = FuseFrames(orbit.camera, orbit.frames, {}, options);
  std::printf("static: %zu triangles, voxel %.1f mm, %.2f s\n", result.mesh.triangles.size(),
              1000 * result.voxel_m, result.seconds);
  ExpectTrackedPoses(orbit, result);
  // Only the figure is in the mesh: every vertex within 0.6 m of its pelvis.
  const Eigen::Vector3d root = orbit.world_from_camera[0].Inverse() * orbit.scene.FigureRootAt(0.0);
  double farthest = 0;
  for (const Eigen::Vector3d& v : result.mesh.vertices)
    farthest = std::max(farthest, (v - root).norm());
  EXPECT_LT(farthest, 1.2);

  std::vector<FusionFrame> unmasked = orbit.frames;
  unmasked[3].mask.release();
  EXPECT_TRUE(Contains(InputErrorMessage([&] { FuseFrames(orbit.camera, unmasked, {}, options); }),
                       "static camera: a mask of the moving subject is needed for every frame"));
}

// (3) Noise cannot be tracked; a first frame with nothing in range cannot start tracking.
TEST(FuseFrames, NoiseIsNotConvergedAndEmptyDepthIsRefused) {
  const Scene scene = Scene::Plane(1.5);
  const PinholeCamera camera = Camera640();
  std::vector<FusionFrame> frames = {RenderFrame(scene, camera, Scene::PlaneCameraPose(), 0)};
  FusionFrame noise = frames[0];
  noise.timestamp_s = 0.1;
  noise.depth_m = cv::Mat(480, 640, CV_32FC1);
  cv::randu(noise.depth_m, 0.5, 3.0);
  frames.push_back(noise);
  FusionOptions skip_lost;  // integrating the noise would fill metres of TSDF: slow
  skip_lost.integrate_lost_frames = false;
  const FusionResult result = FuseFrames(camera, frames, {}, skip_lost);
  ASSERT_EQ(result.tracking.size(), 2u);
  EXPECT_TRUE(result.tracking[0].converged);
  EXPECT_FALSE(result.tracking[1].converged);
  EXPECT_LT(result.tracking[1].fitness, 0.5);
  EXPECT_FALSE(result.tracking_converged);

  FusionFrame empty = frames[0];
  empty.depth_m = cv::Mat(480, 640, CV_32FC1, cv::Scalar(0));  // a new buffer
  EXPECT_EQ(
      InputErrorMessage([&] {
        FuseFrames(camera, {empty, frames[0]}, {}, FusionOptions());
      }),
      "the first fused frame (t = 0 s) has no depth within 0.1-inf m; tracking starts from it");
  // A later empty frame: not converged, not integrated.
  const FusionResult later = FuseFrames(camera, {frames[0], empty}, {}, FusionOptions());
  EXPECT_FALSE(later.tracking[1].converged);
  FusionOptions far;
  far.poses = PoseMode::kGiven;
  far.max_depth_m = 1.0;
  EXPECT_EQ(InputErrorMessage([&] { FuseFrames(camera, {frames[0]}, {Rigid3d()}, far); }),
            "the fused mesh is empty: no frame has depth within 0.1-1 m");
  FusionFrame masked_out = frames[0];
  masked_out.mask = cv::Mat::zeros(480, 640, CV_8UC1);
  far.max_depth_m = 0;
  EXPECT_TRUE(
      Contains(InputErrorMessage([&] { FuseFrames(camera, {masked_out}, {Rigid3d()}, far); }),
               "the fused mesh is empty: the masks are empty"));
}

// (4) The mask and the depth range drop what they should.
TEST(FuseFrames, MasksAndDepthRangeRemoveWhatTheyShould) {
  const Scene scene = Scene::Plane(1.5);
  const PinholeCamera camera = Camera640();
  FusionFrame frame = RenderFrame(scene, camera, Scene::PlaneCameraPose(), 0);
  // The right half at 2.5 m.
  frame.depth_m(cv::Rect(320, 0, 320, 480)).setTo(2.5f);
  FusionOptions options;
  options.poses = PoseMode::kGiven;
  options.voxel_m = 0.005;
  auto z_range = [](const TriangleMesh& mesh) {
    double lo = 1e9, hi = -1e9;
    for (const Eigen::Vector3d& v : mesh.vertices)
      lo = std::min(lo, v.z()), hi = std::max(hi, v.z());
    return std::make_pair(lo, hi);
  };
  const FusionResult both = FuseFrames(camera, {frame}, {Rigid3d()}, options);
  EXPECT_LT(z_range(both.mesh).first, 1.51);
  EXPECT_GT(z_range(both.mesh).second, 2.49);
  options.max_depth_m = 2.0;
  const FusionResult near = FuseFrames(camera, {frame}, {Rigid3d()}, options);
  EXPECT_LT(z_range(near.mesh).second, 1.55);
  options.max_depth_m = 0;
  options.min_depth_m = 2.0;
  const FusionResult far = FuseFrames(camera, {frame}, {Rigid3d()}, options);
  EXPECT_GT(z_range(far.mesh).first, 2.45);
  // A mask of the top half of the near plane: vertices above the image centre only (y < 0),
  // about a quarter of the image's footprint.
  options.min_depth_m = 0.1;
  frame.mask = cv::Mat::zeros(480, 640, CV_8UC1);
  frame.mask(cv::Rect(0, 0, 320, 240)).setTo(255);
  const FusionResult masked = FuseFrames(camera, {frame}, {Rigid3d()}, options);
  double max_x = -1e9, max_y = -1e9;
  for (const Eigen::Vector3d& v : masked.mesh.vertices)
    max_x = std::max(max_x, v.x()), max_y = std::max(max_y, v.y());
  EXPECT_LT(max_x, 0.01);
  EXPECT_LT(max_y, 0.01);
  EXPECT_LT(z_range(masked.mesh).second, 1.55);
  const double quarter = (640 * 1.5 / 525) * (480 * 1.5 / 525) / 4;
  EXPECT_NEAR(masked.mesh.Area(), quarter, 0.1 * quarter);
}

// A box at 1.2 m in front of a wall at 2.0 m, its silhouette smeared over 3 pixels of
// flying depth between the two (what a sensor's edge and a network's blur both give).
// Fused as it is, the smear is a skirt of surface hanging between box and wall; with the
// default 2-pixel edge margin none of it is left, and the box and the wall are still there.
TEST(FuseFrames, EdgeMarginLeavesOutTheFlyingPixelsAtASilhouette) {
  const PinholeCamera camera = Camera640();
  cv::Mat depth(480, 640, CV_32FC1, cv::Scalar(2.0f));
  const cv::Rect box(220, 140, 200, 200);
  depth(box).setTo(1.2f);
  for (int k = 1; k <= 3; ++k) {  // ring k outside the box: k/4 of the way to the wall
    const cv::Rect ring(box.x - k, box.y - k, box.width + 2 * k, box.height + 2 * k);
    const float z = 1.2f + 0.8f * k / 4.0f;
    for (int v = ring.y; v < ring.y + ring.height; ++v) {
      for (int u = ring.x; u < ring.x + ring.width; ++u) {
        const bool on_ring = v == ring.y || v == ring.y + ring.height - 1 || u == ring.x ||
                             u == ring.x + ring.width - 1;
        if (on_ring) depth.at<float>(v, u) = z;
      }
    }
  }
  FusionFrame frame;
  frame.depth_m = depth;
  FusionOptions options;
  options.poses = PoseMode::kGiven;
  options.voxel_m = 0.004;
  // Vertices farther than 3 voxels from both the box's and the wall's depth.
  auto hanging = [](const TriangleMesh& mesh) {
    size_t n = 0;
    for (const Eigen::Vector3d& v : mesh.vertices)
      n += std::abs(v.z() - 1.2) > 0.012 && std::abs(v.z() - 2.0) > 0.012;
    return n;
  };
  auto count_near = [](const TriangleMesh& mesh, double z) {
    size_t n = 0;
    for (const Eigen::Vector3d& v : mesh.vertices) n += std::abs(v.z() - z) < 0.012;
    return n;
  };
  options.edge_margin_px = 0;
  const FusionResult all = FuseFrames(camera, {frame}, {Rigid3d()}, options);
  options.edge_margin_px = FusionOptions().edge_margin_px;
  EXPECT_EQ(options.edge_margin_px, 2);
  const FusionResult kept = FuseFrames(camera, {frame}, {Rigid3d()}, options);
  std::printf("hanging vertices: %zu fused as is, %zu with a %d px edge margin\n",
              hanging(all.mesh), hanging(kept.mesh), options.edge_margin_px);
  EXPECT_GT(hanging(all.mesh), 500u);
  EXPECT_EQ(hanging(kept.mesh), 0u);
  // The box loses its 2-pixel rim (and the skirt's start, within 12 mm of it): most of its
  // vertices are still there (measured 0.85).
  EXPECT_GT(count_near(kept.mesh, 1.2), 0.8 * count_near(all.mesh, 1.2));
  EXPECT_GT(count_near(kept.mesh, 2.0), 0.9 * count_near(all.mesh, 2.0));
  // With a mask of the box, its outer 2 pixels are left out too (its near side is not
  // behind any step): the box's mesh ends 2 pixel footprints (4.6 mm) further in.
  frame.mask = cv::Mat::zeros(480, 640, CV_8UC1);
  frame.mask(box).setTo(255);
  auto max_x = [](const TriangleMesh& mesh) {
    double x = -1e9;
    for (const Eigen::Vector3d& v : mesh.vertices) x = std::max(x, v.x());
    return x;
  };
  options.edge_margin_px = 0;
  const double box_all = max_x(FuseFrames(camera, {frame}, {Rigid3d()}, options).mesh);
  options.edge_margin_px = 2;
  const double box_kept = max_x(FuseFrames(camera, {frame}, {Rigid3d()}, options).mesh);
  std::printf("box's right edge: %.1f mm fused as is, %.1f mm with the margin\n", 1e3 * box_all,
              1e3 * box_kept);
  EXPECT_NEAR(box_all - box_kept, 2 * 1.2 / 525, 0.002);
  frame.mask.release();
  // Bad values are named.
  options.edge_margin_px = -1;
  EXPECT_TRUE(
      Contains(InputErrorMessage([&] { FuseFrames(camera, {frame}, {Rigid3d()}, options); }),
               "edge margin: -1 px"));
  options.edge_margin_px = 2;
  options.edge_jump = 0;
  EXPECT_TRUE(
      Contains(InputErrorMessage([&] { FuseFrames(camera, {frame}, {Rigid3d()}, options); }),
               "edge jump: 0 is outside (0, 1)"));
}

TEST(FuseFrames, RefusesBadOptionsAndPoseCounts) {
  const Scene scene = Scene::Plane(1.5);
  const FusionFrame frame = RenderFrame(scene, Camera640(), Scene::PlaneCameraPose(), 0);
  FusionOptions options;
  options.max_depth_m = 0.05;
  EXPECT_TRUE(Contains(InputErrorMessage([&] { FuseFrames(Camera640(), {frame}, {}, options); }),
                       "max depth: 0.05 m is not above the min depth"));
  options = FusionOptions();
  options.poses = PoseMode::kGiven;
  CheckErrorMessage([&] { FuseFrames(Camera640(), {frame}, {}, options); });
}

TEST(ChooseFrames, EvenlySpacedEveryKthOrAll) {
  EXPECT_EQ(ChooseFrames(100, 7, 0), (std::vector<size_t>{0, 16, 33, 49, 66, 82, 99}));
  EXPECT_EQ(ChooseFrames(10, 0, 3), (std::vector<size_t>{0, 3, 6, 9}));
  EXPECT_EQ(ChooseFrames(4, 0, 0), (std::vector<size_t>{0, 1, 2, 3}));
  EXPECT_EQ(ChooseFrames(4, 9, 0), (std::vector<size_t>{0, 1, 2, 3}));
  EXPECT_EQ(ChooseFrames(4, 1, 0), (std::vector<size_t>{0}));
  EXPECT_EQ(ChooseFrames(4, 2, 0), (std::vector<size_t>{0, 3}));
  EXPECT_TRUE(ChooseFrames(0, 7, 0).empty());
  CheckErrorMessage([] { ChooseFrames(10, 2, 2); });
}

// Depth noise of a good sensor (2 mm at 1.5 m) still tracks within the tolerances. (Measured
// with this set-up: 5 mm -> 0.2 deg / 7 mm, all converged; 10 mm -> 1.4 deg / 49 mm, still
// "converged": the flag does not see drift under noise that large.)
TEST(FuseFrames, StaticTracksThroughTwoMillimetreNoise) {
  Orbit orbit = MakeOrbit(7, 15.0, true);
  cv::RNG rng(1);
  for (FusionFrame& frame : orbit.frames) {
    cv::Mat noise(frame.depth_m.size(), CV_32FC1);
    rng.fill(noise, cv::RNG::NORMAL, 0, 0.002);
    frame.depth_m = frame.depth_m.clone();
    cv::add(frame.depth_m, noise, frame.depth_m, frame.depth_m > 0);
  }
  FusionOptions options;
  options.poses = PoseMode::kStatic;
  ExpectTrackedPoses(orbit, FuseFrames(orbit.camera, orbit.frames, {}, options));
}

}  // namespace
}  // namespace pairdepth
