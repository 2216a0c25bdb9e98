// Tests for scene.h: the exactness of the ray caster (plane depth, incidence, hit points on
// the boxes), the figure (visible, sized, continuous, turning around), determinism, seed
// variety and texture richness.

#include "pairdepth/sim/scene.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "pairdepth/sim/scene_internal.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/parallel.h"
#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

constexpr double kPi = M_PI;

// The LQ-like camera of the brief: 640x480, fx = 590.
PinholeCamera LqCamera() { return PinholeCamera::FromIntrinsics(640, 480, 590, 590, 319.5, 239.5); }

// Kinect-v2-like distortion on a camera whose principal point is a pixel centre.
PinholeCamera DistortedCamera() {
  PinholeCamera camera = PinholeCamera::FromIntrinsics(512, 424, 365.0, 366.0, 256.0, 212.0);
  camera.distortion = {0.09, -0.27, 0.0, 0.0, 0.09};
  return camera;
}

// Smaller textures: the tests that do not look at texture detail build faster.
SceneOptions FastOptions() {
  SceneOptions options;
  options.texture_size = 256;
  return options;
}

// Scenes are slow to build (textures); share them between tests.
const Scene& CachedScene(uint64_t seed, bool full_textures = false) {
  static std::map<std::pair<uint64_t, bool>, std::unique_ptr<Scene>> cache;
  auto& slot = cache[{seed, full_textures}];
  if (!slot) {
    slot = std::make_unique<Scene>(
        Scene::Random(seed, full_textures ? SceneOptions() : FastOptions()));
  }
  return *slot;
}

RenderBuffers Render(const Scene& scene, double t, const PinholeCamera& camera,
                     const Rigid3d& pose) {
  RenderBuffers out;
  scene.Render(t, camera, pose, &out);
  return out;
}

double FigureShare(const RenderBuffers& b) {
  return static_cast<double>(cv::countNonZero(b.object_id == kObjectFigure)) /
         static_cast<double>(b.object_id.total());
}

bool SameMat(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) return false;
  for (int y = 0; y < a.rows; ++y) {
    if (std::memcmp(a.ptr(y), b.ptr(y), a.cols * a.elemSize()) != 0) return false;
  }
  return true;
}

cv::Mat ToGray8(const cv::Mat& linear_bgr) {
  cv::Mat srgb(linear_bgr.size(), CV_8UC3);
  for (int y = 0; y < linear_bgr.rows; ++y) {
    for (int x = 0; x < linear_bgr.cols; ++x) {
      const cv::Vec3f c = linear_bgr.at<cv::Vec3f>(y, x);
      for (int k = 0; k < 3; ++k) {
        const double l = std::clamp(static_cast<double>(c[k]), 0.0, 1.0);
        const double s = l <= 0.0031308 ? 12.92 * l : 1.055 * std::pow(l, 1.0 / 2.4) - 0.055;
        srgb.at<cv::Vec3b>(y, x)[k] = cv::saturate_cast<uint8_t>(255.0 * s);
      }
    }
  }
  cv::Mat gray;
  cv::cvtColor(srgb, gray, cv::COLOR_BGR2GRAY);
  return gray;
}

// ---- Plane: exact depth and incidence ---------------------------------------------------

TEST(ScenePlaneTest, DepthIsExactWithAndWithoutDistortion) {
  for (const double distance : {0.35, 1.0, 2.345, 4.5}) {
    const Scene scene = Scene::Plane(distance, 3);
    // Image sizes that are not multiples of the renderer's 16 x 16 tiles, too.
    PinholeCamera odd = PinholeCamera::FromIntrinsics(61, 37, 40.0, 41.0, 30.2, 17.9);
    odd.distortion = {-0.2, 0.05, 0.001, -0.002, 0.0};
    for (const PinholeCamera& camera : {LqCamera(), DistortedCamera(), odd}) {
      const RenderBuffers b = Render(scene, 0.0, camera, Scene::PlaneCameraPose());
      ASSERT_EQ(b.depth_m.type(), CV_32FC1);
      ASSERT_EQ(b.depth_m.rows, camera.height);
      ASSERT_EQ(b.depth_m.cols, camera.width);
      double max_error = 0.0;
      for (int v = 0; v < camera.height; ++v) {
        for (int u = 0; u < camera.width; ++u) {
          max_error = std::max(max_error, std::abs(b.depth_m.at<float>(v, u) - distance));
        }
      }
      EXPECT_LE(max_error, 1e-6 * distance)
          << "distance " << distance << ", distortion " << camera.HasDistortion();
      EXPECT_EQ(cv::countNonZero(b.object_id == kObjectStatic), camera.width * camera.height);
    }
  }
}

TEST(ScenePlaneTest, PlaneCameraPoseLooksAlongWorldZWithImageYDown) {
  const Rigid3d pose = Scene::PlaneCameraPose();
  EXPECT_NEAR((pose.rotation * Eigen::Vector3d::UnitZ() - Eigen::Vector3d::UnitZ()).norm(), 0.0,
              1e-12);
  EXPECT_NEAR((pose.rotation * Eigen::Vector3d::UnitY() + Eigen::Vector3d::UnitY()).norm(), 0.0,
              1e-12);
  EXPECT_NEAR(pose.translation.norm(), 0.0, 1e-12);
  EXPECT_NEAR(pose.rotation.toRotationMatrix().determinant(), 1.0, 1e-12);
  // Scene::Plane suggests that same pose.
  EXPECT_NEAR(RotationDifferenceDeg(Scene::Plane(1.0).SuggestedWorldFromCamera(), pose), 0.0, 1e-9);
}

