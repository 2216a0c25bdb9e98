#include "pairdepth/warp/warp.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <utility>

#include "pairdepth/util/check.h"
#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

constexpr double kPi = 3.14159265358979323846;

PinholeCamera SimpleCamera(int width = 64, int height = 48) {
  return PinholeCamera::FromIntrinsics(width, height, 500.0, 500.0, (width - 1) / 2.0,
                                       (height - 1) / 2.0);
}

// Kinect v2 depth camera (the HQ sensor) and a 640x480 LQ depth camera.
PinholeCamera KinectDepthCamera() {
  PinholeCamera camera = PinholeCamera::FromIntrinsics(512, 424, 365.5, 365.5, 254.9, 205.4);
  camera.distortion = {0.0905, -0.2707, 0.0, 0.0, 0.0957};
  return camera;
}
PinholeCamera VgaCamera() {
  PinholeCamera camera = PinholeCamera::FromIntrinsics(640, 480, 593.7, 593.7, 319.5, 239.5);
  camera.distortion = {0.012, -0.025, 0.0, 0.0, 0.0};
  return camera;
}

Rigid3d Translation(double x, double y, double z) {
  return Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(x, y, z));
}

cv::Mat ConstantDepth(const PinholeCamera& camera, float depth_m) {
  return cv::Mat(camera.height, camera.width, CV_32FC1, cv::Scalar(depth_m));
}

// Depth of the plane n . p = offset seen by `camera`, by ray casting through the exact
// (double) rays; 0 where the plane is behind the camera.
cv::Mat PlaneDepth(const PinholeCamera& camera, const Eigen::Vector3d& normal, double offset) {
  cv::Mat depth(camera.height, camera.width, CV_32FC1, cv::Scalar(0.0));
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      const Eigen::Vector3d ray = camera.Unproject(Eigen::Vector2d(u, v), 1.0);
      const double s = offset / normal.dot(ray);
      if (s > 0.0) depth.at<float>(v, u) = static_cast<float>(s);
    }
  }
  return depth;
}

int CountNonZero(const cv::Mat& depth) { return cv::countNonZero(depth != 0.0f); }

// The double-precision reference: PinholeCamera::Unproject / Project / IsInImage per pixel
// and a z-buffer, no splats.
cv::Mat ReferenceWarp(const cv::Mat& source_depth_m, const PinholeCamera& source,
                      const PinholeCamera& target, const Rigid3d& target_from_source) {
  cv::Mat out(target.height, target.width, CV_32FC1, cv::Scalar(0.0));
  for (int v = 0; v < source.height; ++v) {
    for (int u = 0; u < source.width; ++u) {
      const float d = source_depth_m.at<float>(v, u);
      if (!(d > 0.0f)) continue;
      const Eigen::Vector3d q = target_from_source * source.Unproject(Eigen::Vector2d(u, v), d);
      Eigen::Vector2d pixel;
      if (!target.Project(q, &pixel) || !target.IsInImage(pixel)) continue;
      float& z = out.at<float>(static_cast<int>(std::floor(pixel.y() + 0.5)),
                               static_cast<int>(std::floor(pixel.x() + 0.5)));
      if (z == 0.0f || q.z() < z) z = static_cast<float>(q.z());
    }
  }
  return out;
}

// A source depth map with a single valid pixel.
cv::Mat SinglePixelDepth(const PinholeCamera& camera, int u, int v, float depth_m) {
  cv::Mat depth(camera.height, camera.width, CV_32FC1, cv::Scalar(0.0));
  depth.at<float>(v, u) = depth_m;
  return depth;
}

TEST(DepthWarperTest, IdentityReproducesDepthExactly) {
  const PinholeCamera camera = SimpleCamera(80, 60);
  cv::Mat depth = PlaneDepth(camera, Eigen::Vector3d(0.3, -0.2, 1.0).normalized(), 1.5);
  // Holes and garbage that must be skipped: 0, negative, NaN, infinity.
  depth.at<float>(10, 10) = 0.0f;
  depth.at<float>(11, 10) = -1.0f;
  depth.at<float>(12, 10) = std::numeric_limits<float>::quiet_NaN();
  depth.at<float>(13, 10) = std::numeric_limits<float>::infinity();
  const cv::Mat warped = DepthWarper(camera, camera).Warp(depth, Rigid3d::Identity());
  ASSERT_EQ(warped.type(), CV_32FC1);
  ASSERT_EQ(warped.size(), depth.size());
  int compared = 0;
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      const float d = depth.at<float>(v, u);
      const float expected = (d > 0.0f && std::isfinite(d)) ? d : 0.0f;
      ASSERT_EQ(warped.at<float>(v, u), expected) << "pixel " << u << "," << v;
      compared += expected > 0.0f;
    }
  }
  EXPECT_EQ(compared, camera.width * camera.height - 4);
}

TEST(DepthWarperTest, IdentityBetweenDistortedCamerasReproducesDepth) {
  // The Kinect's pincushion-like lens, and a wide-angle lens with strong barrel distortion:
  // every pixel, corners included, comes back to itself.
  PinholeCamera wide_angle = PinholeCamera::FromIntrinsics(640, 480, 380.0, 381.0, 318.7, 241.2);
  wide_angle.distortion = {-0.28, 0.07, 0.001, -0.0005, 0.0};
  for (const PinholeCamera& camera : {KinectDepthCamera(), wide_angle}) {
    SCOPED_TRACE(::testing::Message() << camera);
    const cv::Mat depth = PlaneDepth(camera, Eigen::Vector3d(-0.2, 0.1, 1.0).normalized(), 2.0);
    ASSERT_EQ(CountNonZero(depth), camera.width * camera.height);
    const cv::Mat warped = DepthWarper(camera, camera).Warp(depth, Rigid3d::Identity());
    double max_relative_error = 0.0;
    for (int v = 0; v < camera.height; ++v) {
      for (int u = 0; u < camera.width; ++u) {
        const float d = depth.at<float>(v, u), w = warped.at<float>(v, u);
        ASSERT_GT(w, 0.0f) << "pixel " << u << "," << v << " lost";
        max_relative_error = std::max(max_relative_error, std::abs(w - d) / static_cast<double>(d));
      }
    }
    EXPECT_LT(max_relative_error, 1e-6);
  }
}

TEST(DepthWarperTest, KnownTranslationShiftsPixelsByFocalTimesBaselineOverDepth) {
  const PinholeCamera camera = SimpleCamera(64, 48);
  const cv::Mat depth = ConstantDepth(camera, 2.0f);
  // Shift = fx * tx / z = 500 * 0.02 / 2 = 5 pixels to the right.
  const cv::Mat warped = DepthWarper(camera, camera).Warp(depth, Translation(0.02, 0.0, 0.0));
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      ASSERT_EQ(warped.at<float>(v, u), u < 5 ? 0.0f : 2.0f) << "pixel " << u << "," << v;
    }
  }
  // Down by 4.6 px at the old depth and 0.5 m farther: depth 2.5, and the pixel offsets
  // from the principal point scale by 2 / 2.5.
  const cv::Mat moved =
      DepthWarper(camera, camera)
          .Warp(SinglePixelDepth(camera, 50, 10, 2.0f), Translation(0.0, 4.6 * 2.0 / 500.0, 0.5));
  ASSERT_EQ(CountNonZero(moved), 1);
  const double expected_u = (50 - camera.cx) * 2.0 / 2.5 + camera.cx;                // 46.3
  const double expected_v = ((10 - camera.cy) * 2.0 + 4.6 * 2.0) / 2.5 + camera.cy;  // 16.38
  EXPECT_FLOAT_EQ(moved.at<float>(static_cast<int>(std::lround(expected_v)),
                                  static_cast<int>(std::lround(expected_u))),
                  2.5f);
}

