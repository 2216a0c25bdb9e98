// Z-buffered forward warping of depth between cameras, and backward sampling of colour.
//
// Algorithm. DepthWarper precomputes, once, the source camera's ray through every pixel
// centre at z = 1 (PinholeCamera::Unproject, so lens distortion is undone by Newton's
// method once per pixel, not once per frame), stored as separate x and y arrays. Warp()
// then takes the source image row by row. A branch-free, vectorisable pass (ProjectRow)
// computes for every pixel P = ray * d, Q = R * P + t in float with the rotation expanded
// to a 3x3 matrix, the target's Brown–Conrady distortion inline (the same polynomial as
// DistortNormalized) and the *continuous* target pixel, and marks as dropped the pixels
// with no valid depth (0, negative, NaN, infinite), the points not in front of the target
// (Q.z <= 1e-6 m), the points beyond the target lens model's field of view (where the
// polynomial turns round and would fold far off-axis points back into the image), and the
// points off the image: u in [-0.5, width - 0.5) as PinholeCamera::IsInImage, tested
// before rounding, so a point just outside never lands on the border or wraps to the other
// side. A scalar pass rounds the rest to the pixel that contains them and keeps the
// nearest depth (z-buffer minimum, from +infinity; pixels left at infinity become 0).
// With splat_radius r > 0 every point also offers its depth to the (2r+1)^2 pixels around
// its own; a padded buffer keeps the minimum and maximum offered depth per pixel, and a
// pixel that no point hit directly takes the minimum only when max - min <=
// edge_tolerance * min, i.e. when the footprints that reach it lie on one surface:
// pin-holes close, depth edges do not bleed. SampleColor() runs the other way, per pixel
// of the view with depth: the same projection into the colour camera, an optional
// occlusion test against the colour camera's depth at the nearest pixel, then bilinear
// sampling in fixed point (border pixels replicated for the outer half-pixel ring). Warp()
// is single-threaded (it scatters into shared buffers; at ~1 ms per VGA frame callers
// parallelise over frames); SampleColor() gathers per pixel and runs blocks of rows in
// parallel (ParallelFor; each pixel is written by one task, so the result is the same for
// any thread count).
//
// The mesh warp (WarpMethod::kMesh) projects two source rows at a time without the image
// clip (a triangle may reach into the image from a corner outside it) and rasterises the
// two triangles of each 2x2 block over the target pixel centres in their bounding box:
// barycentric weights from edge functions, 1/z interpolated (affine in the image for a
// planar triangle under a pinhole; with lens distortion, whose curvature over one
// triangle is negligible, the corners are exact and the interior nearly so), the nearest
// depth kept. The hidden-surface test (RemoveHiddenImpl, below) is a ray march in the
// source image, with two conservative skips so that it costs little where nothing is
// near: a target pixel with nothing nearer within the rig's largest parallax is not
// marched, and a chunk of the march is skipped when the source has nothing nearer around.

#include "pairdepth/warp/warp.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <type_traits>

#include "pairdepth/util/check.h"
#include "pairdepth/util/parallel.h"

