#pragma once
// The rig extrinsic lq_from_hq (and the clock offset Δ) from keypoint correspondences:
// a RANSAC PnP start, then a Ceres refinement of the paper's reprojection loss (eq. 3),
// with the rotation as a unit quaternion on its manifold and a robust (Cauchy) kernel,
// where the paper used plain gradient descent from the identity.
//
// Going beyond the paper's 5 ms grid: a correspondence may carry the HQ point at the two
// HQ frames that bracket the LQ frame in time (the same surface point at t_hq0 and
// t_hq1). The point at the LQ frame's instant is interpolated linearly between them,
//   P(Δ) = P0 + α(Δ) (P1 − P0),   α(Δ) = (t_lq − Δ − t_hq0) / (t_hq1 − t_hq0),
// so the loss is a continuous function of Δ (moving surfaces pull it to the true value)
// and Δ is solved jointly with the rotation and translation to well below a frame period.

#include <Eigen/Core>
#include <vector>

#include "pairdepth/geometry/camera.h"
#include "pairdepth/geometry/rigid3d.h"

namespace pairdepth {

struct Correspondence {
  Eigen::Vector2d lq_pixel = Eigen::Vector2d::Zero();   // in the LQ colour image
  Eigen::Vector3d hq_point0 = Eigen::Vector3d::Zero();  // HQ depth-camera frame, at t_hq0
  Eigen::Vector3d hq_point1 = Eigen::Vector3d::Zero();  // the same point at t_hq1
  double lq_time_s = 0.0;                               // LQ clock
  double hq_time0_s = 0.0, hq_time1_s = 1.0;            // HQ clock, t_hq1 > t_hq0
  int frame = 0;                                        // caller's frame id, for statistics

  // A correspondence with one HQ observation (no motion model: Δ has no effect on it).
  static Correspondence Static(const Eigen::Vector2d& lq_pixel, const Eigen::Vector3d& hq_point,
                               int frame = 0);
  // The HQ point at the LQ frame's instant for a given Δ.
  Eigen::Vector3d PointAt(double time_offset_s) const;
  double Alpha(double time_offset_s) const;
};

// How LQ-depth-frame points reach LQ colour pixels.
struct LqProjection {
  PinholeCamera color_camera;
  Rigid3d color_from_depth;
};

// Pixel distance between the projected HQ point and the LQ keypoint; +inf when the point
// is behind the LQ camera.
double ReprojectionErrorPx(const Correspondence& c, const LqProjection& lq,
                           const Rigid3d& lq_from_hq, double time_offset_s);

// Robust start: RANSAC PnP (OpenCV) over all correspondences pooled across frames (the rig
// is rigid, so one pose explains every frame; moving points are outliers). Uses hq_point0.
// Returns false when fewer than `min_inliers` agree.
struct RansacResult {
  Rigid3d lq_from_hq;
  std::vector<int> inliers;
};
bool EstimateExtrinsicRansac(const std::vector<Correspondence>& correspondences,
                             const LqProjection& lq, double threshold_px, int min_inliers,
                             RansacResult* result);

struct RefineOptions {
  double robust_scale_px = 2.0;    // Cauchy kernel scale
  bool refine_time_offset = true;  // solve Δ too (needs moving points)
  // Timestamp noise of one frame (seconds; 0 = none). Each frame (Correspondence::frame)
  // then gets its own time error δ_f with a zero-mean prior of this σ, so that Δ is the
  // offset of the clocks, not of the few frames with the most moving points: every
  // timestamp is off by its jitter, and a frame's many points cannot average that out.
  double frame_time_jitter_s = 0.0;
  int max_iterations = 100;
  bool compute_covariance = true;
};

struct RefineResult {
  Rigid3d lq_from_hq;
  double time_offset_s = 0.0;
  // 1-σ uncertainties from the Gauss–Newton covariance, scaled by the residuals' robust
  // spread (0 when not computed or rank-deficient).
  double time_offset_std_s = 0.0;
  double rotation_std_deg = 0.0;
  double translation_std_m = 0.0;
  bool covariance_ok = false;
  int iterations = 0;
  double initial_cost = 0.0, final_cost = 0.0;
};

RefineResult RefineExtrinsic(const std::vector<Correspondence>& correspondences,
                             const LqProjection& lq, const Rigid3d& initial_lq_from_hq,
                             double initial_time_offset_s, const RefineOptions& options);

}  // namespace pairdepth