TEST(DepthWarperTest, NearestSurfaceWinsAndHolesStayHoles) {
  // A near square (z = 1) in front of a far wall (z = 3); the target sits 10 cm to the
  // left (points move +x in its frame): the square shifts 50 px, the wall 16.67 px.
  const PinholeCamera camera = SimpleCamera(400, 300);
  cv::Mat depth = ConstantDepth(camera, 3.0f);
  depth(cv::Rect(200, 150, 100, 100)).setTo(1.0f);
  const cv::Mat warped = DepthWarper(camera, camera).Warp(depth, Translation(0.1, 0.0, 0.0));
  int far_inside_near = 0;
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      const float w = warped.at<float>(v, u);
      const bool near_rows = v >= 150 && v < 250;
      float expected;
      if (near_rows && u >= 250 && u < 350) {
        expected = 1.0f;  // The square, including where wall points land behind it.
      } else if (u < 17) {
        expected = 0.0f;  // No source point reaches the left edge.
      } else if (near_rows && u >= 217 && u < 250) {
        expected = 0.0f;  // Disoccluded wall: no data, a hole, not the square's depth.
      } else {
        expected = 3.0f;
      }
      ASSERT_EQ(w, expected) << "pixel " << u << "," << v;
      far_inside_near += near_rows && u >= 250 && u < 350 && w == 3.0f;
    }
  }
  EXPECT_EQ(far_inside_near, 0);
}

TEST(DepthWarperTest, PointsJustOutsideTheImageAreDroppedNotWrapped) {
  const PinholeCamera camera = SimpleCamera(64, 48);
  const DepthWarper warper(camera, camera);
  const double z = 2.0;
  auto shift_m = [&](double pixels) { return pixels * z / camera.fx; };
  // Rightmost column: u = 63 + 0.49 stays in the last column, 63 + 0.51 (= width - 0.49)
  // is off the image.
  const cv::Mat right = SinglePixelDepth(camera, 63, 20, 2.0f);
  cv::Mat in = warper.Warp(right, Translation(shift_m(0.49), 0, 0));
  EXPECT_EQ(in.at<float>(20, 63), 2.0f);
  EXPECT_EQ(CountNonZero(in), 1);
  EXPECT_EQ(CountNonZero(warper.Warp(right, Translation(shift_m(0.51), 0, 0))), 0);
  EXPECT_EQ(CountNonZero(warper.Warp(right, Translation(shift_m(1.0), 0, 0))), 0);
  // Leftmost column: u = -0.4 belongs to column 0, u = -0.6 is off the image (a floor or
  // a linear index would put it in column -1 = the previous row's last pixel).
  const cv::Mat left = SinglePixelDepth(camera, 0, 20, 2.0f);
  in = warper.Warp(left, Translation(shift_m(-0.4), 0, 0));
  EXPECT_EQ(in.at<float>(20, 0), 2.0f);
  EXPECT_EQ(CountNonZero(in), 1);
  EXPECT_EQ(CountNonZero(warper.Warp(left, Translation(shift_m(-0.6), 0, 0))), 0);
  // Rows likewise.
  const cv::Mat bottom = SinglePixelDepth(camera, 30, 47, 2.0f);
  EXPECT_EQ(CountNonZero(warper.Warp(bottom, Translation(0, shift_m(0.49), 0))), 1);
  EXPECT_EQ(CountNonZero(warper.Warp(bottom, Translation(0, shift_m(0.51), 0))), 0);
  const cv::Mat top = SinglePixelDepth(camera, 30, 0, 2.0f);
  EXPECT_EQ(CountNonZero(warper.Warp(top, Translation(0, shift_m(-0.6), 0))), 0);

  // A whole frame moved 3.6 px left: columns 60..63 stay empty on every row; a wrap-around
  // would fill them from the next row's first columns.
  const cv::Mat frame = warper.Warp(ConstantDepth(camera, 2.0f), Translation(shift_m(-3.6), 0, 0));
  EXPECT_EQ(CountNonZero(frame(cv::Rect(60, 0, 4, 48))), 0);
  EXPECT_EQ(CountNonZero(frame(cv::Rect(0, 0, 60, 48))), 60 * 48);
}

TEST(DepthWarperTest, PointsAtOrBehindTheTargetAreDropped) {
  const PinholeCamera camera = SimpleCamera(64, 48);
  const DepthWarper warper(camera, camera);
  // Turned 180 degrees about y: (x, y, z) -> (-x, y, -z). Dividing by a negative z would
  // mirror every point back into the image.
  const Rigid3d turned(Eigen::Quaterniond(Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitY())),
                       Eigen::Vector3d::Zero());
  EXPECT_EQ(CountNonZero(warper.Warp(ConstantDepth(camera, 2.0f), turned)), 0);
  // Moved 2 m forward: a wall at 2 m is in the image plane, at 1.5 m behind it; only the
  // part at 3 m remains.
  cv::Mat depth = ConstantDepth(camera, 2.0f);
  depth(cv::Rect(0, 0, 20, 48)).setTo(1.5f);
  depth(cv::Rect(40, 0, 24, 48)).setTo(3.0f);
  const cv::Mat warped = warper.Warp(depth, Translation(0, 0, -2.0));
  EXPECT_GT(CountNonZero(warped), 0);
  double min_value = 0.0, max_value = 0.0;
  cv::minMaxLoc(warped, &min_value, &max_value, nullptr, nullptr, warped != 0.0f);
  EXPECT_FLOAT_EQ(static_cast<float>(min_value), 1.0f);
  EXPECT_FLOAT_EQ(static_cast<float>(max_value), 1.0f);
}

TEST(DepthWarperTest, PointsTheLensPolynomialFoldsBackAreDropped) {
  // With k2 < 0 the distortion turns round: a point at x/z = 2.5 (68 degrees off axis)
  // "projects" to u = 465, inside the 640-pixel image, by PinholeCamera::Project.
  const PinholeCamera target = VgaCamera();
  Eigen::Vector2d folded;
  ASSERT_TRUE(target.Project(Eigen::Vector3d(2.5, 0.0, 1.0), &folded));
  ASSERT_TRUE(target.IsInImage(folded));
  // A source camera looking there: its centre pixel's ray is (2.5, 0, 1) in the target.
  const PinholeCamera source = SimpleCamera(64, 48);
  const Eigen::Vector3d direction = Eigen::Vector3d(2.5, 0.0, 1.0).normalized();
  const Rigid3d target_from_source(
      Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), direction),
      Eigen::Vector3d::Zero());
  const cv::Mat depth = ConstantDepth(source, 2.0f);
  EXPECT_GT(CountNonZero(ReferenceWarp(depth, source, target, target_from_source)), 0);
  EXPECT_EQ(CountNonZero(DepthWarper(source, target).Warp(depth, target_from_source)), 0);
}

