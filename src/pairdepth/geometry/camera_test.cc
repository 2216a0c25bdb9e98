#include "pairdepth/geometry/camera.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "pairdepth/util/check.h"

namespace pairdepth {
namespace {

// Kinect v2 depth camera (512x424) with a distortion of the size its factory calibration
// reports; RealSense depth cameras are of the same order.
PinholeCamera KinectLikeCamera() {
  PinholeCamera camera = PinholeCamera::FromIntrinsics(512, 424, 365.0, 365.0, 256.3, 207.8);
  camera.distortion = {0.09, -0.27, 0.001, -0.0005, 0.09};
  return camera;
}

// A wide-angle (about 80 degrees horizontal) lens with strong barrel distortion.
PinholeCamera WideAngleCamera() {
  PinholeCamera camera = PinholeCamera::FromIntrinsics(640, 480, 380.0, 381.0, 318.7, 241.2);
  camera.distortion = {-0.28, 0.07, 0.0, 0.0, 0.0};
  return camera;
}

// Azure Kinect's colour camera at 1080p: the rational model, with the coefficients of a
// factory calibration (k4..k6 nearly cancel k1..k3 at the edge).
PinholeCamera AzureKinectColorCamera() {
  PinholeCamera camera = PinholeCamera::FromIntrinsics(1920, 1080, 913.52, 913.31, 956.12, 549.63);
  camera.distortion = {0.5195, -2.7039, 0.00066, -0.00019, 1.6346, 0.3980, -2.5277, 1.5627};
  return camera;
}

// A RealSense D4xx colour stream that reports "Inverse Brown Conrady": the polynomial maps
// distorted to undistorted coordinates.
PinholeCamera RealSenseInverseCamera() {
  PinholeCamera camera = PinholeCamera::FromIntrinsics(640, 480, 615.9, 616.1, 321.4, 238.7);
  camera.distortion = {0.12, -0.21, 0.0009, -0.0004, 0.08, 0.0, 0.0, 0.0};
  camera.distortion_model = DistortionModel::kInverseBrownConrady;
  return camera;
}

// A RealSense D455 colour stream as librealsense projects it: "Modified Brown Conrady" (or,
// since librealsense 2.45, "Inverse Brown Conrady"), with its small tangential terms.
PinholeCamera RealSenseModifiedCamera() {
  PinholeCamera camera = PinholeCamera::FromIntrinsics(1280, 720, 640.2, 639.4, 652.1, 361.8);
  camera.distortion = {-0.0553, 0.0650, 0.0004, 0.0009, -0.0207, 0.0, 0.0, 0.0};
  camera.distortion_model = DistortionModel::kModifiedBrownConrady;
  return camera;
}

// Pixels on a grid that spans the whole image, edges included: u from -0.5 to
// width - 0.5 in `steps` steps, v likewise.
std::vector<Eigen::Vector2d> PixelGrid(const PinholeCamera& camera, int steps) {
  std::vector<Eigen::Vector2d> pixels;
  for (int j = 0; j <= steps; ++j) {
    for (int i = 0; i <= steps; ++i) {
      pixels.emplace_back(-0.5 + camera.width * static_cast<double>(i) / steps,
                          -0.5 + camera.height * static_cast<double>(j) / steps);
    }
  }
  return pixels;
}

// Normalised coordinates of the grid pixels, before distortion is undone.
std::vector<Eigen::Vector2d> DistortedNormalizedGrid(const PinholeCamera& camera, int steps) {
  std::vector<Eigen::Vector2d> points;
  for (const Eigen::Vector2d& pixel : PixelGrid(camera, steps)) {
    points.emplace_back((pixel.x() - camera.cx) / camera.fx, (pixel.y() - camera.cy) / camera.fy);
  }
  return points;
}

// Records a figure in the test's XML output (--gtest_output=xml) in full precision.
void RecordFigure(const std::string& key, double value) {
  std::ostringstream out;
  out.precision(3);
  out << std::scientific << value;
  ::testing::Test::RecordProperty(key, out.str());
}

TEST(PinholeCameraTest, ProjectKnownPoint) {
  const PinholeCamera camera = PinholeCamera::FromIntrinsics(640, 480, 500.0, 510.0, 320.0, 240.0);
  Eigen::Vector2d pixel;
  ASSERT_TRUE(camera.Project(Eigen::Vector3d(0.1, -0.2, 2.0), &pixel));
  // u = 500 * 0.1 / 2 + 320 = 345, v = 510 * -0.2 / 2 + 240 = 189.
  EXPECT_NEAR(pixel.x(), 345.0, 1e-12);
  EXPECT_NEAR(pixel.y(), 189.0, 1e-12);

  ASSERT_TRUE(camera.ProjectUndistorted(Eigen::Vector3d(0.1, -0.2, 2.0), &pixel));
  EXPECT_NEAR(pixel.x(), 345.0, 1e-12);
  EXPECT_NEAR(pixel.y(), 189.0, 1e-12);

  // The principal point is the image of the optical axis.
  ASSERT_TRUE(camera.Project(Eigen::Vector3d(0.0, 0.0, 3.7), &pixel));
  EXPECT_DOUBLE_EQ(pixel.x(), 320.0);
  EXPECT_DOUBLE_EQ(pixel.y(), 240.0);
}

TEST(PinholeCameraTest, ProjectKnownPointWithDistortion) {
  PinholeCamera camera = PinholeCamera::FromIntrinsics(640, 480, 500.0, 500.0, 320.0, 240.0);
  camera.distortion = {0.1, 0.0, 0.0, 0.0, 0.0};
  Eigen::Vector2d pixel;
  // Normalised (0.2, 0.1): r2 = 0.05, radial = 1.005 -> (0.201, 0.1005).
  ASSERT_TRUE(camera.Project(Eigen::Vector3d(0.4, 0.2, 2.0), &pixel));
  EXPECT_NEAR(pixel.x(), 500.0 * 0.201 + 320.0, 1e-10);
  EXPECT_NEAR(pixel.y(), 500.0 * 0.1005 + 240.0, 1e-10);
}

TEST(PinholeCameraTest, ProjectRejectsPointsAtOrBehindTheCamera) {
  const PinholeCamera camera = KinectLikeCamera();
  const Eigen::Vector2d untouched(-7.0, -9.0);
  for (const double z : {0.0, -0.0, -1e-9, -2.0, std::numeric_limits<double>::quiet_NaN()}) {
    Eigen::Vector2d pixel = untouched;
    EXPECT_FALSE(camera.Project(Eigen::Vector3d(0.1, 0.2, z), &pixel)) << "z=" << z;
    EXPECT_EQ(pixel, untouched) << "z=" << z;
    EXPECT_FALSE(camera.ProjectUndistorted(Eigen::Vector3d(0.1, 0.2, z), &pixel)) << "z=" << z;
    EXPECT_EQ(pixel, untouched) << "z=" << z;
  }
  Eigen::Vector2d pixel;
  EXPECT_TRUE(camera.Project(Eigen::Vector3d(0.0, 0.0, 1e-9), &pixel));
}

TEST(PinholeCameraTest, UnprojectUndistortedKnownPixel) {
  const PinholeCamera camera = PinholeCamera::FromIntrinsics(640, 480, 500.0, 510.0, 320.0, 240.0);
  const Eigen::Vector3d point = camera.UnprojectUndistorted(Eigen::Vector2d(345.0, 189.0), 2.0);
  EXPECT_NEAR(point.x(), 0.1, 1e-15);
  EXPECT_NEAR(point.y(), -0.2, 1e-15);
  EXPECT_EQ(point.z(), 2.0);
  // Without distortion Unproject and UnprojectUndistorted agree.
  EXPECT_EQ(camera.Unproject(Eigen::Vector2d(345.0, 189.0), 2.0), point);
}

void ExpectRoundTripOverImage(const PinholeCamera& camera, double tolerance_px) {
  SCOPED_TRACE(::testing::Message() << "camera " << camera);
  double max_error_px = 0.0;
  for (const double depth : {0.3, 1.0, 4.5}) {
    for (const Eigen::Vector2d& pixel : PixelGrid(camera, 64)) {
      const Eigen::Vector3d point = camera.Unproject(pixel, depth);
      // Depth is z, exactly as requested.
      ASSERT_EQ(point.z(), depth) << "pixel " << pixel.transpose();
      Eigen::Vector2d reprojected;
      ASSERT_TRUE(camera.Project(point, &reprojected));
      const double error_px = (reprojected - pixel).norm();
      max_error_px = std::max(max_error_px, error_px);
      ASSERT_LE(error_px, tolerance_px)
          << "pixel " << pixel.transpose() << " reprojects to " << reprojected.transpose()
          << " at depth " << depth << " for camera " << camera;
    }
  }
  RecordFigure("max_error_px", max_error_px);
}

TEST(PinholeCameraTest, ProjectUnprojectRoundTripWithoutDistortion) {
  const PinholeCamera camera = PinholeCamera::FromIntrinsics(512, 424, 365.0, 366.0, 256.3, 207.8);
  ASSERT_FALSE(camera.HasDistortion());
  ExpectRoundTripOverImage(camera, 1e-6);
}

TEST(PinholeCameraTest, ProjectUnprojectRoundTripKinectLikeDistortion) {
  const PinholeCamera camera = KinectLikeCamera();
  ASSERT_TRUE(camera.HasDistortion());
  ExpectRoundTripOverImage(camera, 1e-6);
}

TEST(PinholeCameraTest, ProjectUnprojectRoundTripWideAngleDistortion) {
  const PinholeCamera camera = WideAngleCamera();
  ASSERT_TRUE(camera.HasDistortion());
  ExpectRoundTripOverImage(camera, 1e-6);
}

TEST(PinholeCameraTest, UnprojectUndoesDistortion) {
  // The ray through a distorted pixel is not the ideal pinhole ray: in the wide-angle
  // camera's corner the two differ by far more than a pixel.
  const PinholeCamera camera = WideAngleCamera();
  const Eigen::Vector2d corner(-0.5, -0.5);
  const Eigen::Vector3d with = camera.Unproject(corner, 1.0);
  const Eigen::Vector3d without = camera.UnprojectUndistorted(corner, 1.0);
  EXPECT_GT((with - without).head<2>().norm() * camera.fx, 50.0);
  // Barrel distortion pulls the corner in, so the true ray points further out.
  EXPECT_LT(with.x(), without.x());
  EXPECT_LT(with.y(), without.y());
}

TEST(PinholeCameraTest, ProjectUnprojectRoundTripRationalAndInverseModels) {
  ExpectRoundTripOverImage(AzureKinectColorCamera(), 1e-6);
  ExpectRoundTripOverImage(RealSenseInverseCamera(), 1e-6);
  ExpectRoundTripOverImage(RealSenseModifiedCamera(), 1e-6);
}

TEST(PinholeCameraTest, ModifiedModelIsLibrealsenseProjection) {
  // rs2_project_point_to_pixel for RS2_DISTORTION_MODIFIED_BROWN_CONRADY, written out in
  // float as librealsense does, on a point near the corner.
  const PinholeCamera camera = RealSenseModifiedCamera();
  const double x = 0.9, y = -0.5;
  const double* c = camera.distortion.data();
  const double r2 = x * x + y * y;
  const double f = 1 + c[0] * r2 + c[1] * r2 * r2 + c[4] * r2 * r2 * r2;
  const double xf = x * f, yf = y * f;
  const double dx = xf + 2 * c[2] * xf * yf + c[3] * (r2 + 2 * xf * xf);
  const double dy = yf + 2 * c[3] * xf * yf + c[2] * (r2 + 2 * yf * yf);
  Eigen::Vector2d pixel;
  ASSERT_TRUE(camera.Project(Eigen::Vector3d(x, y, 1.0), &pixel));
  EXPECT_NEAR(pixel.x(), dx * camera.fx + camera.cx, 1e-9);
  EXPECT_NEAR(pixel.y(), dy * camera.fy + camera.cy, 1e-9);
  // It is not OpenCV's model (the tangential terms act elsewhere) unless p1 = p2 = 0.
  EXPECT_FALSE(camera.IsOpenCvModel());
  PinholeCamera opencv = camera;
  opencv.distortion_model = DistortionModel::kBrownConrady;
  Eigen::Vector2d other;
  ASSERT_TRUE(opencv.Project(Eigen::Vector3d(x, y, 1.0), &other));
  // 0.016 px on this lens's small tangential terms: not OpenCV's function, though close.
  EXPECT_GT((pixel - other).norm(), 0.01);
  PinholeCamera radial_only = camera;
  radial_only.distortion[2] = radial_only.distortion[3] = 0.0;
  EXPECT_TRUE(radial_only.IsOpenCvModel());
  EXPECT_EQ(radial_only.OpenCvDistortion().size(), 5u);
}

TEST(PinholeCameraTest, InverseModelUndistortsByThePolynomial) {
  // Undistort of the inverse model is the polynomial itself; Distort inverts it.
  const PinholeCamera camera = RealSenseInverseCamera();
  PinholeCamera forward = camera;
  forward.distortion_model = DistortionModel::kBrownConrady;
  double largest_shift = 0.0;
  for (const Eigen::Vector2d& distorted : DistortedNormalizedGrid(camera, 32)) {
    const Eigen::Vector2d undistorted = camera.Undistort(distorted);
    ASSERT_EQ(undistorted, forward.Distort(distorted));
    const Eigen::Vector2d back = camera.Distort(undistorted);
    ASSERT_NEAR(back.x(), distorted.x(), 1e-12);
    ASSERT_NEAR(back.y(), distorted.y(), 1e-12);
    largest_shift = std::max(largest_shift, (undistorted - distorted).norm() * camera.fx);
  }
  // The model matters: the corners move by about 8 px.
  EXPECT_GT(largest_shift, 5.0);
  // Read as the forward model, the same numbers project elsewhere.
  Eigen::Vector2d a, b;
  const Eigen::Vector3d corner_point = camera.Unproject(Eigen::Vector2d(0.0, 0.0), 1.0);
  ASSERT_TRUE(camera.Project(corner_point, &a));
  ASSERT_TRUE(forward.Project(corner_point, &b));
  EXPECT_NEAR(a.x(), 0.0, 1e-9);
  EXPECT_GT((a - b).norm(), 10.0);  // 15 px: misreading the model is not a rounding error
}

TEST(PinholeCameraTest, InverseModelTemplatedProjectionIsSmooth) {
  // The templated projection (what the aligner's Ceres functor runs) through the inverse
  // model: equal to Distort, and smooth (its slope is the inverse Jacobian's, near 1).
  const PinholeCamera camera = RealSenseInverseCamera();
  const double x = 0.31, y = -0.22, h = 1e-6;
  double xd, yd, xp, yp, xm, ym;
  DistortWithModel(camera.distortion_model, camera.distortion.data(), x, y, &xd, &yd);
  DistortWithModel(camera.distortion_model, camera.distortion.data(), x + h, y, &xp, &yp);
  DistortWithModel(camera.distortion_model, camera.distortion.data(), x - h, y, &xm, &ym);
  const Eigen::Vector2d check = camera.Distort(Eigen::Vector2d(x, y));
  EXPECT_NEAR(xd, check.x(), 1e-12);
  EXPECT_NEAR(yd, check.y(), 1e-12);
  const double dxd_dx = (xp - xm) / (2 * h);
  EXPECT_GT(dxd_dx, 0.5);
  EXPECT_LT(dxd_dx, 1.5);
}

TEST(PinholeCameraTest, DistortUndistortRoundTrip) {
  for (const PinholeCamera& camera :
       {KinectLikeCamera(), WideAngleCamera(), AzureKinectColorCamera()}) {
    for (const Eigen::Vector2d& distorted : DistortedNormalizedGrid(camera, 64)) {
      // Undistort then Distort.
      const Eigen::Vector2d undistorted = camera.Undistort(distorted);
      const Eigen::Vector2d redistorted = camera.Distort(undistorted);
      ASSERT_NEAR(redistorted.x(), distorted.x(), 1e-12) << camera;
      ASSERT_NEAR(redistorted.y(), distorted.y(), 1e-12) << camera;
      // Distort then Undistort, from the undistorted side.
      const Eigen::Vector2d back = camera.Undistort(camera.Distort(undistorted));
      ASSERT_NEAR(back.x(), undistorted.x(), 1e-12) << camera;
      ASSERT_NEAR(back.y(), undistorted.y(), 1e-12) << camera;
    }
  }
}

TEST(PinholeCameraTest, UndistortWithoutDistortionIsIdentity) {
  const PinholeCamera camera = PinholeCamera::FromIntrinsics(512, 424, 365.0, 365.0, 256.0, 212.0);
  for (const Eigen::Vector2d& p : DistortedNormalizedGrid(camera, 16)) {
    EXPECT_EQ(camera.Undistort(p), p);
    EXPECT_EQ(camera.Distort(p), p);
  }
}

// Our Distort + K must be OpenCV's projection model, so calibrations drop in unchanged.
TEST(PinholeCameraTest, ProjectMatchesOpenCvProjectPoints) {
  const std::vector<std::pair<std::string, PinholeCamera>> cameras = {
      {"kinect", KinectLikeCamera()},
      {"wide", WideAngleCamera()},
      {"azure_kinect_rational8", AzureKinectColorCamera()}};
  for (const auto& [name, camera] : cameras) {
    std::vector<cv::Point3d> object_points;
    std::vector<Eigen::Vector3d> points;
    for (const Eigen::Vector2d& pixel : PixelGrid(camera, 32)) {
      for (const double depth : {0.5, 2.0}) {
        const Eigen::Vector3d point = camera.Unproject(pixel, depth);
        points.push_back(point);
        object_points.emplace_back(point.x(), point.y(), point.z());
      }
    }
    // OpenCV gets our K() and our distortion array as they are.
    const Eigen::Matrix3d k = camera.K();
    cv::Mat k_mat(3, 3, CV_64F);
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) k_mat.at<double>(r, c) = k(r, c);
    }
    std::vector<double> coefficients = camera.OpenCvDistortion();
    ASSERT_EQ(coefficients.size(), camera.IsRational() ? 8u : 5u);
    const cv::Mat dist_coeffs(1, static_cast<int>(coefficients.size()), CV_64F,
                              coefficients.data());
    std::vector<cv::Point2d> image_points;
    cv::projectPoints(object_points, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), k_mat, dist_coeffs,
                      image_points);
    ASSERT_EQ(image_points.size(), points.size());
    double max_difference_px = 0.0;
    for (size_t i = 0; i < points.size(); ++i) {
      Eigen::Vector2d pixel;
      ASSERT_TRUE(camera.Project(points[i], &pixel));
      const Eigen::Vector2d opencv(image_points[i].x, image_points[i].y);
      max_difference_px = std::max(max_difference_px, (pixel - opencv).norm());
      ASSERT_NEAR(pixel.x(), opencv.x(), 1e-9) << camera << " point " << points[i].transpose();
      ASSERT_NEAR(pixel.y(), opencv.y(), 1e-9) << camera << " point " << points[i].transpose();
      // Distort alone, through K, is the same thing.
      const Eigen::Vector2d distorted = camera.Distort(points[i].head<2>() / points[i].z());
      ASSERT_NEAR(camera.fx * distorted.x() + camera.cx, opencv.x(), 1e-9);
      ASSERT_NEAR(camera.fy * distorted.y() + camera.cy, opencv.y(), 1e-9);
    }
    RecordFigure("max_difference_px_" + name, max_difference_px);
  }
}

