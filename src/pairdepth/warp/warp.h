#pragma once
// Z-buffered reprojection of depth (and colour) between cameras: the ground-truth builder
// (HQ depth into the LQ view), the aligner (HQ depth into the HQ colour view to lift
// keypoints; HQ colour into the LQ view to re-match) and the reports all use it.
//
// Conventions: depth maps are CV_32FC1 metres with 0 = no measurement (never NaN);
// `target_from_source` maps points of the source camera frame into the target frame.
// Every projection is bounds-checked (a point just outside the image never wraps around),
// points at or behind the target camera are dropped, and target pixels no source point
// reaches stay 0.

#include <opencv2/core.hpp>
#include <vector>

#include "pairdepth/geometry/camera.h"
#include "pairdepth/geometry/rigid3d.h"

namespace pairdepth {

enum class WarpMethod {
  kPoints,  // each source pixel's point lands in one target pixel (the paper's warp)
  kMesh,    // the source depth map as a triangle mesh, rasterised at target pixel centres
};

struct WarpOptions {
  // 0: each source point writes the one target pixel it projects into (the paper's
  // behaviour: a sparser source leaves pin-holes, masked as invalid downstream).
  // r > 0: each point also offers its depth to the (2r+1)^2 footprint around that pixel,
  // but a footprint only fills pixels that no point projected into directly, and only
  // when the footprint candidates there agree with each other within
  // `edge_tolerance` (relative depth), so that splats close pin-holes without bleeding
  // foreground over background across depth edges.
  int splat_radius = 0;
  double edge_tolerance = 0.03;
  // kPoints (default): z-buffered points, optionally splatted (above). A target pixel takes
  // the depth of a point that lands somewhere in it, not at its centre: on a slanted
  // surface that costs up to half a pixel's depth change, and a sparser source leaves
  // pin-holes.
  // kMesh: each 2x2 block of valid source pixels is two triangles, rasterised into the
  // target with a z-buffer and perspective-correct depth at every covered pixel centre: a
  // dense target, exact on planes, and no see-through (a surface has no pin-holes). A
  // triangle whose corner depths span more than `edge_tolerance` x the nearest is not a
  // surface (it would bridge a depth edge) and is skipped. splat_radius is ignored.
  WarpMethod method = WarpMethod::kPoints;
  // > 0: target pixels the source cannot vouch for are 0. A pixel's ray is walked from
  // the nearest source depth to just before its surface; if any point on it lies more than
  // `hidden_tolerance` (relative) behind a surface the source sees, the source never saw
  // the space in front of the pixel's surface, so something it does not see may stand
  // there. The case that matters: beside a silhouette the source dropped its grazing
  // pixels and sees the background past the edge, and that background lands on target
  // pixels that truly see the foreground. 0 = off.
  double hidden_tolerance = 0.0;
  // The part of the ray well in front of the pixel's surface (nearer than
  // (1 - occluder_zone) x its depth) is held to a stricter rule: there a source surface at
  // the ray's depth is not the pixel's own surface but an occluder the ray passes through
  // or grazes, so a ray point is hidden as soon as a surface the source saw lies less than
  // `occluder_clearance` (relative) behind it, or anywhere in front of it. The case that
  // matters: a target pixel on a rounded foreground's rim (a leg beside a narrow gap, an
  // arm beside the torso) whose ray grazes the foreground -- which the source saw only
  // short of its rim -- and goes on to a background the source saw past its own
  // silhouette; the ray then lies at most millimetres behind the foreground's surface. It
  // also drops background pixels whose ray passes within the clearance of a foreground
  // (conservative). Used only when hidden_tolerance > 0; -hidden_tolerance <=
  // occluder_clearance (at -hidden_tolerance the whole ray has one rule).
  double occluder_clearance = 0.01;
  double occluder_zone = 0.1;
  // For that test only, source pixels with no depth within this radius of valid ones count
  // as at the nearest of those depths: time-of-flight sensors drop the grazing pixels at a
  // silhouette (and RemoveDepthEdges drops both sides of an edge), so without this the
  // rays that cross a foreground object just inside its silhouette would find no surface
  // in front of them. It also drops up to this many source pixels of true background
  // beside a foreground edge: a conservative target.
  int hidden_gap_radius = 2;
};

// Reprojects depth maps from one camera into another. Construction precomputes the
// source camera's rays (undistortion is done once), so Warp() costs one transform and
// one projection per valid source pixel.
class DepthWarper {
 public:
  DepthWarper(const PinholeCamera& source, const PinholeCamera& target,
              const WarpOptions& options = {});