TEST(DepthWarperTest, DistortedToUndistortedMatchesProjectUnproject) {
  const PinholeCamera source = KinectDepthCamera();
  PinholeCamera target = source;
  target.distortion = {};
  const cv::Mat depth = PlaneDepth(source, Eigen::Vector3d(0.1, -0.3, 1.0).normalized(), 2.0);
  const cv::Mat warped = DepthWarper(source, target).Warp(depth, Rigid3d::Identity());
  const cv::Mat expected = ReferenceWarp(depth, source, target, Rigid3d::Identity());
  int both = 0, differ = 0;
  for (int v = 0; v < target.height; ++v) {
    for (int u = 0; u < target.width; ++u) {
      const float w = warped.at<float>(v, u), e = expected.at<float>(v, u);
      if (w == 0.0f && e == 0.0f) continue;
      if (w != 0.0f && e != 0.0f && std::abs(w - e) <= 1e-5f * e) {
        ++both;
      } else {
        ++differ;
      }
    }
  }
  // The distortion spreads source pixels unevenly: the undistorted image has holes and
  // doubles, exactly where the reference has them, up to points within float rounding of
  // a pixel edge.
  EXPECT_GT(both, target.width * target.height / 2);
  EXPECT_LE(differ, both / 2000);
  RecordProperty("differing_pixels", std::to_string(differ));
}

// The warp of a distorted 512x424 HQ depth into `target`, 10 cm and 3 degrees apart, on a
// scene with a depth edge (a box in front of a slanted wall), against the double reference.
// Returns the pixels where both have depth and agree, and those where they do not.
std::pair<int, int> CompareWithDoubleReference(const PinholeCamera& target) {
  const PinholeCamera source = KinectDepthCamera();
  cv::Mat depth = PlaneDepth(source, Eigen::Vector3d(0.3, 0.0, 1.0).normalized(), 2.5);
  depth(cv::Rect(180, 120, 120, 140)).setTo(1.2f);
  const Rigid3d target_from_source(
      Eigen::Quaterniond(
          Eigen::AngleAxisd(3.0 * kPi / 180.0, Eigen::Vector3d(0.2, 1.0, 0.1).normalized())),
      Eigen::Vector3d(0.1, 0.01, -0.02));
  const cv::Mat warped = DepthWarper(source, target).Warp(depth, target_from_source);
  const cv::Mat expected = ReferenceWarp(depth, source, target, target_from_source);
  int both = 0, differ = 0;
  for (int v = 0; v < target.height; ++v) {
    for (int u = 0; u < target.width; ++u) {
      const float w = warped.at<float>(v, u), e = expected.at<float>(v, u);
      if (w == 0.0f && e == 0.0f) continue;
      if (w != 0.0f && e != 0.0f && std::abs(w - e) <= 1e-5f * e) {
        ++both;
      } else {
        ++differ;
      }
    }
  }
  return {both, differ};
}

TEST(DepthWarperTest, KinectIntoVgaMatchesDoubleReference) {
  const auto [both, differ] = CompareWithDoubleReference(VgaCamera());
  EXPECT_GT(both, 100000);
  EXPECT_LE(differ, both / 2000);
  RecordProperty("differing_pixels", std::to_string(differ));
}

TEST(DepthWarperTest, RationalAndInverseTargetsMatchDoubleReference) {
  // The device models of issue 19: Azure Kinect's 8-coefficient rational polynomial, and a
  // RealSense stream's inverse Brown–Conrady (projection inverts the polynomial).
  PinholeCamera rational = VgaCamera();
  rational.distortion = {0.5195, -2.7039, 0.00066, -0.00019, 1.6346, 0.3980, -2.5277, 1.5627};
  PinholeCamera inverse = VgaCamera();
  inverse.distortion = {0.12, -0.21, 0.0009, -0.0004, 0.08, 0.0, 0.0, 0.0};
  inverse.distortion_model = DistortionModel::kInverseBrownConrady;
  PinholeCamera modified = VgaCamera();
  modified.distortion = {-0.0553, 0.0650, 0.004, 0.009, -0.0207, 0.0, 0.0, 0.0};
  modified.distortion_model = DistortionModel::kModifiedBrownConrady;
  for (const PinholeCamera& target : {rational, inverse, modified}) {
    const auto [both, differ] = CompareWithDoubleReference(target);
    EXPECT_GT(both, 100000) << target;
    EXPECT_LE(differ, both / 2000) << target;
  }
}

// Source (512x424, f = 365.5) is sparser than the target (640x480, f = 593.7): each source
// point covers about 1 / 2.6 of the target pixels it lands among.
struct SparseToDense {
  PinholeCamera source = PinholeCamera::FromIntrinsics(512, 424, 365.5, 365.5, 254.9, 205.4);
  PinholeCamera target = PinholeCamera::FromIntrinsics(640, 480, 593.7, 593.7, 319.5, 239.5);

  // Target pixels whose ray through the target centre lands inside the source image by at
  // least `margin` source pixels (the cameras share their centre: identity transform).
  bool Covered(int u, int v, double margin) const {
    const double us = (u - target.cx) / target.fx * source.fx + source.cx;
    const double vs = (v - target.cy) / target.fy * source.fy + source.cy;
    return us >= -0.5 + margin && us < source.width - 0.5 - margin && vs >= -0.5 + margin &&
           vs < source.height - 0.5 - margin;
  }
};

TEST(DepthWarperTest, SplatsCloseThePinHolesOfASparserSource) {
  const SparseToDense rig;
  // A slanted wall, 1.8 to 2.6 m.
  const Eigen::Vector3d normal = Eigen::Vector3d(0.25, 0.1, 1.0).normalized();
  const cv::Mat depth = PlaneDepth(rig.source, normal, 2.0);
  WarpOptions splat;
  splat.splat_radius = 1;
  const cv::Mat plain = DepthWarper(rig.source, rig.target).Warp(depth, Rigid3d::Identity());
  const cv::Mat filled =
      DepthWarper(rig.source, rig.target, splat).Warp(depth, Rigid3d::Identity());
  int covered = 0, plain_holes = 0, filled_holes = 0;
  double max_relative_error = 0.0;
  for (int v = 0; v < rig.target.height; ++v) {
    for (int u = 0; u < rig.target.width; ++u) {
      if (plain.at<float>(v, u) != 0.0f) {
        // Centre hits are never overwritten by splats.
        ASSERT_EQ(filled.at<float>(v, u), plain.at<float>(v, u));
      }
      if (!rig.Covered(u, v, 1.0)) continue;
      ++covered;
      plain_holes += plain.at<float>(v, u) == 0.0f;
      const float f = filled.at<float>(v, u);
      if (f == 0.0f) {
        ++filled_holes;
        continue;
      }
      const Eigen::Vector3d ray = rig.target.Unproject(Eigen::Vector2d(u, v), 1.0);
      const double exact = 2.0 / normal.dot(ray);
      max_relative_error = std::max(max_relative_error, std::abs(f - exact) / exact);
    }
  }
  const double plain_share = static_cast<double>(plain_holes) / covered;
  const double filled_share = static_cast<double>(filled_holes) / covered;
  RecordProperty("plain_hole_share", std::to_string(plain_share));
  RecordProperty("filled_hole_share", std::to_string(filled_share));
  EXPECT_GT(plain_share, 0.5);  // 1 - 1/2.6 of the pixels get no point.
  EXPECT_EQ(filled_holes, 0);
  // A splat carries its neighbour's depth: off by the wall's slope over about 1 pixel.
  EXPECT_LT(max_relative_error, 0.01);

  // A wider footprint reaches the image border from inside, and fills the same holes.
  splat.splat_radius = 3;
  const cv::Mat wide = DepthWarper(rig.source, rig.target, splat).Warp(depth, Rigid3d::Identity());
  EXPECT_EQ(CountNonZero(wide), rig.target.width * rig.target.height);
  cv::Mat centre_hits_kept;
  wide.copyTo(centre_hits_kept, plain != 0.0f);
  EXPECT_EQ(cv::norm(centre_hits_kept, plain, cv::NORM_INF), 0.0);
}