TEST(PinholeCameraTest, KMatrix) {
  const PinholeCamera camera = PinholeCamera::FromIntrinsics(640, 480, 500.0, 510.0, 320.5, 240.5);
  Eigen::Matrix3d expected;
  expected << 500.0, 0.0, 320.5, 0.0, 510.0, 240.5, 0.0, 0.0, 1.0;
  EXPECT_EQ(camera.K(), expected);
}

TEST(PinholeCameraTest, RescaledHalf) {
  PinholeCamera camera = PinholeCamera::FromIntrinsics(1280, 720, 910.0, 912.0, 641.3, 362.7);
  camera.distortion = {0.12, -0.25, 0.0007, -0.0003, 0.1};
  const PinholeCamera half = camera.Rescaled(640, 360);
  EXPECT_EQ(half.width, 640);
  EXPECT_EQ(half.height, 360);
  EXPECT_DOUBLE_EQ(half.fx, 455.0);
  EXPECT_DOUBLE_EQ(half.fy, 456.0);
  EXPECT_DOUBLE_EQ(half.cx, (641.3 + 0.5) / 2.0 - 0.5);  // 320.4
  EXPECT_DOUBLE_EQ(half.cy, (362.7 + 0.5) / 2.0 - 0.5);  // 181.1
  EXPECT_NEAR(half.cx, 320.4, 1e-12);
  EXPECT_NEAR(half.cy, 181.1, 1e-12);
  EXPECT_EQ(half.distortion, camera.distortion);

  // A 3D point lands on the same spot of the sensor: pixel (u, v) of the full image maps
  // to ((u + 0.5) / 2 - 0.5, (v + 0.5) / 2 - 0.5) of the half image.
  for (const Eigen::Vector3d& point :
       {Eigen::Vector3d(0.0, 0.0, 1.0), Eigen::Vector3d(0.3, -0.1, 1.2),
        Eigen::Vector3d(-0.9, 0.5, 1.5), Eigen::Vector3d(1.0, 0.55, 2.0)}) {
    Eigen::Vector2d full_pixel, half_pixel;
    ASSERT_TRUE(camera.Project(point, &full_pixel));
    ASSERT_TRUE(half.Project(point, &half_pixel));
    EXPECT_NEAR(half_pixel.x(), (full_pixel.x() + 0.5) / 2.0 - 0.5, 1e-9);
    EXPECT_NEAR(half_pixel.y(), (full_pixel.y() + 0.5) / 2.0 - 0.5, 1e-9);
  }
  // The image corners stay the image corners.
  Eigen::Vector2d corner;
  ASSERT_TRUE(half.Project(camera.Unproject(Eigen::Vector2d(-0.5, -0.5), 1.0), &corner));
  EXPECT_NEAR(corner.x(), -0.5, 1e-6);
  EXPECT_NEAR(corner.y(), -0.5, 1e-6);
  ASSERT_TRUE(half.Project(camera.Unproject(Eigen::Vector2d(1279.5, 719.5), 1.0), &corner));
  EXPECT_NEAR(corner.x(), 639.5, 1e-6);
  EXPECT_NEAR(corner.y(), 359.5, 1e-6);

  // Rescaling to the same size is the identity; back up again restores the camera.
  EXPECT_EQ(camera.Rescaled(1280, 720), camera);
  const PinholeCamera back = half.Rescaled(1280, 720);
  EXPECT_NEAR(back.fx, camera.fx, 1e-12);
  EXPECT_NEAR(back.cx, camera.cx, 1e-12);
  EXPECT_NEAR(back.cy, camera.cy, 1e-12);

  EXPECT_THROW(camera.Rescaled(0, 360), CheckError);
  EXPECT_THROW(camera.Rescaled(640, -1), CheckError);
}

