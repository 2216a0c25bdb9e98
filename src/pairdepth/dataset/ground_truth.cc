// GroundTruthMaker: HQ depth and colour into the LQ depth camera.

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <string>

#include "pairdepth/dataset/dataset.h"
#include "pairdepth/util/check.h"

namespace pairdepth {

void GroundTruthOptions::Check() const {
  if (warp.splat_radius < 0 || warp.splat_radius > 3) {
    THROW_INPUT_ERROR << "splat radius " << warp.splat_radius << ": need 0..3";
  }
  if (!(warp.edge_tolerance > 0.0 && warp.edge_tolerance < 1.0)) {
    THROW_INPUT_ERROR << "edge tolerance " << warp.edge_tolerance << ": need 0 < tolerance < 1";
  }
  if (!(hidden_tolerance >= 0.0 && hidden_tolerance < 0.5)) {
    THROW_INPUT_ERROR << "hidden tolerance " << hidden_tolerance
                      << ": need 0 (off) <= tolerance < 0.5";
  }
  if (!(occluder_clearance >= -hidden_tolerance && occluder_clearance <= 0.1)) {
    THROW_INPUT_ERROR << "occluder clearance " << occluder_clearance
                      << ": need -(hidden tolerance) .. 0.1";
  }
  if (hidden_gap_radius < 0 || hidden_gap_radius > 8) {
    THROW_INPUT_ERROR << "hidden gap radius " << hidden_gap_radius << ": need 0..8";
  }
  if (!(time_blend_tolerance >= 0.0 && time_blend_tolerance < 0.5)) {
    THROW_INPUT_ERROR << "time blend tolerance " << time_blend_tolerance
                      << ": need 0 (off) <= tolerance < 0.5";
  }
  if (!(time_blend_max_span_s > 0.0 && time_blend_max_span_s <= 1.0)) {
    THROW_INPUT_ERROR << "time blend span " << time_blend_max_span_s << " s: need 0 < span <= 1 s";
  }
  if (!(hq_edge_jump >= 0.0 && hq_edge_jump < 1.0)) {
    THROW_INPUT_ERROR << "HQ edge jump " << hq_edge_jump << ": need 0 (off) <= jump < 1";
  }
  if (see_through_radius < 0 || see_through_radius > 5) {
    THROW_INPUT_ERROR << "see-through radius " << see_through_radius << ": need 0 (off)..5";
  }
  if (!(see_through_tolerance > 0.0 && see_through_tolerance < 1.0)) {
    THROW_INPUT_ERROR << "see-through tolerance " << see_through_tolerance
                      << ": need 0 < tolerance < 1";
  }
}

namespace {

// The HQ-to-LQ warp's options, with the hidden-surface test (for either warp).
WarpOptions TargetWarpOptions(const GroundTruthOptions& options) {
  WarpOptions warp = options.warp;
  warp.hidden_tolerance = options.hidden_tolerance;
  warp.occluder_clearance = options.occluder_clearance;
  warp.hidden_gap_radius = options.hidden_gap_radius;
  return warp;
}

}  // namespace

std::string WarpMethodName(WarpMethod method) {
  return method == WarpMethod::kMesh ? "mesh" : "points";
}

WarpMethod ParseWarpMethod(const std::string& name) {
  if (name == "points") return WarpMethod::kPoints;
  if (name == "mesh") return WarpMethod::kMesh;
  THROW_INPUT_ERROR << "--warp: unknown method '" << name << "' (points or mesh)";
}

GroundTruthMaker::GroundTruthMaker(const RecordingMetadata& lq, const RecordingMetadata& hq,
                                   const Rigid3d& lq_from_hq, const GroundTruthOptions& options)
    : lq_(lq),
      hq_(hq),
      options_(options),
      lq_from_hq_(lq_from_hq),
      hq_color_from_lq_(hq.color_from_depth * lq_from_hq.Inverse()),
      hq_to_lq_(hq.depth_camera, lq.depth_camera, TargetWarpOptions(options)),
      // The HQ depth seen from the HQ colour camera only decides occlusion, so it is
      // splatted to close the pin-holes a 512x424 source leaves in a 1920x1080 view.
      hq_to_hq_color_(hq.depth_camera, hq.color_camera,
                      WarpOptions{2, options.warp.edge_tolerance, WarpMethod::kPoints}),
      lq_to_hq_color_(lq.depth_camera, hq.color_camera),
      lq_color_view_(lq) {}

cv::Mat BlendTargetsInTime(const cv::Mat& d0, const cv::Mat& d1, double weight1, double tolerance,
                           int* blended) {
  THROW_CHECK_EQ(d0.type(), CV_32FC1);
  THROW_CHECK_EQ(d1.type(), CV_32FC1);
  THROW_CHECK(d0.size() == d1.size());
  THROW_CHECK(weight1 >= 0.0 && weight1 <= 1.0);
  cv::Mat out = d0.clone();
  const float w = static_cast<float>(weight1), tol = static_cast<float>(tolerance);
  int count = 0;
  for (int y = 0; y < d0.rows; ++y) {
    const float* a = d0.ptr<float>(y);
    const float* b = d1.ptr<float>(y);
    float* o = out.ptr<float>(y);
    for (int x = 0; x < d0.cols; ++x) {
      if (!(a[x] > 0.0f) || !(b[x] > 0.0f) || std::abs(b[x] - a[x]) > tol * a[x]) continue;
      o[x] = a[x] + w * (b[x] - a[x]);
      ++count;
    }
  }
  if (blended) *blended = count;
  return out;
}

cv::Mat GroundTruthMaker::TargetDepth(const cv::Mat& hq_depth_m) const {
  const cv::Mat hq_clean = options_.hq_edge_jump > 0.0
                               ? RemoveDepthEdges(hq_depth_m, options_.hq_edge_jump)
                               : hq_depth_m;
  // The hidden-surface test reads the HQ depth as measured: the edge clean-up also drops
  // steep slopes, and the test must see them as surfaces.
  cv::Mat depth = hq_to_lq_.Warp(hq_clean, lq_from_hq_, &hq_depth_m);
  if (options_.see_through_radius > 0 && options_.warp.method == WarpMethod::kPoints) {
    depth = RemoveSeeThrough(depth, options_.see_through_tolerance, options_.see_through_radius);
  }
  return depth;
}

GroundTruthMaker::Target GroundTruthMaker::MakeBetween(const cv::Mat& hq_depth0_m,
                                                       const cv::Mat& hq_color0,
                                                       const cv::Mat& hq_depth1_m,
                                                       double weight1) const {
  Target target = Make(hq_depth0_m, hq_color0);
  if (options_.time_blend_tolerance > 0.0 && weight1 > 0.0) {
    target.depth_m = BlendTargetsInTime(target.depth_m, TargetDepth(hq_depth1_m), weight1,
                                        options_.time_blend_tolerance);
  }
  return target;
}

GroundTruthMaker::Target GroundTruthMaker::Make(const cv::Mat& hq_depth_m,
                                                const cv::Mat& hq_color) const {
  Target target;
  target.depth_m = TargetDepth(hq_depth_m);
  const cv::Mat hq_color_view_depth = hq_to_hq_color_.Warp(hq_depth_m, hq_.color_from_depth);
  target.color = lq_to_hq_color_.SampleColor(target.depth_m, hq_color, hq_color_from_lq_,
                                             &hq_color_view_depth);
  return target;
}

}  // namespace pairdepth