TEST(DepthWarperTest, SplatsDoNotGrowTheForegroundByMoreThanOnePixel) {
  const SparseToDense rig;
  const cv::Mat wall = ConstantDepth(rig.source, 3.0f);
  cv::Mat depth = wall.clone();
  const cv::Rect box(200, 150, 100, 100);  // source pixels of a box at 1 m
  depth(box).setTo(1.0f);
  // The target 5 cm to the left: the box shifts 29.7 target px, the wall 9.9 px, so the
  // wall is disoccluded left of the box, where only box points (and none of the wall)
  // offer depth.
  const double tx = 0.05;
  WarpOptions splat;
  splat.splat_radius = 1;
  const cv::Mat filled =
      DepthWarper(rig.source, rig.target, splat).Warp(depth, Translation(tx, 0.0, 0.0));
  // Target pixels whose ray meets the box (z = 1 in both frames).
  cv::Mat box_mask(rig.target.height, rig.target.width, CV_8UC1, cv::Scalar(0));
  for (int v = 0; v < rig.target.height; ++v) {
    for (int u = 0; u < rig.target.width; ++u) {
      const double us = ((u - rig.target.cx) / rig.target.fx - tx) * rig.source.fx + rig.source.cx;
      const double vs = (v - rig.target.cy) / rig.target.fy * rig.source.fy + rig.source.cy;
      if (us >= box.x - 0.5 && us < box.x + box.width - 0.5 && vs >= box.y - 0.5 &&
          vs < box.y + box.height - 0.5) {
        box_mask.at<uchar>(v, u) = 255;
      }
    }
  }
  cv::Mat grown, inner;
  cv::dilate(box_mask, grown, cv::Mat::ones(3, 3, CV_8UC1));
  // On the box's one-pixel rim both the box's and the wall's splats may reach a pixel no
  // point hit; such a pixel rightly stays a hole.
  cv::erode(box_mask, inner, cv::Mat::ones(3, 3, CV_8UC1));
  // Right of target column 401.9 the box covers wall points (source columns >= 299.5, moved
  // 9.9 px) that reach some of its pixels where no box point does: there the farther centre
  // hit wins over the box's splats (centre hits first), and pixels that both offer stay
  // holes. Count box holes left of that strip only.
  const double occluded_wall_u = (299.5 - rig.source.cx) / rig.source.fx * rig.target.fx +
                                 tx * rig.target.fx / 3.0 + rig.target.cx;
  // Above, below and right of the box the wall's points surround it: there the splats
  // disagree and the box does not grow at all; only into the disoccluded strip on its
  // left, which no wall point reaches, may it grow (by the one pixel of the splat).
  const cv::Rect box_in_target = cv::boundingRect(box_mask);
  int near_pixels = 0, near_outside_grown = 0, box_holes = 0, box_pixels = 0;
  int near_beside_wall = 0;
  for (int v = 0; v < rig.target.height; ++v) {
    for (int u = 0; u < rig.target.width; ++u) {
      const float f = filled.at<float>(v, u);
      const bool is_near = f > 0.0f && f < 2.0f;
      near_pixels += is_near;
      near_outside_grown += is_near && grown.at<uchar>(v, u) == 0;
      const bool left_strip =
          u < box_in_target.x && v >= box_in_target.y && v < box_in_target.y + box_in_target.height;
      near_beside_wall += is_near && !box_in_target.contains(cv::Point(u, v)) && !left_strip;
      if (inner.at<uchar>(v, u) != 0 && u < occluded_wall_u - 1.0) {
        ++box_pixels;
        box_holes += f == 0.0f;
      }
    }
  }
  EXPECT_GT(near_pixels, 20000);
  EXPECT_EQ(near_outside_grown, 0) << "the box grew by more than one pixel";
  EXPECT_EQ(near_beside_wall, 0) << "the box's splats bled over the wall";
  EXPECT_GT(box_pixels, 10000);
  EXPECT_EQ(box_holes, 0) << "of " << box_pixels << " box pixels";
  // Away from the box the wall is closed too.
  EXPECT_EQ(CountNonZero(filled(cv::Rect(440, 20, 180, 440))), 180 * 440);
}

// --- The mesh warp (WarpMethod::kMesh) and the hidden-surface test. ---

WarpOptions MeshOptions(double hidden_tolerance = 0.0) {
  WarpOptions options;
  options.method = WarpMethod::kMesh;
  options.hidden_tolerance = hidden_tolerance;
  return options;
}

// The depth seen by `target` of the plane n . p = offset given in the source frame.
cv::Mat PlaneDepthInTarget(const PinholeCamera& target, const Rigid3d& target_from_source,
                           const Eigen::Vector3d& normal, double offset) {
  const Eigen::Vector3d n = target_from_source.rotation * normal;
  return PlaneDepth(target, n, offset + n.dot(target_from_source.translation));
}

// Worst relative depth error of `warped` against `truth` on the pixels both have, and the
// share of `truth`'s pixels that `warped` has.
struct PlaneAgreement {
  double max_relative_error = 0.0;
  double coverage = 0.0;
};
PlaneAgreement Compare(const cv::Mat& warped, const cv::Mat& truth, const cv::Mat& seen) {
  PlaneAgreement a;
  int both = 0, expected = 0;
  for (int v = 0; v < truth.rows; ++v) {
    for (int u = 0; u < truth.cols; ++u) {
      const float w = warped.at<float>(v, u), t = truth.at<float>(v, u);
      if (w > 0.0f && t > 0.0f) {
        a.max_relative_error = std::max(a.max_relative_error, std::abs(w - t) / double{t});
      }
      if (seen.at<uchar>(v, u)) {
        ++expected;
        both += w > 0.0f;
      }
    }
  }
  a.coverage = expected ? static_cast<double>(both) / expected : 0.0;
  return a;
}

// Target pixels whose point on the plane the source sees at least a pixel inside its image.
cv::Mat SeenBySource(const cv::Mat& truth, const PinholeCamera& source, const PinholeCamera& target,
                     const Rigid3d& target_from_source) {
  cv::Mat seen(truth.size(), CV_8UC1, cv::Scalar(0));
  const Rigid3d source_from_target = target_from_source.Inverse();
  for (int v = 0; v < truth.rows; ++v) {
    for (int u = 0; u < truth.cols; ++u) {
      const float z = truth.at<float>(v, u);
      if (!(z > 0.0f)) continue;
      Eigen::Vector2d pixel;
      const Eigen::Vector3d p = source_from_target * target.Unproject(Eigen::Vector2d(u, v), z);
      seen.at<uchar>(v, u) = source.Project(p, &pixel) && pixel.x() >= 1.0 &&
                             pixel.x() <= source.width - 2.0 && pixel.y() >= 1.0 &&
                             pixel.y() <= source.height - 2.0;
    }
  }
  return seen;
}

