#include "pairdepth/align/extrinsic.h"

#include <ceres/ceres.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

#include "pairdepth/util/check.h"
#include "pairdepth/util/parallel.h"

namespace pairdepth {

Correspondence Correspondence::Static(const Eigen::Vector2d& lq_pixel,
                                      const Eigen::Vector3d& hq_point, int frame) {
  Correspondence c;
  c.lq_pixel = lq_pixel;
  c.hq_point0 = hq_point;
  c.hq_point1 = hq_point;
  c.frame = frame;
  return c;
}

double Correspondence::Alpha(double time_offset_s) const {
  return (lq_time_s - time_offset_s - hq_time0_s) / (hq_time1_s - hq_time0_s);
}

Eigen::Vector3d Correspondence::PointAt(double time_offset_s) const {
  return hq_point0 + Alpha(time_offset_s) * (hq_point1 - hq_point0);
}

namespace {

// Residual of one correspondence (pixels / robust scale), parameters: quaternion (x, y, z,
// w as Eigen stores it), translation, Δ, and optionally the frame's time error.
struct ReprojectionCost {
  ReprojectionCost(const Correspondence& c, const LqProjection& lq, double inv_scale)
      : c(c), lq(lq), inv_scale(inv_scale) {}

  template <typename T>
  bool operator()(const T* q, const T* t, const T* offset, T* residual) const {
    const T zero(0.0);
    return (*this)(q, t, offset, &zero, residual);
  }

  // With the frame's own time error.
  template <typename T>
  bool operator()(const T* q, const T* t, const T* offset, const T* frame_error,
                  T* residual) const {
    const Eigen::Map<const Eigen::Quaternion<T>> rotation(q);
    const T alpha = (T(c.lq_time_s) - offset[0] - frame_error[0] - T(c.hq_time0_s)) /
                    T(c.hq_time1_s - c.hq_time0_s);
    const Eigen::Matrix<T, 3, 1> p0 = c.hq_point0.cast<T>();
    const Eigen::Matrix<T, 3, 1> p = p0 + alpha * (c.hq_point1.cast<T>() - p0);
    const Eigen::Matrix<T, 3, 1> in_lq = rotation * p + Eigen::Map<const Eigen::Matrix<T, 3, 1>>(t);
    const Eigen::Matrix<T, 3, 1> x =
        lq.color_from_depth.rotation.cast<T>() * in_lq + lq.color_from_depth.translation.cast<T>();
    if (x.z() <= T(1e-6)) {
      residual[0] = residual[1] = T(1e3);
      return true;
    }
    T xd, yd;
    DistortNormalized(lq.color_camera.distortion.data(), x.x() / x.z(), x.y() / x.z(), &xd, &yd);
    residual[0] =
        (T(lq.color_camera.fx) * xd + T(lq.color_camera.cx) - T(c.lq_pixel.x())) * T(inv_scale);
    residual[1] =
        (T(lq.color_camera.fy) * yd + T(lq.color_camera.cy) - T(c.lq_pixel.y())) * T(inv_scale);
    return true;
  }

  const Correspondence& c;
  const LqProjection& lq;
  double inv_scale;
};

// Zero-mean prior on a frame's time error.
struct FrameTimePrior {
  template <typename T>
  bool operator()(const T* error, T* residual) const {
    residual[0] = error[0] * T(inv_sigma);
    return true;
  }
  double inv_sigma;
};

double Median(std::vector<double> values) {
  if (values.empty()) return 0.0;
  const size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + mid, values.end());
  return values[mid];
}

}  // namespace

double ReprojectionErrorPx(const Correspondence& c, const LqProjection& lq,
                           const Rigid3d& lq_from_hq, double time_offset_s) {
  const Eigen::Vector3d x = lq.color_from_depth * (lq_from_hq * c.PointAt(time_offset_s));
  Eigen::Vector2d pixel;
  if (!lq.color_camera.Project(x, &pixel)) return std::numeric_limits<double>::infinity();
  return (pixel - c.lq_pixel).norm();
}