TEST(ScenePlaneTest, CosIncidenceIsAnalytic) {
  const Scene scene = Scene::Plane(1.7, 5);
  for (const PinholeCamera& camera : {LqCamera(), DistortedCamera()}) {
    const RenderBuffers b = Render(scene, 0.0, camera, Scene::PlaneCameraPose());
    double max_error = 0.0;
    for (int v = 0; v < camera.height; v += 3) {
      for (int u = 0; u < camera.width; u += 3) {
        const Eigen::Vector3d ray = camera.Unproject(Eigen::Vector2d(u, v), 1.0);
        const double expected = 1.0 / std::sqrt(1.0 + ray.x() * ray.x() + ray.y() * ray.y());
        max_error = std::max(max_error, std::abs(b.cos_incidence.at<float>(v, u) - expected));
      }
    }
    EXPECT_LE(max_error, 1e-6) << "distortion " << camera.HasDistortion();
    if (!camera.HasDistortion()) continue;
    // The principal point of DistortedCamera is the centre of pixel (256, 212).
    EXPECT_EQ(b.cos_incidence.at<float>(212, 256), 1.0f);
  }
  // And for a camera with its principal point on a pixel centre and no distortion.
  const PinholeCamera centred = PinholeCamera::FromIntrinsics(64, 48, 50, 50, 32, 24);
  const RenderBuffers b = Render(scene, 0.0, centred, Scene::PlaneCameraPose());
  EXPECT_EQ(b.cos_incidence.at<float>(24, 32), 1.0f);
  EXPECT_NEAR(b.cos_incidence.at<float>(0, 0), 1.0 / std::sqrt(1.0 + 0.64 * 0.64 + 0.48 * 0.48),
              1e-6);
}

TEST(ScenePlaneTest, ColourAlbedoAndTextureAreSane) {
  const Scene scene = Scene::Plane(2.0, 1);
  const RenderBuffers b = Render(scene, 0.0, LqCamera(), Scene::PlaneCameraPose());
  ASSERT_EQ(b.color.type(), CV_32FC3);
  ASSERT_EQ(b.albedo.type(), CV_32FC1);
  ASSERT_EQ(b.object_id.type(), CV_8UC1);
  double lo, hi;
  cv::minMaxLoc(b.color.reshape(1), &lo, &hi);
  EXPECT_GE(lo, 0.0);
  EXPECT_LE(hi, 1.0);
  cv::minMaxLoc(b.albedo, &lo, &hi);
  EXPECT_GE(lo, 0.0);
  EXPECT_LE(hi, 1.0);
  EXPECT_GT(hi - lo, 0.3);  // textured, not flat
  cv::Scalar stddev, mean;
  cv::meanStdDev(b.albedo, mean, stddev);
  EXPECT_GT(stddev[0], 0.05);
  // The albedo is the luminance of the reflectance and the colour is reflectance times
  // shading (<= 1), so the colour's luminance never exceeds the albedo.
  for (int v = 0; v < b.color.rows; v += 7) {
    for (int u = 0; u < b.color.cols; u += 7) {
      const cv::Vec3f c = b.color.at<cv::Vec3f>(v, u);
      const float luminance = 0.0722f * c[0] + 0.7152f * c[1] + 0.2126f * c[2];
      ASSERT_LE(luminance, b.albedo.at<float>(v, u) + 1e-5f);
      ASSERT_GT(luminance, 0.2f * b.albedo.at<float>(v, u));  // lit: ambient at least
    }
  }
}

// ---- Random scene: geometry -------------------------------------------------------------

// Every static pixel back-projects onto a face of a box of the layout: the ray caster
// hits exactly what the scene holds (with and without lens distortion).
TEST(SceneRandomTest, StaticPixelsLieOnBoxFaces) {
  const uint64_t seed = 4;
  const Scene& scene = CachedScene(seed);
  const scene_internal::SceneLayout layout = scene_internal::RandomLayout(seed, FastOptions());
  for (const PinholeCamera& camera : {LqCamera(), DistortedCamera()}) {
    const Rigid3d pose = scene.SuggestedWorldFromCamera();
    const RenderBuffers b = Render(scene, 1.0, camera, pose);
    int checked = 0, off = 0;
    double worst = 0.0;
    for (int v = 0; v < camera.height; v += 2) {
      for (int u = 0; u < camera.width; u += 2) {
        if (b.object_id.at<uint8_t>(v, u) != kObjectStatic) continue;
        const double z = b.depth_m.at<float>(v, u);
        const Eigen::Vector3d p = pose * camera.Unproject(Eigen::Vector2d(u, v), z);
        const double tolerance = 2e-6 * z + 2e-6;
        double nearest = 1e9;
        for (const scene_internal::StaticBox& box : layout.boxes) {
          const Eigen::Vector3d lo = box.lo.cast<double>(), hi = box.hi.cast<double>();
          // Distance to the box surface (inside or outside).
          const Eigen::Vector3d outside = (lo - p).cwiseMax(p - hi).cwiseMax(0.0);
          const double inside = std::min((p - lo).minCoeff(), (hi - p).minCoeff());
          nearest = std::min(nearest, inside > 0 ? inside : outside.norm());
        }
        worst = std::max(worst, nearest / (z + 1.0));
        ++checked;
        if (nearest > tolerance) ++off;
      }
    }
    EXPECT_GT(checked, 10000);
    EXPECT_EQ(off, 0) << "worst distance / (depth + 1 m) " << worst;
  }
}