TEST(PinholeCameraTest, IsInImageBounds) {
  const PinholeCamera camera = PinholeCamera::FromIntrinsics(512, 424, 365.0, 365.0, 256.0, 212.0);
  const double eps = 1e-9;
  EXPECT_TRUE(camera.IsInImage(Eigen::Vector2d(-0.5, -0.5)));
  EXPECT_TRUE(camera.IsInImage(Eigen::Vector2d(0.0, 0.0)));
  EXPECT_TRUE(camera.IsInImage(Eigen::Vector2d(511.5 - eps, 423.5 - eps)));
  EXPECT_FALSE(camera.IsInImage(Eigen::Vector2d(-0.5 - eps, 10.0)));
  EXPECT_FALSE(camera.IsInImage(Eigen::Vector2d(10.0, -0.5 - eps)));
  EXPECT_FALSE(camera.IsInImage(Eigen::Vector2d(511.5, 10.0)));  // width - 0.5 is outside
  EXPECT_FALSE(camera.IsInImage(Eigen::Vector2d(10.0, 423.5)));  // height - 0.5 is outside
  EXPECT_FALSE(camera.IsInImage(Eigen::Vector2d(std::nan(""), 10.0)));
  EXPECT_FALSE(camera.IsInImage(Eigen::Vector2d(10.0, std::nan(""))));
}

