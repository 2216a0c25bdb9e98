#include "pairdepth/geometry/camera.h"

#include <Eigen/Dense>
#include <cmath>
#include <ostream>
#include <sstream>

#include "pairdepth/util/check.h"

namespace pairdepth {

std::string DistortionModelName(DistortionModel model) {
  switch (model) {
    case DistortionModel::kBrownConrady:
      return "brown_conrady";
    case DistortionModel::kModifiedBrownConrady:
      return "modified_brown_conrady";
    case DistortionModel::kInverseBrownConrady:
      return "inverse_brown_conrady";
  }
  return "unknown";
}

bool ParseDistortionModel(const std::string& name, DistortionModel* model) {
  if (name == "brown_conrady") {
    *model = DistortionModel::kBrownConrady;
  } else if (name == "modified_brown_conrady") {
    *model = DistortionModel::kModifiedBrownConrady;
  } else if (name == "inverse_brown_conrady") {
    *model = DistortionModel::kInverseBrownConrady;
  } else {
    return false;
  }
  return true;
}

PinholeCamera PinholeCamera::FromIntrinsics(int width, int height, double fx, double fy, double cx,
                                            double cy) {
  PinholeCamera camera;
  camera.width = width;
  camera.height = height;
  camera.fx = fx;
  camera.fy = fy;
  camera.cx = cx;
  camera.cy = cy;
  return camera;
}

namespace {

// One Newton step p -= J⁻¹ r. False when J is singular (outside the lens model's
// invertible region; p unchanged) or the step was below 1e-14 (converged).
bool NewtonStep(const Eigen::Matrix2d& jacobian, const Eigen::Vector2d& residual,
                Eigen::Vector2d* p) {
  if (!(std::abs(jacobian.determinant()) > 1e-12)) return false;
  const Eigen::Vector2d step = jacobian.inverse() * residual;
  *p -= step;
  return step.squaredNorm() >= 1e-28;
}

// Newton's method on Distort(p) = distorted for the forward model, with its analytic
// Jacobian: radial = N(r²) / D(r²) (D = 1 exactly for the 5-coefficient model). It converges
// quadratically where OpenCV's fixed-point iteration needs many steps.
Eigen::Vector2d UndistortBrownConrady(const std::array<double, kNumDistortion>& d,
                                      const Eigen::Vector2d& distorted) {
  const double k1 = d[0], k2 = d[1], p1 = d[2], p2 = d[3], k3 = d[4], k4 = d[5], k5 = d[6],
               k6 = d[7];
  Eigen::Vector2d p = distorted;
  for (int iteration = 0; iteration < 50; ++iteration) {
    const double x = p.x(), y = p.y();
    const double r2 = x * x + y * y;
    const double n = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
    const double dn = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2);
    const double den = 1.0 + r2 * (k4 + r2 * (k5 + r2 * k6));
    const double dden = k4 + r2 * (2.0 * k5 + 3.0 * k6 * r2);
    if (!(std::abs(den) > 1e-12)) break;
    const double radial = n / den;
    const double d_radial_d_r2 = (dn * den - n * dden) / (den * den);
    Eigen::Vector2d value;
    DistortNormalized(d.data(), x, y, &value.x(), &value.y());
    const Eigen::Vector2d residual = value - distorted;
    Eigen::Matrix2d jacobian;
    jacobian(0, 0) = radial + 2.0 * x * x * d_radial_d_r2 + 2.0 * p1 * y + 6.0 * p2 * x;
    jacobian(0, 1) = 2.0 * x * y * d_radial_d_r2 + 2.0 * p1 * x + 2.0 * p2 * y;
    jacobian(1, 0) = jacobian(0, 1);
    jacobian(1, 1) = radial + 2.0 * y * y * d_radial_d_r2 + 6.0 * p1 * y + 2.0 * p2 * x;
    if (!NewtonStep(jacobian, residual, &p)) break;
  }
  return p;
}

// Newton's method on DistortModified(p) = distorted, with a central-difference Jacobian
// (the modified model's analytic one is long and used only on a few real devices).
Eigen::Vector2d UndistortModified(const std::array<double, kNumDistortion>& d,
                                  const Eigen::Vector2d& distorted) {
  auto f = [&](const Eigen::Vector2d& p) {
    Eigen::Vector2d out;
    DistortModified(d.data(), p.x(), p.y(), &out.x(), &out.y());
    return out;
  };
  Eigen::Vector2d p = distorted;
  constexpr double kH = 1e-7;
  for (int iteration = 0; iteration < 50; ++iteration) {
    const Eigen::Vector2d residual = f(p) - distorted;
    Eigen::Matrix2d jacobian;
    jacobian.col(0) = (f(p + Eigen::Vector2d(kH, 0)) - f(p - Eigen::Vector2d(kH, 0))) / (2 * kH);
    jacobian.col(1) = (f(p + Eigen::Vector2d(0, kH)) - f(p - Eigen::Vector2d(0, kH))) / (2 * kH);
    if (!NewtonStep(jacobian, residual, &p)) break;
  }
  return p;
}

}  // namespace