// The figure hides what is behind it: at the left and right edges of its silhouette (upper
// body, away from the floor), the room beside it is farther away.
TEST(SceneRandomTest, FigureOccludesTheRoomBehindIt) {
  for (const uint64_t seed : {1, 2, 3}) {
    const Scene& scene = CachedScene(seed);
    const RenderBuffers b = Render(scene, 0.0, LqCamera(), scene.SuggestedWorldFromCamera());
    const cv::Rect box = cv::boundingRect(b.object_id == kObjectFigure);
    ASSERT_GT(box.area(), 0);
    int pairs = 0, violations = 0;
    for (int v = box.y; v < box.y + box.height * 6 / 10; ++v) {
      for (int u = 1; u < b.object_id.cols; ++u) {
        const uint8_t a = b.object_id.at<uint8_t>(v, u - 1), c = b.object_id.at<uint8_t>(v, u);
        if (a == c || a == kObjectNone || c == kObjectNone) continue;
        const float fig =
            a == kObjectFigure ? b.depth_m.at<float>(v, u - 1) : b.depth_m.at<float>(v, u);
        const float room =
            a == kObjectFigure ? b.depth_m.at<float>(v, u) : b.depth_m.at<float>(v, u - 1);
        ++pairs;
        if (!(room > fig + 0.05f)) ++violations;
      }
    }
    EXPECT_GT(pairs, 100) << "seed " << seed;
    EXPECT_EQ(violations, 0) << "seed " << seed;
  }
}

TEST(SceneRandomTest, BuffersAreConsistent) {
  const Scene& scene = CachedScene(2);
  // The LQ camera, and a tiny one of a size that is not a multiple of the tiles.
  for (const PinholeCamera& camera :
       {LqCamera(), PinholeCamera::FromIntrinsics(64, 53, 59.0, 59.0, 31.5, 26.0)}) {
    const RenderBuffers b = Render(scene, 7.3, camera, scene.SuggestedWorldFromCamera());
    int misses = 0;
    for (int v = 0; v < b.depth_m.rows; ++v) {
      for (int u = 0; u < b.depth_m.cols; ++u) {
        const float z = b.depth_m.at<float>(v, u);
        const uint8_t id = b.object_id.at<uint8_t>(v, u);
        ASSERT_TRUE(std::isfinite(z));
        ASSERT_EQ(z > 0.0f, id != kObjectNone) << u << "," << v;
        const float c = b.cos_incidence.at<float>(v, u);
        ASSERT_TRUE(c >= 0.0f && c <= 1.0f);
        const float a = b.albedo.at<float>(v, u);
        ASSERT_TRUE(a >= 0.0f && a <= 1.0f);
        misses += id == kObjectNone;
        // Inside a closed room every ray hits something, at most the room's diagonal away.
        ASSERT_LT(z, 12.0f);
      }
    }
    EXPECT_EQ(misses, 0);
    EXPECT_GT(FigureShare(b), 0.03);
  }
}

// ---- The figure ---------------------------------------------------------------------------

TEST(SceneFigureTest, VisibleFromTheSuggestedCameraThroughoutATake) {
  const SceneOptions options;
  for (const uint64_t seed : {1, 2, 3}) {
    const Scene& scene = CachedScene(seed);
    std::vector<double> times = {0.0, options.turnaround_s / 2, options.turnaround_s};
    for (double t = 8.0; t <= 60.0; t += 4.0) times.push_back(t);
    RenderBuffers b;
    for (const double t : times) {
      scene.Render(t, LqCamera(), scene.SuggestedWorldFromCamera(), &b);
      const double share = FigureShare(b);
      EXPECT_GE(share, 0.03) << "seed " << seed << " t " << t;
      EXPECT_LE(share, 0.60) << "seed " << seed << " t " << t;
    }
  }
}

TEST(SceneFigureTest, PixelHeightAtStartMatchesHeightAndDistance) {
  for (const uint64_t seed : {1, 2, 3}) {
    const Scene& scene = CachedScene(seed);
    const double height = scene.FigureHeightM();
    EXPECT_GE(height, 1.55);
    EXPECT_LE(height, 1.95);
    const PinholeCamera camera = LqCamera();
    const Rigid3d pose = scene.SuggestedWorldFromCamera();
    const RenderBuffers b = Render(scene, 0.0, camera, pose);
    const Eigen::Vector3d root = scene.FigureRootAt(0.0);
    const Rigid3d camera_from_world = pose.Inverse();
    // The top of the head above the pelvis, and the tips of the shoes, which point at the
    // camera at t = 0 (the feet are about 0.15 * height long, 3/4 of it before the ankle).
    const Eigen::Vector3d to_camera =
        Eigen::Vector3d(pose.translation.x() - root.x(), 0.0, pose.translation.z() - root.z())
            .normalized();
    const Eigen::Vector3d toes =
        Eigen::Vector3d(root.x(), 0.0, root.z()) + 0.75 * 0.152 * height * to_camera;
    Eigen::Vector2d top, bottom;
    ASSERT_TRUE(
        camera.Project(camera_from_world * Eigen::Vector3d(root.x(), height, root.z()), &top));
    ASSERT_TRUE(camera.Project(camera_from_world * toes, &bottom));
    ASSERT_TRUE(camera.IsInImage(top) && camera.IsInImage(bottom))
        << "seed " << seed << ": the standing figure should fit in the view at t = 0, top "
        << top.transpose() << ", bottom " << bottom.transpose();
    const cv::Rect box = cv::boundingRect(b.object_id == kObjectFigure);
    const double expected = bottom.y() - top.y();
    // About f * height / distance.
    const double distance = (camera_from_world * root).z();
    EXPECT_NEAR(expected, camera.fy * height / distance, 0.08 * expected);
    // The rendered silhouette spans the same rows.
    EXPECT_NEAR(box.y, top.y(), 0.02 * expected + 2.0) << "seed " << seed;
    EXPECT_NEAR(box.height, expected, 0.03 * expected) << "seed " << seed;
  }
}

