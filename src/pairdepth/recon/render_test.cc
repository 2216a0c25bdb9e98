#include "pairdepth/recon/render.h"

#include <gtest/gtest.h>

#include <cmath>

#include "pairdepth/recon/testing.h"
#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

// A grid of n x n cells over [x0, x1] x [y0, y1] at the points f(x, y).
template <typename Surface>
TriangleMesh Patch(int n, double x0, double x1, double y0, double y1, Surface f) {
  return GridMesh(n, n, x0, x1, y0, y1, f);
}

TriangleMesh PlaneAt(double z, double half, int n = 4) {
  return Patch(n, -half, half, -half, half,
               [z](double x, double y) { return Eigen::Vector3d(x, y, z); });
}

// An axis-aligned box (12 triangles) between corners low and high.
TriangleMesh Box(const Eigen::Vector3d& low, const Eigen::Vector3d& high) {
  TriangleMesh mesh;
  for (int k = 0; k < 8; ++k) {
    mesh.vertices.emplace_back((k & 1) ? high.x() : low.x(), (k & 2) ? high.y() : low.y(),
                               (k & 4) ? high.z() : low.z());
  }
  const int quads[6][4] = {{0, 1, 3, 2}, {4, 6, 7, 5}, {0, 4, 5, 1},
                           {2, 3, 7, 6}, {0, 2, 6, 4}, {1, 5, 7, 3}};
  for (const auto& q : quads) {
    mesh.triangles.emplace_back(q[0], q[1], q[2]);
    mesh.triangles.emplace_back(q[0], q[2], q[3]);
  }
  return mesh;
}

const PinholeCamera kCamera = PinholeCamera::FromIntrinsics(640, 480, 500.0, 500.0, 319.5, 239.5);

float DepthAt(const cv::Mat& depth, int u, int v) { return depth.at<float>(v, u); }

TEST(RenderMeshDepthTest, PlaneFacingTheCamera) {
  // x, y in [-0.5, 0.5] at z = 1.5: u, v within 319.5 / 239.5 +- 166.7 pixels.
  const cv::Mat depth = RenderMeshDepth(PlaneAt(1.5, 0.5), kCamera, Rigid3d::Identity());
  ASSERT_EQ(depth.type(), CV_32FC1);
  ASSERT_EQ(depth.size(), cv::Size(640, 480));
  EXPECT_NEAR(DepthAt(depth, 320, 240), 1.5, 1e-3);
  EXPECT_NEAR(DepthAt(depth, 160, 80), 1.5, 1e-3);
  EXPECT_NEAR(DepthAt(depth, 480, 400), 1.5, 1e-3);
  EXPECT_EQ(DepthAt(depth, 150, 240), 0.0f);
  EXPECT_EQ(DepthAt(depth, 490, 240), 0.0f);
  EXPECT_EQ(DepthAt(depth, 320, 70), 0.0f);
  EXPECT_EQ(DepthAt(depth, 320, 410), 0.0f);
  EXPECT_EQ(DepthAt(depth, 10, 10), 0.0f);
  // The footprint is the projected square: (2 * 166.7)^2 pixels.
  EXPECT_NEAR(cv::countNonZero(depth), 333.3 * 333.3, 2 * 4 * 334);
  // Moved 0.5 m away by the pose (camera_from_mesh), it is at 2 m.
  const cv::Mat moved = RenderMeshDepth(PlaneAt(1.5, 0.5), kCamera,
                                        Rigid3d(Eigen::Quaterniond::Identity(), {0, 0, 0.5}));
  EXPECT_NEAR(DepthAt(moved, 320, 240), 2.0, 1e-3);
  // Behind the camera (z = -1.5), turned half a turn about y: in front again.
  const Rigid3d turned(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitY())),
                       Eigen::Vector3d::Zero());
  const cv::Mat back = RenderMeshDepth(PlaneAt(-1.5, 0.5), kCamera, turned);
  EXPECT_NEAR(DepthAt(back, 320, 240), 1.5, 1e-3);
  EXPECT_EQ(DepthAt(back, 150, 240), 0.0f);
}

