#include "pairdepth/align/extrinsic.h"

#include <ceres/ceres.h>
#include <spdlog/spdlog.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

#include "pairdepth/util/check.h"
#include "pairdepth/util/parallel.h"
#include "pairdepth/util/stats.h"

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
  if (!quadratic) return hq_point0 + Alpha(time_offset_s) * (hq_point1 - hq_point0);
  return InterpolatePath<double>(lq_time_s - time_offset_s, hq_time0_s, hq_time1_s, hq_time2_s,
                                 hq_point0, hq_point1, hq_point2, true);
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

  // With the LQ frame's own time error.
  template <typename T>
  bool operator()(const T* q, const T* t, const T* offset, const T* frame_error,
                  T* residual) const {
    const T zero(0.0);
    return Evaluate(q, t, offset, frame_error, &zero, &zero, residual);
  }

  // With the HQ frames' time errors: (HQ frame 0's, HQ frame 1's), or (LQ frame's,
  // HQ frame 0's, HQ frame 1's).
  template <typename T>
  bool operator()(const T* q, const T* t, const T* offset, const T* e_a, const T* e_b,
                  T* residual) const {
    const T zero(0.0);
    return Evaluate(q, t, offset, &zero, e_a, e_b, residual);
  }
  template <typename T>
  bool operator()(const T* q, const T* t, const T* offset, const T* e_lq, const T* e_hq0,
                  const T* e_hq1, T* residual) const {
    return Evaluate(q, t, offset, e_lq, e_hq0, e_hq1, residual);
  }

  // Each timestamp is the true instant plus its error: the LQ instant t_lq − e_lq is
  // placed between the HQ instants t_hq0 − e_hq0 and t_hq1 − e_hq1 (and on the parabola
  // through t_hq2 − e_hq2 too, for a quadratic correspondence).
  template <typename T>
  bool Evaluate(const T* q, const T* t, const T* offset, const T* e_lq, const T* e_hq0,
                const T* e_hq1, T* residual) const {
    const T zero(0.0);
    return Evaluate(q, t, offset, e_lq, e_hq0, e_hq1, &zero, residual);
  }
  template <typename T>
  bool Evaluate(const T* q, const T* t, const T* offset, const T* e_lq, const T* e_hq0,
                const T* e_hq1, const T* e_hq2, T* residual) const {
    const Eigen::Map<const Eigen::Quaternion<T>> rotation(q);
    const T h0 = T(c.hq_time0_s) - e_hq0[0];
    const T h1 = T(c.hq_time1_s) - e_hq1[0];
    const T h2 = T(c.hq_time2_s) - e_hq2[0];
    const T tau = T(c.lq_time_s) - offset[0] - e_lq[0];
    const Eigen::Matrix<T, 3, 1> p =
        InterpolatePath<T>(tau, h0, h1, h2, c.hq_point0.cast<T>(), c.hq_point1.cast<T>(),
                           c.hq_point2.cast<T>(), c.quadratic);
    const Eigen::Matrix<T, 3, 1> in_lq = rotation * p + Eigen::Map<const Eigen::Matrix<T, 3, 1>>(t);
    const Eigen::Matrix<T, 3, 1> x =
        lq.color_from_depth.rotation.cast<T>() * in_lq + lq.color_from_depth.translation.cast<T>();
    if (x.z() <= T(1e-6)) {
      residual[0] = residual[1] = T(1e3);
      return true;
    }
    T xd, yd;
    DistortWithModel(lq.color_camera.distortion_model, lq.color_camera.distortion.data(),
                     x.x() / x.z(), x.y() / x.z(), &xd, &yd);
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

// A quadratic correspondence with the HQ frames' time errors: (HQ frame 0's, 1's, 2's), or
// (LQ frame's, HQ 0's, 1's, 2's). Without them it is a ReprojectionCost (whose Evaluate
// reads the third point whenever the correspondence has one).
struct QuadraticReprojectionCost {
  template <typename T>
  bool operator()(const T* q, const T* t, const T* offset, const T* e_hq0, const T* e_hq1,
                  const T* e_hq2, T* residual) const {
    const T zero(0.0);
    return cost.Evaluate(q, t, offset, &zero, e_hq0, e_hq1, e_hq2, residual);
  }
  template <typename T>
  bool operator()(const T* q, const T* t, const T* offset, const T* e_lq, const T* e_hq0,
                  const T* e_hq1, const T* e_hq2, T* residual) const {
    return cost.Evaluate(q, t, offset, e_lq, e_hq0, e_hq1, e_hq2, residual);
  }
  ReprojectionCost cost;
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
  const PinholeCamera& cam = lq.color_camera;
  // OpenCV takes the forward model (5 or 8 coefficients); for the models it lacks the
  // pixels are undistorted here and OpenCV sees an ideal pinhole.
  const bool inverse = !cam.IsOpenCvModel();
  for (const Correspondence& c : correspondences) {
    object.emplace_back(c.hq_point0.x(), c.hq_point0.y(), c.hq_point0.z());
    if (inverse) {
      const Eigen::Vector2d n = cam.Undistort(
          Eigen::Vector2d((c.lq_pixel.x() - cam.cx) / cam.fx, (c.lq_pixel.y() - cam.cy) / cam.fy));
      image.emplace_back(cam.fx * n.x() + cam.cx, cam.fy * n.y() + cam.cy);
    } else {
      image.emplace_back(c.lq_pixel.x(), c.lq_pixel.y());
    }
  }
  const cv::Matx33d k(cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1);
  const std::vector<double> distortion =
      inverse ? std::vector<double>(5, 0.0) : cam.OpenCvDistortion();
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
  TakeCorrespondences take;
  take.correspondences = correspondences;
  take.projection = lq;
  take.time_offset_s = initial_time_offset_s;
  take.refine_time_offset = options.refine_time_offset;
  const RigRefineResult rig = RefineRig({take}, initial_lq_from_hq, options);
  RefineResult result;
  result.lq_from_hq = rig.lq_from_hq;
  result.time_offset_s = rig.time_offset_s[0];
  result.time_offset_std_s = rig.time_offset_std_s[0];
  result.rotation_std_deg = rig.rotation_std_deg;
  result.translation_std_m = rig.translation_std_m;
  result.covariance_ok = rig.covariance_ok;
  result.rotation_translation_correlation = rig.rotation_translation_correlation;
  result.iterations = rig.iterations;
  result.initial_cost = rig.initial_cost;
  result.final_cost = rig.final_cost;
  return result;
}

namespace {

// Largest canonical correlation of the two 3-vectors of a 6×6 covariance [A B; B' C]:
// sqrt of the largest eigenvalue of A^-1/2 B C^-1 B' A^-1/2.
double CanonicalCorrelation(const Eigen::Matrix<double, 6, 6>& cov) {
  const Eigen::Matrix3d a = cov.topLeftCorner<3, 3>();
  const Eigen::Matrix3d b = cov.topRightCorner<3, 3>();
  const Eigen::Matrix3d c = cov.bottomRightCorner<3, 3>();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> ea(a);
  if (ea.eigenvalues().minCoeff() <= 0.0) return 1.0;
  const Eigen::Matrix3d a_inv_sqrt = ea.operatorInverseSqrt();
  const Eigen::LDLT<Eigen::Matrix3d> c_ldlt(c);
  if (c_ldlt.info() != Eigen::Success) return 1.0;
  const Eigen::Matrix3d m = a_inv_sqrt * b * c_ldlt.solve(b.transpose()) * a_inv_sqrt;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> em(0.5 * (m + m.transpose()));
  return std::sqrt(std::clamp(em.eigenvalues().maxCoeff(), 0.0, 1.0));
}

}  // namespace

namespace {

// What Ceres solves for, at addresses that stay put while the problem refers to them.
struct RigParameters {
  Eigen::Quaterniond q;         // lq_from_hq's rotation
  Eigen::Vector3d t;            // and translation
  std::vector<double> offsets;  // Δ per take
  // A time error per (take, LQ frame) and per (take, HQ frame), when jitter is modelled.
  std::map<std::pair<size_t, int>, double> lq_errors, hq_errors;
  std::vector<bool> take_refines;  // Δ of take k is solved
};

// The reprojection residuals of take k (with the frames' time errors the options call for)
// into `problem`; Δ of the take is held when it is not solved.
void AddTakeResiduals(const TakeCorrespondences& take, size_t k, const RefineOptions& options,
                      ceres::LossFunction* loss, RigParameters* p, ceres::Problem* problem) {
  const double inv_scale = 1.0 / options.robust_scale_px;
  const bool refine_offset = options.refine_time_offset && take.refine_time_offset;
  p->take_refines[k] = refine_offset && !take.correspondences.empty();
  // Frames' timestamp errors whether or not Δ is solved: with Δ given (synchronised
  // sensors) each frame is still stamped with noise, and moving points must not pull
  // the extrinsic to absorb it. Nothing needs them when neither Δ nor the extrinsic is
  // solved.
  const bool timing = refine_offset || options.refine_extrinsic;
  const bool per_frame = options.frame_time_jitter_s > 0.0 && timing;
  const bool per_hq_frame = options.hq_frame_time_jitter_s > 0.0 && timing;
  double* q = p->q.coeffs().data();
  double* t = p->t.data();
  double* offset = &p->offsets[k];
  for (const Correspondence& c : take.correspondences) {
    const bool hq_errors_here =
        per_hq_frame && c.hq_frame0 >= 0 && c.hq_frame1 >= 0 && c.hq_frame0 != c.hq_frame1;
    if (hq_errors_here && c.quadratic && c.hq_frame2 >= 0) {
      auto* functor =
          new QuadraticReprojectionCost{ReprojectionCost(c, take.projection, inv_scale)};
      double* e0 = &p->hq_errors[{k, c.hq_frame0}];
      double* e1 = &p->hq_errors[{k, c.hq_frame1}];
      double* e2 = &p->hq_errors[{k, c.hq_frame2}];
      if (per_frame) {
        problem->AddResidualBlock(
            new ceres::AutoDiffCostFunction<QuadraticReprojectionCost, 2, 4, 3, 1, 1, 1, 1, 1>(
                functor),
            loss, q, t, offset, &p->lq_errors[{k, c.frame}], e0, e1, e2);
      } else {
        problem->AddResidualBlock(
            new ceres::AutoDiffCostFunction<QuadraticReprojectionCost, 2, 4, 3, 1, 1, 1, 1>(
                functor),
            loss, q, t, offset, e0, e1, e2);
      }
      continue;
    }
    auto* functor = new ReprojectionCost(c, take.projection, inv_scale);
    if (hq_errors_here) {
      double* e_lq = per_frame ? &p->lq_errors[{k, c.frame}] : nullptr;
      double* e0 = &p->hq_errors[{k, c.hq_frame0}];
      double* e1 = &p->hq_errors[{k, c.hq_frame1}];
      if (e_lq != nullptr) {
        problem->AddResidualBlock(
            new ceres::AutoDiffCostFunction<ReprojectionCost, 2, 4, 3, 1, 1, 1, 1>(functor), loss,
            q, t, offset, e_lq, e0, e1);
      } else {
        problem->AddResidualBlock(
            new ceres::AutoDiffCostFunction<ReprojectionCost, 2, 4, 3, 1, 1, 1>(functor), loss, q,
            t, offset, e0, e1);
      }
    } else if (per_frame) {
      problem->AddResidualBlock(
          new ceres::AutoDiffCostFunction<ReprojectionCost, 2, 4, 3, 1, 1>(functor), loss, q, t,
          offset, &p->lq_errors[{k, c.frame}]);
    } else {
      problem->AddResidualBlock(
          new ceres::AutoDiffCostFunction<ReprojectionCost, 2, 4, 3, 1>(functor), loss, q, t,
          offset);
    }
  }
  if (!take.correspondences.empty() && !refine_offset) problem->SetParameterBlockConstant(offset);
}

// The zero-mean priors on every frame's time error.
void AddTimePriors(const RefineOptions& options, RigParameters* p, ceres::Problem* problem) {
  for (auto& [key, error] : p->lq_errors) {
    (void)key;
    problem->AddResidualBlock(new ceres::AutoDiffCostFunction<FrameTimePrior, 1, 1>(
                                  new FrameTimePrior{1.0 / options.frame_time_jitter_s}),
                              nullptr, &error);
  }
  for (auto& [key, error] : p->hq_errors) {
    (void)key;
    problem->AddResidualBlock(new ceres::AutoDiffCostFunction<FrameTimePrior, 1, 1>(
                                  new FrameTimePrior{1.0 / options.hq_frame_time_jitter_s}),
                              nullptr, &error);
  }
}

ceres::Solver::Options RigSolverOptions(const RefineOptions& options) {
  ceres::Solver::Options solver_options;
  // Every residual touches 7–11 of the 7 + takes + frames parameters, so the Jacobian is
  // sparse: the normal equations J'J cost ~64 flops per residual, where DENSE_QR factored
  // the dense (2 × correspondences) × (8 + frames) Jacobian, ~3 GFLOP per iteration for
  // the 46 000 correspondences of a well-textured pair (its solves took 36 of that pair's
  // 110 CPU seconds; then 4).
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
  return solver_options;
}

// The factor from the residuals' assumed variance (σ = robust_scale px, as they were
// scaled) to the spread actually seen: 1.4826 · median absolute residual of the inliers.
double VarianceScale(const std::vector<TakeCorrespondences>& takes, const RefineOptions& options,
                     const RigRefineResult& solved, size_t total) {
  const double inv_scale = 1.0 / options.robust_scale_px;
  std::vector<double> errors;
  errors.reserve(total);
  for (size_t k = 0; k < takes.size(); ++k) {
    for (const Correspondence& c : takes[k].correspondences) {
      const double e =
          ReprojectionErrorPx(c, takes[k].projection, solved.lq_from_hq, solved.time_offset_s[k]);
      if (e < 3.0 * options.robust_scale_px) errors.push_back(e);
    }
  }
  const double sigma_px = std::max(1e-3, 1.4826 * Quantile(errors, 0.5) / std::sqrt(2.0));
  return (sigma_px * sigma_px) * inv_scale * inv_scale;
}

ceres::Covariance::Options RigCovarianceOptions() {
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
  return covariance_options;
}

// The extrinsic's 6 × 6 covariance (rotation vector, translation), scaled, from the
// computed blocks.
Eigen::Matrix<double, 6, 6> ExtrinsicCovariance(const ceres::Covariance& covariance,
                                                const RigParameters& p, double variance_scale) {
  double qq[3 * 3], tt[3 * 3], qt[3 * 3];
  covariance.GetCovarianceBlockInTangentSpace(p.q.coeffs().data(), p.q.coeffs().data(), qq);
  covariance.GetCovarianceBlock(p.t.data(), p.t.data(), tt);
  covariance.GetCovarianceBlockInTangentSpace(p.q.coeffs().data(), p.t.data(), qt);
  // Ceres's quaternion manifold: x ⊞ δ = [cos|δ|, sin|δ| δ/|δ|] ⊗ x, a rotation by
  // 2|δ|, so the rotation vector is twice the tangent.
  Eigen::Matrix<double, 6, 6> cov;
  const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> mqq(qq), mtt(tt), mqt(qt);
  cov.topLeftCorner<3, 3>() = 4.0 * mqq;
  cov.topRightCorner<3, 3>() = 2.0 * mqt;
  cov.bottomLeftCorner<3, 3>() = 2.0 * mqt.transpose();
  cov.bottomRightCorner<3, 3>() = mtt;
  cov *= variance_scale;
  return cov;
}

// The Gauss–Newton covariance of the solution into `result` (σs, the rotation–translation
// correlation, covariance_ok); nothing when it is rank-deficient.
void ComputeRigCovariance(const RefineOptions& options, double variance_scale,
                          ceres::Problem* problem, RigParameters* p, RigRefineResult* result) {
  ceres::Covariance covariance(RigCovarianceOptions());
  std::vector<std::pair<const double*, const double*>> blocks;
  if (options.refine_extrinsic) {
    blocks = {{p->q.coeffs().data(), p->q.coeffs().data()},
              {p->t.data(), p->t.data()},
              {p->q.coeffs().data(), p->t.data()}};
  }
  for (size_t k = 0; k < p->offsets.size(); ++k) {
    if (p->take_refines[k]) blocks.emplace_back(&p->offsets[k], &p->offsets[k]);
  }
  if (!covariance.Compute(blocks, problem)) return;
  if (options.refine_extrinsic) {
    const Eigen::Matrix<double, 6, 6> cov = ExtrinsicCovariance(covariance, *p, variance_scale);
    result->rotation_std_deg =
        std::sqrt(std::max(0.0, cov.topLeftCorner<3, 3>().trace())) * 180.0 / M_PI;
    result->translation_std_m = std::sqrt(std::max(0.0, cov.bottomRightCorner<3, 3>().trace()));
    result->rotation_translation_correlation = CanonicalCorrelation(cov);
  }
  for (size_t k = 0; k < p->offsets.size(); ++k) {
    if (!p->take_refines[k]) continue;
    double oo = 0.0;
    covariance.GetCovarianceBlock(&p->offsets[k], &p->offsets[k], &oo);
    // With per-frame time errors the offset's variance is dominated by their priors,
    // which are in seconds, not pixels: no pixel rescaling then.
    const bool per_frame =
        options.frame_time_jitter_s > 0.0 || options.hq_frame_time_jitter_s > 0.0;
    result->time_offset_std_s[k] =
        std::sqrt(std::max(0.0, oo * (per_frame ? 1.0 : variance_scale)));
  }
  result->covariance_ok = true;
}

}  // namespace

RigRefineResult RefineRig(const std::vector<TakeCorrespondences>& takes,
                          const Rigid3d& initial_lq_from_hq, const RefineOptions& options) {
  THROW_CHECK_GT(options.robust_scale_px, 0.0);
  THROW_CHECK(!takes.empty());
  RigRefineResult result;
  result.lq_from_hq = initial_lq_from_hq;
  for (const TakeCorrespondences& take : takes) {
    result.time_offset_s.push_back(take.time_offset_s);
    result.time_offset_std_s.push_back(0.0);
  }
  size_t total = 0;
  for (const TakeCorrespondences& take : takes) total += take.correspondences.size();
  if (total == 0) return result;

  RigParameters p;
  p.q = initial_lq_from_hq.rotation.normalized();
  p.t = initial_lq_from_hq.translation;
  p.offsets = result.time_offset_s;
  p.take_refines.assign(takes.size(), false);
  ceres::Problem::Options problem_options;
  problem_options.cost_function_ownership = ceres::TAKE_OWNERSHIP;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  ceres::CauchyLoss loss(1.0);  // residuals are already divided by the robust scale
  for (size_t k = 0; k < takes.size(); ++k) {
    AddTakeResiduals(takes[k], k, options, &loss, &p, &problem);
  }
  AddTimePriors(options, &p, &problem);
  problem.SetManifold(p.q.coeffs().data(), new ceres::EigenQuaternionManifold);
  if (!options.refine_extrinsic) {
    problem.SetParameterBlockConstant(p.q.coeffs().data());
    problem.SetParameterBlockConstant(p.t.data());
  }
  const bool any_offset =
      std::find(p.take_refines.begin(), p.take_refines.end(), true) != p.take_refines.end();
  if (!options.refine_extrinsic && !any_offset) return result;  // nothing to solve

  ceres::Solver::Summary summary;
  ceres::Solve(RigSolverOptions(options), &problem, &summary);
  result.lq_from_hq = Rigid3d(p.q, p.t);
  result.time_offset_s = p.offsets;
  result.iterations = static_cast<int>(summary.iterations.size());
  result.initial_cost = summary.initial_cost;
  result.final_cost = summary.final_cost;
  if (options.compute_covariance) {
    ComputeRigCovariance(options, VarianceScale(takes, options, result, total), &problem, &p,
                         &result);
  }
  return result;
}

int ImageTile3x3(const Eigen::Vector2d& pixel, int width, int height) {
  const int tx = std::clamp(static_cast<int>(3 * pixel.x() / width), 0, 2);
  const int ty = std::clamp(static_cast<int>(3 * pixel.y() / height), 0, 2);
  return ty * 3 + tx;
}

SolutionSpread JackknifeSpread(const std::vector<TakeCorrespondences>& takes,
                               const RigRefineResult& solution, const RefineOptions& options) {
  SolutionSpread spread;
  spread.time_offset_std_s.assign(takes.size(), 0.0);
  std::map<int, size_t> sizes;
  for (const TakeCorrespondences& take : takes) {
    for (const Correspondence& c : take.correspondences) {
      if (c.group >= 0) ++sizes[c.group];
    }
  }
  std::vector<int> groups;
  for (const auto& [g, n] : sizes) {
    if (n > 0) groups.push_back(g);
  }
  if (groups.size() < 3) return spread;
  RefineOptions sub = options;
  sub.compute_covariance = false;
  sub.max_iterations = std::min(options.max_iterations, 30);
  std::vector<Eigen::Vector3d> rotations(groups.size()), translations(groups.size());
  std::vector<std::vector<double>> offsets(groups.size());
  for (size_t gi = 0; gi < groups.size(); ++gi) {
    std::vector<TakeCorrespondences> rest = takes;
    for (size_t k = 0; k < rest.size(); ++k) {
      auto& cs = rest[k].correspondences;
      cs.erase(std::remove_if(cs.begin(), cs.end(),
                              [&](const Correspondence& c) { return c.group == groups[gi]; }),
               cs.end());
      rest[k].time_offset_s = solution.time_offset_s[k];
    }
    const RigRefineResult r = RefineRig(rest, solution.lq_from_hq, sub);
    // Rotation vector of r · solution⁻¹ (degrees) and the translation difference.
    const Eigen::AngleAxisd d(r.lq_from_hq.rotation * solution.lq_from_hq.rotation.inverse());
    rotations[gi] = d.axis() * d.angle() * 180.0 / M_PI;
    translations[gi] = r.lq_from_hq.translation - solution.lq_from_hq.translation;
    offsets[gi] = r.time_offset_s;
    spread.group_ids.push_back(groups[gi]);
    spread.rotation_deg.push_back(rotations[gi].norm());
    spread.translation_m.push_back(translations[gi].norm());
    spread.solutions.push_back(r);
  }
  const double g = static_cast<double>(groups.size());
  Eigen::Vector3d mean_r = Eigen::Vector3d::Zero(), mean_t = Eigen::Vector3d::Zero();
  for (size_t gi = 0; gi < groups.size(); ++gi) {
    mean_r += rotations[gi] / g;
    mean_t += translations[gi] / g;
  }
  double var_r = 0.0, var_t = 0.0;
  for (size_t gi = 0; gi < groups.size(); ++gi) {
    var_r += (rotations[gi] - mean_r).squaredNorm();
    var_t += (translations[gi] - mean_t).squaredNorm();
  }
  spread.groups = static_cast<int>(groups.size());
  spread.rotation_std_deg = std::sqrt((g - 1.0) / g * var_r);
  spread.translation_std_m = std::sqrt((g - 1.0) / g * var_t);
  for (size_t k = 0; k < takes.size(); ++k) {
    // Only the groups that hold correspondences of this take move its Δ.
    double mean = 0.0;
    for (size_t gi = 0; gi < groups.size(); ++gi) mean += offsets[gi][k] / g;
    double var = 0.0;
    for (size_t gi = 0; gi < groups.size(); ++gi) var += std::pow(offsets[gi][k] - mean, 2);
    spread.time_offset_std_s[k] = std::sqrt((g - 1.0) / g * var);
  }
  return spread;
}

}  // namespace pairdepth