TEST(SceneFigureTest, RootMovesContinuously) {
  const double dt = 1.0 / 30.0;
  for (const uint64_t seed : {1, 2, 3}) {
    const Scene& scene = CachedScene(seed);
    double max_speed = 0.0, travelled = 0.0;
    Eigen::Vector3d previous = scene.FigureRootAt(0.0);
    for (int i = 1; i <= 60 * 30; ++i) {
      const Eigen::Vector3d p = scene.FigureRootAt(i * dt);
      ASSERT_TRUE(p.allFinite());
      const double step = (p - previous).norm();
      max_speed = std::max(max_speed, step / dt);
      travelled += step;
      previous = p;
    }
    EXPECT_LT(max_speed, 3.0) << "seed " << seed;
    EXPECT_GT(travelled, 8.0) << "seed " << seed << ": the figure should walk about";
    // The plan repeats: also continuous where it wraps, and valid far beyond.
    const scene_internal::SceneLayout layout = scene_internal::RandomLayout(seed, FastOptions());
    const double wrap = SceneOptions().turnaround_s + layout.motion.period_s();
    for (double t = wrap - 1.0; t < wrap + 1.0; t += dt) {
      EXPECT_LT((scene.FigureRootAt(t + dt) - scene.FigureRootAt(t)).norm(), 3.0 * dt);
    }
    EXPECT_TRUE(scene.FigureRootAt(3600.0).allFinite());
  }
}

TEST(SceneFigureTest, StaysInTheWalkAreaAndOnTheFloor) {
  for (const uint64_t seed : {1, 2, 3}) {
    const Scene& scene = CachedScene(seed);
    const Rigid3d camera_from_world = scene.SuggestedWorldFromCamera().Inverse();
    for (double t = 0.0; t < 120.0; t += 0.25) {
      const Eigen::Vector3d root = scene.FigureRootAt(t);
      const Eigen::Vector3d c = camera_from_world * root;
      const double distance = std::hypot(c.x(), c.z());
      EXPECT_GT(distance, 1.0) << "seed " << seed << " t " << t;
      EXPECT_LT(distance, 3.0) << "seed " << seed << " t " << t;
      EXPECT_GT(c.z(), 0.0);
      // The pelvis at about half the height (legs straight or bent a little).
      EXPECT_GT(root.y(), 0.4 * scene.FigureHeightM());
      EXPECT_LT(root.y(), 0.56 * scene.FigureHeightM());
    }
  }
}

// Width of the figure's silhouette in pixels (its bounding box).
int SilhouetteWidth(const Scene& scene, double t) {
  const RenderBuffers b = Render(scene, t, LqCamera(), scene.SuggestedWorldFromCamera());
  return cv::boundingRect(b.object_id == kObjectFigure).width;
}

