// alignment.json with the solver's options, a known extrinsic for --extrinsic, the
// loss-curve plot and the --check overlay.
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "pairdepth/align/aligner.h"
#include "pairdepth/io/recording.h"
#include "pairdepth/io/visualize.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/strings.h"
#include "pairdepth/warp/warp.h"

namespace pairdepth {

namespace {

// "options": the solver's options, for a reader to see how the alignment was found.
Json AlignOptionsToJson(const AlignOptions& o) {
  return {{"features", o.features.type},
          {"max_features", o.features.max_features},
          {"ratio", o.features.ratio},
          {"mutual", o.features.mutual},
          {"feature_width", o.feature_width},
          {"frames", o.frames},
          {"block_length", o.block_length},
          {"stride", o.stride},
          {"offset_guess_s", o.time_offset_guess_s},
          {"max_offset_s", o.max_offset_s},
          {"search_window_s", o.search_window_s},
          {"curve_step_s", o.curve_step_s},
          {"rematch_iterations", o.rematch_iterations},
          {"start_stride", o.start_stride},
          {"rematch_radius_px", o.rematch_radius_px},
          {"quadratic_motion", o.quadratic_motion},
          {"refine_keypoints", o.refine_keypoints},
          {"regular_clocks", o.regular_clocks},
          {"regular_clock_jitter_s", o.regular_clock_jitter_s},
          {"robust_scale_px", o.robust_scale_px},
          {"frame_jitter_s", o.frame_jitter_s},
          {"inlier_threshold_px", o.inlier_threshold_px},
          {"min_inliers", o.min_inliers},
          {"min_moving", o.min_moving},
          {"min_confidence", o.min_confidence},
          {"max_offset_std_s", o.max_time_offset_std_s},
          {"hq_frame_jitter_s", o.hq_frame_jitter_s},
          {"time_offset_given", o.time_offset_given},
          {"max_gap_s", o.max_gap_s},
          {"spread_groups", o.spread_groups},
          {"max_rotation_std_deg", o.max_rotation_std_deg},
          {"max_translation_std_m", o.max_translation_std_m},
          {"keep_undetermined", o.keep_undetermined},
          {"short_take_features", o.short_take_features}};
}

}  // namespace

Json AlignmentToJson(const Alignment& alignment, const AlignOptions& options) {
  Json json = AlignmentToJson(alignment);
  json["residuals"]["inlier_threshold_px"] = options.inlier_threshold_px;
  json["options"] = AlignOptionsToJson(options);
  return json;
}

Json AlignmentToJson(const AlignmentResult& result, const AlignOptions& options) {
  Json json = AlignmentToJson(static_cast<const Alignment&>(result), options);
  if (result.feature_width_used > 0) {
    json["options"]["feature_width_used"] = result.feature_width_used;
  }
  if (result.start_frames > 0) json["options"]["start_frames_used"] = result.start_frames;
  return json;
}

void ReadKnownExtrinsic(const std::filesystem::path& path, AlignOptions* options) {
  const Json root = ReadJsonFile(path);
  const JsonField f(path.string(), &root);
  const std::string format = f["format"].String();
  if (format != kAlignmentFormatName && format != "pairdepth-rig") {
    f["format"].Fail(std::string("expected \"") + kAlignmentFormatName +
                     "\" or \"pairdepth-rig\" (an alignment.json or a rig.json)");
  }
  if (f["version"].Integer() != 1) f["version"].Fail("unsupported version (expected 1)");
  if (f.Has("extrinsic_determined") && f["extrinsic_determined"].value().is_boolean() &&
      !f["extrinsic_determined"].value().get<bool>()) {
    f["extrinsic_determined"].Fail(
        "this alignment's extrinsic is flagged as not determined; it cannot serve as a known "
        "rig");
  }
  options->extrinsic = ParseRigid3dJson(f["lq_from_hq"]);
  options->extrinsic_given = true;
  options->extrinsic_source = path.string();
  options->extrinsic_rotation_std_deg = 0.0;
  options->extrinsic_translation_std_m = 0.0;
  if (f.Has("lq_from_hq_std")) {
    options->extrinsic_rotation_std_deg = f["lq_from_hq_std"]["rotation_deg"].FiniteDouble();
    options->extrinsic_translation_std_m = f["lq_from_hq_std"]["translation_m"].FiniteDouble();
  }
}

cv::Mat PlotLossCurve(const Alignment& result) {
  PlotSeries series;
  for (const LossCurvePoint& p : result.loss_curve) {
    series.x.push_back(p.time_offset_s * 1e3);
    series.y.push_back(p.loss_px);
  }
  series.label = "reprojection loss";
  PlotOptions options;
  options.title = "Clock offset search: t_lq = t_hq + delta";
  options.x_label = "delta (ms)";
  options.y_label = "mean reprojection error, truncated (px)";
  options.markers_x = {result.time_offset_s * 1e3};
  char caption[96];
  std::snprintf(caption, sizeof(caption), "delta = %.2f ms, confidence %.2f",
                result.time_offset_s * 1e3, result.confidence);
  options.marker_label = caption;
  return PlotLines({series}, options);
}

namespace {

// Depth edges (255) of a depth map: the near side of a jump of more than 4 % to a
// neighbour, dilated by one pixel to be visible in the overlay.
cv::Mat DepthEdges(const cv::Mat& depth) {
  cv::Mat edges(depth.size(), CV_8UC1, cv::Scalar(0));
  for (int y = 1; y + 1 < depth.rows; ++y) {
    for (int x = 1; x + 1 < depth.cols; ++x) {
      const float d = depth.at<float>(y, x);
      if (d <= 0) continue;
      for (const auto& [dx, dy] :
           {std::pair(1, 0), std::pair(0, 1), std::pair(-1, 0), std::pair(0, -1)}) {
        const float e = depth.at<float>(y + dy, x + dx);
        if (e > 0 && e > d * 1.04f) {  // this pixel is the near side of an edge
          edges.at<uint8_t>(y, x) = 255;
          break;
        }
      }
    }
  }
  cv::dilate(edges, edges, cv::Mat());
  return edges;
}

}  // namespace

cv::Mat MakeAlignmentOverlay(const Recording& lq, const Recording& hq, const Alignment& result,
                             int frames) {
  THROW_CHECK_GT(frames, 0);
  std::vector<Tile> tiles;
  if (result.frames.empty()) return cv::Mat();
  const RecordingMetadata& lq_meta = lq.metadata();
  const RecordingMetadata& hq_meta = hq.metadata();
  WarpOptions splat;
  splat.splat_radius = 1;
  const DepthWarper warper(hq_meta.depth_camera, lq_meta.color_camera, splat);
  const Rigid3d lqcolor_from_hq = lq_meta.color_from_depth * result.lq_from_hq;
  const int n = std::min<int>(frames, static_cast<int>(result.frames.size()));
  for (int k = 0; k < n; ++k) {
    const AlignedFrame& f = result.frames[(result.frames.size() - 1) * (2 * k + 1) / (2 * n)];
    const size_t j = f.alpha < 0.5 ? f.hq0 : f.hq1;
    cv::Mat color = lq.ReadColor(f.lq);
    const cv::Mat depth = warper.Warp(hq.ReadDepthMeters(j), lqcolor_from_hq);
    const cv::Mat edges = DepthEdges(depth);
    cv::Mat overlay = color.clone();
    overlay.setTo(cv::Scalar(255, 0, 255), edges);
    cv::addWeighted(color, 0.35, overlay, 0.65, 0.0, overlay);
    const double dt_ms =
        (lq.Timestamps()[f.lq] - (hq.Timestamps()[j] + result.time_offset_s)) * 1e3;
    char caption[128];
    std::snprintf(caption, sizeof(caption), "LQ %zu + HQ %zu depth edges (dt %.1f ms)", f.lq, j,
                  dt_ms);
    tiles.push_back({overlay, caption});
    tiles.push_back({ColorizeDepth(depth, 0.3, 5.0), "HQ depth in the LQ view"});
  }
  return MakeContactSheet(tiles, 2, 360);
}

}  // namespace pairdepth