std::string PinholeCamera::Validate() const {
  std::ostringstream out;
  if (width <= 0 || height <= 0) {
    out << "width and height must be positive, got " << width << "x" << height;
  } else if (!(std::isfinite(fx) && fx > 0)) {
    out << "fx must be a positive finite number, got " << fx;
  } else if (!(std::isfinite(fy) && fy > 0)) {
    out << "fy must be a positive finite number, got " << fy;
  } else if (!std::isfinite(cx) || !std::isfinite(cy)) {
    out << "cx and cy must be finite, got " << cx << ", " << cy;
  } else {
    for (size_t i = 0; i < distortion.size(); ++i) {
      if (!std::isfinite(distortion[i])) {
        out << "distortion[" << i << "] must be finite, got " << distortion[i];
        break;
      }
    }
  }
  return out.str();
}

void PinholeCamera::Check() const {
  const std::string problem = Validate();
  THROW_CHECK_MSG(problem.empty(), problem);
}

bool PinholeCamera::HasDistortion() const {
  for (double d : distortion) {
    if (d != 0.0) return true;
  }
  return false;
}

bool PinholeCamera::IsRational() const {
  return distortion[5] != 0.0 || distortion[6] != 0.0 || distortion[7] != 0.0;
}

bool PinholeCamera::IsOpenCvModel() const {
  return distortion_model == DistortionModel::kBrownConrady ||
         (distortion_model == DistortionModel::kModifiedBrownConrady && distortion[2] == 0.0 &&
          distortion[3] == 0.0);
}

std::vector<double> PinholeCamera::OpenCvDistortion() const {
  THROW_CHECK_MSG(IsOpenCvModel(), "OpenCV has no " << DistortionModelName(distortion_model)
                                                    << " model with these coefficients");
  return std::vector<double>(distortion.begin(), distortion.begin() + (IsRational() ? 8 : 5));
}

Eigen::Matrix3d PinholeCamera::K() const {
  Eigen::Matrix3d k;
  k << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  return k;
}

Eigen::Vector2d PinholeCamera::Distort(const Eigen::Vector2d& normalized) const {
  Eigen::Vector2d out;
  if (!HasDistortion()) return normalized;
  DistortWithModel(distortion_model, distortion.data(), normalized.x(), normalized.y(), &out.x(),
                   &out.y());
  return out;
}

Eigen::Vector2d PinholeCamera::Undistort(const Eigen::Vector2d& distorted) const {
  if (!HasDistortion()) return distorted;
  if (distortion_model == DistortionModel::kInverseBrownConrady) {
    // The polynomial itself maps distorted -> undistorted.
    Eigen::Vector2d out;
    DistortNormalized(distortion.data(), distorted.x(), distorted.y(), &out.x(), &out.y());
    return out;
  }
  if (distortion_model == DistortionModel::kModifiedBrownConrady) {
    return UndistortModified(distortion, distorted);
  }
  return UndistortBrownConrady(distortion, distorted);
}