// The plane n . p = offset (source frame) seen by `source`, warped into `target` by the
// mesh and by the point warp, each compared with what `target` sees of the plane.
std::pair<PlaneAgreement, PlaneAgreement> WarpPlane(const PinholeCamera& source,
                                                    const PinholeCamera& target,
                                                    const Rigid3d& target_from_source,
                                                    const Eigen::Vector3d& normal, double offset) {
  const cv::Mat depth = PlaneDepth(source, normal, offset);
  const cv::Mat truth = PlaneDepthInTarget(target, target_from_source, normal, offset);
  const cv::Mat seen = SeenBySource(truth, source, target, target_from_source);
  return {Compare(DepthWarper(source, target, MeshOptions()).Warp(depth, target_from_source), truth,
                  seen),
          Compare(DepthWarper(source, target).Warp(depth, target_from_source), truth, seen)};
}

TEST(MeshWarpTest, IsExactAtPixelCentresOnASlantedPlane) {
  // Undistorted cameras: the mesh's perspective-correct depth is the plane's, to float
  // precision, at every pixel; the point warp takes a point somewhere in each pixel.
  const PinholeCamera source = SimpleCamera(160, 120);
  const PinholeCamera target = PinholeCamera::FromIntrinsics(200, 150, 750.0, 750.0, 99.5, 74.5);
  const Eigen::Vector3d normal = Eigen::Vector3d(0.5, 0.2, 1.0).normalized();
  const double offset = 2.0;
  const Rigid3d target_from_source(
      Eigen::Quaterniond(Eigen::AngleAxisd(2.0 * kPi / 180.0, Eigen::Vector3d::UnitY())),
      Eigen::Vector3d(0.05, 0.01, 0.02));
  const auto [mesh, points] = WarpPlane(source, target, target_from_source, normal, offset);
  EXPECT_LT(mesh.max_relative_error, 2e-6);
  EXPECT_EQ(mesh.coverage, 1.0);
  // The point warp is off by up to half a pixel's depth change and leaves pin-holes where
  // the target is denser than the source.
  EXPECT_GT(points.max_relative_error, 100 * mesh.max_relative_error);
  EXPECT_LT(points.coverage, 0.9);
}

TEST(MeshWarpTest, KinectIntoVgaIsDenseAndSubMillimetre) {
  // The real use: distorted 512x424 into distorted 640x480 (1.6x denser), on a slanted
  // wall. The distortion bends each triangle's image a little; the error stays far below
  // the HQ's noise.
  const PinholeCamera source = KinectDepthCamera(), target = VgaCamera();
  const Eigen::Vector3d normal = Eigen::Vector3d(0.3, 0.1, 1.0).normalized();
  const double offset = 2.5;
  const Rigid3d target_from_source(
      Eigen::Quaterniond(
          Eigen::AngleAxisd(3.0 * kPi / 180.0, Eigen::Vector3d(0.2, 1.0, 0.1).normalized())),
      Eigen::Vector3d(0.1, 0.01, -0.02));
  const auto [mesh, points] = WarpPlane(source, target, target_from_source, normal, offset);
  EXPECT_LT(mesh.max_relative_error, 1e-4);  // 0.25 mm at 2.5 m
  EXPECT_GT(mesh.coverage, 0.999);
  EXPECT_LT(points.coverage, 0.7);
  RecordProperty("mesh_max_relative_error", std::to_string(mesh.max_relative_error));
  RecordProperty("points_max_relative_error", std::to_string(points.max_relative_error));
}

// A wall at 2 m and, in front of it, a board at 1 m over source columns [kLeft, kRight),
// seen by a target camera kBaseline to the source's left (x = -kBaseline): the target sees
// the board shifted right by f b / 1 m = 10 px and the wall by 5 px.
constexpr int kLeft = 60, kRight = 100;
constexpr double kBaseline = 0.02;  // f = 500: 10 px at 1 m, 5 px at 2 m
struct BoardScene {
  PinholeCamera camera = SimpleCamera(160, 60);
  Rigid3d target_from_source = Translation(kBaseline, 0.0, 0.0);
  cv::Mat source_depth;
  BoardScene() {
    source_depth = ConstantDepth(camera, 2.0f);
    source_depth.colRange(kLeft, kRight).setTo(1.0f);
  }
  // The board's x extent at z = 1 (source frame), from the edges of its pixels.
  double BoardLeftX() const { return (kLeft - 0.5 - camera.cx) / camera.fx; }
  double BoardRightX() const { return (kRight - 0.5 - camera.cx) / camera.fx; }
  // What the target truly sees at column u: 1 m on the board, else 2 m.
  float TrueDepth(int u) const {
    const double x = (u - camera.cx) / camera.fx - kBaseline;  // its ray at z = 1, source x
    return x >= BoardLeftX() && x < BoardRightX() ? 1.0f : 2.0f;
  }
};

TEST(MeshWarpTest, NoTriangleBridgesADepthEdge) {
  const BoardScene scene;
  const cv::Mat warped = DepthWarper(scene.camera, scene.camera, MeshOptions())
                             .Warp(scene.source_depth, scene.target_from_source);
  int board = 0, wall = 0, between = 0, holes = 0;
  for (int u = 0; u < scene.camera.width; ++u) {
    const float z = warped.at<float>(30, u);
    board += std::abs(z - 1.0f) < 1e-5f;
    wall += std::abs(z - 2.0f) < 1e-5f;
    between += z > 1.0f + 1e-5f && z < 2.0f - 1e-5f;
    holes += z == 0.0f && u >= 20 && u < 140;  // off the image's edges
    if (z > 0.0f && u > 0 && u < scene.camera.width - 1) {
      EXPECT_NEAR(z, scene.TrueDepth(u), 1e-5f) << "column " << u;
    }
  }
  EXPECT_EQ(between, 0);
  EXPECT_EQ(board, kRight - kLeft);  // a pure shift by 10 px: every column lands on a centre
  // Left of the board the target sees wall that the board hides from the source (10 - 5
  // px): holes, as the triangles from the wall to the board's edge are skipped.
  EXPECT_EQ(holes, 5);
}

