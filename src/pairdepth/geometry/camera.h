#pragma once
// Pinhole camera with Brown–Conrady lens distortion: OpenCV's 5-parameter model, its
// 8-parameter rational model (Azure Kinect / Orbbec Femto, ROS `rational_polynomial`),
// librealsense's "modified" model, and the inverse model (the polynomial maps distorted to
// undistorted coordinates).
//
// Conventions (the same as OpenCV's, so intrinsics from any calibration tool drop in):
//  - Camera frame: x right, y down, z forward (optical axis), metres.
//  - Pixel coordinates: the centre of the top-left pixel is (0, 0); pixel (u, v) covers
//    [u - 0.5, u + 0.5) x [v - 0.5, v + 0.5).
//  - Depth is the z coordinate of a point in the camera frame (not the ray length).
//  - distortion = {k1, k2, p1, p2, k3, k4, k5, k6} (OpenCV's order) applied to normalised
//    coordinates (x/z, y/z); k4..k6 = 0 is the 5-parameter model exactly:
//      radial = (1 + k1 r² + k2 r⁴ + k3 r⁶) / (1 + k4 r² + k5 r⁴ + k6 r⁶)
//      x_d = x·radial + 2 p1 x y + p2 (r² + 2x²),  y_d = y·radial + p1 (r² + 2y²) + 2 p2 x y
//  - distortion_model kBrownConrady: undistorted -> distorted by that polynomial (OpenCV,
//    Azure Kinect, ROS plumb_bob / rational_polynomial, RealSense "Brown-Conrady").
//    kModifiedBrownConrady: librealsense's projection (rsutil.h) of streams reporting
//    "Modified Brown Conrady" and, since librealsense 2.45, "Inverse Brown Conrady": the
//    tangential terms act on the radially distorted point (x' = x·radial, y' = y·radial;
//    x_d = x' + 2 p1 x' y' + p2 (r² + 2x'²), y_d = y' + 2 p2 x' y' + p1 (r² + 2y'²), r² of
//    the undistorted point; k4..k6 unused). With p1 = p2 = 0 it is kBrownConrady.
//    kInverseBrownConrady: the polynomial maps distorted -> undistorted (what older
//    librealsense deprojection did with "Inverse Brown Conrady"; calibration tools that
//    fit the undistortion map), so projecting a point inverts it by Newton's method.

#include <Eigen/Core>
#include <array>
#include <iosfwd>
#include <string>
#include <vector>

namespace pairdepth {

inline constexpr int kNumDistortion = 8;

enum class DistortionModel { kBrownConrady, kModifiedBrownConrady, kInverseBrownConrady };
// "brown_conrady" / "modified_brown_conrady" / "inverse_brown_conrady" (recording.json's
// distortion_model).
std::string DistortionModelName(DistortionModel model);
// Empty optional-like: returns false for an unknown name.
bool ParseDistortionModel(const std::string& name, DistortionModel* model);

// Applies the Brown–Conrady polynomial (rational form, 8 coefficients) to normalised image
// coordinates (x, y). Templated so that solvers (Ceres) can differentiate through it. With
// k4..k6 zero the denominator is exactly 1 (the 5-parameter model, bit for bit).
template <typename T>
void DistortNormalized(const double* distortion, const T& x, const T& y, T* x_distorted,
                       T* y_distorted) {
  const double k1 = distortion[0], k2 = distortion[1], p1 = distortion[2], p2 = distortion[3],
               k3 = distortion[4], k4 = distortion[5], k5 = distortion[6], k6 = distortion[7];
  const T r2 = x * x + y * y;
  T radial = T(1.0) + r2 * (k1 + r2 * (k2 + r2 * k3));
  if (k4 != 0.0 || k5 != 0.0 || k6 != 0.0) radial /= T(1.0) + r2 * (k4 + r2 * (k5 + r2 * k6));
  *x_distorted = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
  *y_distorted = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
}

// Solves DistortNormalized(p) = (xd, yd) for p by Newton's method (a forward-difference
// Jacobian; a fixed 12 steps so that Ceres' derivatives flow through the iteration; from
// the start p = (xd, yd) it reaches 1e-12 within a real lens's field in 4-6 steps). Used to
// project through an inverse model.
template <typename T>
void InvertDistortion(const double* distortion, const T& xd, const T& yd, T* x, T* y) {
  T px = xd, py = yd;
  const double h = 1e-7;  // forward differences on the polynomial's value, in double steps
  for (int iteration = 0; iteration < 12; ++iteration) {
    T fx, fy, fxh, fyh, fxv, fyv;
    DistortNormalized(distortion, px, py, &fx, &fy);
    DistortNormalized(distortion, px + T(h), py, &fxh, &fyh);
    DistortNormalized(distortion, px, py + T(h), &fxv, &fyv);
    const T a = (fxh - fx) / h, b = (fxv - fx) / h, c = (fyh - fy) / h, d = (fyv - fy) / h;
    const T det = a * d - b * c;
    const T rx = fx - xd, ry = fy - yd;
    px -= (d * rx - b * ry) / det;
    py -= (a * ry - c * rx) / det;
  }
  *x = px;
  *y = py;
}

// librealsense's modified Brown–Conrady (see above), templated.
template <typename T>
void DistortModified(const double* distortion, const T& x, const T& y, T* x_distorted,
                     T* y_distorted) {
  const double k1 = distortion[0], k2 = distortion[1], p1 = distortion[2], p2 = distortion[3],
               k3 = distortion[4];
  const T r2 = x * x + y * y;
  const T radial = T(1.0) + r2 * (k1 + r2 * (k2 + r2 * k3));
  const T xr = x * radial, yr = y * radial;
  *x_distorted = xr + 2.0 * p1 * xr * yr + p2 * (r2 + 2.0 * xr * xr);
  *y_distorted = yr + 2.0 * p2 * xr * yr + p1 * (r2 + 2.0 * yr * yr);
}

// Normalised undistorted (x, y) -> normalised distorted, for any model (templated).
template <typename T>
void DistortWithModel(DistortionModel model, const double* distortion, const T& x, const T& y,
                      T* x_distorted, T* y_distorted) {
  if (model == DistortionModel::kBrownConrady) {
    DistortNormalized(distortion, x, y, x_distorted, y_distorted);
  } else if (model == DistortionModel::kModifiedBrownConrady) {
    DistortModified(distortion, x, y, x_distorted, y_distorted);
  } else {
    InvertDistortion(distortion, x, y, x_distorted, y_distorted);
  }
}

struct PinholeCamera {
  int width = 0;
  int height = 0;
  double fx = 0.0;
  double fy = 0.0;
  double cx = 0.0;
  double cy = 0.0;
  std::array<double, kNumDistortion> distortion{};  // k1, k2, p1, p2, k3, k4, k5, k6
  DistortionModel distortion_model = DistortionModel::kBrownConrady;

