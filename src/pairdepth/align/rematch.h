#pragma once
// Re-matching (aligner step 7, as in the paper): HQ colour reprojected into the LQ view with
// the current estimate and matched there, guided by position; a keypoint matched in only
// one of the two bracketing HQ views is found in the other by Lucas–Kanade tracking (same
// sensor on both sides). Internal to align/.

#include <vector>

#include "pairdepth/align/align_context.h"
#include "pairdepth/warp/warp.h"

namespace pairdepth {

// The two camera pairs re-matching warps between. Each warper undistorts every pixel of
// its cameras when built, so a solve builds them once, not once per view.
struct RematchWarpers {
  explicit RematchWarpers(const AlignContext& ctx);
  DepthWarper hq_depth_to_lq;  // HQ depth camera -> LQ feature camera (the view's depth)
  DepthWarper lq_to_hq_color;  // LQ feature camera -> HQ feature camera (its colour)
};

// The correspondences of every used LQ frame against HQ colour reprojected into its view
// with the estimate, matched within radius_px (LQ colour pixels) of where the estimate
// puts each keypoint.
std::vector<Correspondence> RematchedTriples(const AlignContext& ctx, const RematchWarpers& warpers,
                                             const Rigid3d& lq_from_hq, double time_offset_s,
                                             double radius_px);

}  // namespace pairdepth