TEST(MeshWarpTest, HiddenTestDropsTheBackgroundSeenWhereTheSourceDroppedTheEdge) {
  // The source dropped the board's two rightmost columns (time-of-flight sensors drop the
  // grazing pixels at a silhouette). The target sees the board there, but the wall the
  // source sees past the edge lands on those pixels: a wrong target, 1 m too far. The
  // hidden test finds the target's rays crossing the board inside its silhouette.
  BoardScene scene;
  scene.source_depth.colRange(kRight - 2, kRight).setTo(0.0f);
  const cv::Mat plain = DepthWarper(scene.camera, scene.camera, MeshOptions())
                            .Warp(scene.source_depth, scene.target_from_source);
  const cv::Mat checked = DepthWarper(scene.camera, scene.camera, MeshOptions(0.02))
                              .Warp(scene.source_depth, scene.target_from_source);
  int wrong_plain = 0, wrong_checked = 0, kept = 0, lost = 0;
  for (int v = 0; v < scene.camera.height; ++v) {
    for (int u = 0; u < scene.camera.width; ++u) {
      const float truth = scene.TrueDepth(u);
      const float p = plain.at<float>(v, u), c = checked.at<float>(v, u);
      wrong_plain += p > 0.0f && std::abs(p - truth) > 0.01f;
      wrong_checked += c > 0.0f && std::abs(c - truth) > 0.01f;
      kept += c > 0.0f;
      lost += p > 0.0f && std::abs(p - truth) <= 0.01f && c == 0.0f;
    }
  }
  EXPECT_GE(wrong_plain, 2 * scene.camera.height);  // the two columns, every row
  EXPECT_EQ(wrong_checked, 0);
  // The price: the right pixels dropped with them, at most ~3 columns beside the edge.
  EXPECT_LE(lost, 3 * scene.camera.height);
  EXPECT_GT(kept, 140 * scene.camera.height);
  RecordProperty("correct_pixels_dropped", std::to_string(lost));
}

// Two legs (vertical cylinders of 6.5 cm radius) 1.9 m away with a narrow gap between
// them, and a wall at 4.2 m, seen by a time-of-flight source: its grazing pixels dropped
// (|cos| < 0.1), flying pixels (mixed depths) at 30 % of the edge pixels, 2 mm noise, 1 mm
// steps, and RemoveDepthEdges as the dataset builder applies it. Depth by exact ray casting
// in the source frame; `source_from_camera` places the camera rendered.
struct LegsScene {
  double gap_m = 0.01;
  static constexpr double kRadius = 0.065, kDistance = 1.9, kWall = 4.2;
  // The first hit of o + s d (s is the z-depth when d = R (x_n, y_n, 1)) and |cos| there.
  bool Hit(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double* s_out,
           double* cos_out) const {
    double best = std::numeric_limits<double>::infinity(), cos_best = 1.0;
    for (const double side : {-1.0, 1.0}) {
      const double cx = side * (kRadius + gap_m / 2), cz = kDistance + kRadius;
      const double ox = o.x() - cx, oz = o.z() - cz;
      const double a = d.x() * d.x() + d.z() * d.z(), b = 2 * (ox * d.x() + oz * d.z());
      const double disc = b * b - 4 * a * (ox * ox + oz * oz - kRadius * kRadius);
      if (disc < 0) continue;
      const double s = (-b - std::sqrt(disc)) / (2 * a);
      if (s <= 0 || s >= best) continue;
      best = s;
      const Eigen::Vector3d p = o + s * d;
      cos_best =
          std::abs(Eigen::Vector3d(p.x() - cx, 0, p.z() - cz).normalized().dot(d.normalized()));
    }
    const double s_wall = (kWall - o.z()) / d.z();
    if (d.z() > 0 && s_wall < best) {
      best = s_wall;
      cos_best = std::abs(d.normalized().z());
    }
    *s_out = best;
    *cos_out = cos_best;
    return std::isfinite(best);
  }
  cv::Mat Render(const PinholeCamera& camera, const Rigid3d& source_from_camera,
                 bool time_of_flight, uint64_t seed = 1) const {
    cv::Mat depth(camera.height, camera.width, CV_32FC1, cv::Scalar(0.0));
    const Eigen::Matrix3d r = source_from_camera.rotation.toRotationMatrix();
    for (int v = 0; v < camera.height; ++v) {
      for (int u = 0; u < camera.width; ++u) {
        double s = 0, c = 0;
        if (Hit(source_from_camera.translation, r * camera.Unproject(Eigen::Vector2d(u, v), 1.0),
                &s, &c) &&
            (!time_of_flight || c >= 0.1)) {
          depth.at<float>(v, u) = static_cast<float>(s);
        }
      }
    }
    if (!time_of_flight) return depth;
    cv::RNG rng(seed);
    cv::Mat noisy = depth.clone();
    for (int v = 1; v + 1 < depth.rows; ++v) {
      for (int u = 1; u + 1 < depth.cols; ++u) {
        const float z = depth.at<float>(v, u);
        if (z <= 0.0f) continue;
        float other = 0.0f;
        for (const auto& [dv, du] : {std::pair{0, -1}, {0, 1}, {-1, 0}, {1, 0}}) {
          const float n = depth.at<float>(v + dv, u + du);
          if (n > 0.0f && std::abs(n - z) > 0.05f) other = n;
        }
        float out = z + static_cast<float>(rng.gaussian(0.002));
        if (other > 0.0f && rng.uniform(0.0, 1.0) < 0.3) {
          out = z + static_cast<float>(rng.uniform(0.0, 1.0)) * (other - z);
        }
        noisy.at<float>(v, u) = std::round(out * 1000.0f) / 1000.0f;
      }
    }
    return noisy;
  }
};

TEST(MeshWarpTest, HiddenTestDropsTheWallSeenThroughANarrowGapBetweenRoundedLegs) {
  // The case the board test does not cover: a rounded foreground. A target pixel just
  // inside a leg's silhouette looks past the leg's flank, which the source dropped (grazing,
  // flying pixels, the edge clean-up), and the wall the source sees beside the leg lands
  // on it; its ray passes only a little behind the leg's surface. Before: the whole ray
  // had the 2 % tolerance, gaps were closed over 2 pixels and the cleaned depth was the
  // only evidence of surfaces.
  const PinholeCamera source = KinectDepthCamera(), target = VgaCamera();
  WarpOptions after = MeshOptions(0.02), before = MeshOptions(0.02);
  before.occluder_clearance = -0.02;
  before.hidden_gap_radius = 2;
  WarpOptions points_after;
  points_after.hidden_tolerance = 0.02;
  points_after.hidden_gap_radius = after.hidden_gap_radius;
  int gross_after = 0, gross_before = 0, gross_points = 0, gross_points_before = 0;
  int leg_pixels = 0, leg_with_target = 0, leg_with_target_before = 0;
  for (const double gap : {0.005, 0.01, 0.02}) {
    for (const auto& [baseline, direction] :
         std::vector<std::pair<double, double>>{{0.06, 30.0}, {0.1, 60.0}, {0.15, 210.0}}) {
      LegsScene scene;
      scene.gap_m = gap;
      const double a = direction * kPi / 180.0;
      const Rigid3d source_from_target(
          Eigen::Quaterniond(
              Eigen::AngleAxisd(3.0 * kPi / 180.0, Eigen::Vector3d(0.3, 1.0, 0.2).normalized())),
          Eigen::Vector3d(baseline * std::cos(a), baseline * std::sin(a), 0.0));
      const Rigid3d target_from_source = source_from_target.Inverse();
      const cv::Mat measured = scene.Render(source, Rigid3d(), true);
      const cv::Mat cleaned = RemoveDepthEdges(measured, 0.01);
      const cv::Mat truth = scene.Render(target, source_from_target, false);
      auto gross = [&](const cv::Mat& warped) {
        int n = 0;
        for (int v = 0; v < truth.rows; ++v) {
          for (int u = 0; u < truth.cols; ++u) {
            const float w = warped.at<float>(v, u), t = truth.at<float>(v, u);
            n += w > 0.0f && std::abs(w - t) > 0.1f * t;
          }
        }
        return n;
      };
      const cv::Mat mesh =
          DepthWarper(source, target, after).Warp(cleaned, target_from_source, &measured);
      const cv::Mat mesh_before =
          DepthWarper(source, target, before).Warp(cleaned, target_from_source);
      gross_after += gross(mesh);
      gross_before += gross(mesh_before);
      gross_points += gross(RemoveSeeThrough(
          DepthWarper(source, target, points_after).Warp(cleaned, target_from_source, &measured),
          0.03, 3));
      gross_points_before += gross(
          RemoveSeeThrough(DepthWarper(source, target).Warp(cleaned, target_from_source), 0.03, 3));
      for (int v = 0; v < truth.rows; ++v) {
        for (int u = 0; u < truth.cols; ++u) {
          if (truth.at<float>(v, u) >= 2.5f) continue;
          ++leg_pixels;
          leg_with_target += mesh.at<float>(v, u) > 0.0f;
          leg_with_target_before += mesh_before.at<float>(v, u) > 0.0f;
        }
      }
    }
  }
  std::printf("gross target pixels: mesh %d (before %d), points %d (before %d)\n", gross_after,
              gross_before, gross_points, gross_points_before);
  // Measured: mesh 3 (173 before), points 0 (71 before); the few left are rays exactly
  // tangent to a leg's rim.
  EXPECT_GT(gross_before, 100);
  EXPECT_LT(gross_after, gross_before / 30);
  EXPECT_GT(gross_points_before, 50);
  EXPECT_LT(gross_points, gross_points_before / 30);
  // The legs keep their targets: the test drops background, not the silhouette (measured:
  // 78 % of the leg pixels have a target; the rest the source does not see).
  EXPECT_GT(leg_with_target, 0.99 * leg_with_target_before);
  EXPECT_GT(leg_with_target, 0.75 * leg_pixels);
}