namespace pairdepth {
namespace {

constexpr float kInfinity = std::numeric_limits<float>::infinity();
// Points nearer than this to the target's image plane (z, metres) are dropped: at or behind
// the camera, or so close that the projection is meaningless.
constexpr float kMinDepthM = 1e-6f;

// The square of the largest normalised radius (undistorted x/z, y/z) through which a point
// can legitimately project into `camera`'s image, with a margin; beyond it the distortion
// polynomial is not to be trusted (it turns round and folds points back into the image).
// Infinite for an undistorted camera.
float MaxNormalizedRadius2(const PinholeCamera& camera) {
  if (!camera.HasDistortion()) return kInfinity;
  double max_r2 = 0.0;
  auto visit = [&](double u, double v) {
    const Eigen::Vector2d distorted((u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy);
    max_r2 = std::max(max_r2, camera.Undistort(distorted).squaredNorm());
  };
  const double right = camera.width - 0.5, bottom = camera.height - 0.5;
  for (int i = 0; i <= camera.width; ++i) {
    visit(i - 0.5, -0.5);
    visit(i - 0.5, bottom);
  }
  for (int j = 0; j <= camera.height; ++j) {
    visit(-0.5, j - 0.5);
    visit(right, j - 0.5);
  }
  // 12% in radius for the tangential terms and Newton's tolerance.
  double limit_r2 = 1.25 * max_r2;
  // Stop where the radial map r -> r * radial(r^2) stops increasing (forward model; the
  // inverse model's forward map is the inverse of a polynomial, monotonic where defined).
  const auto& d = camera.distortion;
  const double limit_r = std::sqrt(limit_r2);
  constexpr int kSteps = 2000;
  if (camera.distortion_model != DistortionModel::kInverseBrownConrady && !camera.IsRational()) {
    const double k1 = d[0], k2 = d[1], k3 = d[4];
    for (int i = 1; i <= kSteps; ++i) {
      const double r = limit_r * i / kSteps;
      const double r2 = r * r;
      const double slope = 1.0 + r2 * (3.0 * k1 + r2 * (5.0 * k2 + r2 * 7.0 * k3));
      if (!(slope > 0.0)) {
        limit_r2 = r2;
        break;
      }
    }
  } else if (camera.distortion_model == DistortionModel::kBrownConrady) {
    // The rational model: the same test on the map's value, step by step.
    double previous = 0.0;
    for (int i = 1; i <= kSteps; ++i) {
      const double r = limit_r * i / kSteps;
      const double r2 = r * r;
      const double value = r * (1.0 + r2 * (d[0] + r2 * (d[1] + r2 * d[4]))) /
                           (1.0 + r2 * (d[5] + r2 * (d[6] + r2 * d[7])));
      if (!(value > previous)) {
        limit_r2 = r2;
        break;
      }
      previous = value;
    }
  }
  return static_cast<float>(limit_r2);
}

// The lens a projection's hot loop is compiled for: none, OpenCV's 5 coefficients (the
// simulator's and most calibrations; vectorised), or the other models (branching).
constexpr int kLensNone = 0, kLensForward = 1, kLensOther = 2;

// A camera's projection in float, for the hot loops.
struct FloatProjection {
  float fx, fy, cx, cy;
  float k1, k2, p1, p2, k3, k4, k5, k6;
  float max_r2;
  float u_max, v_max;  // width - 0.5, height - 0.5
  int width, height;
  bool distorted;
  // librealsense's modified model: tangential terms on the radially distorted point.
  bool modified;
  // The inverse Brown–Conrady model: the polynomial maps distorted ->
  // undistorted, so projection solves poly(p_d) = p by fixed-point steps
  // p_d <- p - (poly(p_d) - p_d), which converge for a real lens's small displacement.
  bool inverse;
  static constexpr int kInverseSteps = 8;

  FloatProjection(const PinholeCamera& camera, float max_normalized_r2)
      : fx(static_cast<float>(camera.fx)),
        fy(static_cast<float>(camera.fy)),
        cx(static_cast<float>(camera.cx)),
        cy(static_cast<float>(camera.cy)),
        k1(static_cast<float>(camera.distortion[0])),
        k2(static_cast<float>(camera.distortion[1])),
        p1(static_cast<float>(camera.distortion[2])),
        p2(static_cast<float>(camera.distortion[3])),
        k3(static_cast<float>(camera.distortion[4])),
        k4(static_cast<float>(camera.distortion[5])),
        k5(static_cast<float>(camera.distortion[6])),
        k6(static_cast<float>(camera.distortion[7])),
        max_r2(max_normalized_r2),
        u_max(static_cast<float>(camera.width) - 0.5f),
        v_max(static_cast<float>(camera.height) - 0.5f),
        width(camera.width),
        height(camera.height),
        distorted(camera.HasDistortion()),
        modified(camera.distortion_model == DistortionModel::kModifiedBrownConrady),
        inverse(camera.distortion_model == DistortionModel::kInverseBrownConrady) {}

  // The polynomial's displacement of a normalised point, (x, y) -> poly(x, y) - (x, y).
  void Displacement(float xn, float yn, float* dx, float* dy) const {
    const float rr = xn * xn + yn * yn;
    const float radial =
        (1.0f + rr * (k1 + rr * (k2 + rr * k3))) / (1.0f + rr * (k4 + rr * (k5 + rr * k6)));
    const float xy = xn * yn;
    *dx = xn * (radial - 1.0f) + 2.0f * p1 * xy + p2 * (rr + 2.0f * xn * xn);
    *dy = yn * (radial - 1.0f) + p1 * (rr + 2.0f * yn * yn) + 2.0f * p2 * xy;
  }

  // The continuous pixel (u, v) of a point in this camera's frame, and whether it has one:
  // false when the point is not in front (z <= kMinDepthM, or NaN) or, with a lens,
  // beyond the lens model's field of view (max_r2). Not clipped to the image. Branch-free
  // for kLensNone and kLensForward (for a rejected point u and v are garbage), so that
  // ProjectRow's loop vectorises; kLensOther (the rational, modified and inverse models of
  // a few devices) branches on the model.
  template <int kLens>
  bool Project(float qx, float qy, float qz, float* u, float* v) const {
    bool ok = qz > kMinDepthM;
    const float inv_z = 1.0f / qz;
    float xn = qx * inv_z, yn = qy * inv_z;
    if (kLens != kLensNone) {
      const float rr = xn * xn + yn * yn;
      ok &= rr <= max_r2;
      if (kLens == kLensOther && modified) {
        const float radial = 1.0f + rr * (k1 + rr * (k2 + rr * k3));
        const float xr = xn * radial, yr = yn * radial;
        *u = fx * (xr + 2.0f * p1 * xr * yr + p2 * (rr + 2.0f * xr * xr)) + cx;
        *v = fy * (yr + 2.0f * p2 * xr * yr + p1 * (rr + 2.0f * yr * yr)) + cy;
        return ok;
      }
      if (kLens == kLensOther && inverse) {
        float xd = xn, yd = yn;
        for (int step = 0; step < kInverseSteps; ++step) {
          float dx, dy;
          Displacement(xd, yd, &dx, &dy);
          xd = xn - dx;
          yd = yn - dy;
        }
        *u = fx * xd + cx;
        *v = fy * yd + cy;
        return ok;
      }
      float radial = 1.0f + rr * (k1 + rr * (k2 + rr * k3));
      if (kLens == kLensOther) radial /= 1.0f + rr * (k4 + rr * (k5 + rr * k6));  // rational
      const float xy = xn * yn;
      const float xd = xn * radial + 2.0f * p1 * xy + p2 * (rr + 2.0f * xn * xn);
      const float yd = yn * radial + p1 * (rr + 2.0f * yn * yn) + 2.0f * p2 * xy;
      xn = xd;
      yn = yd;
    }
    *u = fx * xn + cx;
    *v = fy * yn + cy;
    return ok;
  }

  // Which Project<kLens> this camera needs.
  int Lens() const {
    if (!distorted) return kLensNone;
    return modified || inverse || k4 != 0.0f || k5 != 0.0f || k6 != 0.0f ? kLensOther
                                                                         : kLensForward;
  }

  // The pixel that contains an in-image continuous coordinate (u in [-0.5, width - 0.5)).
  static int PixelIndex(float u, int size) {
    return std::min(static_cast<int>(u + 0.5f), size - 1);  // u + 0.5 >= 0: cast = floor
  }
};

// Calls f(std::integral_constant<int, lens>) for the projection's lens.
template <typename F>
void DispatchLens(const FloatProjection& projection, F&& f) {
  switch (projection.Lens()) {
    case kLensNone:
      f(std::integral_constant<int, kLensNone>());
      break;
    case kLensForward:
      f(std::integral_constant<int, kLensForward>());
      break;
    default:
      f(std::integral_constant<int, kLensOther>());
  }
}

struct FloatTransform {
  float r[9];
  float t[3];
  explicit FloatTransform(const Rigid3d& transform) {
    const Eigen::Matrix3d rotation = transform.rotation.normalized().toRotationMatrix();
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) r[3 * i + j] = static_cast<float>(rotation(i, j));
      t[i] = static_cast<float>(transform.translation[i]);
    }
  }
};

// u of a point that does not reach the image; every real one is >= -0.5.
constexpr float kOffImage = -1e30f;

// One source row through the transform and the target's projection, branch-free so that
// the compiler vectorises it: u[i], v[i] the continuous target pixel and z[i] the depth in
// the target frame, or u[i] = kOffImage when the depth is invalid (0, negative, NaN,
// infinite), the point is at or behind the target, outside its lens model's field of view
// (kLens), or off the image (u in [-0.5, width - 0.5), v likewise).
template <int kLens, bool kClip = true>
void ProjectRow(const float* __restrict depth, const float* __restrict ray_x,
                const float* __restrict ray_y, int count, const FloatTransform& transform,
                const FloatProjection& projection, float* __restrict out_u, float* __restrict out_v,
                float* __restrict out_z) {
  const float r0 = transform.r[0], r1 = transform.r[1], r2 = transform.r[2];
  const float r3 = transform.r[3], r4 = transform.r[4], r5 = transform.r[5];
  const float r6 = transform.r[6], r7 = transform.r[7], r8 = transform.r[8];
  const float t0 = transform.t[0], t1 = transform.t[1], t2 = transform.t[2];
  const float u_max = projection.u_max, v_max = projection.v_max;
  for (int i = 0; i < count; ++i) {
    const float d = depth[i];
    const float px = ray_x[i] * d, py = ray_y[i] * d;
    const float qx = r0 * px + r1 * py + r2 * d + t0;
    const float qy = r3 * px + r4 * py + r5 * d + t1;
    const float qz = r6 * px + r7 * py + r8 * d + t2;
    float u, v;
    bool ok = (d > 0.0f) & (d <= std::numeric_limits<float>::max()) &
              projection.Project<kLens>(qx, qy, qz, &u, &v);
    // Comparisons written so that NaN fails. Without kClip (the mesh warp: a triangle may
    // reach into the image from a corner outside it) only non-finite pixels are dropped.
    if (kClip) {
      ok &= (u >= -0.5f) & (u < u_max) & (v >= -0.5f) & (v < v_max);
    } else {
      ok &= (u > -1e9f) & (u < 1e9f) & (v > -1e9f) & (v < 1e9f);
    }
    out_u[i] = ok ? u : kOffImage;
    out_v[i] = v;
    out_z[i] = qz;
  }
}

// The depths offered to one pixel by splat footprints.
struct DepthRange {
  float lo, hi;
};

// Per-row scratch for ProjectRow.
struct RowBuffers {
  std::vector<float> u, v, z;
  explicit RowBuffers(int width) : u(width), v(width), z(width) {}
};

void CheckDepthMap(const cv::Mat& depth_m, const PinholeCamera& camera, const char* what) {
  THROW_CHECK_MSG(depth_m.type() == CV_32FC1,
                  what << " must be CV_32FC1 (float metres), got type " << depth_m.type());
  THROW_CHECK_MSG(depth_m.cols == camera.width && depth_m.rows == camera.height,
                  what << " is " << depth_m.cols << "x" << depth_m.rows << ", the camera is "
                       << camera.width << "x" << camera.height);
}

// The forward warp; kSplat adds the footprint buffers.
template <int kLens, bool kSplat>
void WarpImpl(const cv::Mat& source_depth_m, const float* ray_x, const float* ray_y,
              const FloatTransform& transform, const FloatProjection& projection, int radius,
              float edge_tolerance, cv::Mat* out) {
  const int width = projection.width, height = projection.height;
  // The footprint buffer, padded by the radius on every side so that no splat needs a
  // bounds test: the minimum and maximum depth offered to each pixel. Kept per thread
  // between calls: a fresh allocation of this size costs more in page faults than the
  // splatting itself.
  const int padded_width = width + 2 * radius;
  thread_local std::vector<DepthRange> footprint_buffer;
  DepthRange* footprint = nullptr;
  if (kSplat) {
    footprint_buffer.assign(static_cast<size_t>(padded_width) * (height + 2 * radius),
                            DepthRange{kInfinity, 0.0f});
    footprint = footprint_buffer.data();
  }
  float* const out_data = out->ptr<float>(0);
  const int source_width = source_depth_m.cols;
  RowBuffers row(source_width);
  for (int sv = 0; sv < source_depth_m.rows; ++sv) {
    ProjectRow<kLens>(source_depth_m.ptr<float>(sv), ray_x + static_cast<size_t>(sv) * source_width,
                      ray_y + static_cast<size_t>(sv) * source_width, source_width, transform,
                      projection, row.u.data(), row.v.data(), row.z.data());
    for (int su = 0; su < source_width; ++su) {
      if (row.u[su] == kOffImage) continue;
      const float z = row.z[su];
      const int tu = FloatProjection::PixelIndex(row.u[su], width);
      const int tv = FloatProjection::PixelIndex(row.v[su], height);
      float& depth = out_data[static_cast<size_t>(tv) * width + tu];
      depth = std::min(depth, z);
      if (kSplat) {
        // Pixel (tu + du, tv + dv) sits at padded (tu + du + radius, tv + dv + radius).
        for (int dv = 0; dv <= 2 * radius; ++dv) {
          DepthRange* range = footprint + static_cast<size_t>(tv + dv) * padded_width + tu;
          for (int du = 0; du <= 2 * radius; ++du) {
            range[du].lo = std::min(range[du].lo, z);
            range[du].hi = std::max(range[du].hi, z);
          }
        }
      }
    }
  }
  for (int v = 0; v < height; ++v) {
    float* out_row = out_data + static_cast<size_t>(v) * width;
    if (!kSplat) {
      for (int u = 0; u < width; ++u) out_row[u] = out_row[u] == kInfinity ? 0.0f : out_row[u];
      continue;
    }
    const DepthRange* range = footprint + static_cast<size_t>(v + radius) * padded_width + radius;
    for (int u = 0; u < width; ++u) {
      // A point projected here wins; else the footprints' nearest, if they agree; else 0.
      const float lo = range[u].lo, hi = range[u].hi;
      const bool fill = (lo < kInfinity) & (hi - lo <= edge_tolerance * lo);
      const float splat = fill ? lo : 0.0f;
      out_row[u] = out_row[u] == kInfinity ? splat : out_row[u];
    }
  }
}

// Rasterises one triangle of the source mesh (its corners' continuous target pixels and
// depths) into the z-buffer: every pixel centre inside it, or on its edges, takes the
// depth interpolated perspective-correctly (1/z is affine in the image for a planar
// triangle seen through a pinhole) if nearer than what is there.
inline void RasterTriangle(float u0, float v0, float z0, float u1, float v1, float z1, float u2,
                           float v2, float z2, float edge_tolerance, int width, int height,
                           float* zbuffer) {
  if (u0 == kOffImage || u1 == kOffImage || u2 == kOffImage) return;
  const float z_lo = std::min(z0, std::min(z1, z2)), z_hi = std::max(z0, std::max(z1, z2));
  if (z_hi - z_lo > edge_tolerance * z_lo) return;  // bridges a depth edge: not a surface
  const float u_lo = std::min(u0, std::min(u1, u2)), u_hi = std::max(u0, std::max(u1, u2));
  const float v_lo = std::min(v0, std::min(v1, v2)), v_hi = std::max(v0, std::max(v1, v2));
  // Neighbouring pixels of one surface land a few pixels apart at most; a larger triangle
  // is a surface seen edge-on, whose interpolated depth means little.
  constexpr float kMaxExtentPx = 32.0f;
  if (u_hi - u_lo > kMaxExtentPx || v_hi - v_lo > kMaxExtentPx) return;
  const int x_first = std::max(0, static_cast<int>(std::ceil(u_lo)));
  const int x_last = std::min(width - 1, static_cast<int>(std::floor(u_hi)));
  const int y_first = std::max(0, static_cast<int>(std::ceil(v_lo)));
  const int y_last = std::min(height - 1, static_cast<int>(std::floor(v_hi)));
  if (x_first > x_last || y_first > y_last) return;
  const float e1u = u1 - u0, e1v = v1 - v0, e2u = u2 - u0, e2v = v2 - v0;
  const float area = e1u * e2v - e1v * e2u;
  if (!(std::abs(area) > 1e-8f)) return;
  const float inv_area = 1.0f / area;
  const float iz0 = 1.0f / z0, iz1 = 1.0f / z1, iz2 = 1.0f / z2;
  // Barycentric weights of corners 1 and 2; a small slack keeps the centres on shared
  // edges, which both triangles then write with the same depth.
  constexpr float kSlack = -1e-5f;
  for (int y = y_first; y <= y_last; ++y) {
    const float dv = static_cast<float>(y) - v0;
    float* row = zbuffer + static_cast<size_t>(y) * width;
    for (int x = x_first; x <= x_last; ++x) {
      const float du = static_cast<float>(x) - u0;
      const float l1 = (du * e2v - dv * e2u) * inv_area;
      const float l2 = (e1u * dv - e1v * du) * inv_area;
      const float l0 = 1.0f - l1 - l2;
      if (l0 < kSlack || l1 < kSlack || l2 < kSlack) continue;
      const float z = 1.0f / (l0 * iz0 + l1 * iz1 + l2 * iz2);
      row[x] = std::min(row[x], z);
    }
  }
}

// The mesh warp: two source rows at a time through ProjectRow (unclipped, so that
// triangles with a corner off the image still cover the pixels they reach), then the two
// triangles of every 2x2 block. Single-threaded like the point warp.
template <int kLens>
void MeshWarpImpl(const cv::Mat& source_depth_m, const float* ray_x, const float* ray_y,
                  const FloatTransform& transform, const FloatProjection& projection,
                  float edge_tolerance, cv::Mat* out) {
  const int width = projection.width, height = projection.height;
  const int source_width = source_depth_m.cols;
  float* const zbuffer = out->ptr<float>(0);
  RowBuffers upper(source_width), lower(source_width);
  auto project = [&](int sv, RowBuffers* row) {
    const size_t offset = static_cast<size_t>(sv) * source_width;
    ProjectRow<kLens, false>(source_depth_m.ptr<float>(sv), ray_x + offset, ray_y + offset,
                             source_width, transform, projection, row->u.data(), row->v.data(),
                             row->z.data());
  };
  project(0, &upper);
  for (int sv = 0; sv + 1 < source_depth_m.rows; ++sv) {
    project(sv + 1, &lower);
    const float *au = upper.u.data(), *av = upper.v.data(), *az = upper.z.data();
    const float *bu = lower.u.data(), *bv = lower.v.data(), *bz = lower.z.data();
    for (int su = 0; su + 1 < source_width; ++su) {
      // Corners a = (su, sv), b = (su + 1, sv), c = (su, sv + 1), d = (su + 1, sv + 1).
      RasterTriangle(au[su], av[su], az[su], au[su + 1], av[su + 1], az[su + 1], bu[su], bv[su],
                     bz[su], edge_tolerance, width, height, zbuffer);
      RasterTriangle(au[su + 1], av[su + 1], az[su + 1], bu[su + 1], bv[su + 1], bz[su + 1], bu[su],
                     bv[su], bz[su], edge_tolerance, width, height, zbuffer);
    }
    std::swap(upper, lower);
  }
  float* const end = zbuffer + static_cast<size_t>(width) * height;
  for (float* p = zbuffer; p != end; ++p) *p = *p == kInfinity ? 0.0f : *p;
}

// The hidden-surface test (WarpOptions::hidden_tolerance). For each target pixel with a
// depth z, points of its ray at depths s from `near_m` (no source surface is nearer) to
// z (1 - tolerance) are moved into the source frame and looked up in the source depth
// (`occupied`), in steps of under a source pixel (uniform in 1/s, the parametrisation in
// which the ray's image in the source moves most evenly); the pixel is dropped at the first
// point that lies over `tolerance` behind the source's surface there, or, for points well
// in front of the pixel's surface (s <= z (1 - occluder_zone)), that lies behind or less
// than `occluder_clearance` in front of it: there a source surface near the ray's depth
// is an occluder the ray passes through or grazes, not the pixel's own surface. Most rays pass
// nowhere near a nearer surface, so the points go in chunks of kChunk: `nearest_around`
// holds the nearest source depth within kAroundPx of each pixel (a chunk spans fewer
// pixels than that), and a chunk is skipped whole when nothing around its first point is
// nearer than that point, the chunk's farthest (hierarchical ray marching, one level). Rows in
// parallel: each pixel reads the source maps and writes only itself.
constexpr int kHiddenChunk = 8;
constexpr int kHiddenAroundPx = 8;

template <int kLens>
void RemoveHiddenImpl(const cv::Mat& occupied, const cv::Mat& nearest_around,
                      const cv::Mat& target_nearest_around, const float* ray_x, const float* ray_y,
                      const FloatTransform& source_from_target,
                      const FloatProjection& source_projection, float tolerance,
                      float occluder_clearance, float occluder_zone, float near_m,
                      cv::Mat* target_depth_m) {
  const int width = target_depth_m->cols, height = target_depth_m->rows;
  const float* r = source_from_target.r;
  const float* t = source_from_target.t;
  const FloatProjection& p = source_projection;
  // The source pixel (row, column) that contains it, or false off the image.
  auto pixel_of = [&](float x, float y, float z, int* row, int* col) {
    float u, v;
    if (!p.template Project<kLens>(x, y, z, &u, &v)) return false;
    if (!(u >= -0.5f && u < p.u_max && v >= -0.5f && v < p.v_max)) return false;
    *col = FloatProjection::PixelIndex(u, p.width);
    *row = FloatProjection::PixelIndex(v, p.height);
    return true;
  };
  const float keep = 1.0f - tolerance;
  const float occluder_keep = 1.0f + occluder_clearance;
  constexpr int kMaxSamples = 4096;
  ParallelFor(0, static_cast<size_t>(height), [&](size_t target_row) {
    float* depth = target_depth_m->ptr<float>(static_cast<int>(target_row));
    const float* target_nearest = target_nearest_around.ptr<float>(static_cast<int>(target_row));
    const size_t offset = target_row * width;
    for (int x = 0; x < width; ++x) {
      const float z = depth[x];
      const float far_m = z * keep;
      if (!(far_m > near_m) || target_nearest[x] >= far_m) continue;
      // The ray in the source frame: P(s) = s * d + t.
      const float rx = ray_x[offset + x], ry = ray_y[offset + x];
      const float dx = r[0] * rx + r[1] * ry + r[2], dy = r[3] * rx + r[4] * ry + r[5];
      const float dz = r[6] * rx + r[7] * ry + r[8];
      float u_far = 0, v_far = 0, u_near = 0, v_near = 0;
      int samples = kMaxSamples;
      // The ray's image in the source, from its far to its near end (false: behind the
      // source or outside its lens model; the march then takes the most points).
      if (p.template Project<kLens>(far_m * dx + t[0], far_m * dy + t[1], far_m * dz + t[2], &u_far,
                                    &v_far) &&
          p.template Project<kLens>(near_m * dx + t[0], near_m * dy + t[1], near_m * dz + t[2],
                                    &u_near, &v_near)) {
        // 1.5 points per pixel of the ray's image, plus one for the rounding of its ends.
        const float length = std::hypot(u_far - u_near, v_far - v_near) + 2.0f;
        samples = std::min(kMaxSamples, static_cast<int>(1.5f * length) + 2);
      }
      const float w_far = 1.0f / far_m, w_step = (1.0f / near_m - w_far) / (samples - 1);
      auto point = [&](int k, float* qx, float* qy, float* qz) {
        const float s = 1.0f / (w_far + w_step * static_cast<float>(k));
        *qx = s * dx + t[0];
        *qy = s * dy + t[1];
        *qz = s * dz + t[2];
      };
      // Points from this index on (nearer) are in the occluder zone, s <= z (1 - zone).
      const float w_occluder = 1.0f / (z * (1.0f - occluder_zone));
      const int first_occluder =
          std::clamp(static_cast<int>(std::ceil((w_occluder - w_far) / w_step)), 0, samples);
      // Each point's pixel is tested with the depth of the point before it (farther): the
      // farthest the ray gets in the stretch that leads into that pixel, so that a surface
      // whose shadow the ray crosses for under a point spacing is still found.
      bool hidden = false;
      for (int first = 0; first < samples && !hidden; first += kHiddenChunk) {
        const int last = std::min(samples, first + kHiddenChunk) - 1;
        float qx, qy, qz, farthest_qz;
        point(std::max(first - 1, 0), &qx, &qy, &farthest_qz);
        point(first, &qx, &qy, &qz);
        int row = 0, col = 0;
        const float chunk_keep = last >= first_occluder ? std::max(occluder_keep, keep) : keep;
        if (pixel_of(qx, qy, qz, &row, &col) &&
            nearest_around.ptr<float>(row)[col] >= farthest_qz * chunk_keep) {
          continue;  // no source surface near enough to hide any point of the chunk
        }
        float previous_qz = farthest_qz;
        for (int k = first; k <= last; ++k) {
          point(k, &qx, &qy, &qz);
          const float tested_qz = previous_qz;
          previous_qz = qz;
          if (!pixel_of(qx, qy, qz, &row, &col)) continue;
          const float seen = occupied.ptr<float>(row)[col];
          if (seen > 0.0f && seen < tested_qz * (k >= first_occluder ? occluder_keep : keep)) {
            hidden = true;
            break;
          }
        }
      }
      if (hidden) depth[x] = 0.0f;
    }
  });
}

// Colours one row from its projection into the colour image (ProjectRow's u, v, z). Plain
// pointers and values only, so that nothing the uchar stores might alias is reloaded.
template <int kChannels>
void SampleColorRow(const float* __restrict row_u, const float* __restrict row_v,
                    const float* __restrict row_z, int count, const uchar* color_data,
                    size_t color_step, int color_width, int color_height, const uchar* seen_data,
                    size_t seen_step, float occluded_factor, uchar* __restrict out_row) {
  const int last_u = color_width - 1, last_v = color_height - 1;
  for (int i = 0; i < count; ++i) {
    const float u = row_u[i], v = row_v[i];
    if (u == kOffImage) continue;
    if (seen_data != nullptr) {
      // The colour camera's depth at the pixel the point projects into.
      const float seen = reinterpret_cast<const float*>(
          seen_data + static_cast<size_t>(FloatProjection::PixelIndex(v, color_height)) *
                          seen_step)[FloatProjection::PixelIndex(u, color_width)];
      if (seen > 0.0f && row_z[i] > seen * occluded_factor) continue;
    }
    // Bilinear, with the outer half-pixel ring (u in [-0.5, 0) or [width - 1, width - 0.5))
    // replicating the border pixels, so every neighbour read lies inside the image. In
    // fixed point, weights in 1/256 pixel (OpenCV's remap uses 1/32): the four weights sum
    // to 2^16 and the result needs no saturation.
    const int u0 = static_cast<int>(u + 1.0f) - 1;  // floor, as u > -1
    const int v0 = static_cast<int>(v + 1.0f) - 1;
    const int au = static_cast<int>((u - static_cast<float>(u0)) * 256.0f + 0.5f);
    const int av = static_cast<int>((v - static_cast<float>(v0)) * 256.0f + 0.5f);
    const size_t ua = static_cast<size_t>(std::max(u0, 0)) * kChannels;
    const size_t ub = static_cast<size_t>(std::min(u0 + 1, last_u)) * kChannels;
    const uchar* row_a = color_data + static_cast<size_t>(std::max(v0, 0)) * color_step;
    const uchar* row_b = color_data + static_cast<size_t>(std::min(v0 + 1, last_v)) * color_step;
    const int w00 = (256 - au) * (256 - av), w01 = au * (256 - av);
    const int w10 = (256 - au) * av, w11 = au * av;
    uchar* result = out_row + static_cast<size_t>(i) * kChannels;
    for (int c = 0; c < kChannels; ++c) {
      const int value =
          w00 * row_a[ua + c] + w01 * row_a[ub + c] + w10 * row_b[ua + c] + w11 * row_b[ub + c];
      result[c] = static_cast<uchar>((value + (1 << 15)) >> 16);
    }
  }
}

template <int kChannels, int kLens>
void SampleColorImpl(const cv::Mat& view_depth_m, const float* ray_x, const float* ray_y,
                     const FloatTransform& transform, const FloatProjection& projection,
                     const cv::Mat& color, const cv::Mat* color_view_depth_m,
                     float occlusion_tolerance, cv::Mat* out) {
  const int width = view_depth_m.cols, height = view_depth_m.rows;
  const float occluded_factor = 1.0f + occlusion_tolerance;
  const uchar* seen_data = color_view_depth_m != nullptr ? color_view_depth_m->data : nullptr;
  const size_t seen_step = color_view_depth_m != nullptr ? color_view_depth_m->step[0] : 0;
  // Blocks of rows, each a task with its own scratch.
  constexpr int kRowsPerTask = 16;
  const int tasks = (height + kRowsPerTask - 1) / kRowsPerTask;
  ParallelFor(0, static_cast<size_t>(tasks), [&](size_t task) {
    RowBuffers row(width);
    const int first = static_cast<int>(task) * kRowsPerTask;
    const int last = std::min(first + kRowsPerTask, height);
    for (int v = first; v < last; ++v) {
      const size_t offset = static_cast<size_t>(v) * width;
      ProjectRow<kLens>(view_depth_m.ptr<float>(v), ray_x + offset, ray_y + offset, width,
                        transform, projection, row.u.data(), row.v.data(), row.z.data());
      SampleColorRow<kChannels>(row.u.data(), row.v.data(), row.z.data(), width, color.data,
                                color.step[0], color.cols, color.rows, seen_data, seen_step,
                                occluded_factor, out->ptr<uchar>(v));
    }
  });
}

// The minimum over the (2r+1)^2 window of every pixel (OpenCV's rectangular erosion,
// border replicated).
cv::Mat MinFilter(const cv::Mat& image, int radius) {
  cv::Mat out;
  cv::erode(image, out, cv::getStructuringElement(cv::MORPH_RECT, {2 * radius + 1, 2 * radius + 1}),
            {-1, -1}, 1, cv::BORDER_REPLICATE);
  return out;
}

// The depth with its holes (<= 0) at FLT_MAX, so that a minimum filter skips them.
cv::Mat HolesAsFarthest(const cv::Mat& depth_m) {
  cv::Mat out = depth_m.clone();
  out.setTo(std::numeric_limits<float>::max(), depth_m <= 0.0f);
  return out;
}

// Per-pixel minimum and maximum of the valid (> 0) depths in the (2r+1)^2 window; the
// minimum is FLT_MAX where the window holds none.
void ValidMinMax(const cv::Mat& depth_m, int radius, cv::Mat* min_m, cv::Mat* max_m) {
  *min_m = MinFilter(HolesAsFarthest(depth_m), radius);
  if (max_m) {
    const cv::Mat kernel =
        cv::getStructuringElement(cv::MORPH_RECT, {2 * radius + 1, 2 * radius + 1});
    cv::dilate(depth_m, *max_m, kernel, {-1, -1}, 1, cv::BORDER_REPLICATE);
  }
}

// Every pixel's ray at z = 1, as separate x and y arrays.
void ComputeRays(const PinholeCamera& camera, std::vector<float>* ray_x,
                 std::vector<float>* ray_y) {
  const int width = camera.width;
  ray_x->resize(static_cast<size_t>(width) * camera.height);
  ray_y->resize(ray_x->size());
  ParallelFor(0, static_cast<size_t>(camera.height), [&](size_t v) {
    for (int u = 0; u < width; ++u) {
      const Eigen::Vector3d ray =
          camera.Unproject(Eigen::Vector2d(static_cast<double>(u), static_cast<double>(v)), 1.0);
      (*ray_x)[v * width + u] = static_cast<float>(ray.x());
      (*ray_y)[v * width + u] = static_cast<float>(ray.y());
    }
  });
}

}  // namespace

