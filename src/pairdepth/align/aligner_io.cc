// alignment.json, the loss-curve plot and the --check overlay.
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

AlignmentResult KnownAlignment(const Recording& lq, const Recording& hq, double time_offset_s,
                               const Rigid3d& lq_from_hq) {
  THROW_CHECK(lq.NumFrames() > 0 && hq.NumFrames() > 0);
  AlignmentResult a;
  a.time_offset_s = time_offset_s;
  a.lq_from_hq = lq_from_hq;
  a.lq_path = lq.root().string();
  a.hq_path = hq.root().string();
  a.lq_frames = lq.NumFrames();
  a.hq_frames = hq.NumFrames();
  a.lq_first_timestamp_s = lq.frames().front().timestamp_s;
  a.hq_first_timestamp_s = hq.frames().front().timestamp_s;
  return a;
}

namespace {

// An uncertainty to 6 significant digits. The Gauss–Newton covariance's σs differ between
// runs with more than one thread in their last one or two of 17 digits (the solution does
// not; measured: 0.0349180519715551 against …55064), and a σ is itself an estimate good to
// a few per cent: written rounded, alignment.json is byte-identical across runs.
double Sigma(double value) {
  if (!std::isfinite(value) || value == 0.0) return value;
  const double scale = std::pow(10.0, 5 - std::floor(std::log10(std::abs(value))));
  return std::round(value * scale) / scale;
}

Json SpreadToJson(const AlignmentResult::Spread& s) {
  return {{"groups", s.groups},
          {"time_offset_s", Sigma(s.time_offset_std_s)},
          {"rotation_deg", Sigma(s.rotation_std_deg)},
          {"translation_m", Sigma(s.translation_std_m)}};
}

}  // namespace

Json AlignmentToJson(const AlignmentResult& r, const AlignOptions& o) {
  Json curve = Json::array();
  for (const LossCurvePoint& p : r.loss_curve) {
    curve.push_back({{"time_offset_s", p.time_offset_s},
                     {"loss_px", p.loss_px},
                     {"correspondences", p.correspondences}});
  }
  Json frames = Json::array();
  for (const AlignedFrame& f : r.frames) {
    frames.push_back({{"lq", f.lq},
                      {"hq0", f.hq0},
                      {"hq1", f.hq1},
                      {"alpha", f.alpha},
                      {"correspondences", f.correspondences},
                      {"inliers", f.inliers},
                      {"median_px", f.median_px}});
  }
  Json timing = Json::object();
  for (const auto& [name, seconds] : r.stage_seconds) timing[name] = seconds;
  Json cpu_timing = Json::object();
  for (const auto& [name, seconds] : r.stage_cpu_seconds) cpu_timing[name] = seconds;
  return {
      {"format", kAlignmentFormatName},
      {"version", 1},
      {"time_offset_s", r.time_offset_s},
      {"time_offset_std_s", Sigma(r.time_offset_std_s)},
      {"time_offset_source", r.time_offset_source},
      {"lq_from_hq", Rigid3dToJson(r.lq_from_hq)},
      {"lq_from_hq_std",
       {{"rotation_deg", Sigma(r.rotation_std_deg)}, {"translation_m", Sigma(r.translation_std_m)}}},
      {"extrinsic_source", r.extrinsic_source},
      {"extrinsic_determined", r.extrinsic_determined},
      {"warnings", r.warnings},
      {"uncertainty",
       {{"covariance",
         {{"time_offset_s", Sigma(r.covariance_time_offset_std_s)},
          {"rotation_deg", Sigma(r.covariance_rotation_std_deg)},
          {"translation_m", Sigma(r.covariance_translation_std_m)},
          {"rotation_translation_correlation", Sigma(r.rotation_translation_correlation)}}},
        {"spread",
         {{"frame_blocks", SpreadToJson(r.spread_blocks)},
          {"image_tiles", SpreadToJson(r.spread_tiles)}}}}},
      {"inlier_depth_m",
       {{"median", r.inlier_depth_median_m},
        {"p10", r.inlier_depth_p10_m},
        {"p90", r.inlier_depth_p90_m}}},
      {"confidence", r.time_offset_source == "given" ? Json(nullptr) : Json(r.confidence)},
      {"loss_curve", curve},
      {"residuals",
       {{"median_px", r.median_px},
        {"p90_px", r.p90_px},
        {"correspondences", r.correspondences},
        {"inliers", r.inliers},
        {"inlier_threshold_px", o.inlier_threshold_px},
        {"moving_correspondences", r.moving_correspondences}}},
      {"frames", frames},
      {"presearch",
       {{"used", r.presearch_used},
        {"time_offset_s", r.presearch_offset_s},
        {"peak_correlation", r.presearch_peak}}},
      {"rematch_iterations", r.rematch_iterations},
      {"recordings",
       {{"lq",
         {{"path", r.lq_path},
          {"frames", r.lq_frames},
          {"first_timestamp_s", r.lq_first_timestamp_s}}},
        {"hq",
         {{"path", r.hq_path},
          {"frames", r.hq_frames},
          {"first_timestamp_s", r.hq_first_timestamp_s}}}}},
      {"options",
       {{"features", o.features.type},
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
        {"rematch_radius_px", o.rematch_radius_px},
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
        {"keep_undetermined", o.keep_undetermined}}},
      {"timing_s", timing},
      {"cpu_timing_s", cpu_timing},
  };
}