TEST(MeshWarpTest, HiddenTestKeepsAnUnoccludedScene) {
  // A slanted plane seen from both cameras: nothing is hidden, nothing is dropped.
  const PinholeCamera source = KinectDepthCamera(), target = VgaCamera();
  const Eigen::Vector3d normal = Eigen::Vector3d(0.4, 0.1, 1.0).normalized();
  const cv::Mat depth = PlaneDepth(source, normal, 2.0);
  const Rigid3d target_from_source = Translation(0.06, 0.0, 0.0);
  const cv::Mat plain = DepthWarper(source, target, MeshOptions()).Warp(depth, target_from_source);
  const cv::Mat checked =
      DepthWarper(source, target, MeshOptions(0.02)).Warp(depth, target_from_source);
  EXPECT_EQ(CountNonZero(checked), CountNonZero(plain));
  EXPECT_GT(CountNonZero(plain), 250000);
}

TEST(DepthWarperTest, WarpDepthIsTheOneOffOfDepthWarper) {
  const PinholeCamera source = KinectDepthCamera();
  const PinholeCamera target = VgaCamera();
  const cv::Mat depth = PlaneDepth(source, Eigen::Vector3d(0.0, 0.2, 1.0).normalized(), 1.8);
  WarpOptions options;
  options.splat_radius = 1;
  const Rigid3d transform = Translation(0.05, -0.01, 0.02);
  const cv::Mat a = WarpDepth(depth, source, target, transform, options);
  const cv::Mat b = DepthWarper(source, target, options).Warp(depth, transform);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
  EXPECT_GT(CountNonZero(a), 200000);
}

TEST(DepthWarperTest, RejectsWrongInputs) {
  const PinholeCamera camera = SimpleCamera(64, 48);
  const DepthWarper warper(camera, camera);
  EXPECT_TRUE(Contains(CheckErrorMessage([&] {
                         warper.Warp(cv::Mat(47, 64, CV_32FC1, cv::Scalar(1.0)),
                                     Rigid3d::Identity());
                       }),
                       "64x47"));
  EXPECT_TRUE(Contains(CheckErrorMessage([&] {
                         warper.Warp(cv::Mat(48, 64, CV_16UC1, cv::Scalar(1000)),
                                     Rigid3d::Identity());
                       }),
                       "CV_32FC1"));
  CheckErrorMessage(
      [&] { warper.Warp(cv::Mat(48, 64, CV_64FC1, cv::Scalar(1.0)), Rigid3d::Identity()); });
  CheckErrorMessage([&] { warper.Warp(cv::Mat(), Rigid3d::Identity()); });
  WarpOptions bad;
  bad.splat_radius = -1;
  CheckErrorMessage([&] { (void)DepthWarper(camera, camera, bad); });
  bad = WarpOptions();
  bad.edge_tolerance = -0.1;
  CheckErrorMessage([&] { (void)DepthWarper(camera, camera, bad); });
  PinholeCamera broken = camera;
  broken.fx = 0.0;
  EXPECT_TRUE(Contains(CheckErrorMessage([&] { (void)DepthWarper(broken, camera); }), "fx"));
  CheckErrorMessage([&] { (void)DepthWarper(camera, broken); });
}

// A colour image whose every pixel differs from its neighbours, values in [16, 240].
cv::Mat TestColor(int width, int height, int type) {
  cv::Mat color(height, width, type);
  cv::RNG rng(7);
  rng.fill(color, cv::RNG::UNIFORM, cv::Scalar::all(16), cv::Scalar::all(241));
  return color;
}

TEST(SampleColorIntoViewTest, IdentityReturnsTheImage) {
  const PinholeCamera camera = KinectDepthCamera();
  const cv::Mat depth = PlaneDepth(camera, Eigen::Vector3d(0.2, 0.2, 1.0).normalized(), 2.0);
  for (const int type : {CV_8UC3, CV_8UC1}) {
    const cv::Mat color = TestColor(camera.width, camera.height, type);
    const cv::Mat sampled = SampleColorIntoView(depth, camera, color, camera, Rigid3d::Identity());
    ASSERT_EQ(sampled.type(), type);
    ASSERT_EQ(sampled.size(), color.size());
    EXPECT_EQ(cv::norm(sampled, color, cv::NORM_INF), 0.0);
  }
}

TEST(SampleColorIntoViewTest, KnownShiftGivesShiftedColour) {
  const PinholeCamera camera = SimpleCamera(64, 48);
  const cv::Mat depth = ConstantDepth(camera, 2.0f);
  const cv::Mat color = TestColor(camera.width, camera.height, CV_8UC3);
  // The colour camera 2 cm to the left: target pixel u sees colour pixel u + 5.
  const cv::Mat shifted =
      SampleColorIntoView(depth, camera, color, camera, Translation(0.02, 0.0, 0.0));
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      const cv::Vec3b expected = u + 5 < camera.width ? color.at<cv::Vec3b>(v, u + 5) : cv::Vec3b();
      ASSERT_EQ(shifted.at<cv::Vec3b>(v, u), expected) << "pixel " << u << "," << v;
    }
  }
  // Half a pixel: the mean of two neighbours (bilinear), up to rounding.
  const cv::Mat half =
      SampleColorIntoView(depth, camera, color, camera, Translation(0.002, 0.0, 0.0));
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u + 1 < camera.width; ++u) {
      for (int c = 0; c < 3; ++c) {
        const double mean = (color.at<cv::Vec3b>(v, u)[c] + color.at<cv::Vec3b>(v, u + 1)[c]) / 2.0;
        ASSERT_NEAR(half.at<cv::Vec3b>(v, u)[c], mean, 0.51) << "pixel " << u << "," << v;
      }
    }
  }
  // No depth, no colour; behind the colour camera, no colour.
  cv::Mat holes = depth.clone();
  holes(cv::Rect(10, 10, 5, 5)).setTo(0.0f);
  const cv::Mat with_holes = SampleColorIntoView(holes, camera, color, camera, Rigid3d::Identity());
  EXPECT_EQ(cv::countNonZero(with_holes.reshape(1) == 0), 5 * 5 * 3);
  const cv::Mat behind =
      SampleColorIntoView(depth, camera, color, camera, Translation(0.0, 0.0, -2.5));
  EXPECT_EQ(cv::countNonZero(behind.reshape(1)), 0);
}

