// pairdepth align --lq DIR --hq DIR --out alignment.json: clock offset and rig extrinsic;
// pairdepth align --pair LQ HQ [--pair ...] --out-dir DIR: one rig over many takes;
// with --each (or --shard K/N, a cluster's share of the list) every take on its own.

#include <cmath>
#include <set>

#include "pairdepth/align/aligner.h"
#include "pairdepth/align/rig.h"
#include "pairdepth/dataset/dataset.h"
#include "pairdepth/exe/command.h"
#include "pairdepth/exe/output.h"
#include "pairdepth/io/image_io.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/json.h"

namespace fs = std::filesystem;

namespace pairdepth {
namespace {

void PrintAlignment(const AlignmentResult& r) {
  const auto q = r.lq_from_hq.RotationXyzw();
  const auto t = r.lq_from_hq.translation;
  if (r.time_offset_source == "given") {
    Print("Δ = %+.3f ms (given; t_lq = t_hq + Δ)\n", r.time_offset_s * 1e3);
  } else {
    Print("Δ = %+.3f ms ± %.3f ms (t_lq = t_hq + Δ), confidence %.2f\n", r.time_offset_s * 1e3,
          r.time_offset_std_s * 1e3, r.confidence);
  }
  Print(
      "lq_from_hq: rotation xyzw [%.6f %.6f %.6f %.6f] (%.3f° ± %.4f°), translation "
      "[%.4f %.4f %.4f] m (± %.2f mm)%s\n",
      q[0], q[1], q[2], q[3], RotationDifferenceDeg(r.lq_from_hq, Rigid3d::Identity()),
      r.rotation_std_deg, t.x(), t.y(), t.z(), r.translation_std_m * 1e3,
      r.extrinsic_source == "estimated" ? "" : (" (from " + r.extrinsic_source + ")").c_str());
  const std::string quadratic =
      r.quadratic_correspondences > 0
          ? ", " + std::to_string(r.quadratic_correspondences) + " of them over three HQ frames"
          : "";
  Print(
      "residuals: median %.2f px, 90%% %.2f px, %d inliers of %d correspondences over "
      "%zu LQ frames (%d on moving surfaces%s)\n",
      r.median_px, r.p90_px, r.inliers, r.correspondences, r.frames.size(),
      r.moving_correspondences, quadratic.c_str());
  for (const std::string& w : r.warnings) Print("WARNING: %s\n", w.c_str());
}

void PrintTiming(const AlignmentResult& r) {
  Print("time:");
  for (size_t k = 0; k < r.stage_seconds.size(); ++k) {
    Print(" %s %.1f s", r.stage_seconds[k].first.c_str(), r.stage_seconds[k].second);
    if (k < r.stage_cpu_seconds.size()) Print(" (CPU %.1f s)", r.stage_cpu_seconds[k].second);
    Print(";");
  }
  Print("\n");
}

class AlignCommand : public Command {
 public:
  std::string Name() const override { return "align"; }
  std::string Description() const override {
    return "Find the clock offset Δ (t_lq = t_hq + Δ) and the rig extrinsic lq_from_hq of an "
           "LQ/HQ recording pair from the recordings themselves (--pair ... --out-dir: one rig "
           "over many takes)";
  }
  void Register(CLI::App* app) override {
    app->add_option("--lq", lq_, "LQ recording (a folder, or an .mkv / .bag file)");
    app->add_option("--hq", hq_, "HQ recording (a folder, or an .mkv / .bag file)");
    app->add_option("--out", out_,
                    "alignment.json to write (refused if it exists, unless --force)");
    app->add_option("--pair", pair_args_,
                    "LQ and HQ recording of one take of the same rig (repeat per take; with "
                    "--out-dir): one extrinsic solved jointly, a Δ per take")
        ->type_size(2)
        ->expected(1, 1000)
        ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
    app->add_option("--out-dir", out_dir_,
                    "With --pair: folder for rig.json and <take>/alignment.json per take");
    app->add_flag("--each", each_,
                  "With --pair: align every take on its own (takes of different rigs), "
                  "<take>/alignment.json each, no joint solve and no rig.json");
    app->add_option("--shard", shard_,
                    "With --pair: K/N, align only the takes k with k % N == K, each on its own "
                    "(as --each), into the same --out-dir as the other shards (a cluster's job "
                    "array)");
    app->add_option("--plot", plot_, "Also write the loss curve over Δ as a PNG");
    app->add_option("--check", check_,
                    "Also write an overlay PNG: HQ depth edges reprojected onto LQ colour");
    time_offset_option_ = app->add_option(
        "--time-offset", given_offset_,
        "The clock offset Δ in seconds when known (synchronised sensors, still pairs: 0): only "
        "the extrinsic is solved");
    app->add_option("--extrinsic", extrinsic_file_,
                    "A known lq_from_hq (an alignment.json or rig.json): only Δ is solved");
    app->add_option("--lq-intrinsics", lq_intrinsics_, "--intrinsics for the LQ recording only");
    app->add_option("--hq-intrinsics", hq_intrinsics_, "--intrinsics for the HQ recording only");
    app->add_flag("--force", force_, "Replace existing output files");
    OptionsBinder& b = NewBinder(app);
    AddRecordingReaderOptions(b, &reader_);
    b.Add("features", &options_.features.type, "Keypoints: sift (default), orb or akaze");
    b.Add("max-features", &options_.features.max_features, "Keypoints per frame; 0 = no limit");
    b.Add("ratio", &options_.features.ratio, "Lowe ratio test threshold");
    b.Add("mutual", &options_.features.mutual, "Keep only mutual best matches");
    b.Add("feature-width", &options_.feature_width,
          "Colour is decoded at 1/2, 1/4 or 1/8 size while at least this wide");
    b.Add("frames", &options_.frames, "LQ frames to use (0 = every --stride-th frame)");
    b.Add("short-take-features", &options_.short_take_features,
          "A take with fewer LQ frames than --frames has its features taken wider, by --frames "
          "over its frames, up to 2x --feature-width (false: always --feature-width)");
    b.Add("quadratic-motion", &options_.quadratic_motion,
          "Moving points follow the parabola through three HQ frames (the bracket and its "
          "nearer neighbour) in the re-matched correspondences (default: the chord of the two "
          "bracketing frames)");
    b.Add("refine-keypoints", &options_.refine_keypoints,
          "Move each re-matched LQ keypoint to where the reprojected HQ patch lies in the LQ "
          "image, by Lucas-Kanade on contrast-normalised grey (on; false: the descriptor "
          "match's position)");
    b.Add("regular-clocks", &options_.regular_clocks,
          "Fit each sensor's stamps to the frame grid it captured on and, where they lie on one, "
          "use the fitted instants (the stamps' noise removed) in the solve (on; "
          "--regular-clocks=false uses the stamps as recorded)");
    b.Add("regular-clock-jitter", &options_.regular_clock_jitter_s,
          "Prior σ of each frame's time error on a regular clock, seconds");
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
    b.Add("start-stride", &options_.start_stride,
          "With --time-offset: the robust start matches every this-many-th used LQ frame "
          "(1 = all); re-matching then finds every frame's correspondences");
    b.Add("robust-scale", &options_.robust_scale_px, "Cauchy kernel scale, pixels");
    b.Add("frame-jitter", &options_.frame_jitter_s,
          "Prior sigma of each LQ frame's timestamp error, seconds (0 = timestamps exact)");
    b.Add("hq-frame-jitter", &options_.hq_frame_jitter_s,
          "Prior sigma of each HQ frame's timestamp error, seconds (0 = timestamps exact)");
    b.Add("max-gap-ms", &max_gap_ms_,
          "With --time-offset: LQ frames with an HQ frame within this many ms are used");
    b.Add("inlier-threshold", &options_.inlier_threshold_px, "RANSAC / inlier threshold, pixels");
    b.Add("min-inliers", &options_.min_inliers, "Refuse the pair below this many inliers");
    b.Add("min-moving", &options_.min_moving,
          "Refuse the pair below this many inliers on moving surfaces (they fix Δ)");
    b.Add("min-confidence", &options_.min_confidence,
          "Refuse when the loss curve singles out Δ less clearly than this");
    b.Add("max-offset-std", &options_.max_time_offset_std_s,
          "Refuse when Δ's 1-sigma uncertainty exceeds this, seconds");
    b.Add("spread-groups", &options_.spread_groups,
          "Groups of frame blocks left out in turn (as are the 3x3 image tiles) for the "
          "solution's spread, the honest part of sigma (0 = no spread, covariance only)");
    b.Add("max-rotation-std", &options_.max_rotation_std_deg,
          "The extrinsic is not determined when its rotation sigma exceeds this, degrees");
    b.Add("max-translation-std-mm", &max_translation_std_mm_,
          "... or its translation sigma exceeds this, millimetres");
    b.Add("keep-undetermined", &options_.keep_undetermined,
          "Write an undetermined extrinsic, flagged and with the reason, instead of refusing");
    b.Add("max-sigma", &max_sigma_,
          "With --pair: a take whose extrinsic is this many sigma from the other takes' is "
          "named (the rig moved) and left out of the joint solve");
  }