AlignmentResult ReadAlignment(const std::filesystem::path& path) {
  const Json root = ReadJsonFile(path);
  const JsonField f(path.string(), &root);
  if (f["format"].String() != kAlignmentFormatName) {
    f["format"].Fail(std::string("expected \"") + kAlignmentFormatName + "\"");
  }
  if (f["version"].Integer() != 1) f["version"].Fail("unsupported version (expected 1)");
  AlignmentResult r;
  r.time_offset_s = f["time_offset_s"].FiniteDouble();
  r.lq_from_hq = ParseRigid3dJson(f["lq_from_hq"]);
  if (f.Has("time_offset_std_s")) r.time_offset_std_s = f["time_offset_std_s"].FiniteDouble();
  if (f.Has("confidence") && !f["confidence"].value().is_null())
    r.confidence = f["confidence"].FiniteDouble();
  if (f.Has("time_offset_source")) {
    r.time_offset_source = f["time_offset_source"].String();
    if (r.time_offset_source != "given" && r.time_offset_source != "estimated")
      f["time_offset_source"].Fail("expected \"given\" or \"estimated\"");
  }
  if (f.Has("lq_from_hq_std")) {
    r.rotation_std_deg = f["lq_from_hq_std"]["rotation_deg"].FiniteDouble();
    r.translation_std_m = f["lq_from_hq_std"]["translation_m"].FiniteDouble();
  }
  if (f.Has("extrinsic_source")) r.extrinsic_source = f["extrinsic_source"].String();
  if (f.Has("extrinsic_determined")) {
    if (!f["extrinsic_determined"].value().is_boolean())
      f["extrinsic_determined"].Fail("expected true or false");
    r.extrinsic_determined = f["extrinsic_determined"].value().get<bool>();
  }
  if (f.Has("warnings")) {
    for (size_t i = 0; i < f["warnings"].ArraySize(); ++i)
      r.warnings.push_back(f["warnings"][i].String());
  }
  if (f.Has("loss_curve")) {
    const JsonField curve = f["loss_curve"];
    for (size_t i = 0; i < curve.ArraySize(); ++i) {
      LossCurvePoint p;
      p.time_offset_s = curve[i]["time_offset_s"].FiniteDouble();
      p.loss_px = curve[i]["loss_px"].FiniteDouble();
      p.correspondences = static_cast<int>(curve[i]["correspondences"].Integer());
      r.loss_curve.push_back(p);
    }
  }
  if (f.Has("residuals")) {
    const JsonField res = f["residuals"];
    r.median_px = res["median_px"].FiniteDouble();
    r.p90_px = res["p90_px"].FiniteDouble();
    r.correspondences = static_cast<int>(res["correspondences"].Integer());
    r.inliers = static_cast<int>(res["inliers"].Integer());
  }
  if (f.Has("frames")) {
    const JsonField frames = f["frames"];
    for (size_t i = 0; i < frames.ArraySize(); ++i) {
      AlignedFrame a;
      a.lq = static_cast<size_t>(frames[i]["lq"].Integer());
      a.hq0 = static_cast<size_t>(frames[i]["hq0"].Integer());
      a.hq1 = static_cast<size_t>(frames[i]["hq1"].Integer());
      a.alpha = frames[i]["alpha"].FiniteDouble();
      r.frames.push_back(a);
    }
  }
  if (f.Has("recordings")) {
    const JsonField rec = f["recordings"];
    r.lq_path = rec["lq"]["path"].String();
    r.hq_path = rec["hq"]["path"].String();
    r.lq_frames = static_cast<size_t>(rec["lq"]["frames"].Integer());
    r.hq_frames = static_cast<size_t>(rec["hq"]["frames"].Integer());
    r.lq_first_timestamp_s = rec["lq"]["first_timestamp_s"].FiniteDouble();
    r.hq_first_timestamp_s = rec["hq"]["first_timestamp_s"].FiniteDouble();
  }
  return r;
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

cv::Mat PlotLossCurve(const AlignmentResult& result) {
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

cv::Mat MakeAlignmentOverlay(const Recording& lq, const Recording& hq,
                             const AlignmentResult& result, int frames) {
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
    // Depth edges: a jump of more than 4 % to a neighbour, or the border of valid depth.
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