DepthWarper::DepthWarper(const PinholeCamera& source, const PinholeCamera& target,
                         const WarpOptions& options)
    : source_(source), target_(target), options_(options) {
  source_.Check();
  target_.Check();
  THROW_CHECK_GE(options_.splat_radius, 0);
  THROW_CHECK_LE(options_.splat_radius, 16);
  THROW_CHECK_MSG(std::isfinite(options_.edge_tolerance) && options_.edge_tolerance >= 0.0,
                  "edge_tolerance must be a non-negative number, got " << options_.edge_tolerance);
  THROW_CHECK_MSG(std::isfinite(options_.hidden_tolerance) && options_.hidden_tolerance >= 0.0 &&
                      options_.hidden_tolerance < 1.0,
                  "hidden_tolerance must be in [0, 1), got " << options_.hidden_tolerance);
  THROW_CHECK_MSG(options_.hidden_gap_radius >= 0 && options_.hidden_gap_radius <= 8,
                  "hidden_gap_radius must be in 0..8, got " << options_.hidden_gap_radius);
  THROW_CHECK_MSG(std::isfinite(options_.occluder_clearance) &&
                      options_.occluder_clearance >= -options_.hidden_tolerance &&
                      options_.occluder_clearance <= 0.1,
                  "occluder_clearance must be in [-hidden_tolerance, 0.1], got "
                      << options_.occluder_clearance);
  THROW_CHECK_MSG(std::isfinite(options_.occluder_zone) && options_.occluder_zone > 0.0 &&
                      options_.occluder_zone < 1.0,
                  "occluder_zone must be in (0, 1), got " << options_.occluder_zone);
  target_max_r2_ = MaxNormalizedRadius2(target_);
  source_max_r2_ = MaxNormalizedRadius2(source_);
  ComputeRays(source_, &ray_x_, &ray_y_);
  if (options_.hidden_tolerance > 0.0) ComputeRays(target_, &target_ray_x_, &target_ray_y_);
}

