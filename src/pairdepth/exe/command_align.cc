// pairdepth align --lq DIR --hq DIR --out alignment.json: clock offset and rig extrinsic.

#include <cstdio>
#include <iostream>

#include "pairdepth/align/aligner.h"
#include "pairdepth/exe/command.h"
#include "pairdepth/io/image_io.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/json.h"

namespace pairdepth {
namespace {

class AlignCommand : public Command {
 public:
  std::string Name() const override { return "align"; }
  std::string Description() const override {
    return "Find the clock offset Δ (t_lq = t_hq + Δ) and the rig extrinsic lq_from_hq of an "
           "unsynchronised LQ/HQ recording pair from the recordings themselves";
  }
  void Register(CLI::App* app) override {
    app->add_option("--lq", lq_, "LQ recording folder")->required();
    app->add_option("--hq", hq_, "HQ recording folder (needs depth)")->required();
    app->add_option("--out", out_, "alignment.json to write (refused if it exists, unless --force)")
        ->required();
    app->add_option("--plot", plot_, "Also write the loss curve over Δ as a PNG");
    app->add_option("--check", check_,
                    "Also write an overlay PNG: HQ depth edges reprojected onto LQ colour");
    app->add_flag("--force", force_, "Replace existing output files");
    OptionsBinder& b = NewBinder(app);
    b.Add("features", &options_.features.type, "Keypoints: sift (default), orb or akaze");
    b.Add("max-features", &options_.features.max_features, "Keypoints per frame; 0 = no limit");
    b.Add("ratio", &options_.features.ratio, "Lowe ratio test threshold");
    b.Add("mutual", &options_.features.mutual, "Keep only mutual best matches");
    b.Add("feature-width", &options_.feature_width,
          "Colour is decoded at 1/2, 1/4 or 1/8 size while at least this wide");
    b.Add("frames", &options_.frames, "LQ frames to use (0 = every --stride-th frame)");
    b.Add("block-length", &options_.block_length, "Consecutive LQ frames per block");
    b.Add("stride", &options_.stride, "Step between used LQ frames");
    b.Add("offset-guess", &options_.time_offset_guess_s, "Centre of the Δ search, seconds");
    b.Add("max-offset", &options_.max_offset_s,
          "Search Δ within offset-guess ± this, seconds (beyond search-window, motion "
          "cross-correlation narrows it first)");
    b.Add("search-window", &options_.search_window_s,
          "Half-width of the keypoint-based Δ search, seconds");
    b.Add("curve-step", &options_.curve_step_s, "Spacing of the reported loss curve, seconds");
    b.Add("rematch-iterations", &options_.rematch_iterations,
          "Rounds of re-matching against HQ colour reprojected into the LQ view");
    b.Add("rematch-radius", &options_.rematch_radius_px, "Guided matching radius, LQ pixels");
    b.Add("robust-scale", &options_.robust_scale_px, "Cauchy kernel scale, pixels");
    b.Add("frame-jitter", &options_.frame_jitter_s,
          "Prior sigma of each frame's timestamp error, seconds (0 = timestamps exact)");
    b.Add("inlier-threshold", &options_.inlier_threshold_px, "RANSAC / inlier threshold, pixels");
    b.Add("min-inliers", &options_.min_inliers, "Refuse the pair below this many inliers");
    b.Add("min-moving", &options_.min_moving,
          "Refuse the pair below this many inliers on moving surfaces (they fix Δ)");
    b.Add("min-confidence", &options_.min_confidence,
          "Refuse when the loss curve singles out Δ less clearly than this");
    b.Add("max-offset-std", &options_.max_time_offset_std_s,
          "Refuse when Δ's 1-sigma uncertainty exceeds this, seconds");
  }
  int Run() override {
    options_.Check();
    // Refuse taken outputs before any work.
    CheckOutputPathFree(out_, force_);
    if (!plot_.empty()) CheckOutputPathFree(plot_, force_);
    if (!check_.empty()) CheckOutputPathFree(check_, force_);
    const Recording lq = OpenRecording(lq_, RecordingReaderOptions{});
    const Recording hq = OpenRecording(hq_, RecordingReaderOptions{});
    const AlignmentResult r = AlignRecordings(lq, hq, options_);

    if (!plot_.empty()) WriteImage(plot_, PlotLossCurve(r), force_);
    if (!check_.empty()) WriteImage(check_, MakeAlignmentOverlay(lq, hq, r), force_);
    WriteJsonFile(out_, AlignmentToJson(r, options_), force_);

    const auto q = r.lq_from_hq.RotationXyzw();
    const auto t = r.lq_from_hq.translation;
    std::printf("Δ = %+.3f ms ± %.3f ms (t_lq = t_hq + Δ), confidence %.2f\n",
                r.time_offset_s * 1e3, r.time_offset_std_s * 1e3, r.confidence);
    std::printf(
        "lq_from_hq: rotation xyzw [%.6f %.6f %.6f %.6f] (%.3f° ± %.4f°), translation "
        "[%.4f %.4f %.4f] m (± %.2f mm)\n",
        q[0], q[1], q[2], q[3], 2.0 * std::acos(std::min(1.0, std::abs(q[3]))) * 180.0 / M_PI,
        r.rotation_std_deg, t.x(), t.y(), t.z(), r.translation_std_m * 1e3);
    std::printf(
        "residuals: median %.2f px, 90%% %.2f px, %d inliers of %d correspondences over "
        "%zu LQ frames (%d on moving surfaces)\n",
        r.median_px, r.p90_px, r.inliers, r.correspondences, r.frames.size(),
        r.moving_correspondences);
    std::printf("time:");
    for (size_t k = 0; k < r.stage_seconds.size(); ++k) {
      std::printf(" %s %.1f s", r.stage_seconds[k].first.c_str(), r.stage_seconds[k].second);
      if (k < r.stage_cpu_seconds.size())
        std::printf(" (CPU %.1f s)", r.stage_cpu_seconds[k].second);
      std::printf(";");
    }
    std::printf("\nwrote %s\n", out_.c_str());
    return 0;
  }

 private:
  std::string lq_, hq_, out_, plot_, check_;
  bool force_ = false;
  AlignOptions options_;
};

}  // namespace

std::unique_ptr<Command> MakeAlignCommand() { return std::make_unique<AlignCommand>(); }

}  // namespace pairdepth
