#include "pairdepth/recon/render.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "pairdepth/util/check.h"
#include "pairdepth/util/parallel.h"

// Rendering is done here rather than with Open3D: its Filament renderer needs a display
// (an EGL/GLX context), and t::geometry::RaycastingScene::CastRays returns no hits in
// Debian's 0.16 build (ComputeDistance, on the same Embree scene, works). A z-buffer
// rasteriser is also what a 200k-triangle mesh needs to be drawn in tens of milliseconds.

namespace pairdepth {
namespace {

constexpr double kNearM = 0.01;  // the near plane: triangles are clipped at z = 1 cm
constexpr int kBandRows = 16;    // rows per band of the parallel rasterisation

// A triangle ready to rasterise: pixel coordinates and 1/z of its corners, and each
// corner's barycentric coordinates in the mesh triangle it comes from (a corner made by
// clipping at the near plane lies on an edge).
struct ScreenTriangle {
  std::array<Eigen::Vector2d, 3> pixel;
  std::array<double, 3> inverse_z;
  std::array<Eigen::Vector3d, 3> barycentric;
  int32_t source = 0;  // index of the mesh triangle
};

// What the z-buffer pass leaves per pixel.
struct Fragments {
  cv::Mat depth;     // CV_32FC1, 0 = no surface
  cv::Mat triangle;  // CV_32SC1, -1 = no surface
  cv::Mat weights;   // CV_32FC2: barycentric coordinates 1 and 2 in the mesh triangle
};

// Which projection each corner of a triangle uses: through the lens model while the point is
// inside the field where the model is meaningful, else through the ideal pinhole.
class Projector {
 public:
  explicit Projector(const PinholeCamera& camera) : camera_(camera) {
    if (!camera.HasDistortion()) return;
    double radius = 0.0;
    const double w = camera.width - 0.5, h = camera.height - 0.5;
    for (const Eigen::Vector2d& corner :
         {Eigen::Vector2d(-0.5, -0.5), Eigen::Vector2d(w, -0.5), Eigen::Vector2d(-0.5, h),
          Eigen::Vector2d(w, h), Eigen::Vector2d(0.5 * w, -0.5), Eigen::Vector2d(0.5 * w, h),
          Eigen::Vector2d(-0.5, 0.5 * h), Eigen::Vector2d(w, 0.5 * h)}) {
      radius = std::max(radius, camera.Unproject(corner, 1.0).head<2>().norm());
    }
    max_radius_ = 1.5 * radius;
  }
  bool UseDistortion(const Eigen::Vector3d& point) const {
    return camera_.HasDistortion() && point.head<2>().norm() <= max_radius_ * point.z();
  }
  Eigen::Vector2d Project(const Eigen::Vector3d& point, bool distorted) const {
    Eigen::Vector2d pixel(0.0, 0.0);
    if (distorted) {
      camera_.Project(point, &pixel);
    } else {
      camera_.ProjectUndistorted(point, &pixel);
    }
    return pixel;
  }