TEST(SceneFigureTest, TurnsAroundOnceAtTheStart) {
  const SceneOptions options = FastOptions();
  const double T = options.turnaround_s;
  for (const uint64_t seed : {1, 2, 3}) {
    const scene_internal::SceneLayout layout = scene_internal::RandomLayout(seed, options);
    const Scene& scene = CachedScene(seed);
    // The layout is the scene's.
    for (const double t : {0.0, 1.3, 17.0}) {
      EXPECT_NEAR((layout.FigurePoseAt(t).root - scene.FigureRootAt(t)).norm(), 0.0, 1e-12);
    }
    // Facing the camera at the start.
    const double yaw0 = layout.motion.StateAt(0.0).yaw;
    const Eigen::Vector3d root = scene.FigureRootAt(0.0);
    const Eigen::Vector3d to_camera = scene.SuggestedWorldFromCamera().translation - root;
    const Eigen::Vector2d facing(std::sin(yaw0), std::cos(yaw0));
    EXPECT_GT(facing.dot(Eigen::Vector2d(to_camera.x(), to_camera.z()).normalized()), 0.99);
    // The heading grows monotonically by one full turn, in place.
    double previous = yaw0;
    for (int i = 1; i <= 120; ++i) {
      const double t = T * i / 120.0;
      const double yaw = layout.motion.StateAt(t).yaw;
      EXPECT_GE(yaw, previous - 1e-12);
      previous = yaw;
      EXPECT_LT((scene.FigureRootAt(t) - root).norm(), 0.02);
    }
    EXPECT_NEAR(previous - yaw0, 2.0 * kPi, 1e-9);
    EXPECT_NEAR(layout.motion.StateAt(T / 2).yaw - yaw0, kPi, 1e-9);
    // In the pictures: seen from the side (heading a quarter turn) the silhouette is much
    // narrower than from the front, arms held out; after the full turn it is the front
    // view again.
    auto time_of_heading = [&](double heading) {
      double lo = 0.0, hi = T;
      for (int k = 0; k < 60; ++k) {
        const double mid = 0.5 * (lo + hi);
        (layout.motion.StateAt(mid).yaw - yaw0 < heading ? lo : hi) = mid;
      }
      return lo;
    };
    const int front = SilhouetteWidth(scene, 0.0);
    const int side = SilhouetteWidth(scene, time_of_heading(kPi / 2));
    const int back = SilhouetteWidth(scene, time_of_heading(kPi));
    const int other_side = SilhouetteWidth(scene, time_of_heading(1.5 * kPi));
    EXPECT_LT(side, 0.8 * front) << "seed " << seed;
    EXPECT_LT(other_side, 0.8 * front) << "seed " << seed;
    EXPECT_GT(back, 0.75 * front) << "seed " << seed;
    // After the turn the silhouette is the start's again (up to the slow idle sway of the
    // head and chest).
    const RenderBuffers start = Render(scene, 0.0, LqCamera(), scene.SuggestedWorldFromCamera());
    const RenderBuffers end = Render(scene, T, LqCamera(), scene.SuggestedWorldFromCamera());
    const cv::Mat a = start.object_id == kObjectFigure, e = end.object_id == kObjectFigure;
    const double iou = static_cast<double>(cv::countNonZero(a & e)) / cv::countNonZero(a | e);
    EXPECT_GT(iou, 0.85) << "seed " << seed;
    const RenderBuffers quarter =
        Render(scene, time_of_heading(kPi / 2), LqCamera(), scene.SuggestedWorldFromCamera());
    const cv::Mat q = quarter.object_id == kObjectFigure;
    EXPECT_LT(static_cast<double>(cv::countNonZero(a & q)) / cv::countNonZero(a | q), 0.8)
        << "seed " << seed;
    // The face is at the front: the head's colour seen at the start differs from the back
    // of the head (hair) half way.
    const RenderBuffers half = Render(scene, T / 2, LqCamera(), scene.SuggestedWorldFromCamera());
    cv::Mat diff;
    cv::absdiff(start.color, half.color, diff);
    const cv::Rect head = cv::boundingRect(start.object_id == kObjectFigure);
    const cv::Rect top(head.x, head.y, head.width, head.height / 10);
    EXPECT_GT(cv::mean(diff(top))[0] + cv::mean(diff(top))[1] + cv::mean(diff(top))[2], 0.02)
        << "seed " << seed;
  }
}

// Golden values of one seed's layout, printed once from the build the simulator's takes
// were made with (GCC 12, libstdc++). They pin the order of the layout's random draws:
// several used to be made in one expression (the arguments of Hsv, cv::Scalar, Metric,
// Eigen vectors), whose order of evaluation the compiler chooses; now each is a statement
// of its own, so a compiler that evaluates arguments in another order makes the same scene.
TEST(SceneRandomTest, LayoutOfASeedIsPinned) {
  using scene_internal::SceneLayout;
  SceneOptions options;
  options.texture_size = 256;
  const SceneLayout a = scene_internal::RandomLayout(3, options);
  EXPECT_EQ(a.room_size.x(), 5.451346085412359);
  EXPECT_EQ(a.room_size.y(), 2.8803881435102094);
  EXPECT_EQ(a.room_size.z(), 7.8029293044932411);
  // The light's z is drawn before its x; the camera's target likewise.
  EXPECT_EQ(a.light.x(), 2.3530621115196761);
  EXPECT_EQ(a.light.z(), 2.0271374118977477);
  EXPECT_EQ(a.world_from_camera.translation.x(), 3.036378573315921);
  EXPECT_EQ(a.world_from_camera.translation.y(), 1.1993530549691818);
  EXPECT_EQ(a.figure.height_m, 1.7922413507931305);
  EXPECT_EQ(a.motion.period_s(), 310.85378507756622);
  ASSERT_EQ(a.textures.size(), 17u);
  // Wall paints (Hsv of three draws), the shirt, the wood (cv::Scalar of three draws) and a
  // cabinet front (two draws).
  EXPECT_EQ(a.textures[3].color[0], 89.260818842043832);
  EXPECT_EQ(a.textures[3].color[2], 191.19469757358681);
  EXPECT_EQ(a.textures[4].style.shirt[0], 56.852251817146836);
  EXPECT_EQ(a.textures[4].style.shirt[2], 227.95313630999141);
  EXPECT_EQ(a.textures[10].color[0], 66.029288234101216);
  EXPECT_EQ(a.textures[10].color[1], 84.600095424304286);
  EXPECT_EQ(a.textures[10].color[2], 173.88351150202669);
  EXPECT_EQ(a.textures[16].color[0], 153.29500728162523);
  EXPECT_EQ(a.textures[16].color[1], 219.67884370269559);
  // A desk's wood grain offsets (Metric's two draws).
  ASSERT_EQ(a.groups.size(), 4u);
  EXPECT_EQ(a.boxes[a.groups[0].first].faces[0].ou, 0.962254107f);
  EXPECT_EQ(a.boxes[a.groups[0].first].faces[0].ov, 0.984298766f);
  // The first gesture of the motion (a look: its sign, then its duration drawn).
  const auto& segments = a.motion.segments();
  const auto gesture = std::find_if(segments.begin(), segments.end(), [](const auto& segment) {
    return segment.gesture != scene_internal::FigureMotion::Gesture::kNone;
  });
  ASSERT_NE(gesture, segments.end());
  EXPECT_EQ(gesture->gesture, scene_internal::FigureMotion::Gesture::kLook);
  EXPECT_EQ(gesture->duration, 2.4666183009376796);
  EXPECT_EQ(gesture->gesture_sign, 1.0);

  // The gaps scene: the back wall, and the chair's seat (its wood's two draws).
  options.stance = SceneOptions::Stance::kClose;
  options.back_wall_m = 4.2;
  options.chair = true;
  const SceneLayout gaps = scene_internal::RandomLayout(3, options);
  EXPECT_EQ(gaps.room_size.z(), 4.8360570494468202);
  ASSERT_EQ(gaps.groups.size(), 5u);
  const scene_internal::StaticBox& seat = gaps.boxes[gaps.groups.back().first + 4];
  EXPECT_EQ(seat.faces[0].ou, 0.323301524f);
  EXPECT_EQ(seat.faces[0].ov, 0.230684221f);
  EXPECT_EQ(gaps.motion.period_s(), 307.4493272911734);
}