  RecordingReaderOptions ReaderFor(const std::string& intrinsics) const {
    RecordingReaderOptions r = reader_;
    if (!intrinsics.empty()) r.intrinsics = intrinsics;
    return r;
  }

  int Run() override {
    options_.max_gap_s = max_gap_ms_ * 1e-3;
    options_.max_translation_std_m = max_translation_std_mm_ * 1e-3;
    if (time_offset_option_->count() > 0) {
      options_.time_offset_given = true;
      options_.time_offset_s = given_offset_;
    }
    if (!extrinsic_file_.empty()) ReadKnownExtrinsic(extrinsic_file_, &options_);
    if (options_.extrinsic_given && options_.time_offset_given) {
      THROW_INPUT_ERROR << "--time-offset and --extrinsic: with both given there is nothing to "
                           "estimate";
    }
    options_.Check();
    reader_.Check();
    if (!pair_args_.empty()) return RunRig();
    if (lq_.empty() || hq_.empty() || out_.empty()) {
      THROW_INPUT_ERROR << "give --lq, --hq and --out (one take), or --pair LQ HQ per take with "
                           "--out-dir (one rig over many takes)";
    }
    if (!out_dir_.empty())
      THROW_INPUT_ERROR << "--out-dir goes with --pair (use --out for --lq/--hq)";
    if (each_ || !shard_.empty()) {
      THROW_INPUT_ERROR << (each_ ? "--each" : "--shard")
                        << " goes with --pair ... --out-dir (a list of takes)";
    }
    if (!plot_.empty() && options_.time_offset_given) {
      THROW_INPUT_ERROR << "--plot: there is no loss curve over Δ when Δ is given (--time-offset)";
    }
    // Refuse taken outputs before any work.
    CheckOutputPathFree(out_, force_);
    if (!plot_.empty()) CheckOutputPathFree(plot_, force_);
    if (!check_.empty()) CheckOutputPathFree(check_, force_);
    const Recording lq = OpenRecording(lq_, ReaderFor(lq_intrinsics_));
    const Recording hq = OpenRecording(hq_, ReaderFor(hq_intrinsics_));
    const AlignmentResult r = AlignRecordings(lq, hq, options_);

    if (!plot_.empty()) WriteImage(plot_, PlotLossCurve(r), force_);
    if (!check_.empty()) WriteImage(check_, MakeAlignmentOverlay(lq, hq, r), force_);
    WriteJsonFile(out_, AlignmentToJson(r, options_), force_);
    PrintAlignment(r);
    PrintTiming(r);
    Print("wrote %s\n", out_.c_str());
    return 0;
  }