bool PinholeCamera::ProjectUndistorted(const Eigen::Vector3d& point_in_camera,
                                       Eigen::Vector2d* pixel) const {
  if (!(point_in_camera.z() > 0.0)) return false;
  const double inv_z = 1.0 / point_in_camera.z();
  *pixel =
      Eigen::Vector2d(fx * point_in_camera.x() * inv_z + cx, fy * point_in_camera.y() * inv_z + cy);
  return true;
}

bool PinholeCamera::Project(const Eigen::Vector3d& point_in_camera, Eigen::Vector2d* pixel) const {
  if (!(point_in_camera.z() > 0.0)) return false;
  const Eigen::Vector2d normalized = point_in_camera.head<2>() / point_in_camera.z();
  const Eigen::Vector2d distorted = Distort(normalized);
  *pixel = Eigen::Vector2d(fx * distorted.x() + cx, fy * distorted.y() + cy);
  return true;
}

Eigen::Vector3d PinholeCamera::UnprojectUndistorted(const Eigen::Vector2d& pixel,
                                                    double depth_m) const {
  return Eigen::Vector3d((pixel.x() - cx) / fx * depth_m, (pixel.y() - cy) / fy * depth_m, depth_m);
}

Eigen::Vector3d PinholeCamera::Unproject(const Eigen::Vector2d& pixel, double depth_m) const {
  const Eigen::Vector2d distorted((pixel.x() - cx) / fx, (pixel.y() - cy) / fy);
  const Eigen::Vector2d normalized = Undistort(distorted);
  return Eigen::Vector3d(normalized.x() * depth_m, normalized.y() * depth_m, depth_m);
}

bool PinholeCamera::IsInImage(const Eigen::Vector2d& pixel) const {
  return pixel.x() >= -0.5 && pixel.x() < width - 0.5 && pixel.y() >= -0.5 &&
         pixel.y() < height - 0.5;
}

PinholeCamera PinholeCamera::Rescaled(int new_width, int new_height) const {
  THROW_CHECK_GT(new_width, 0);
  THROW_CHECK_GT(new_height, 0);
  const double sx = static_cast<double>(new_width) / width;
  const double sy = static_cast<double>(new_height) / height;
  PinholeCamera out = *this;
  out.width = new_width;
  out.height = new_height;
  out.fx = fx * sx;
  out.fy = fy * sy;
  // The pixel edge at -0.5 stays at -0.5: (c + 0.5) scales, then shift back.
  out.cx = (cx + 0.5) * sx - 0.5;
  out.cy = (cy + 0.5) * sy - 0.5;
  return out;
}

bool PinholeCamera::operator==(const PinholeCamera& other) const {
  return width == other.width && height == other.height && fx == other.fx && fy == other.fy &&
         cx == other.cx && cy == other.cy && distortion == other.distortion &&
         (distortion_model == other.distortion_model || !HasDistortion());
}

std::ostream& operator<<(std::ostream& out, const PinholeCamera& camera) {
  out << camera.width << "x" << camera.height << " fx=" << camera.fx << " fy=" << camera.fy
      << " cx=" << camera.cx << " cy=" << camera.cy;
  if (camera.HasDistortion()) {
    out << " k1=" << camera.distortion[0] << " k2=" << camera.distortion[1]
        << " p1=" << camera.distortion[2] << " p2=" << camera.distortion[3]
        << " k3=" << camera.distortion[4];
    if (camera.IsRational()) {
      out << " k4=" << camera.distortion[5] << " k5=" << camera.distortion[6]
          << " k6=" << camera.distortion[7];
    }
    if (camera.distortion_model != DistortionModel::kBrownConrady) {
      out << " (" << DistortionModelName(camera.distortion_model) << ")";
    }
  }
  return out;
}

}  // namespace pairdepth
