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
//  6. Uncertainty: both clocks' frames carry a timestamp error in the joint solve; σ is
//     the largest of the Gauss–Newton covariance's and the spreads of the solution with
//     each image tile (3 × 3) or group of frame blocks left out (the covariance takes
//     every residual as independent and misses a near-planar point set's ambiguity).
//  7. The pair is refused, with the reason, when too few matches agree (the extrinsic is
//     not fixed), σ of the extrinsic exceeds its bounds (not determined), or the loss
//     does not single out Δ (a static scene).
//
// With Δ given (time_offset_given: synchronised sensors, still pairs) steps 1 and 4 are
// skipped and every LQ frame with an HQ frame within max_gap_s counts; with the extrinsic
// given, step 3's RANSAC is skipped and only Δ is solved. rig.h solves one extrinsic over
// many takes.

#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "pairdepth/align/extrinsic.h"
#include "pairdepth/align/features.h"
#include "pairdepth/alignment/alignment.h"
#include "pairdepth/geometry/rigid3d.h"
#include "pairdepth/io/recording.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/json.h"

namespace pairdepth {

struct AlignOptions {
  FeatureOptions features;
  int feature_width = 640;  // colour frames are decoded at 1/2, 1/4 or 1/8 size when they
                            // stay at least this wide (JPEG decodes reduced for free)
  int frames = 128;         // LQ frames to use; 0 = all (every --stride-th)
  // A take with fewer LQ frames than `frames` (a short take) has its features taken wider,
  // up to twice feature_width, in proportion (aligner.cc, ScaleFeaturesToFrameBudget).
  bool short_take_features = true;
  int block_length = 8;              // consecutive LQ frames per block
  int stride = 1;                    // step between used LQ frames
  double time_offset_guess_s = 0.0;  // centre of the search
  double max_offset_s = 0.06;        // Δ is searched in guess ± max_offset_s
  double search_window_s = 0.06;     // half-width of the feature-based search; wider
                                     // max offsets are narrowed by motion cross-correlation
  double curve_step_s = 0.0005;      // spacing of the reported loss curve
  int rematch_iterations = 2;        // re-matching rounds (0 = none)
  // With Δ given and re-matching on, the robust start's direct matches are taken on every
  // start_stride-th used LQ frame only (1 = all): re-matching finds every frame's
  // correspondences from that start (aligner.cc, ChooseStartFrames).
  int start_stride = 4;
  // The path of a moving point between HQ frames in the re-matched correspondences: true,
  // the parabola through three HQ frames (the bracket and the nearer neighbour, the
  // point tracked into it), false: the chord of the bracket (extrinsic.h explains why a
  // chord biases Δ on accelerating limbs). Off by default: neutral on the simulator's
  // swinging limbs (docs/align.md), and on a take with few inliers its third positions
  // made the tile spread of the extrinsic 4x larger.
  bool quadratic_motion = false;
  // Each re-matched LQ keypoint moved to where the matched HQ view's patch lies in the LQ
  // image (Lucas–Kanade on contrast-normalised grey, rematch.h): descriptor matching
  // leaves the two detections up to a pixel apart, and on a far, shallow take a
  // take-wide share of that moves the rig along its weak direction.
  bool refine_keypoints = true;
  // Each sensor's stamps fitted to the frame grid it captured on (alignment/timeline.h):
  // when they lie on one, the fitted instants replace the stamps, and each frame's time
  // error gets the prior σ regular_clock_jitter_s instead of frame_jitter_s /
  // hq_frame_jitter_s (the stamps' noise is what the fit removed).
  bool regular_clocks = true;
  double regular_clock_jitter_s = 0.0005;
  double rematch_radius_px = 12.0;       // guided-matching radius in the LQ image
  double robust_scale_px = 2.0;          // Cauchy scale of the refinement
  double frame_jitter_s = 0.002;         // prior σ of each frame's timestamp error (0 = none)
  double inlier_threshold_px = 4.0;      // RANSAC threshold and the inlier count's
  int min_inliers = 100;                 // refuse below this many inlier correspondences
  double min_confidence = 0.01;          // refuse when the curve singles out Δ less clearly
  double max_time_offset_std_s = 0.003;  // refuse when Δ's 1-σ uncertainty is larger
  int min_moving = 30;  // refuse with fewer inlier correspondences on moving surfaces
  // The HQ clock's frames get a timestamp error with this prior σ too (0 = exact).
  double hq_frame_jitter_s = 0.002;
  // A clock offset known from elsewhere (synchronised sensors, still pairs: 0, a Δ found
  // on an earlier take): only the extrinsic is solved, Δ's σ is 0, and every LQ frame with
  // an HQ frame within max_gap_s of it at that Δ counts (one frame each is a still pair).
  bool time_offset_given = false;
  double time_offset_s = 0.0;
  double max_gap_s = 0.015;
  // A known lq_from_hq (an earlier alignment or rig.json): only Δ is solved.
  bool extrinsic_given = false;
  Rigid3d extrinsic;
  double extrinsic_rotation_std_deg = 0.0, extrinsic_translation_std_m = 0.0;
  std::string extrinsic_source;  // the file it came from
  // Honest uncertainty: the solution is re-solved with each group of the correspondences
  // left out in turn -- the image's 3 × 3 tiles (how much the geometry rests on one
  // region), and up to this many groups of frame blocks (how much it rests on one
  // stretch of time) -- and the larger spread is reported when it exceeds the
  // covariance's σ (0 = off, covariance only).
  int spread_groups = 8;
  // The extrinsic is not determined (refused, or written flagged with keep_undetermined)
  // when its 1-σ uncertainty exceeds these.
  double max_rotation_std_deg = 0.5;
  double max_translation_std_m = 0.02;
  bool keep_undetermined = false;
  void Check() const;  // InputError naming the bad option
};

// The alignment as alignment.json records it (alignment/alignment.h), and what the solver
// keeps for a joint rig solve over takes (rig.h), not written: the final inlier
// correspondences and the LQ projection.
struct AlignmentResult : Alignment {
  AlignmentResult() = default;
  // A record without the solver's internals (as ReadAlignment gives it back).
  AlignmentResult(Alignment record) : Alignment(std::move(record)) {}  // NOLINT: implicit
  std::vector<Correspondence> final_correspondences;
  LqProjection projection;
  // The width features were taken at: options.feature_width, or wider for a still pair or a
  // short take (0 in a record read back).
  int feature_width_used = 0;
  // The LQ frames whose direct matches gave the robust start (0 in a record read back).
  int start_frames = 0;
};

// The feature width for a take of `lq_frames` LQ frames (before --stride) that is not a
// still pair: options.feature_width, or for a take with fewer frames than options.frames
// (and short_take_features on) that times frames over the take's frames, up to 2x.
int ShortTakeFeatureWidth(const AlignOptions& options, size_t lq_frames);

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

// alignment.json: the record (alignment/alignment.h) with the options it was solved with
// and the inlier threshold of its residuals.
Json AlignmentToJson(const Alignment& alignment, const AlignOptions& options);
// The same, with the width the features were taken at (options.feature_width_used).
Json AlignmentToJson(const AlignmentResult& result, const AlignOptions& options);
// The lq_from_hq (and its σ) of an alignment.json or a rig.json, for --extrinsic.
void ReadKnownExtrinsic(const std::filesystem::path& path, AlignOptions* options);

// Loss-curve plot (PNG-ready BGR image) with the chosen Δ marked.
cv::Mat PlotLossCurve(const Alignment& alignment);
// Overlay for a person to check: for a few aligned frames, LQ colour with the edges of HQ
// depth reprojected into the LQ view drawn on top, tiled.
cv::Mat MakeAlignmentOverlay(const Recording& lq, const Recording& hq, const Alignment& alignment,
                             int frames = 4);

}  // namespace pairdepth
