#pragma once
// The alignment of one LQ/HQ recording pair as alignment.json records it (docs/formats.md):
// the clock offset Δ (t_lq = t_hq + Δ), the rig extrinsic lq_from_hq, their uncertainties
// and where they came from, the loss over Δ, the residuals and the recordings it belongs
// to. This is what a reader of the file needs (build-dataset, the demo, the evaluation
// programs); the solver that finds it (align/aligner.h, Ceres) sits above and adds its
// options and internals. Times in seconds, angles in degrees, lengths in metres.

#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "pairdepth/geometry/rigid3d.h"
#include "pairdepth/io/recording.h"
#include "pairdepth/util/json.h"

namespace pairdepth {

struct LossCurvePoint {
  double time_offset_s = 0.0;
  double loss_px = 0.0;  // mean reprojection error of the correspondences, truncated at 10 px
  int correspondences = 0;
};

struct AlignedFrame {
  size_t lq = 0;            // LQ frame position
  size_t hq0 = 0, hq1 = 0;  // bracketing HQ frames at the final Δ
  double alpha = 0.0;       // interpolation weight between them
  int correspondences = 0;
  int inliers = 0;
  double median_px = 0.0;
};

struct Alignment {
  double time_offset_s = 0.0;
  double time_offset_std_s = 0.0;                // the larger of the covariance's and the spread's
  std::string time_offset_source = "estimated";  // or "given"
  Rigid3d lq_from_hq;
  double rotation_std_deg = 0.0;  // the larger of the covariance's and the spread's
  double translation_std_m = 0.0;
  std::string extrinsic_source = "estimated";  // or the file of a given extrinsic
  // The two estimates of the 1-σ uncertainties: the Gauss–Newton covariance (every
  // residual independent) and the leave-one-group-out spread (0 groups: not measured).
  double covariance_time_offset_std_s = 0.0;
  double covariance_rotation_std_deg = 0.0, covariance_translation_std_m = 0.0;
  double rotation_translation_correlation = 0.0;  // canonical, from the covariance
  struct Spread {
    int groups = 0;  // groups left out in turn (0: not measured)
    double time_offset_std_s = 0.0, rotation_std_deg = 0.0, translation_std_m = 0.0;
  };
  Spread spread_blocks, spread_tiles;
  // Depth of the inlier points in the LQ camera: median and the 10–90 % range (m).
  double inlier_depth_median_m = 0.0, inlier_depth_p10_m = 0.0, inlier_depth_p90_m = 0.0;
  bool extrinsic_determined = true;  // false only when written with keep_undetermined
  std::vector<std::string> warnings;
  double confidence = 0.0;  // 1 − loss(Δ) / loss a frame period or more away, in [0, 1]
  std::vector<LossCurvePoint> loss_curve;  // loss (eq. 3, interpolated) over the window
  bool presearch_used = false;
  double presearch_offset_s = 0.0;  // motion cross-correlation peak
  double presearch_peak = 0.0;      // its normalised correlation
  // Residuals of the final correspondences.
  double median_px = 0.0, p90_px = 0.0;
  int correspondences = 0, inliers = 0, moving_correspondences = 0;
  // Of the moving ones, those on the parabola through three HQ frames (AlignOptions::
  // quadratic_motion); the others are on the chord of two.
  int quadratic_correspondences = 0;
  int rematch_iterations = 0;
  // Each sensor's capture clock (alignment/timeline.h): whether its stamps lie on one
  // frame grid, and if so whether the fitted instants were used in place of the stamps.
  struct Clock {
    bool regular = false;
    bool used = false;   // the fitted instants replaced the stamps in the solve
    std::string reason;  // why not regular
    double period_s = 0.0, noise_s = 0.0;
    int outliers = 0;
    double frame_jitter_s = 0.0;  // the prior σ of each frame's time error in the solve
  };
  Clock lq_clock, hq_clock;
  // Δ's uncertainty from the fitted clocks alone (in time_offset_std_s, in quadrature).
  double clock_time_offset_std_s = 0.0;
  std::vector<AlignedFrame> frames;
  std::vector<std::pair<std::string, double>> stage_seconds;      // wall time per stage
  std::vector<std::pair<std::string, double>> stage_cpu_seconds;  // process CPU time (all threads)
  // The recordings it belongs to (checked by the consumers of alignment.json).
  std::string lq_path, hq_path;
  size_t lq_frames = 0, hq_frames = 0;
  double lq_first_timestamp_s = 0.0, hq_first_timestamp_s = 0.0;
};

// An alignment known from elsewhere (a hardware-synchronised, calibrated rig; the
// simulator's truth in tests): Δ and lq_from_hq as given, with the recordings' paths,
// frame counts and first timestamps filled in so that build-dataset accepts it for this
// pair and no other. No residuals, loss curve or uncertainties.
Alignment KnownAlignment(const Recording& lq, const Recording& hq, double time_offset_s,
                         const Rigid3d& lq_from_hq);

inline constexpr const char* kAlignmentFormatName = "pairdepth-alignment";
// alignment.json without the solver's options (align/aligner.h's AlignmentToJson adds them
// and the inlier threshold of the residuals). σs are written to 6 significant digits.
Json AlignmentToJson(const Alignment& alignment);
// Reads alignment.json (InputError naming the file and field when malformed).
Alignment ReadAlignment(const std::filesystem::path& path);

}  // namespace pairdepth