  // An undistorted camera.
  static PinholeCamera FromIntrinsics(int width, int height, double fx, double fy, double cx,
                                      double cy);

  // Throws CheckError naming the first bad field (non-positive size or focal length,
  // non-finite value).
  void Check() const;
  // Empty if valid, else a user-facing description of the first bad field.
  std::string Validate() const;

  bool HasDistortion() const;
  // Whether k4..k6 are used (the 8-coefficient rational model).
  bool IsRational() const;
  // Whether OpenCV's model is this camera's (the forward model, or the modified one with no
  // tangential terms, which is the same function).
  bool IsOpenCvModel() const;
  // The coefficients as OpenCV takes them (5, or 8 when rational). CheckError unless
  // IsOpenCvModel().
  std::vector<double> OpenCvDistortion() const;
  Eigen::Matrix3d K() const;

  // Normalised (x/z, y/z) -> distorted normalised coordinates.
  Eigen::Vector2d Distort(const Eigen::Vector2d& normalized) const;
  // Inverse of Distort by Newton's method (converges to 1e-12 inside the image for the
  // distortions of real lenses). Returns the input unchanged when there is no distortion.
  Eigen::Vector2d Undistort(const Eigen::Vector2d& distorted) const;

  // Point in the camera frame -> pixel, with distortion. Returns false (and leaves *pixel
  // untouched) for points at or behind the camera (z <= 0). Does not test the image bounds.
  bool Project(const Eigen::Vector3d& point_in_camera, Eigen::Vector2d* pixel) const;
  // The same without distortion (the ideal pinhole).
  bool ProjectUndistorted(const Eigen::Vector3d& point_in_camera, Eigen::Vector2d* pixel) const;

  // Pixel + depth (z, metres) -> point in the camera frame, undoing distortion.
  Eigen::Vector3d Unproject(const Eigen::Vector2d& pixel, double depth_m) const;
  // The same for an undistorted pixel.
  Eigen::Vector3d UnprojectUndistorted(const Eigen::Vector2d& pixel, double depth_m) const;

  // Whether the pixel lies on the image: u in [-0.5, width - 0.5), v likewise.
  bool IsInImage(const Eigen::Vector2d& pixel) const;

  // The same camera at another resolution (a resize of the whole image): focal lengths
  // scale with the size and the principal point keeps its place on the sensor under the
  // pixel-centre convention. Distortion, defined on normalised coordinates, is unchanged.
  PinholeCamera Rescaled(int new_width, int new_height) const;

  bool operator==(const PinholeCamera& other) const;
  bool operator!=(const PinholeCamera& other) const { return !(*this == other); }
};

std::ostream& operator<<(std::ostream& out, const PinholeCamera& camera);

}  // namespace pairdepth