TEST(SceneFigureTest, MotionIsDeterministicAndDiffersBySeed) {
  const scene_internal::SceneLayout a = scene_internal::RandomLayout(7, FastOptions());
  const scene_internal::SceneLayout b = scene_internal::RandomLayout(7, FastOptions());
  const scene_internal::SceneLayout c = scene_internal::RandomLayout(8, FastOptions());
  double differs = 0.0;
  for (double t = 0.0; t < 60.0; t += 0.5) {
    EXPECT_EQ((a.FigurePoseAt(t).root - b.FigurePoseAt(t).root).norm(), 0.0);
    differs = std::max(differs, (a.FigurePoseAt(t).root - c.FigurePoseAt(t).root).norm());
  }
  EXPECT_GT(differs, 0.3);
  EXPECT_NE(a.figure.height_m, c.figure.height_m);
}

TEST(SceneFigureTest, JointsMoveSmoothly) {
  // The hands (ends of the forearms) never jump: their speed stays human.
  const scene_internal::SceneLayout layout = scene_internal::RandomLayout(2, FastOptions());
  const double dt = 1.0 / 60.0;
  double max_speed = 0.0;
  auto hand = [&](double t, int bone) {
    const scene_internal::FigurePose pose = layout.FigurePoseAt(t);
    const scene_internal::BoneFrame& f = pose.bones[bone];
    return Eigen::Vector3d(f.origin + f.rotation * Eigen::Vector3d(0, -layout.figure.forearm, 0));
  };
  for (double t = 0.0; t < 90.0; t += dt) {
    for (int bone : {scene_internal::kForearmL, scene_internal::kForearmR}) {
      max_speed = std::max(max_speed, (hand(t + dt, bone) - hand(t, bone)).norm() / dt);
    }
  }
  EXPECT_LT(max_speed, 6.0);
  EXPECT_GT(max_speed, 0.5);  // the arms do move (swing, wave)
}

// ---- Determinism, variety, texture --------------------------------------------------------

class SceneThreadsTest : public ::testing::Test {
 protected:
  SceneThreadsTest() : saved_threads_(GetNumThreads()) {}
  ~SceneThreadsTest() override { SetNumThreads(saved_threads_); }
  const int saved_threads_;
};

TEST_F(SceneThreadsTest, RenderIsIdenticalForAnyThreadCount) {
  const Scene& scene = CachedScene(1);
  for (const PinholeCamera& camera : {LqCamera(), DistortedCamera()}) {
    SetNumThreads(1);
    const RenderBuffers one = Render(scene, 3.3, camera, scene.SuggestedWorldFromCamera());
    SetNumThreads(2);
    const RenderBuffers two = Render(scene, 3.3, camera, scene.SuggestedWorldFromCamera());
    const RenderBuffers again = Render(scene, 3.3, camera, scene.SuggestedWorldFromCamera());
    EXPECT_TRUE(SameMat(one.depth_m, two.depth_m));
    EXPECT_TRUE(SameMat(one.color, two.color));
    EXPECT_TRUE(SameMat(one.albedo, two.albedo));
    EXPECT_TRUE(SameMat(one.cos_incidence, two.cos_incidence));
    EXPECT_TRUE(SameMat(one.object_id, two.object_id));
    EXPECT_TRUE(SameMat(two.color, again.color));
  }
  // A scene built again from the same seed renders the same.
  const Scene rebuilt = Scene::Random(1, FastOptions());
  const RenderBuffers a = Render(scene, 12.0, LqCamera(), scene.SuggestedWorldFromCamera());
  const RenderBuffers b = Render(rebuilt, 12.0, LqCamera(), rebuilt.SuggestedWorldFromCamera());
  EXPECT_TRUE(SameMat(a.color, b.color));
  EXPECT_TRUE(SameMat(a.depth_m, b.depth_m));
}