cv::Mat DepthWarper::Warp(const cv::Mat& source_depth_m, const Rigid3d& target_from_source,
                          const cv::Mat* seen_depth_m) const {
  CheckDepthMap(source_depth_m, source_, "source_depth_m");
  if (seen_depth_m != nullptr) CheckDepthMap(*seen_depth_m, source_, "seen_depth_m");
  // The z-buffer starts at +infinity (branch-free minimum); WarpImpl turns it into 0.
  cv::Mat out(target_.height, target_.width, CV_32FC1, cv::Scalar(kInfinity));
  const FloatTransform transform(target_from_source);
  const FloatProjection projection(target_, target_max_r2_);
  const int radius = options_.splat_radius;
  const float tolerance = static_cast<float>(options_.edge_tolerance);
  if (options_.method == WarpMethod::kMesh) {
    DispatchLens(projection, [&](auto lens) {
      MeshWarpImpl<decltype(lens)::value>(source_depth_m, ray_x_.data(), ray_y_.data(), transform,
                                          projection, tolerance, &out);
    });
  } else {
    DispatchLens(projection, [&](auto lens) {
      if (radius > 0) {
        WarpImpl<decltype(lens)::value, true>(source_depth_m, ray_x_.data(), ray_y_.data(),
                                              transform, projection, radius, tolerance, &out);
      } else {
        WarpImpl<decltype(lens)::value, false>(source_depth_m, ray_x_.data(), ray_y_.data(),
                                               transform, projection, 0, tolerance, &out);
      }
    });
  }
  if (options_.hidden_tolerance > 0.0) {
    RemoveHidden(source_depth_m, seen_depth_m, target_from_source, &out);
  }
  return out;
}