  int RunRig() {
    if (!lq_.empty() || !hq_.empty() || !out_.empty() || !plot_.empty()) {
      THROW_INPUT_ERROR << "--pair goes with --out-dir (not --lq, --hq, --out or --plot)";
    }
    if (out_dir_.empty()) THROW_INPUT_ERROR << "--pair: give --out-dir for rig.json and the takes";
    if (!(max_sigma_ > 0.0)) THROW_INPUT_ERROR << "--max-sigma: must be > 0";
    THROW_CHECK_EQ(pair_args_.size() % 2, 0u);
    int shard_index = 0, shard_count = 1;
    if (!shard_.empty()) ParseShard(shard_, &shard_index, &shard_count);
    const std::vector<std::string> names = TakeNames();
    if (each_ || !shard_.empty()) return RunEach(names, shard_index, shard_count);
    // Refuse a taken output before any work; write into a staged folder.
    CheckOutputPathFree(out_dir_, force_);
    std::vector<Recording> recordings;
    recordings.reserve(pair_args_.size());
    for (size_t k = 0; k < pair_args_.size(); ++k) {
      recordings.push_back(
          OpenRecording(pair_args_[k], ReaderFor(k % 2 == 0 ? lq_intrinsics_ : hq_intrinsics_)));
    }
    std::vector<RigTake> takes;
    for (size_t k = 0; k < names.size(); ++k) {
      takes.push_back({&recordings[2 * k], &recordings[2 * k + 1], names[k]});
    }
    const RigResult rig = AlignRig(takes, options_, max_sigma_);

    StagedDirectory staged(out_dir_, force_);
    std::vector<std::string> files(takes.size());
    for (size_t k = 0; k < takes.size(); ++k) {
      if (!rig.takes[k].aligned) continue;
      files[k] = names[k] + "/alignment.json";
      fs::create_directories(staged.path() / names[k]);
      const AlignmentResult a = RigTakeAlignment(rig, k);
      WriteJsonFile(staged.path() / files[k], AlignmentToJson(a, options_), false);
      if (!check_.empty()) {
        WriteImage(staged.path() / names[k] / "check.png",
                   MakeAlignmentOverlay(*takes[k].lq, *takes[k].hq, a), false);
      }
    }
    WriteJsonFile(staged.path() / "rig.json", RigToJson(rig, files), false);
    staged.Commit();

    Print("%-16s %10s %10s %10s %10s %8s  %s\n", "take", "Δ (ms)", "own rot°", "own mm",
          "from rest", "inliers", "status");
    for (const RigTakeResult& t : rig.takes) {
      if (!t.aligned) {
        Print("%-16s %10s %10s %10s %10s %8s  refused\n", t.name.c_str(), "-", "-", "-", "-", "-");
        continue;
      }
      Print("%-16s %+10.3f %10.4f %10.2f %9.1fσ %8d  %s\n", t.name.c_str(),
            (t.in_joint ? t.joint_time_offset_s : t.own.time_offset_s) * 1e3,
            t.own.rotation_std_deg, t.own.translation_std_m * 1e3, t.distance_sigma, t.own.inliers,
            t.in_joint ? "in the joint solve" : t.excluded_reason.c_str());
    }
    const auto q = rig.lq_from_hq.RotationXyzw();
    const auto tr = rig.lq_from_hq.translation;
    Print(
        "joint lq_from_hq over %d takes: rotation xyzw [%.6f %.6f %.6f %.6f] (± %.4f°), "
        "translation [%.4f %.4f %.4f] m (± %.2f mm)\n",
        rig.JointTakes(), q[0], q[1], q[2], q[3], rig.rotation_std_deg, tr.x(), tr.y(), tr.z(),
        rig.translation_std_m * 1e3);
    for (const std::string& w : rig.warnings) Print("WARNING: %s\n", w.c_str());
    Print("wrote %s (rig.json and %d alignments)\n", out_dir_.c_str(),
          static_cast<int>(std::count_if(files.begin(), files.end(),
                                         [](const std::string& f) { return !f.empty(); })));
    return 0;
  }