TEST_F(SceneThreadsTest, AnySubsetOfOutputsGivesTheSameBuffersBitForBit) {
  const Scene& scene = CachedScene(1);
  // With and without distortion, with partial tiles at the right and bottom edges (53 and
  // 37 are not multiples of the renderer's 16-pixel tiles).
  const PinholeCamera odd = DistortedCamera().Rescaled(53, 37);
  const std::vector<unsigned> subsets = {kRenderColor, kRenderDepth | kRenderCosIncidence,
                                         kRenderDepth, kRenderAlbedo | kRenderObjectId,
                                         kRenderAll & ~kRenderColor};
  for (const PinholeCamera& camera : {LqCamera(), DistortedCamera(), odd}) {
    for (const int threads : {1, 2}) {
      SetNumThreads(threads);
      for (const double t : {0.5, 3.3, 9.0}) {
        SCOPED_TRACE(std::to_string(camera.width) + "x" + std::to_string(camera.height) + " t " +
                     std::to_string(t) + " threads " + std::to_string(threads));
        const RenderBuffers all = Render(scene, t, camera, scene.SuggestedWorldFromCamera());
        for (const unsigned outputs : subsets) {
          RenderBuffers some;
          scene.Render(t, camera, scene.SuggestedWorldFromCamera(), &some, outputs);
          auto check = [&](unsigned output, const cv::Mat& full, const cv::Mat& part) {
            if (outputs & output) {
              EXPECT_TRUE(SameMat(full, part)) << "outputs " << outputs << ", buffer " << output;
            } else {
              EXPECT_TRUE(part.empty()) << "outputs " << outputs << ", buffer " << output;
            }
          };
          check(kRenderDepth, all.depth_m, some.depth_m);
          check(kRenderColor, all.color, some.color);
          check(kRenderAlbedo, all.albedo, some.albedo);
          check(kRenderCosIncidence, all.cos_incidence, some.cos_incidence);
          check(kRenderObjectId, all.object_id, some.object_id);
        }
      }
    }
  }
  RenderBuffers b;
  EXPECT_FALSE(CheckErrorMessage([&] {
                 scene.Render(0.0, LqCamera(), scene.SuggestedWorldFromCamera(), &b, 0);
               }).empty());
}

TEST(SceneRandomTest, DifferentSeedsGiveDifferentImages) {
  const Scene& a = CachedScene(1);
  const Scene& b = CachedScene(2);
  const RenderBuffers ra = Render(a, 0.0, LqCamera(), a.SuggestedWorldFromCamera());
  const RenderBuffers rb = Render(b, 0.0, LqCamera(), b.SuggestedWorldFromCamera());
  cv::Mat diff;
  cv::absdiff(ra.color, rb.color, diff);
  const cv::Scalar m = cv::mean(diff);
  EXPECT_GT(m[0] + m[1] + m[2], 0.1);
  cv::absdiff(ra.depth_m, rb.depth_m, diff);
  EXPECT_GT(cv::mean(diff)[0], 0.1);
  EXPECT_GT(
      (a.SuggestedWorldFromCamera().translation - b.SuggestedWorldFromCamera().translation).norm(),
      0.01);
}

TEST(SceneRandomTest, ColourIsRichInKeypoints) {
  for (const uint64_t seed : {1, 2, 3}) {
    const Scene& scene = CachedScene(seed, /*full_textures=*/true);
    const RenderBuffers b = Render(scene, 0.0, LqCamera(), scene.SuggestedWorldFromCamera());
    std::vector<cv::KeyPoint> keypoints;
    cv::ORB::create(3000)->detect(ToGray8(b.color), keypoints);
    EXPECT_GE(keypoints.size(), 300u) << "seed " << seed;
    // Spread over the image, not only on the figure: at least a tenth in each half.
    int left = 0;
    for (const cv::KeyPoint& k : keypoints) left += k.pt.x < 320;
    EXPECT_GT(left, static_cast<int>(keypoints.size()) / 10) << "seed " << seed;
    EXPECT_LT(left, static_cast<int>(keypoints.size()) * 9 / 10) << "seed " << seed;
  }
}

TEST(SceneRandomTest, RoomSizeAndCameraFollowTheOptions) {
  SceneOptions options = FastOptions();
  options.room_size_m = Eigen::Vector3d(5.0, 2.6, 6.0);
  options.furniture_count = 6;
  for (uint64_t seed = 1; seed <= 12; ++seed) {
    const scene_internal::SceneLayout layout = scene_internal::RandomLayout(seed, options);
    for (int k = 0; k < 3; ++k) {
      EXPECT_GE(layout.room_size[k], 0.85 * options.room_size_m[k] - 1e-9);
      EXPECT_LE(layout.room_size[k], 1.15 * options.room_size_m[k] + 1e-9);
    }
    // Camera about 1.2 m high, inside the room near the z = 0 wall, looking into the
    // room and a little down, image y down.
    const Rigid3d& pose = layout.world_from_camera;
    EXPECT_GE(pose.translation.y(), 0.99);
    EXPECT_LE(pose.translation.y(), 1.41);
    EXPECT_LT(pose.translation.z(), 0.7);
    const Eigen::Vector3d forward = pose.rotation * Eigen::Vector3d::UnitZ();
    const Eigen::Vector3d down = pose.rotation * Eigen::Vector3d::UnitY();
    EXPECT_GT(forward.z(), 0.9);
    EXPECT_LT(forward.y(), -0.01);  // pitched down
    EXPECT_GT(forward.y(), -0.18);  // a few degrees only
    EXPECT_LT(down.y(), -0.95);
    // Furniture: groups of boxes inside the room, on the floor.
    EXPECT_GE(layout.groups.size(), 3u);
    for (size_t i = 1; i < layout.boxes.size(); ++i) {
      const auto& b = layout.boxes[i];
      EXPECT_GE(b.lo.minCoeff(), -1e-4f);
      EXPECT_LE(b.hi.x(), layout.room_size.x() + 1e-4);
      EXPECT_LE(b.hi.y(), layout.room_size.y() + 1e-4);
      EXPECT_LE(b.hi.z(), layout.room_size.z() + 1e-4);
    }
  }
}