void DepthWarper::RemoveHidden(const cv::Mat& source_depth_m, const cv::Mat* seen_depth_m,
                               const Rigid3d& target_from_source, cv::Mat* target_depth_m) const {
  // What the test takes as the surfaces the source saw (`occupied`, 0 = nothing): the
  // source depth, its holes within the gap radius of valid pixels at the nearest of those
  // (FLT_MAX where none), and with `seen_depth_m` the nearer of that and the measured depth.
  const int gap_radius = options_.hidden_gap_radius;
  cv::Mat occupied = HolesAsFarthest(source_depth_m);
  if (gap_radius > 0) {
    const cv::Mat gaps_closed = MinFilter(occupied, gap_radius);
    gaps_closed.copyTo(occupied, source_depth_m <= 0.0f);
  }
  if (seen_depth_m != nullptr) {
    // (A flying pixel at a silhouette is farther than the gap's closing: the nearer wins.)
    cv::Mat seen = HolesAsFarthest(*seen_depth_m);
    seen.setTo(std::numeric_limits<float>::max(), seen != seen);  // NaN
    occupied = cv::min(occupied, seen);
  }
  // No source surface is nearer than the nearest occupied depth, so no ray point nearer than
  // that (less the baseline, over the steepest ray's z component) can be behind one; and
  // the nearest around each pixel lets the march skip the stretches with nothing near.
  double nearest = 0.0;
  cv::minMaxLoc(occupied, &nearest);
  if (nearest == std::numeric_limits<float>::max()) return;  // nothing vouches, nothing hides
  const cv::Mat nearest_around = MinFilter(occupied, kHiddenAroundPx);
  occupied.setTo(0.0f, occupied == std::numeric_limits<float>::max());
  const Rigid3d source_from_target = target_from_source.Inverse();
  const double baseline = source_from_target.translation.norm();
  const double near_m = std::max(0.01, (nearest - baseline) / 1.5);
  // Only a pixel with something nearer (or a hole) in the target within the largest
  // parallax of the rig can be hidden: a source surface S that hides part of its ray lies
  // in front of it, and S's own image in the target (or whatever hides S there, or the
  // hole where S's triangles were skipped) is displaced from the pixel by at most
  // f b (1/near - 1/far). Holes count as depth 0; the image border is replicated, so a
  // surface outside the target's view that shadows a ray near its border is not sought.
  const int parallax_px = std::min(
      96, static_cast<int>(std::ceil(std::max(target_.fx, target_.fy) * baseline / near_m)) + 2);
  const cv::Mat target_nearest_around = MinFilter(*target_depth_m, parallax_px);
  const FloatProjection projection(source_, source_max_r2_);
  const FloatTransform transform(source_from_target);
  const float tolerance = static_cast<float>(options_.hidden_tolerance);
  const float occluder_clearance = static_cast<float>(options_.occluder_clearance);
  const float occluder_zone = static_cast<float>(options_.occluder_zone);
  DispatchLens(projection, [&](auto lens) {
    RemoveHiddenImpl<decltype(lens)::value>(
        occupied, nearest_around, target_nearest_around, target_ray_x_.data(), target_ray_y_.data(),
        transform, projection, tolerance, occluder_clearance, occluder_zone,
        static_cast<float>(near_m), target_depth_m);
  });
}