TEST(RenderMeshDepthTest, NoCracksBetweenTriangles) {
  // 20000 small triangles (a few pixels each): every pixel inside the footprint is covered.
  const cv::Mat depth = RenderMeshDepth(PlaneAt(1.5, 0.5, 100), kCamera, Rigid3d::Identity());
  const cv::Rect inside(154, 74, 485 - 154 + 1, 405 - 74 + 1);
  EXPECT_EQ(cv::countNonZero(depth(inside)), inside.area());
  double low = 0.0, high = 0.0;
  cv::minMaxLoc(depth(inside), &low, &high);
  EXPECT_NEAR(low, 1.5, 1e-4);
  EXPECT_NEAR(high, 1.5, 1e-4);
}

TEST(RenderMeshDepthTest, DepthIsPerspectiveCorrectOnASlantedPlane) {
  // Two triangles spanning z = 1 + 0.5 x: a screen-space interpolation of depth would be off.
  const TriangleMesh slope = Patch(1, -1.0, 1.0, -1.0, 1.0, [](double x, double y) {
    return Eigen::Vector3d(x, y, 1.0 + 0.5 * x);
  });
  const cv::Mat depth = RenderMeshDepth(slope, kCamera, Rigid3d::Identity());
  for (const int u : {200, 320, 450}) {
    // The ray x = a z meets z = 1 + 0.5 x at z = 1 / (1 - 0.5 a).
    const double a = (u - kCamera.cx) / kCamera.fx;
    EXPECT_NEAR(DepthAt(depth, u, 300), 1.0 / (1.0 - 0.5 * a), 1e-4) << "u = " << u;
  }
}

TEST(RenderMeshDepthTest, BoxInFrontOfAPlaneOccludesIt) {
  const TriangleMesh plane = PlaneAt(1.5, 1.0);
  const TriangleMesh box = Box({-0.1, -0.1, 0.9}, {0.1, 0.1, 1.1});
  for (const TriangleMesh& scene :
       {JoinMeshes(plane, box), JoinMeshes(box, plane)}) {  // either order
    const cv::Mat depth = RenderMeshDepth(scene, kCamera, Rigid3d::Identity());
    EXPECT_NEAR(DepthAt(depth, 320, 240), 0.9, 1e-3);  // the box's front face
    EXPECT_NEAR(DepthAt(depth, 360, 240), 0.9, 1e-3);  // x = 0.07 at z = 0.9: on the box
    EXPECT_NEAR(DepthAt(depth, 420, 240), 1.5, 1e-3);  // beside the box: the plane
  }
}

TEST(RenderMeshDepthTest, ClipsTrianglesBehindTheCamera) {
  // A floor y = 0.5 from z = -2 (behind the camera) to z = 6, in two large triangles.
  const TriangleMesh floor =
      Patch(1, -3.0, 3.0, -2.0, 6.0, [](double x, double z) { return Eigen::Vector3d(x, 0.5, z); });
  const cv::Mat depth = RenderMeshDepth(floor, kCamera, Rigid3d::Identity());
  for (const int v : {300, 400, 479}) {
    // The ray y = b z meets y = 0.5 at z = 0.5 / b.
    const double b = (v - kCamera.cy) / kCamera.fy;
    EXPECT_NEAR(DepthAt(depth, 320, v), 0.5 / b, 1e-3 * 0.5 / b) << "v = " << v;
  }
  EXPECT_EQ(DepthAt(depth, 320, 100), 0.0f);  // above the horizon
  // Entirely behind the camera: nothing.
  EXPECT_EQ(cv::countNonZero(RenderMeshDepth(PlaneAt(-1.5, 0.5), kCamera, Rigid3d::Identity())), 0);
}

TEST(RenderMeshDepthTest, ProjectsVerticesThroughTheLensModel) {
  PinholeCamera camera = kCamera;
  camera.distortion[0] = -0.2;  // barrel: the plane's edge moves towards the centre
  const TriangleMesh plane = PlaneAt(1.5, 0.6, 60);
  Eigen::Vector2d edge, ideal;
  ASSERT_TRUE(camera.Project({0.6, 0.0, 1.5}, &edge));
  ASSERT_TRUE(camera.ProjectUndistorted({0.6, 0.0, 1.5}, &ideal));
  ASSERT_GT(ideal.x() - edge.x(), 5.0);
  const cv::Mat depth = RenderMeshDepth(plane, camera, Rigid3d::Identity());
  const int v = static_cast<int>(std::lround(edge.y()));
  EXPECT_NEAR(DepthAt(depth, static_cast<int>(edge.x()) - 1, v), 1.5, 1e-3);
  EXPECT_EQ(DepthAt(depth, static_cast<int>(edge.x()) + 2, v), 0.0f);
}

