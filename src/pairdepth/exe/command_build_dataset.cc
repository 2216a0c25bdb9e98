// pairdepth build-dataset --pair LQ HQ ALIGNMENT [--pair ...] --out DATASET: ground truth
// and folds for training.

#include "pairdepth/dataset/dataset.h"
#include "pairdepth/exe/command.h"
#include "pairdepth/exe/output.h"
#include "pairdepth/io/image_io.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"

namespace pairdepth {
namespace {

class BuildDatasetCommand : public Command {
 public:
  std::string Name() const override { return "build-dataset"; }
  std::string Description() const override {
    return "Build the training dataset: HQ depth reprojected into the LQ view as ground truth "
           "for every LQ frame within the time gap, masks, and folds P1/P2/Ptest";
  }
  void Register(CLI::App* app) override {
    app->add_option("--pair", pair_args_,
                    "LQ recording, HQ recording and their alignment.json (repeat per take)")
        ->type_size(3)
        ->expected(1, 1000)
        ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll)
        ->required();
    app->add_option("--out", out_, "Dataset folder to write (refused if it exists, unless --force)")
        ->required();
    app->add_option("--mask-dir", mask_dirs_,
                    "With --mask folder: the mask folder of each --pair, in the same order");
    app->add_option("--check", check_,
                    "Also write a contact sheet PNG: LQ colour | LQ depth | target | error");
    app->add_flag("--force", force_,
                  "Replace an existing dataset, or discard an unfinished build of other inputs");
    OptionsBinder& b = NewBinder(app);
    b.Add("max-gap-ms", &max_gap_ms_,
          "Keep LQ frames whose matched HQ frame is within this many ms (5 to fine-tune)");
    b.Add("frame-stride", &options_.frame_stride,
          "Consider every n-th LQ frame (neighbouring frames are near-duplicates)");
    b.Add("mask", &mask_source_, "Foreground mask: none, range (LQ depth range) or folder");
    b.Add("mask-min", &options_.range.min_m, "--mask range: nearest depth, m");
    b.Add("mask-max", &options_.range.max_m, "--mask range: farthest depth, m");
    b.Add("warp", &warp_,
          "HQ depth into the LQ view: mesh (a dense target exact at pixel centres) or points "
          "(the paper's z-buffered points, sparse)");
    b.Add("hidden-tolerance", &options_.ground_truth.hidden_tolerance,
          "Drop targets whose LQ ray passes this far (relative) behind an HQ surface: the "
          "background the HQ sees past a silhouette or through a gap (0 = keep)");
    b.Add("splat-radius", &options_.ground_truth.warp.splat_radius,
          "--warp points: splat HQ points over (2r+1)^2 LQ pixels to close pin-holes (0: sparse "
          "target)");
    b.Add("time-blend", &options_.ground_truth.time_blend_tolerance,
          "Interpolate the target between the two HQ frames around the LQ instant where "
          "their depths agree within this (relative; 0 = the nearer frame alone, the paper)");
    b.Add("hq-edge-jump", &options_.ground_truth.hq_edge_jump,
          "Drop HQ pixels at relative depth jumps above this (flying pixels; 0 = keep)");
    b.Add("see-through-radius", &options_.ground_truth.see_through_radius,
          "--warp points: drop targets with a nearer surface within this many pixels (0 = keep)");
    b.Add("hidden-gap-radius", &options_.ground_truth.hidden_gap_radius,
          "Hidden-surface test: HQ holes within this many pixels of depth count as at its "
          "nearest");
    b.Add("occluder-clearance", &options_.ground_truth.occluder_clearance,
          "Hidden-surface test: well in front of a target, a ray within this (relative) of an "
          "HQ surface is blocked");
    b.Add("lq-gross-bound", &options_.lq_gross_bound,
          "Target check: a target pixel more than this x the LQ depth off it disagrees");
    b.Add("warn-off-lq", &options_.warn_disagreeing_share,
          "Warn about a sequence whose share of disagreeing target pixels is above this");
    b.Add("test-share", &options_.folds.test_share, "Share of sequences in Ptest");
    b.Add("seed", &seed_, "Seed of the fold assignment");
    b.Add("shard", &shard_,
          "K/N: build only the pairs k with k % N == K, as shard K of N of this list (for a "
          "cluster's job array); pairdepth dataset merge joins the N shards");
  }
  int Run() override {
    options_.max_gap_s = max_gap_ms_ * 1e-3;
    options_.mask_source = ParseMaskSource(mask_source_);
    options_.ground_truth.warp.method = ParseWarpMethod(warp_);
    options_.folds.seed = static_cast<uint64_t>(seed_);
    options_.force = force_;
    if (!shard_.empty()) ParseShard(shard_, &options_.shard_index, &options_.shard_count);
    options_.Check();
    if (!check_.empty()) CheckOutputPathFree(check_, force_);
    THROW_CHECK_EQ(pair_args_.size() % 3, 0u);
    std::vector<DatasetPair> pairs;
    for (size_t k = 0; k < pair_args_.size(); k += 3) {
      pairs.push_back({pair_args_[k], pair_args_[k + 1], pair_args_[k + 2], {}});
    }
    if (options_.mask_source == MaskSource::kFolder) {
      if (mask_dirs_.size() != pairs.size()) {
        THROW_INPUT_ERROR << "--mask folder: give one --mask-dir per --pair (" << pairs.size()
                          << " pairs, " << mask_dirs_.size() << " mask folders)";
      }
      for (size_t k = 0; k < pairs.size(); ++k) pairs[k].mask_dir = mask_dirs_[k];
    } else if (!mask_dirs_.empty()) {
      THROW_INPUT_ERROR << "--mask-dir needs --mask folder";
    }
    const BuildDatasetReport r = BuildDataset(pairs, out_, options_);
    THROW_CHECK(r.complete);
    const DatasetManifest& m = r.manifest;
    Print("%-16s %-6s %8s %8s %9s %10s %14s\n", "sequence", "fold", "frames", "samples", "over gap",
          "target %", "off the LQ %");
    for (const DatasetSequence& s : m.sequences) {
      double share = 0.0;
      size_t n = 0;
      for (const DatasetSample& d : m.samples) {
        if (d.sequence == s.name) {
          share += d.target_valid_share;
          ++n;
        }
      }
      Print("%-16s %-6s %8zu %8zu %9zu %9.1f%% %13.3f%%\n", s.name.c_str(),
            FoldName(s.fold).c_str(), s.lq_frames, s.samples, s.over_gap,
            n ? 100.0 * share / n : 0.0, 100.0 * s.DisagreeingShare());
    }
    Print(
        "off the LQ: the share of target pixels (in the mask, where the LQ has depth) more "
        "than %.0f %% off the LQ depth\n",
        100 * options_.lq_gross_bound);
    Print("%zu samples (%zu built, %zu from an interrupted build) in %.1f s, %.1f samples/s\n",
          m.samples.size(), r.built, r.resumed, r.seconds,
          r.seconds > 0 ? r.built / r.seconds : 0.0);
    if (!check_.empty()) {
      WriteImage(check_, MakeDatasetContactSheet(out_, m), force_);
      Print("wrote %s\n", check_.c_str());
    }
    Print("wrote %s\n", (std::filesystem::path(out_) / "manifest.json").c_str());
    if (options_.shard_count > 1) {
      Print("shard %d/%d of %zu pairs: join the %d shards with pairdepth dataset merge\n",
            options_.shard_index, options_.shard_count, pairs.size(), options_.shard_count);
    }
    return 0;
  }

 private:
  std::vector<std::string> pair_args_, mask_dirs_;
  std::string out_, check_, mask_source_ = "range", warp_ = "mesh", shard_;
  double max_gap_ms_ = 15.0;
  long long seed_ = 0;
  bool force_ = false;
  BuildDatasetOptions options_;
};

}  // namespace

std::unique_ptr<Command> MakeBuildDatasetCommand() {
  return std::make_unique<BuildDatasetCommand>();
}

}  // namespace pairdepth
