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
//
// A line is the wrong path for a limb that speeds up or slows down: the chord between two
// HQ samples lies a·T²·α(1−α)/2 ahead of (or behind) the point, which reads as a time shift
// of a·T²·α(1−α)/(2v) -- about a millisecond for a hand at 1 m/s and 6 m/s² with a 33 ms
// HQ period, the size of the Δ errors left on short takes. A correspondence may therefore
// carry a third observation of the point (the HQ frame before t_hq0 or after t_hq1); the
// point is then on the parabola through the three (Lagrange interpolation), exact for
// constant acceleration.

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
  // The HQ frames of hq_point0 / hq_point1 (-1 = none): with RefineOptions::
  // hq_frame_time_jitter_s each gets its own timestamp error, as LQ frames do.
  int hq_frame0 = -1, hq_frame1 = -1;
  // The third observation (quadratic == true): the same point at t_hq2, outside
  // [t_hq0, t_hq1], from HQ frame hq_frame2.
  bool quadratic = false;
  Eigen::Vector3d hq_point2 = Eigen::Vector3d::Zero();
  double hq_time2_s = 0.0;
  int hq_frame2 = -1;
  // Which group JackknifeSpread leaves out with this correspondence (-1 = never).
  int group = -1;

  // A correspondence with one HQ observation (no motion model: Δ has no effect on it).
  static Correspondence Static(const Eigen::Vector2d& lq_pixel, const Eigen::Vector3d& hq_point,
                               int frame = 0);
  // The HQ point at the LQ frame's instant for a given Δ (on the line through the two
  // observations, or the parabola through the three).
  Eigen::Vector3d PointAt(double time_offset_s) const;
  double Alpha(double time_offset_s) const;
};

// The point at instant `tau` on the path through (h0, p0), (h1, p1) -- and (h2, p2) when
// `quadratic` -- for any scalar type (Ceres's Jets too): the chord, or the Lagrange parabola.
template <typename T>
Eigen::Matrix<T, 3, 1> InterpolatePath(const T& tau, const T& h0, const T& h1, const T& h2,
                                       const Eigen::Matrix<T, 3, 1>& p0,
                                       const Eigen::Matrix<T, 3, 1>& p1,
                                       const Eigen::Matrix<T, 3, 1>& p2, bool quadratic) {
  if (!quadratic) return p0 + ((tau - h0) / (h1 - h0)) * (p1 - p0);
  const T l0 = (tau - h1) * (tau - h2) / ((h0 - h1) * (h0 - h2));
  const T l1 = (tau - h0) * (tau - h2) / ((h1 - h0) * (h1 - h2));
  const T l2 = (tau - h0) * (tau - h1) / ((h2 - h0) * (h2 - h1));
  return l0 * p0 + l1 * p1 + l2 * p2;
}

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
  bool refine_extrinsic = true;    // false: lq_from_hq is known (held fixed), only Δ is solved
  // Timestamp noise of one frame (seconds; 0 = none). Each frame (Correspondence::frame)
  // then gets its own time error δ_f with a zero-mean prior of this σ, so that Δ is the
  // offset of the clocks, not of the few frames with the most moving points: every
  // timestamp is off by its jitter, and a frame's many points cannot average that out.
  double frame_time_jitter_s = 0.0;
  // The same for the HQ clock's frames (Correspondence::hq_frame0/1): both sensors stamp
  // their frames with noise, and the interpolated HQ point's instant is off by the HQ
  // frames' errors as much as the LQ frame's (0 = HQ timestamps exact).
  double hq_frame_time_jitter_s = 0.0;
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
  // Correlation of rotation and translation: the largest canonical correlation of the two
  // 3-vectors under the covariance (1 = a rotation and a translation explain the data
  // equally well, as for a near-planar point set seen from afar). 0 when not computed.
  double rotation_translation_correlation = 0.0;
  int iterations = 0;
  double initial_cost = 0.0, final_cost = 0.0;
};

RefineResult RefineExtrinsic(const std::vector<Correspondence>& correspondences,
                             const LqProjection& lq, const Rigid3d& initial_lq_from_hq,
                             double initial_time_offset_s, const RefineOptions& options);

// One rig over several takes: the correspondences of each take with its own LQ projection
// and clock offset, one shared lq_from_hq.
struct TakeCorrespondences {
  std::vector<Correspondence> correspondences;
  LqProjection projection;
  double time_offset_s = 0.0;      // start value (the value, when not refined)
  bool refine_time_offset = true;  // and RefineOptions::refine_time_offset
};

struct RigRefineResult {
  Rigid3d lq_from_hq;
  std::vector<double> time_offset_s, time_offset_std_s;  // per take
  double rotation_std_deg = 0.0, translation_std_m = 0.0;
  double rotation_translation_correlation = 0.0;
  bool covariance_ok = false;
  int iterations = 0;
  double initial_cost = 0.0, final_cost = 0.0;
};

// Jointly refines the shared extrinsic and each take's Δ (and per-frame time errors);
// frame ids are per take. RefineExtrinsic is this with one take.
RigRefineResult RefineRig(const std::vector<TakeCorrespondences>& takes,
                          const Rigid3d& initial_lq_from_hq, const RefineOptions& options);

// The spread of the solution when each group of correspondences (Correspondence::group)
// is left out in turn and the rest re-solved from `solution` (a jackknife): an
// uncertainty that sees what the Gauss–Newton covariance cannot -- errors shared by the
// correspondences of one group (a frame block's timing, a region's depth bias, a
// near-planar subset that lets rotation and translation trade off), since the covariance
// takes every residual as independent. σ² = (G − 1) / G · Σ_g |θ_g − θ̄|².
struct SolutionSpread {
  int groups = 0;  // groups left out (0: fewer than 3 with correspondences, not measured)
  double rotation_std_deg = 0.0, translation_std_m = 0.0;
  std::vector<double> time_offset_std_s;  // per take
  // Of each left-out solution: the group, its rotation and translation distance from
  // `solution` (degrees, metres).
  std::vector<int> group_ids;
  std::vector<double> rotation_deg, translation_m;
  std::vector<RigRefineResult> solutions;  // each left-out solve
};
// Which of the 3 × 3 tiles of a width × height image holds `pixel` (0..8, row-major): the
// groups of JackknifeSpread's image-tile spread.
int ImageTile3x3(const Eigen::Vector2d& pixel, int width, int height);

SolutionSpread JackknifeSpread(const std::vector<TakeCorrespondences>& takes,
                               const RigRefineResult& solution, const RefineOptions& options);

}  // namespace pairdepth
