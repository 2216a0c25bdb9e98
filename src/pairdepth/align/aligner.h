#pragma once
// `pairdepth align`: the clock offset Δ (t_lq = t_hq + Δ) and the rig extrinsic lq_from_hq
// of an unsynchronised LQ/HQ recording pair, from the recordings alone (paper sections
// 4.1–4.2, extended):
//
//  1. A motion signal (mean absolute frame difference of small grey frames) of both
//     recordings; when the allowed offset exceeds the feature search window, their cross-
//     correlation finds Δ to a few frames first, so clocks seconds apart still align.
//  2. LQ frames are taken in blocks of consecutive frames where the person moves most,
//     spread over the take (consecutive frames share their HQ neighbours, so features are
//     computed for few frames). Features (SIFT by default) are computed once per frame;
//     HQ keypoints are lifted to 3D with HQ depth reprojected into the HQ colour camera
//     through the device's own color_from_depth. Matches are cached per frame pair.
//  3. RANSAC PnP over all matches at the first Δ guess, then Ceres refinement (eq. 3,
//     Cauchy kernel, quaternion manifold).
//  4. The loss over Δ: every LQ keypoint matched in both HQ frames that bracket the LQ
//     frame gives the HQ point at the LQ instant by interpolation, so the loss is
//     continuous in Δ (not only on a frame-period grid). The curve's minimum starts a
//     joint Ceres refinement of (rotation, translation, Δ).
//  5. As in the paper, HQ colour is reprojected into the LQ view with the current
//     estimate and re-matched (guided by position; a keypoint matched in only one of the
//     two bracketing HQ views is found in the other by Lucas–Kanade tracking, same sensor
//     on both sides), then everything is refined again, until the estimate stops changing.
//  6. The pair is refused, with the reason, when too few matches agree (the extrinsic is
//     not fixed) or the loss does not single out Δ (a static scene).

#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "pairdepth/align/features.h"
#include "pairdepth/geometry/rigid3d.h"
#include "pairdepth/io/recording.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/json.h"

namespace pairdepth {

struct AlignOptions {
  FeatureOptions features;
  int feature_width = 640;           // colour frames are decoded at 1/2, 1/4 or 1/8 size when they
                                     // stay at least this wide (JPEG decodes reduced for free)
  int frames = 128;                  // LQ frames to use; 0 = all (every --stride-th)
  int block_length = 8;              // consecutive LQ frames per block
  int stride = 1;                    // step between used LQ frames
  double time_offset_guess_s = 0.0;  // centre of the search
  double max_offset_s = 0.06;        // Δ is searched in guess ± max_offset_s
  double search_window_s = 0.06;     // half-width of the feature-based search; wider
                                     // max offsets are narrowed by motion cross-correlation
  double curve_step_s = 0.0005;      // spacing of the reported loss curve
  int rematch_iterations = 2;        // re-matching rounds (0 = none)
  double rematch_radius_px = 12.0;   // guided-matching radius in the LQ image
  double robust_scale_px = 2.0;      // Cauchy scale of the refinement
  double frame_jitter_s = 0.002;     // prior σ of each frame's timestamp error (0 = none)
  double inlier_threshold_px = 4.0;  // RANSAC threshold and the inlier count's
  int min_inliers = 100;             // refuse below this many inlier correspondences
  double min_confidence = 0.01;      // refuse when the curve singles out Δ less clearly
  double max_time_offset_std_s = 0.003;  // refuse when Δ's 1-σ uncertainty is larger
  int min_moving = 30;  // refuse with fewer inlier correspondences on moving surfaces
  void Check() const;   // InputError naming the bad option
};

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

struct AlignmentResult {
  double time_offset_s = 0.0;
  double time_offset_std_s = 0.0;
  Rigid3d lq_from_hq;
  double rotation_std_deg = 0.0;
  double translation_std_m = 0.0;
  double confidence = 0.0;  // 1 − loss(Δ) / loss a frame period or more away, in [0, 1]
  std::vector<LossCurvePoint> loss_curve;  // loss (eq. 3, interpolated) over the window
  bool presearch_used = false;
  double presearch_offset_s = 0.0;  // motion cross-correlation peak
  double presearch_peak = 0.0;      // its normalised correlation
  // Residuals of the final correspondences.
  double median_px = 0.0, p90_px = 0.0;
  int correspondences = 0, inliers = 0, moving_correspondences = 0;
  int rematch_iterations = 0;
  std::vector<AlignedFrame> frames;
  std::vector<std::pair<std::string, double>> stage_seconds;      // wall time per stage
  std::vector<std::pair<std::string, double>> stage_cpu_seconds;  // process CPU time (all threads)
  // The recordings it belongs to (checked by the consumers of alignment.json).
  std::string lq_path, hq_path;
  size_t lq_frames = 0, hq_frames = 0;
  double lq_first_timestamp_s = 0.0, hq_first_timestamp_s = 0.0;
};

// Aligns the pair. Throws InputError for unusable input (empty recordings, no overlap in
// time, missing or invalid HQ depth, ...) and AlignmentRefused when the data cannot fix
// the answer.
AlignmentResult AlignRecordings(const Recording& lq, const Recording& hq,
                                const AlignOptions& options);

// The data does not determine Δ or the extrinsic (message says which and why).
class AlignmentRefused : public InputError {
 public:
  using InputError::InputError;
};

// An alignment known from elsewhere (a hardware-synchronised, calibrated rig; the
// simulator's truth in tests): Δ and lq_from_hq as given, with the recordings' paths,
// frame counts and first timestamps filled in so that build-dataset accepts it for this
// pair and no other. No residuals, loss curve or uncertainties.
AlignmentResult KnownAlignment(const Recording& lq, const Recording& hq, double time_offset_s,
                               const Rigid3d& lq_from_hq);

inline constexpr const char* kAlignmentFormatName = "pairdepth-alignment";
Json AlignmentToJson(const AlignmentResult& result, const AlignOptions& options);
// Reads alignment.json (InputError naming the file and field when malformed).
AlignmentResult ReadAlignment(const std::filesystem::path& path);

// Loss-curve plot (PNG-ready BGR image) with the chosen Δ marked.
cv::Mat PlotLossCurve(const AlignmentResult& result);
// Overlay for a person to check: for a few aligned frames, LQ colour with the edges of HQ
// depth reprojected into the LQ view drawn on top, tiled.
cv::Mat MakeAlignmentOverlay(const Recording& lq, const Recording& hq,
                             const AlignmentResult& result, int frames = 4);

}  // namespace pairdepth