TEST(SampleColorIntoViewTest, HiddenPixelsGetNoColour) {
  // The target sees a box at 1 m before a wall at 3 m. The colour camera, 10 cm to the
  // left (points move +x in its frame), sees the box 50 px and the wall 16.67 px shifted,
  // so part of the wall the target sees lies behind the box for the colour camera.
  const PinholeCamera camera = SimpleCamera(400, 300);
  cv::Mat depth = ConstantDepth(camera, 3.0f);
  depth(cv::Rect(200, 150, 100, 100)).setTo(1.0f);
  const Rigid3d color_from_target = Translation(0.1, 0.0, 0.0);
  const cv::Mat color_view_depth = DepthWarper(camera, camera).Warp(depth, color_from_target);
  const cv::Mat color = TestColor(camera.width, camera.height, CV_8UC3);
  const cv::Mat naive = SampleColorIntoView(depth, camera, color, camera, color_from_target);
  const cv::Mat checked =
      SampleColorIntoView(depth, camera, color, camera, color_from_target, &color_view_depth);
  int hidden = 0;
  for (int v = 150; v < 250; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      const bool is_box = u >= 200 && u < 300;
      // A wall pixel's colour pixel is u + 16.67; the box covers colour columns 250..349.
      const double colour_u = u + 500.0 * 0.1 / 3.0;
      const bool behind_box = !is_box && colour_u >= 249.5 && colour_u < 349.5;
      const bool off_image = colour_u >= camera.width - 0.5;
      const cv::Vec3b c = checked.at<cv::Vec3b>(v, u);
      if (behind_box) {
        ++hidden;
        ASSERT_EQ(c, cv::Vec3b()) << "pixel " << u << "," << v;
        ASSERT_NE(naive.at<cv::Vec3b>(v, u), cv::Vec3b());  // borrowed the box's colour
      } else if (!off_image && (colour_u < 249.5 || colour_u >= 350.5 || is_box)) {
        ASSERT_NE(c, cv::Vec3b()) << "pixel " << u << "," << v;
        ASSERT_EQ(c, naive.at<cv::Vec3b>(v, u));
      }
    }
  }
  EXPECT_EQ(hidden, 33 * 100);  // wall columns 300..332 (233..299 are the box itself)
}

TEST(SampleColorIntoViewTest, RejectsWrongInputs) {
  const PinholeCamera camera = SimpleCamera(64, 48);
  const PinholeCamera color_camera = SimpleCamera(128, 96);
  const cv::Mat depth = ConstantDepth(camera, 2.0f);
  const cv::Mat color = TestColor(128, 96, CV_8UC3);
  const Rigid3d identity = Rigid3d::Identity();
  EXPECT_EQ(SampleColorIntoView(depth, camera, color, color_camera, identity).size(), depth.size());
  EXPECT_TRUE(Contains(CheckErrorMessage([&] {
                         SampleColorIntoView(depth, camera, TestColor(64, 48, CV_8UC3),
                                             color_camera, identity);
                       }),
                       "64x48"));
  EXPECT_TRUE(Contains(CheckErrorMessage([&] {
                         SampleColorIntoView(depth, camera, cv::Mat(96, 128, CV_16UC3),
                                             color_camera, identity);
                       }),
                       "CV_8UC1 or CV_8UC3"));
  CheckErrorMessage([&] {
    SampleColorIntoView(depth, camera, cv::Mat(96, 128, CV_32FC3), color_camera, identity);
  });
  CheckErrorMessage([&] {
    SampleColorIntoView(ConstantDepth(color_camera, 2.0f), camera, color, color_camera, identity);
  });
  const cv::Mat wrong_view_depth = ConstantDepth(camera, 2.0f);
  CheckErrorMessage([&] {
    SampleColorIntoView(depth, camera, color, color_camera, identity, &wrong_view_depth);
  });
  const cv::Mat view_depth = ConstantDepth(color_camera, 2.0f);
  CheckErrorMessage([&] {
    SampleColorIntoView(depth, camera, color, color_camera, identity, &view_depth, -1.0);
  });
}

}  // namespace
}  // namespace pairdepth

namespace pairdepth {
namespace {

TEST(DepthCleanups, RemoveDepthEdgesDropsBothSidesOfAJumpOnly) {
  cv::Mat depth(10, 10, CV_32FC1, cv::Scalar(2.0f));
  depth(cv::Rect(0, 0, 5, 10)).setTo(1.0f);  // a jump between columns 4 and 5
  depth.at<float>(0, 9) = 0.0f;              // a hole is no edge
  depth.at<float>(5, 7) = 2.01f;             // a 0.5 % bump is no edge
  const cv::Mat out = RemoveDepthEdges(depth, 0.01);
  for (int y = 0; y < 10; ++y) {
    EXPECT_EQ(out.at<float>(y, 4), 0.0f);
    EXPECT_EQ(out.at<float>(y, 5), 0.0f);
    EXPECT_EQ(out.at<float>(y, 3), 1.0f);
    EXPECT_EQ(out.at<float>(y, 6), 2.0f);
  }
  EXPECT_EQ(out.at<float>(1, 9), 2.0f);
  EXPECT_EQ(out.at<float>(5, 7), 2.01f);
  EXPECT_EQ(cv::countNonZero(out), 100 - 20 - 1);
}

TEST(DepthCleanups, RemoveSeeThroughDropsFarPixelsAmongNearOnes) {
  // A sparse foreground at 1 m (every other pixel) with the wall at 3 m in its gaps,
  // beside a plain wall.
  cv::Mat depth(12, 12, CV_32FC1, cv::Scalar(3.0f));
  for (int y = 0; y < 12; ++y) {
    for (int x = 0; x < 6; ++x) {
      if ((x + y) % 2 == 0) depth.at<float>(y, x) = 1.0f;
    }
  }
  const cv::Mat out = RemoveSeeThrough(depth, 0.03, 1);
  for (int y = 0; y < 12; ++y) {
    for (int x = 0; x < 12; ++x) {
      const float in = depth.at<float>(y, x), o = out.at<float>(y, x);
      if (in == 1.0f)
        EXPECT_EQ(o, 1.0f);  // the foreground stays
      else if (x <= 6)
        EXPECT_EQ(o, 0.0f) << x << "," << y;  // gaps and the band beside it go
      else
        EXPECT_EQ(o, 3.0f);  // the open wall stays
    }
  }
}

}  // namespace
}  // namespace pairdepth