cv::Mat DepthWarper::SampleColor(const cv::Mat& source_depth_m, const cv::Mat& color,
                                 const Rigid3d& target_from_source,
                                 const cv::Mat* color_view_depth_m,
                                 double occlusion_tolerance) const {
  CheckDepthMap(source_depth_m, source_, "the depth of the view to colour");
  THROW_CHECK_MSG(color.type() == CV_8UC1 || color.type() == CV_8UC3,
                  "color must be CV_8UC1 or CV_8UC3, got type " << color.type());
  THROW_CHECK_MSG(color.cols == target_.width && color.rows == target_.height,
                  "color is " << color.cols << "x" << color.rows << ", its camera is "
                              << target_.width << "x" << target_.height);
  if (color_view_depth_m != nullptr) {
    CheckDepthMap(*color_view_depth_m, target_, "color_view_depth_m");
  }
  THROW_CHECK_MSG(std::isfinite(occlusion_tolerance) && occlusion_tolerance >= 0.0,
                  "occlusion_tolerance must be a non-negative number, got " << occlusion_tolerance);
  cv::Mat out(source_.height, source_.width, color.type(), cv::Scalar::all(0));
  const FloatTransform transform(target_from_source);
  const FloatProjection projection(target_, target_max_r2_);
  const float tolerance = static_cast<float>(occlusion_tolerance);
  DispatchLens(projection, [&](auto lens) {
    if (color.channels() == 3) {
      SampleColorImpl<3, decltype(lens)::value>(source_depth_m, ray_x_.data(), ray_y_.data(),
                                                transform, projection, color, color_view_depth_m,
                                                tolerance, &out);
    } else {
      SampleColorImpl<1, decltype(lens)::value>(source_depth_m, ray_x_.data(), ray_y_.data(),
                                                transform, projection, color, color_view_depth_m,
                                                tolerance, &out);
    }
  });
  return out;
}