TEST(RenderMeshTest, ShadingIsBrighterWhereTheSurfaceFacesTheCamera) {
  // A sphere of radius 1 at 3 m: at the centre of the image it faces the camera; near its
  // silhouette (about 167 pixels from the centre) it is seen at a grazing angle.
  TriangleMesh sphere = Patch(120, 0.0, M_PI, 0.0, 2 * M_PI, [](double theta, double phi) {
    return Eigen::Vector3d(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi),
                           3.0 + std::cos(theta));
  });
  const cv::Mat image = RenderMesh(sphere, kCamera, Rigid3d::Identity());
  ASSERT_EQ(image.type(), CV_8UC3);
  ASSERT_EQ(image.size(), cv::Size(640, 480));
  const cv::Vec3b centre = image.at<cv::Vec3b>(240, 320);
  const cv::Vec3b rim = image.at<cv::Vec3b>(240, 320 + 160);
  const cv::Vec3b outside = image.at<cv::Vec3b>(240, 320 + 200);
  EXPECT_NEAR(centre[1], 0.8 * 255, 3);  // grey 0.8, lit head-on
  EXPECT_LT(rim[1], centre[1] - 60);
  EXPECT_GE(rim[1], static_cast<int>(0.25 * 0.8 * 255) - 1);  // the ambient share stays
  EXPECT_EQ(outside, cv::Vec3b(40, 40, 40));                  // the background
  // Unshaded, vertex colours come through as they are (RGB -> BGR).
  sphere.colors.assign(sphere.vertices.size(), Eigen::Vector3d(1.0, 0.5, 0.0));
  RenderOptions flat;
  flat.shade = false;
  flat.background = cv::Scalar(0, 0, 255);
  const cv::Mat colored = RenderMesh(sphere, kCamera, Rigid3d::Identity(), flat);
  EXPECT_EQ(colored.at<cv::Vec3b>(240, 480), cv::Vec3b(0, 128, 255));
  EXPECT_EQ(colored.at<cv::Vec3b>(240, 520), cv::Vec3b(0, 0, 255));
}

TEST(RenderMeshTest, EmptyMeshGivesTheBackground) {
  const cv::Mat image = RenderMesh(TriangleMesh(), kCamera, Rigid3d::Identity());
  EXPECT_EQ(image.size(), cv::Size(640, 480));
  EXPECT_EQ(cv::countNonZero(image.reshape(1) != 40), 0);
}

TEST(DefaultMeshViewTest, IdentityWhenInViewElseMovedBack) {
  Rigid3d pose;
  const PinholeCamera camera = DefaultMeshView(PlaneAt(2.0, 0.5), &pose);
  EXPECT_EQ(camera.width, 640);
  EXPECT_EQ(camera.height, 480);
  EXPECT_NEAR(camera.fx, 320.0 / std::tan(M_PI / 6), 1e-9);
  EXPECT_EQ(pose.translation, Eigen::Vector3d::Zero());
  // A box around the origin (the camera inside it): moved back until it is all in view.
  const TriangleMesh box = Box({-1, -1, -1}, {1, 1, 1});
  DefaultMeshView(box, &pose);
  EXPECT_GT(pose.translation.z(), 3.0);
  EXPECT_EQ(pose.translation.head<2>(), Eigen::Vector2d::Zero());
  for (const Eigen::Vector3d& corner : box.vertices) {
    Eigen::Vector2d pixel;
    ASSERT_TRUE(camera.Project(pose * corner, &pixel));
    EXPECT_TRUE(camera.IsInImage(pixel)) << pixel.transpose();
  }
  const cv::Mat depth = RenderMeshDepth(box, camera, pose);
  EXPECT_NEAR(DepthAt(depth, 320, 240), pose.translation.z() - 1.0, 1e-3);
}

}  // namespace
}  // namespace pairdepth