// ---- API ---------------------------------------------------------------------------------

TEST(SceneApiTest, OptionsAreChecked) {
  SceneOptions options;
  options.Check();
  options.furniture_count = -1;
  EXPECT_TRUE(Contains(CheckErrorMessage([&] { options.Check(); }), "furniture_count"));
  options = SceneOptions();
  options.texture_size = 8;
  EXPECT_TRUE(Contains(CheckErrorMessage([&] { Scene::Random(1, options); }), "texture_size"));
  options = SceneOptions();
  options.room_size_m.x() = std::nan("");
  EXPECT_TRUE(Contains(CheckErrorMessage([&] { options.Check(); }), "room_size_m"));
  options = SceneOptions();
  options.turnaround_s = -1.0;
  EXPECT_TRUE(Contains(CheckErrorMessage([&] { options.Check(); }), "turnaround_s"));
  EXPECT_TRUE(Contains(CheckErrorMessage([] { Scene::Plane(0.0); }), "distance"));
}

TEST(SceneApiTest, MovableAndMovedFromIsAnError) {
  Scene a = Scene::Plane(1.5, 2);
  const RenderBuffers before = Render(a, 0.0, LqCamera(), Scene::PlaneCameraPose());
  Scene b(std::move(a));
  const RenderBuffers after = Render(b, 0.0, LqCamera(), Scene::PlaneCameraPose());
  EXPECT_TRUE(SameMat(before.color, after.color));
  RenderBuffers out;
  EXPECT_TRUE(Contains(CheckErrorMessage([&] {
                         a.Render(0.0, LqCamera(), Scene::PlaneCameraPose(), &out);  // NOLINT
                       }),
                       "moved-from"));
  Scene c;
  c = std::move(b);
  EXPECT_EQ(c.FigureHeightM(), 0.0);  // the plane has no figure
  EXPECT_EQ(c.FigureRootAt(1.0), Eigen::Vector3d::Zero());
  // An empty scene renders nothing.
  const RenderBuffers empty = Render(Scene(), 0.0, LqCamera(), Rigid3d::Identity());
  EXPECT_EQ(cv::countNonZero(empty.object_id), 0);
  EXPECT_EQ(cv::countNonZero(empty.depth_m), 0);
}

TEST(SceneApiTest, RenderRejectsBadInputs) {
  const Scene scene = Scene::Plane(1.0);
  RenderBuffers out;
  PinholeCamera bad = LqCamera();
  bad.fx = 0.0;
  EXPECT_FALSE(
      CheckErrorMessage([&] { scene.Render(0.0, bad, Scene::PlaneCameraPose(), &out); }).empty());
  EXPECT_FALSE(CheckErrorMessage([&] {
                 scene.Render(std::nan(""), LqCamera(), Scene::PlaneCameraPose(), &out);
               }).empty());
  EXPECT_FALSE(CheckErrorMessage([&] {
                 scene.Render(0.0, LqCamera(), Scene::PlaneCameraPose(), nullptr);
               }).empty());
}

TEST(SceneApiTest, BuffersAreReusedButSharedOnesAreNotOverwritten) {
  const Scene& scene = CachedScene(1);
  RenderBuffers out;
  scene.Render(0.0, LqCamera(), scene.SuggestedWorldFromCamera(), &out);
  const cv::Mat kept = out.depth_m;  // shallow: the caller keeps the frame
  const cv::Mat copy = kept.clone();
  scene.Render(9.0, LqCamera(), scene.SuggestedWorldFromCamera(), &out);
  EXPECT_TRUE(SameMat(kept, copy));
  EXPECT_FALSE(SameMat(out.depth_m, copy));
  // Not shared: rendered in place.
  const uchar* data = out.color.data;
  scene.Render(10.0, LqCamera(), scene.SuggestedWorldFromCamera(), &out);
  EXPECT_EQ(out.color.data, data);
  // Another size: reallocated.
  scene.Render(10.0, DistortedCamera(), scene.SuggestedWorldFromCamera(), &out);
  EXPECT_EQ(out.color.cols, 512);
  EXPECT_EQ(out.color.rows, 424);
}

TEST(SceneTextureTest, PowerOfTwoSidesAndWrapping) {
  EXPECT_EQ(scene_internal::NearestPowerOfTwo(1024), 1024);
  EXPECT_EQ(scene_internal::NearestPowerOfTwo(1000), 1024);
  EXPECT_EQ(scene_internal::NearestPowerOfTwo(700), 512);
  EXPECT_EQ(scene_internal::NearestPowerOfTwo(64), 64);
  cv::Mat image(64, 32, CV_8UC3);
  cv::randu(image, 0, 255);
  const scene_internal::Texture t = scene_internal::Texture::FromBgr(image);
  EXPECT_EQ(t.views.size(), 7u);  // 32x64 ... 1x1
  cv::Mat level0 = t.LevelImage(0);
  EXPECT_TRUE(SameMat(level0, image));
  EXPECT_EQ(t.LevelImage(1).cols, 16);
  // The padding repeats the start of each row (for the sampler's wrap).
  const scene_internal::Texture::Level& v = t.views[0];
  EXPECT_EQ(std::memcmp(v.data + 32 * 4, v.data, 4), 0);
  EXPECT_FALSE(CheckErrorMessage([] {
                 scene_internal::Texture::FromBgr(cv::Mat(30, 32, CV_8UC3, cv::Scalar::all(0)));
               }).empty());
}

}  // namespace
}  // namespace pairdepth