  // Take names: the LQ folder's name, or its parent's when those repeat (take1/lq,
  // take2/lq), else numbered; from the whole --pair list, so every shard names a take alike.
  std::vector<std::string> TakeNames() const {
    std::vector<std::string> names;
    for (int level = 0; level < 2 && names.empty(); ++level) {
      std::set<std::string> seen;
      std::vector<std::string> candidate;
      for (size_t k = 0; k < pair_args_.size(); k += 2) {
        fs::path p = fs::absolute(pair_args_[k]).lexically_normal();
        if (p.filename().empty()) p = p.parent_path();
        const std::string name = (level == 0 ? p : p.parent_path()).filename().string();
        if (name.empty() || !seen.insert(name).second) break;
        candidate.push_back(name);
      }
      if (candidate.size() == pair_args_.size() / 2) names = candidate;
    }
    if (names.empty()) {
      for (size_t k = 0; k < pair_args_.size() / 2; ++k) {
        names.push_back((k < 10 ? "take0" : "take") + std::to_string(k));
      }
    }
    return names;
  }

  // --each / --shard: the takes k with k % count == index, each aligned on its own into
  // out_dir/<take>/ (staged, so a take's folder is whole or absent). A take's refusal does
  // not stop the others; the command then ends with an error naming every refused take.
  int RunEach(const std::vector<std::string>& names, int index, int count) {
    std::vector<size_t> mine;
    for (size_t k = static_cast<size_t>(index); k < names.size(); k += static_cast<size_t>(count)) {
      mine.push_back(k);
    }
    // Refuse taken outputs before any work: the shard's take folders (--out-dir itself is
    // shared with the other shards).
    for (size_t k : mine) CheckOutputPathFree(fs::path(out_dir_) / names[k], force_);
    // A missing or unreadable recording is bad input, refused before anything is written;
    // only the alignment itself may refuse a take and leave the others to go on.
    std::vector<Recording> recordings;
    recordings.reserve(2 * mine.size());
    for (size_t k : mine) {
      recordings.push_back(OpenRecording(pair_args_[2 * k], ReaderFor(lq_intrinsics_)));
      recordings.push_back(OpenRecording(pair_args_[2 * k + 1], ReaderFor(hq_intrinsics_)));
    }
    std::error_code ec;
    fs::create_directories(out_dir_, ec);
    if (ec) THROW_INPUT_ERROR << out_dir_ << ": cannot create folder (" << ec.message() << ")";
    std::vector<std::string> refused;
    Print("%-16s %10s %10s %10s %8s  %s\n", "take", "Δ (ms)", "rot σ°", "σ mm", "inliers",
          "status");
    for (size_t u = 0; u < mine.size(); ++u) {
      const size_t k = mine[u];
      const Recording& lq = recordings[2 * u];
      const Recording& hq = recordings[2 * u + 1];
      try {
        const AlignmentResult r = AlignRecordings(lq, hq, options_);
        StagedDirectory staged(fs::path(out_dir_) / names[k], force_);
        WriteJsonFile(staged.path() / "alignment.json", AlignmentToJson(r, options_), false);
        if (!check_.empty()) {
          WriteImage(staged.path() / "check.png", MakeAlignmentOverlay(lq, hq, r), false);
        }
        staged.Commit();
        Print("%-16s %+10.3f %10.4f %10.2f %8d  %s\n", names[k].c_str(), r.time_offset_s * 1e3,
              r.rotation_std_deg, r.translation_std_m * 1e3, r.inliers,
              r.warnings.empty() ? "aligned" : "aligned, with warnings");
      } catch (const InputError& e) {
        Print("%-16s %10s %10s %10s %8s  refused\n", names[k].c_str(), "-", "-", "-", "-");
        refused.push_back(names[k] + ": " + e.what());
      }
    }
    if (!refused.empty()) {
      std::string all;
      for (const std::string& r : refused) all += (all.empty() ? " " : "; ") + r;
      const size_t written = mine.size() - refused.size();
      THROW_INPUT_ERROR << refused.size() << " of " << mine.size() << " takes refused ("
                        << (written == 0 ? "nothing written"
                                         : "the other " + std::to_string(written) + " written in " +
                                               out_dir_)
                        << "):" << all;
    }
    const std::string shard =
        count > 1 ? ", shard " + std::to_string(index) + "/" + std::to_string(count) : "";
    Print("wrote %s (%zu alignments%s)\n", out_dir_.c_str(), mine.size(), shard.c_str());
    return 0;
  }

 private:
  std::string lq_, hq_, out_, plot_, check_, out_dir_, extrinsic_file_, shard_;
  bool each_ = false;
  std::string lq_intrinsics_, hq_intrinsics_;
  std::vector<std::string> pair_args_;
  CLI::Option* time_offset_option_ = nullptr;
  double given_offset_ = 0.0;
  double max_gap_ms_ = 15.0;
  double max_translation_std_mm_ = 20.0;
  double max_sigma_ = 3.0;
  bool force_ = false;
  RecordingReaderOptions reader_;
  AlignOptions options_;
};

}  // namespace

std::unique_ptr<Command> MakeAlignCommand() { return std::make_unique<AlignCommand>(); }

}  // namespace pairdepth