bool EstimateExtrinsicRansac(const std::vector<Correspondence>& correspondences,
                             const LqProjection& lq, double threshold_px, int min_inliers,
                             RansacResult* result) {
  if (correspondences.size() < 6 || static_cast<int>(correspondences.size()) < min_inliers) {
    return false;
  }
  // PnP in the LQ colour camera, then moved to the LQ depth camera.
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  object.reserve(correspondences.size());
  image.reserve(correspondences.size());
  for (const Correspondence& c : correspondences) {
    object.emplace_back(c.hq_point0.x(), c.hq_point0.y(), c.hq_point0.z());
    image.emplace_back(c.lq_pixel.x(), c.lq_pixel.y());
  }
  const PinholeCamera& cam = lq.color_camera;
  const cv::Matx33d k(cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1);
  const std::vector<double> distortion(cam.distortion.begin(), cam.distortion.end());
  cv::Mat rvec, tvec;
  std::vector<int> inliers;
  const bool ok =
      cv::solvePnPRansac(object, image, k, distortion, rvec, tvec, false, 2000,
                         static_cast<float>(threshold_px), 0.999, inliers, cv::SOLVEPNP_EPNP);
  if (!ok || static_cast<int>(inliers.size()) < std::max(min_inliers, 6)) return false;
  // Polish on the inliers (Levenberg–Marquardt inside OpenCV).
  std::vector<cv::Point3d> object_in;
  std::vector<cv::Point2d> image_in;
  for (int i : inliers) {
    object_in.push_back(object[i]);
    image_in.push_back(image[i]);
  }
  cv::solvePnPRefineLM(object_in, image_in, k, distortion, rvec, tvec);
  cv::Matx33d r;
  cv::Rodrigues(rvec, r);
  Eigen::Matrix3d rotation;
  cv::cv2eigen(cv::Mat(r), rotation);
  const Rigid3d color_from_hq(
      Eigen::Quaterniond(rotation),
      Eigen::Vector3d(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2)));
  result->lq_from_hq = lq.color_from_depth.Inverse() * color_from_hq;
  result->inliers = std::move(inliers);
  return true;
}

RefineResult RefineExtrinsic(const std::vector<Correspondence>& correspondences,
                             const LqProjection& lq, const Rigid3d& initial_lq_from_hq,
                             double initial_time_offset_s, const RefineOptions& options) {
  THROW_CHECK_GT(options.robust_scale_px, 0.0);
  RefineResult result;
  result.lq_from_hq = initial_lq_from_hq;
  result.time_offset_s = initial_time_offset_s;
  if (correspondences.empty()) return result;

  Eigen::Quaterniond q = initial_lq_from_hq.rotation.normalized();
  Eigen::Vector3d t = initial_lq_from_hq.translation;
  double offset = initial_time_offset_s;

  ceres::Problem::Options problem_options;
  problem_options.cost_function_ownership = ceres::TAKE_OWNERSHIP;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  ceres::CauchyLoss loss(1.0);  // residuals are already divided by the robust scale
  const double inv_scale = 1.0 / options.robust_scale_px;
  const bool per_frame = options.frame_time_jitter_s > 0.0 && options.refine_time_offset;
  std::map<int, double> frame_errors;  // stable addresses for Ceres
  for (const Correspondence& c : correspondences) {
    if (per_frame) {
      double* error = &frame_errors[c.frame];
      auto* cost = new ceres::AutoDiffCostFunction<ReprojectionCost, 2, 4, 3, 1, 1>(
          new ReprojectionCost(c, lq, inv_scale));
      problem.AddResidualBlock(cost, &loss, q.coeffs().data(), t.data(), &offset, error);
    } else {
      auto* cost = new ceres::AutoDiffCostFunction<ReprojectionCost, 2, 4, 3, 1>(
          new ReprojectionCost(c, lq, inv_scale));
      problem.AddResidualBlock(cost, &loss, q.coeffs().data(), t.data(), &offset);
    }
  }
  for (auto& [frame, error] : frame_errors) {
    (void)frame;
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<FrameTimePrior, 1, 1>(
                                 new FrameTimePrior{1.0 / options.frame_time_jitter_s}),
                             nullptr, &error);
  }
  problem.SetManifold(q.coeffs().data(), new ceres::EigenQuaternionManifold);
  if (!options.refine_time_offset) problem.SetParameterBlockConstant(&offset);

  ceres::Solver::Options solver_options;
  // Every residual touches 7–9 of the 8 + frames parameters, so the Jacobian is sparse:
  // the normal equations J'J cost ~64 flops per residual, where DENSE_QR factored the
  // dense (2 × correspondences) × (8 + frames) Jacobian, ~3 GFLOP per iteration for the
  // 46 000 correspondences of a well-textured pair (its solves took 36 of that pair's
  // 110 CPU seconds; now 4).