cv::Mat WarpDepth(const cv::Mat& source_depth_m, const PinholeCamera& source,
                  const PinholeCamera& target, const Rigid3d& target_from_source,
                  const WarpOptions& options) {
  return DepthWarper(source, target, options).Warp(source_depth_m, target_from_source);
}

cv::Mat SampleColorIntoView(const cv::Mat& target_depth_m, const PinholeCamera& target,
                            const cv::Mat& color, const PinholeCamera& color_camera,
                            const Rigid3d& color_from_target, const cv::Mat* color_view_depth_m,
                            double occlusion_tolerance) {
  return DepthWarper(target, color_camera)
      .SampleColor(target_depth_m, color, color_from_target, color_view_depth_m,
                   occlusion_tolerance);
}

cv::Mat RemoveDepthEdges(const cv::Mat& depth_m, double relative_jump, int radius) {
  THROW_CHECK_EQ(depth_m.type(), CV_32FC1);
  THROW_CHECK_GT(relative_jump, 0.0);
  THROW_CHECK_GE(radius, 1);
  cv::Mat lo, hi;
  ValidMinMax(depth_m, radius, &lo, &hi);
  cv::Mat out = depth_m.clone();
  for (int y = 0; y < out.rows; ++y) {
    float* o = out.ptr<float>(y);
    const float* l = lo.ptr<float>(y);
    const float* h = hi.ptr<float>(y);
    for (int x = 0; x < out.cols; ++x) {
      if (o[x] > 0.0f && h[x] - l[x] > static_cast<float>(relative_jump) * o[x]) o[x] = 0.0f;
    }
  }
  return out;
}

cv::Mat RemoveSeeThrough(const cv::Mat& depth_m, double relative_tolerance, int radius) {
  THROW_CHECK_EQ(depth_m.type(), CV_32FC1);
  THROW_CHECK_GT(relative_tolerance, 0.0);
  THROW_CHECK_GE(radius, 1);
  cv::Mat lo;
  ValidMinMax(depth_m, radius, &lo, nullptr);
  cv::Mat out = depth_m.clone();
  const float keep = static_cast<float>(1.0 - relative_tolerance);
  for (int y = 0; y < out.rows; ++y) {
    float* o = out.ptr<float>(y);
    const float* l = lo.ptr<float>(y);
    for (int x = 0; x < out.cols; ++x) {
      if (o[x] > 0.0f && l[x] < keep * o[x]) o[x] = 0.0f;
    }
  }
  return out;
}

}  // namespace pairdepth