  // source_depth_m: CV_32FC1 of the source camera's size (CheckError otherwise).
  // Returns CV_32FC1 of the target's size: the z-depth, in the target frame, of the
  // nearest source surface seen through each pixel; 0 where none.
  // `seen_depth_m` (optional, CV_32FC1 of the source's size): the sensor's depth before
  // clean-ups that drop valid pixels, which the hidden-surface test takes as surfaces too
  // where `source_depth_m` has a hole (RemoveDepthEdges drops a steeply slanted surface
  // along with the flying pixels at its silhouette; the test must still see that surface,
  // or the background past it passes as unoccluded). Where both have depth, the nearer
  // counts.
  cv::Mat Warp(const cv::Mat& source_depth_m, const Rigid3d& target_from_source,
               const cv::Mat* seen_depth_m = nullptr) const;

  // SampleColorIntoView with this warper's precomputed rays: the source is the view whose
  // depth is known (`source_depth_m`), the target the colour camera (`color` of the
  // target's size; `color_view_depth_m` the optional depth seen from it). Keep one warper
  // per camera pair to skip the undistortion of every pixel on each call.
  cv::Mat SampleColor(const cv::Mat& source_depth_m, const cv::Mat& color,
                      const Rigid3d& target_from_source,
                      const cv::Mat* color_view_depth_m = nullptr,
                      double occlusion_tolerance = 0.03) const;

  const PinholeCamera& source() const { return source_; }
  const PinholeCamera& target() const { return target_; }

 private:
  // WarpOptions::hidden_tolerance's test on the warped `target_depth_m`; `seen_depth_m`
  // as in Warp() (may be null).
  void RemoveHidden(const cv::Mat& source_depth_m, const cv::Mat* seen_depth_m,
                    const Rigid3d& target_from_source, cv::Mat* target_depth_m) const;

  PinholeCamera source_, target_;
  WarpOptions options_;
  // The source pixels unprojected at depth 1 (z = 1): their normalised coordinates x/z
  // and y/z, one array each (structure of arrays, so that Warp() vectorises).
  std::vector<float> ray_x_, ray_y_;
  // Squared normalised radius beyond which points are outside the target's lens model
  // (its distortion polynomial folds them back into the image); infinite if undistorted.
  float target_max_r2_ = 0.0f;
  float source_max_r2_ = 0.0f;
  // The target pixels' rays at z = 1, for the hidden-surface test (empty when it is off).
  std::vector<float> target_ray_x_, target_ray_y_;
};

// One-off convenience over DepthWarper.
cv::Mat WarpDepth(const cv::Mat& source_depth_m, const PinholeCamera& source,
                  const PinholeCamera& target, const Rigid3d& target_from_source,
                  const WarpOptions& options = {});

// Resamples a colour image into a view whose depth is known: for each target pixel with
// depth > 0, the 3D point is moved into the colour camera (`color_from_target`),
// projected, and the colour image is sampled there bilinearly. Pixels with no depth, or
// whose point falls outside the colour image or behind it, are 0. `color` may be
// CV_8UC1 or CV_8UC3 and of any size matching `color_camera`; the result has the same
// type and the target's size.
//
// If `color_view_depth_m` (the source depth seen from the colour camera, e.g. DepthWarper
// output; same size as the colour image) is given, pixels whose point is hidden from the
// colour camera by a nearer surface (farther than `occlusion_tolerance` relative depth
// behind it) are 0 as well, so occluded surfaces do not borrow the occluder's colour.
// Points in the outer half-pixel ring of the colour image take the border pixels' colour.
// Each call undistorts every target pixel once; for a stream of frames keep a
// DepthWarper(target, color_camera) and call its SampleColor().
cv::Mat SampleColorIntoView(const cv::Mat& target_depth_m, const PinholeCamera& target,
                            const cv::Mat& color, const PinholeCamera& color_camera,
                            const Rigid3d& color_from_target,
                            const cv::Mat* color_view_depth_m = nullptr,
                            double occlusion_tolerance = 0.03);

// Clean-ups for depth used as ground truth (the dataset builder applies both).

// Drops pixels at depth discontinuities: where the depths within `radius` (valid ones
// only) span more than `relative_jump` × the pixel's depth. Time-of-flight sensors
// report "flying pixels" there, values between the two surfaces that belong to neither.
cv::Mat RemoveDepthEdges(const cv::Mat& depth_m, double relative_jump, int radius = 1);

// Drops pixels that see a far surface through the gaps of a nearer one: a sparse source
// warped into a denser view leaves pin-holes in a foreground surface, and z-buffering
// lets background points land in them. A pixel is dropped when a valid pixel within
// `radius` is nearer by more than `relative_tolerance` × its depth. This also drops a
// `radius`-wide band of true background beside foreground edges: a conservative target.
cv::Mat RemoveSeeThrough(const cv::Mat& depth_m, double relative_tolerance, int radius = 1);

}  // namespace pairdepth