#if defined(CERES_NO_SPARSE)
  solver_options.linear_solver_type = ceres::DENSE_QR;
#else
  solver_options.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
#endif
  solver_options.max_num_iterations = options.max_iterations;
  solver_options.function_tolerance = 1e-10;
  solver_options.parameter_tolerance = 1e-10;
  solver_options.num_threads = std::max(1, GetNumThreads());  // residual evaluation
  solver_options.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, &problem, &summary);

  result.lq_from_hq = Rigid3d(q, t);
  result.time_offset_s = offset;
  result.iterations = static_cast<int>(summary.iterations.size());
  result.initial_cost = summary.initial_cost;
  result.final_cost = summary.final_cost;

  if (options.compute_covariance) {
    // Residuals were scaled by 1/robust_scale, i.e. assumed σ = robust_scale px; rescale
    // by the spread actually seen (1.4826 · median absolute residual of the inliers).
    std::vector<double> errors;
    errors.reserve(correspondences.size());
    for (const Correspondence& c : correspondences) {
      const double e = ReprojectionErrorPx(c, lq, result.lq_from_hq, offset);
      if (e < 3.0 * options.robust_scale_px) errors.push_back(e);
    }
    const double sigma_px = std::max(1e-3, 1.4826 * Median(errors) / std::sqrt(2.0));
    const double variance_scale = (sigma_px * sigma_px) * inv_scale * inv_scale;
    ceres::Covariance::Options covariance_options;
    // Rank-deficient (e.g. Δ when nothing moves) fails instead of returning a
    // pseudo-inverse that would call the undetermined direction certain: SPARSE_QR is
    // rank-revealing and fails then, as DENSE_SVD does with null_space_rank 0 (which
    // decomposes the dense Jacobian, seconds for tens of thousands of residuals).
#if defined(CERES_NO_SPARSE)
    covariance_options.algorithm_type = ceres::DENSE_SVD;
    covariance_options.null_space_rank = 0;
#else
    covariance_options.algorithm_type = ceres::SPARSE_QR;
#endif
    covariance_options.num_threads = std::max(1, GetNumThreads());
    ceres::Covariance covariance(covariance_options);
    std::vector<std::pair<const double*, const double*>> blocks = {
        {q.coeffs().data(), q.coeffs().data()}, {t.data(), t.data()}};
    if (options.refine_time_offset) blocks.emplace_back(&offset, &offset);
    if (covariance.Compute(blocks, &problem)) {
      double qq[3 * 3], tt[3 * 3], oo = 0.0;
      covariance.GetCovarianceBlockInTangentSpace(q.coeffs().data(), q.coeffs().data(), qq);
      covariance.GetCovarianceBlock(t.data(), t.data(), tt);
      if (options.refine_time_offset) covariance.GetCovarianceBlock(&offset, &offset, &oo);
      // Ceres's quaternion manifold: x ⊞ δ = [cos|δ|, sin|δ| δ/|δ|] ⊗ x, a rotation by
      // 2|δ|, so the angle's σ is twice the tangent's.
      const double rotation_var = qq[0] + qq[4] + qq[8];
      result.rotation_std_deg =
          2.0 * std::sqrt(std::max(0.0, rotation_var * variance_scale)) * 180.0 / M_PI;
      result.translation_std_m = std::sqrt(std::max(0.0, (tt[0] + tt[4] + tt[8]) * variance_scale));
      // With per-frame time errors the offset's variance is dominated by their priors,
      // which are in seconds, not pixels: no pixel rescaling then.
      result.time_offset_std_s = std::sqrt(std::max(0.0, oo * (per_frame ? 1.0 : variance_scale)));
      result.covariance_ok = true;
    }
  }
  return result;
}

}  // namespace pairdepth