// Validate() names the bad field; Check() throws CheckError with the same message.
void ExpectInvalid(const PinholeCamera& camera, const std::string& field) {
  const std::string problem = camera.Validate();
  EXPECT_NE(problem.find(field), std::string::npos)
      << "Validate() = \"" << problem << "\" does not name " << field;
  try {
    camera.Check();
    ADD_FAILURE() << "Check() did not throw for bad " << field;
  } catch (const CheckError& error) {
    EXPECT_NE(std::string(error.what()).find(field), std::string::npos) << error.what();
  }
}

TEST(PinholeCameraTest, ValidateAndCheck) {
  const PinholeCamera good = KinectLikeCamera();
  EXPECT_EQ(good.Validate(), "");
  EXPECT_NO_THROW(good.Check());

  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  for (const double bad : {0.0, -365.0, nan, inf}) {
    PinholeCamera camera = good;
    camera.fx = bad;
    ExpectInvalid(camera, "fx");
    camera = good;
    camera.fy = bad;
    ExpectInvalid(camera, "fy");
  }
  for (const double bad : {nan, inf, -inf}) {
    PinholeCamera camera = good;
    camera.cx = bad;
    ExpectInvalid(camera, "cx");
    camera = good;
    camera.cy = bad;
    ExpectInvalid(camera, "cy");
    camera = good;
    camera.distortion[3] = bad;
    ExpectInvalid(camera, "distortion[3]");
  }
  PinholeCamera camera = good;
  camera.width = 0;
  ExpectInvalid(camera, "width");
  camera = good;
  camera.height = -424;
  ExpectInvalid(camera, "height");
  // A default-constructed camera is invalid.
  ExpectInvalid(PinholeCamera(), "width");
}

TEST(PinholeCameraTest, EqualityAndPrinting) {
  const PinholeCamera a = KinectLikeCamera();
  PinholeCamera b = a;
  EXPECT_EQ(a, b);
  b.distortion[4] = 0.0;
  EXPECT_NE(a, b);
  std::ostringstream out;
  out << a;
  EXPECT_NE(out.str().find("512x424"), std::string::npos) << out.str();
  EXPECT_NE(out.str().find("k1=0.09"), std::string::npos) << out.str();
}

}  // namespace
}  // namespace pairdepth
