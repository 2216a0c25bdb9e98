#pragma once
// The state the aligner's stages share (aligner.cc), built once per pair, and the helpers
// that read it: which HQ frames an LQ frame pairs with at Δ, the correspondence of an LQ
// keypoint with a surface point at two HQ instants, and lifting a pixel to 3D with depth.
// Internal to align/ (aligner.cc and rematch.cc); not for use outside it.

#include <map>
#include <opencv2/core.hpp>
#include <set>
#include <utility>
#include <vector>

#include "pairdepth/align/aligner.h"
#include "pairdepth/align/extrinsic.h"
#include "pairdepth/align/features.h"
#include "pairdepth/alignment/frame_matching.h"
#include "pairdepth/alignment/timeline.h"
#include "pairdepth/geometry/camera.h"
#include "pairdepth/geometry/rigid3d.h"
#include "pairdepth/io/recording.h"
#include "pairdepth/warp/warp.h"

namespace pairdepth {

// A correspondence whose HQ point moves more than this between the bracketing HQ frames is
// a wrong match (a person moves < 3 m/s: 10 cm in a 33 ms frame period).
inline constexpr double kMaxPointMotionM = 0.15;

struct HqFrameData {
  Features features;           // keypoints with 3D points (HQ depth frame)
  cv::Mat gray;                // reduced grey colour
  cv::Mat depth_m;             // HQ depth
  cv::Mat color_view_depth_m;  // HQ depth in the reduced colour camera
};

// Everything the solver needs about the pair, built once.
struct AlignContext {
  const Recording* lq = nullptr;
  const Recording* hq = nullptr;
  AlignOptions options;
  LqProjection projection;  // LQ depth frame -> LQ colour pixels
  PinholeCamera lq_feature_camera, hq_feature_camera;
  double lq_scale = 1.0, hq_scale = 1.0;
  int lq_reduction = 1, hq_reduction = 1;
  std::vector<double> lq_times, hq_times;
  std::vector<size_t> lq_used;  // selected LQ frames
  // Of those, the ones whose direct (descriptor) matches give the robust start: every
  // start_stride-th with Δ given, re-matching on and at least start_stride blocks, else
  // all (aligner.cc, ChooseStartFrames).
  std::set<size_t> lq_start;
  std::map<size_t, Features> lq_features;  // by LQ frame
  // Contrast-normalised grey of the used LQ frames (ContrastNormalized), for re-matching's
  // keypoint refinement; empty unless AlignOptions::refine_keypoints and re-matching.
  std::map<size_t, cv::Mat> lq_normalized;
  std::map<size_t, HqFrameData> hq_data;  // by HQ frame
  std::set<size_t> hq_track_only;         // of those, read without keypoints
  std::map<std::pair<size_t, size_t>, std::vector<std::pair<int, int>>> matches;
  int lq_width = 0, lq_height = 0;  // LQ colour image, for the spread's image tiles
  std::map<size_t, int> lq_block;   // block of each used LQ frame, for the spread
  double hq_period_s = 0.0;         // median HQ frame period
  // The clocks fitted to frame grids (alignment/timeline.h); lq_times / hq_times are the
  // fitted instants where AlignOptions::regular_clocks found them regular.
  ClockFit lq_clock, hq_clock;
};

// Grey with its local mean removed and its local contrast scaled to one (Gaussian windows
// of σ 4 pixels), as 8-bit about 128: the LQ and HQ colour sensors differ in exposure,
// white balance, gamma and vignetting, which Lucas–Kanade's brightness constancy does
// not allow; after this the same surface patch looks alike from both.
//
// With `valid` (8-bit, non-zero where gray is an observation) the local mean and contrast
// are taken over valid pixels only (normalised convolution) and the others are set to a
// flat 128. For HQ colour reprojected into the LQ view, whose holes (beyond HQ range,
// unseen by HQ) are black: a black hole would pull the mean and contrast of the pixels
// beside it, and give Lucas–Kanade, which takes its gradients from the template, a false
// edge at every silhouette where the LQ image shows the real background. Flat, a hole has
// no gradient and so no weight.
cv::Mat ContrastNormalized(const cv::Mat& gray, const cv::Mat& valid = cv::Mat());

// HQ depth is splatted (1 pixel) wherever it is warped into a colour camera.
WarpOptions SplatOptions();

// The 3D point (in `target_from_camera`'s target frame) seen at `pixel` of a depth map taken
// by `camera`: depth by bilinear interpolation, refused (false) near depth edges (the four
// neighbours must all be valid and agree within 3 %).
bool LiftPixel(const cv::Mat& depth_m, const PinholeCamera& camera, const Eigen::Vector2d& pixel,
               const Rigid3d& target_from_camera, Eigen::Vector3d* point);

// The HQ frames LQ frame i is paired with at Δ: the two whose timestamps bracket it
// (hq0 != hq1, the point interpolated between them). With Δ given, only frames with an HQ
// frame within max_gap_s count, and one without a bracket (a still pair; the ends of a
// take) pairs with that nearest frame alone (hq0 == hq1).
bool PairAt(const AlignContext& ctx, size_t i, double time_offset_s, FrameBracket* b);

// The correspondence of LQ keypoint `pixel` of frame i with the surface point p0 at HQ
// frame j0 and p1 at j1.
Correspondence MakeTriple(const AlignContext& ctx, size_t i, size_t j0, size_t j1,
                          const Eigen::Vector2d& pixel, const Eigen::Vector3d& p0,
                          const Eigen::Vector3d& p1);

}  // namespace pairdepth