 private:
  const PinholeCamera& camera_;
  double max_radius_ = 0.0;
};

// Clips the mesh's triangles at the near plane and projects them.
std::vector<ScreenTriangle> ProjectTriangles(const TriangleMesh& mesh,
                                             const std::vector<Eigen::Vector3d>& in_camera,
                                             const PinholeCamera& camera) {
  const Projector projector(camera);
  std::vector<ScreenTriangle> out;
  out.reserve(mesh.triangles.size());
  const std::array<Eigen::Vector3d, 3> unit = {Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(),
                                               Eigen::Vector3d::UnitZ()};
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const Eigen::Vector3i& f = mesh.triangles[t];
    const std::array<Eigen::Vector3d, 3> p = {in_camera[f[0]], in_camera[f[1]], in_camera[f[2]]};
    // Sutherland–Hodgman against z >= near: up to 4 corners.
    std::array<Eigen::Vector3d, 4> corner, weight;
    int n = 0;
    for (int k = 0; k < 3; ++k) {
      const int next = (k + 1) % 3;
      const bool in = p[k].z() >= kNearM, next_in = p[next].z() >= kNearM;
      if (in) {
        corner[n] = p[k];
        weight[n++] = unit[k];
      }
      if (in != next_in) {
        const double s = (kNearM - p[k].z()) / (p[next].z() - p[k].z());
        corner[n] = p[k] + s * (p[next] - p[k]);
        weight[n++] = (1.0 - s) * unit[k] + s * unit[next];
      }
    }
    if (n < 3) continue;
    bool distorted = true;
    for (int k = 0; k < n; ++k) distorted = distorted && projector.UseDistortion(corner[k]);
    std::array<Eigen::Vector2d, 4> pixel;
    for (int k = 0; k < n; ++k) pixel[k] = projector.Project(corner[k], distorted);
    for (int fan = 1; fan + 1 < n; ++fan) {  // a fan: (0, 1, 2) and (0, 2, 3)
      ScreenTriangle s;
      const std::array<int, 3> ids = {0, fan, fan + 1};
      for (int k = 0; k < 3; ++k) {
        s.pixel[k] = pixel[ids[k]];
        s.inverse_z[k] = 1.0 / corner[ids[k]].z();
        s.barycentric[k] = weight[ids[k]];
      }
      s.source = static_cast<int32_t>(t);
      out.push_back(s);
    }
  }
  return out;
}

// The z-buffer pass: triangles binned into bands of rows, bands rasterised in parallel.
Fragments Rasterise(const TriangleMesh& mesh, const PinholeCamera& camera,
                    const Rigid3d& camera_from_mesh) {
  camera.Check();
  mesh.Check();
  const int width = camera.width, height = camera.height;
  Fragments fragments;
  fragments.depth = cv::Mat(height, width, CV_32FC1, cv::Scalar(0.0f));
  fragments.triangle = cv::Mat(height, width, CV_32SC1, cv::Scalar(-1));
  fragments.weights = cv::Mat(height, width, CV_32FC2, cv::Scalar(0.0f, 0.0f));
  if (mesh.triangles.empty()) return fragments;

  std::vector<Eigen::Vector3d> in_camera(mesh.vertices.size());
  for (size_t i = 0; i < mesh.vertices.size(); ++i)
    in_camera[i] = camera_from_mesh * mesh.vertices[i];
  const std::vector<ScreenTriangle> triangles = ProjectTriangles(mesh, in_camera, camera);

  const int bands = (height + kBandRows - 1) / kBandRows;
  std::vector<std::vector<int32_t>> in_band(bands);
  for (size_t i = 0; i < triangles.size(); ++i) {
    const ScreenTriangle& s = triangles[i];
    const double low = std::min({s.pixel[0].y(), s.pixel[1].y(), s.pixel[2].y()});
    const double high = std::max({s.pixel[0].y(), s.pixel[1].y(), s.pixel[2].y()});
    // Pixel centres are at integer coordinates.
    const double first = std::max(0.0, std::ceil(low)),
                 last = std::min(height - 1.0, std::floor(high));
    if (!(first <= last)) continue;  // also drops NaN
    for (int band = static_cast<int>(first) / kBandRows; band <= static_cast<int>(last) / kBandRows;
         ++band) {
      in_band[band].push_back(static_cast<int32_t>(i));
    }
  }

  ParallelFor(0, bands, [&](size_t band) {
    const int band_first = static_cast<int>(band) * kBandRows;
    const int band_last = std::min(height - 1, band_first + kBandRows - 1);
    for (const int32_t index : in_band[band]) {
      const ScreenTriangle& s = triangles[index];
      const Eigen::Vector2d& a = s.pixel[0];
      const Eigen::Vector2d& b = s.pixel[1];
      const Eigen::Vector2d& c = s.pixel[2];
      const double area = (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();
      if (!(std::abs(area) > 1e-12)) continue;
      const int x0 = static_cast<int>(std::max(0.0, std::ceil(std::min({a.x(), b.x(), c.x()}))));
      const int x1 =
          static_cast<int>(std::min(width - 1.0, std::floor(std::max({a.x(), b.x(), c.x()}))));
      const int y0 = std::max(
          band_first, static_cast<int>(std::max(0.0, std::ceil(std::min({a.y(), b.y(), c.y()})))));
      const int y1 = std::min(
          band_last,
          static_cast<int>(std::min(height - 1.0, std::floor(std::max({a.y(), b.y(), c.y()})))));
      if (x0 > x1 || y0 > y1) continue;
      const double inv_area = 1.0 / area;
      // Barycentric weight of corner k at pixel (x, y): an affine function, w = e + ex x + ey y.
      std::array<double, 3> e, ex, ey;
      const std::array<const Eigen::Vector2d*, 3> v = {&a, &b, &c};
      for (int k = 0; k < 3; ++k) {
        const Eigen::Vector2d& p = *v[(k + 1) % 3];
        const Eigen::Vector2d& q = *v[(k + 2) % 3];
        // Edge function of (p, q) at (x, y), normalised by the area.
        ex[k] = -(q.y() - p.y()) * inv_area;
        ey[k] = (q.x() - p.x()) * inv_area;
        e[k] = ((q.y() - p.y()) * p.x() - (q.x() - p.x()) * p.y()) * inv_area;
      }
      constexpr double kEdge = -1e-9;  // pixels on a shared edge belong to both triangles
      for (int y = y0; y <= y1; ++y) {
        float* depth_row = fragments.depth.ptr<float>(y);
        int32_t* triangle_row = fragments.triangle.ptr<int32_t>(y);
        cv::Vec2f* weight_row = fragments.weights.ptr<cv::Vec2f>(y);
        for (int x = x0; x <= x1; ++x) {
          const double w0 = e[0] + ex[0] * x + ey[0] * y;
          const double w1 = e[1] + ex[1] * x + ey[1] * y;
          const double w2 = e[2] + ex[2] * x + ey[2] * y;
          if (w0 < kEdge || w1 < kEdge || w2 < kEdge) continue;
          // Screen-space weights -> perspective-correct ones (1/z is affine on the screen).
          const double q0 = w0 * s.inverse_z[0], q1 = w1 * s.inverse_z[1], q2 = w2 * s.inverse_z[2];
          const double inverse_z = q0 + q1 + q2;
          if (!(inverse_z > 0.0)) continue;
          const float z = static_cast<float>(1.0 / inverse_z);
          if (depth_row[x] != 0.0f && depth_row[x] <= z) continue;
          const Eigen::Vector3d weight =
              (q0 * s.barycentric[0] + q1 * s.barycentric[1] + q2 * s.barycentric[2]) / inverse_z;
          depth_row[x] = z;
          triangle_row[x] = s.source;
          weight_row[x] = cv::Vec2f(static_cast<float>(weight.y()), static_cast<float>(weight.z()));
        }
      }
    }
  });
  return fragments;
}

}  // namespace

cv::Mat RenderMeshDepth(const TriangleMesh& mesh, const PinholeCamera& camera,
                        const Rigid3d& camera_from_mesh) {
  return Rasterise(mesh, camera, camera_from_mesh).depth;
}

cv::Mat RenderMesh(const TriangleMesh& mesh, const PinholeCamera& camera,
                   const Rigid3d& camera_from_mesh, const RenderOptions& options) {
  THROW_CHECK_MSG(options.ambient >= 0.0 && options.ambient <= 1.0,
                  "ambient = " << options.ambient);
  const Fragments fragments = Rasterise(mesh, camera, camera_from_mesh);
  cv::Mat image(camera.height, camera.width, CV_8UC3, options.background);
  if (mesh.triangles.empty()) return image;

  // Area-weighted vertex normals in the camera's frame, for smooth shading.
  const Eigen::Matrix3d rotation = camera_from_mesh.rotation.toRotationMatrix();
  std::vector<Eigen::Vector3d> normal;
  if (options.shade) {
    normal.assign(mesh.vertices.size(), Eigen::Vector3d::Zero());
    for (const Eigen::Vector3i& f : mesh.triangles) {
      const Eigen::Vector3d n = (mesh.vertices[f[1]] - mesh.vertices[f[0]])
                                    .cross(mesh.vertices[f[2]] - mesh.vertices[f[0]]);
      for (int k = 0; k < 3; ++k) normal[f[k]] += n;
    }
    for (Eigen::Vector3d& n : normal) n = rotation * n;
  }
  const Eigen::Vector3d grey(0.8, 0.8, 0.8);
  ParallelFor(0, static_cast<size_t>(camera.height), [&](size_t row) {
    const int y = static_cast<int>(row);
    const int32_t* triangle_row = fragments.triangle.ptr<int32_t>(y);
    const cv::Vec2f* weight_row = fragments.weights.ptr<cv::Vec2f>(y);
    cv::Vec3b* out = image.ptr<cv::Vec3b>(y);
    for (int x = 0; x < camera.width; ++x) {
      const int32_t t = triangle_row[x];
      if (t < 0) continue;
      const Eigen::Vector3i& f = mesh.triangles[t];
      const double w1 = weight_row[x][0], w2 = weight_row[x][1], w0 = 1.0 - w1 - w2;
      Eigen::Vector3d color = mesh.HasColors()
                                  ? Eigen::Vector3d(w0 * mesh.colors[f[0]] +
                                                    w1 * mesh.colors[f[1]] + w2 * mesh.colors[f[2]])
                                  : grey;
      if (options.shade) {
        Eigen::Vector3d n = w0 * normal[f[0]] + w1 * normal[f[1]] + w2 * normal[f[2]];
        if (!(n.squaredNorm() > 0.0)) {  // normals cancelled out: the face's own
          n = rotation * (mesh.vertices[f[1]] - mesh.vertices[f[0]])
                             .cross(mesh.vertices[f[2]] - mesh.vertices[f[0]]);
        }
        // The view ray through the pixel (the ideal pinhole's: the lens's bend of it does not
        // show in the shading, and undistorting every pixel would cost a Newton solve).
        const Eigen::Vector3d ray((x - camera.cx) / camera.fx, (y - camera.cy) / camera.fy, 1.0);
        const double norms = n.norm() * ray.norm();
        const double cosine = norms > 0.0 ? std::abs(n.dot(ray)) / norms : 1.0;
        color *= options.ambient + (1.0 - options.ambient) * cosine;
      }
      for (int k = 0; k < 3; ++k) {
        out[x][2 - k] = static_cast<uint8_t>(std::lround(std::clamp(color[k], 0.0, 1.0) * 255.0));
      }
    }
  });
  return image;
}

PinholeCamera DefaultMeshView(const TriangleMesh& mesh, Rigid3d* camera_from_mesh) {
  THROW_CHECK(camera_from_mesh != nullptr);
  const double focal = 320.0 / std::tan(30.0 * M_PI / 180.0);
  const PinholeCamera camera = PinholeCamera::FromIntrinsics(640, 480, focal, focal, 319.5, 239.5);
  *camera_from_mesh = Rigid3d::Identity();
  if (mesh.vertices.empty()) return camera;
  Eigen::Vector3d low = mesh.vertices.front(), high = low;
  for (const Eigen::Vector3d& v : mesh.vertices) {
    low = low.cwiseMin(v);
    high = high.cwiseMax(v);
  }
  // Each corner must lie in front of the near plane and project inside the image, with a 5 %
  // margin: |x| / (z + back) <= 0.95 * 320 / fx, likewise for y.
  const double tan_x = 0.95 * 320.0 / focal, tan_y = 0.95 * 240.0 / focal;
  double back = 0.0;
  for (int corner = 0; corner < 8; ++corner) {
    const Eigen::Vector3d p((corner & 1) ? high.x() : low.x(), (corner & 2) ? high.y() : low.y(),
                            (corner & 4) ? high.z() : low.z());
    back = std::max({back, 2.0 * kNearM - p.z(), std::abs(p.x()) / tan_x - p.z(),
                     std::abs(p.y()) / tan_y - p.z()});
  }
  camera_from_mesh->translation = Eigen::Vector3d(0.0, 0.0, back);
  return camera;
}

}  // namespace pairdepth
