#pragma once
// The training dataset (paper sections 4.1, 4.2 and 5): for every LQ frame whose matched
// HQ frame is close enough in time, the LQ colour and depth, the ground truth (HQ depth
// reprojected into the LQ depth camera with a z-buffer), the HQ colour seen from the LQ
// view, and a foreground mask; sequences assigned to folds P1/P2/Ptest.
//
// On disk (docs/formats.md):
//   DATASET/manifest.json
//   DATASET/<sequence>/{lq_color,lq_depth,target_depth,target_color,mask}/<frame>.png|jpg
//   DATASET/<sequence>/first_level/<frame>.png   out-of-fold UNet predictions (optional,
//                                                written by train/stacking.h)
// Depth PNGs are uint16 in the LQ recording's depth unit, 0 = none.

#include <filesystem>
#include <functional>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "pairdepth/dataset/folds.h"
#include "pairdepth/dataset/lq_view.h"
#include "pairdepth/dataset/masks.h"
#include "pairdepth/geometry/camera.h"
#include "pairdepth/geometry/rigid3d.h"
#include "pairdepth/io/recording.h"
#include "pairdepth/util/json.h"
#include "pairdepth/warp/warp.h"

namespace pairdepth {

inline constexpr const char* kDatasetFormatName = "pairdepth-dataset";
inline constexpr int kDatasetFormatVersion = 1;

// --- The manifest. ---

struct DatasetSample {
  std::string sequence;
  Fold fold = Fold::kP1;
  size_t lq_frame = 0;        // position of the LQ frame in its recording
  long long lq_index = 0;     // the frame's index (frames.csv)
  long long hq_index = 0;     // the matched HQ frame's index Φ(lq; Δ)
  double lq_timestamp_s = 0;  // LQ clock
  double dt_s = 0;            // t_lq − (t_hq + Δ), signed; |dt_s| <= the build's max gap
  // The HQ frame on the other side of the LQ instant that the target depth is interpolated
  // towards (GroundTruthOptions::time_blend_tolerance), its index, and its weight (the
  // share of the way from frame hq_index to it, < 0.5); -1 and 0 when the target is frame
  // hq_index's alone (blending off, no such frame, or datasets made before blending).
  long long hq_index2 = -1;
  double hq_weight2 = 0;
  // Paths relative to the dataset folder.
  std::string lq_color, lq_depth, target_depth, target_color, mask;
  double mask_share = 0;          // share of the frame in the mask
  double target_valid_share = 0;  // share of mask pixels with a target depth
  // The target's check against the LQ depth (no truth needed): mask pixels with both a
  // target and an LQ depth, and of them those where the two differ by more than the
  // build's lq_gross_bound x the LQ depth -- far beyond any LQ noise, so nearly always a
  // target of the wrong surface (background through a gap, a limb that moved between the
  // two captures). 0 and 0 in datasets made before the check.
  size_t lq_compared_pixels = 0, lq_disagreeing_pixels = 0;
  // The out-of-fold first-level prediction (train/stacking.h), relative to the dataset
  // folder, same encoding as lq_depth; "" when the sample has none. Both or neither.
  std::string first_level_depth;
  std::string first_level_model;  // the stack member that made it: "U1", "U2" or "U"; "" when none
};

struct DatasetSequence {
  std::string name;
  Fold fold = Fold::kP1;
  std::string lq_path, hq_path, alignment_path, mask_dir;  // as given to the builder
  double time_offset_s = 0;
  Rigid3d lq_from_hq;
  size_t lq_frames = 0;     // frames of the LQ recording
  size_t samples = 0;       // of them kept
  size_t over_gap = 0;      // dropped by the time-gap filter
  PinholeCamera lq_camera;  // the LQ depth camera: the view of every image of the sample
  double depth_unit_m = 0.001;
  // The samples' target checks summed (DatasetSample::lq_*_pixels).
  size_t lq_compared_pixels = 0, lq_disagreeing_pixels = 0;
  double DisagreeingShare() const {
    return lq_compared_pixels ? static_cast<double>(lq_disagreeing_pixels) / lq_compared_pixels
                              : 0.0;
  }
};

struct DatasetManifest {
  std::vector<DatasetSequence> sequences;
  std::vector<DatasetSample> samples;  // by sequence, then LQ frame
  double max_gap_s = 0;
  std::string mask_source;
  Json options;  // the build options, as given
  // The models that made the samples' first-level predictions (train/stacking.h):
  // {"stack", "models": {"U1": {"weights_fnv1a64", "sequences", "folds"}, ...}, "predicts":
  // {"P1": "U2", "P2": "U1", "Ptest": "U"}}. Null when the dataset has none.
  Json first_level;

  const DatasetSequence& Sequence(const std::string& name) const;  // CheckError if absent
  // Samples of the given folds, in manifest order.
  std::vector<const DatasetSample*> SamplesIn(const std::vector<Fold>& folds) const;
};

Json ManifestToJson(const DatasetManifest& manifest);
// One sample as a manifest entry, and back (the files must exist under `dataset_dir`).
Json SampleToJson(const DatasetSample& sample);
DatasetSample ParseSampleJson(const JsonField& field, const std::filesystem::path& dataset_dir);
// Reads DATASET/manifest.json, validating every field and that every listed file exists.
// InputError "<file>: <field>: <problem>". Manifests without first-level fields (datasets
// made before stacking) read with them empty / null.
DatasetManifest ReadManifest(const std::filesystem::path& dataset_dir);

// A sample's images, decoded: all in the LQ depth camera's view and size.
struct SampleImages {
  cv::Mat lq_color;             // CV_8UC3
  cv::Mat lq_depth_m;           // CV_32FC1 metres, 0 = none
  cv::Mat target_depth_m;       // CV_32FC1 metres, 0 = none
  cv::Mat target_color;         // CV_8UC3, 0 where no target
  cv::Mat mask;                 // CV_8UC1 255/0
  cv::Mat first_level_depth_m;  // CV_32FC1 metres, 0 = none; empty when the sample has none
};
SampleImages LoadSample(const std::filesystem::path& dataset_dir, const DatasetManifest& manifest,
                        const DatasetSample& sample);

// --- Ground truth for one frame. ---

// The share of a sequence's target pixels disagreeing with its LQ depth (the target check,
// DatasetSample::lq_disagreeing_pixels) above which build-dataset and eval warn. Measured
// on the simulator's takes: 0.000-0.14 % once gaps are handled, 0.11-0.45 % before.
inline constexpr double kTargetCheckWarnShare = 0.002;

// The target warp of a default build: the HQ depth as a mesh (WarpMethod::kMesh).
inline WarpOptions DefaultTargetWarp() {
  WarpOptions warp;
  warp.method = WarpMethod::kMesh;
  return warp;
}

struct GroundTruthOptions {
  // method kMesh (the default): a dense target exact at pixel centres; splats and the
  // see-through test (both pin-hole fixes) do not apply to it. kPoints, splat_radius 0:
  // the paper's sparse target. Both take the hidden-surface test below:
  // warp.hidden_tolerance, occluder_clearance and hidden_gap_radius are set from the
  // fields here.
  WarpOptions warp = DefaultTargetWarp();
  // Drop target pixels whose LQ ray crosses space the HQ saw as behind a surface
  // (WarpOptions::hidden_tolerance; 0 = off): the background the HQ sees past a
  // silhouette or through a gap that the LQ's view of the pixel does not reach.
  double hidden_tolerance = 0.02;
  // Where the ray is well in front of the pixel's own surface, a surface the HQ saw less
  // than this (relative) behind the ray's point, or in front of it, hides the pixel
  // (WarpOptions::occluder_clearance): a ray that grazes a rounded foreground.
  double occluder_clearance = 0.01;
  // HQ holes within this many pixels of valid depth count, for the test, as at the
  // nearest of it (WarpOptions::hidden_gap_radius): time-of-flight sensors and
  // --hq-edge-jump drop 2-4 pixels at a silhouette, flying pixels included.
  int hidden_gap_radius = 4;
  // HQ pixels at depth jumps over this relative size are dropped before the warp
  // (time-of-flight flying pixels); 0 keeps them.
  double hq_edge_jump = 0.01;
  // The LQ instant lies between two HQ frames (up to half a frame from the nearer): where
  // both frames' targets see one surface (their depths within this relative tolerance),
  // the target depth is interpolated linearly to the instant; elsewhere (a silhouette that
  // moved, a surface only one frame has) it is the nearer frame's. A person walking at
  // 1 m/s moves 8 mm in the mean 8 ms between the LQ instant and the nearer HQ frame:
  // the nearest frame (0, the paper) leaves that in the target, along the ray. 0.05 holds
  // 1.5 m/s over a 33 ms period at 1 m and keeps an arm apart from the torso behind it.
  double time_blend_tolerance = 0.05;
  // An HQ frame further than this from the nearer one (dropped frames) is not blended in.
  double time_blend_max_span_s = 0.1;
  // Target pixels with a valid pixel within this radius nearer by more than
  // see_through_tolerance (relative) are dropped: background seen through the pin-holes
  // of a sparser foreground. 0 keeps them (the paper's plain z-buffer). --warp points only.
  int see_through_radius = 3;
  double see_through_tolerance = 0.03;
  void Check() const;
};

// The targets of one LQ/HQ pair: HQ depth into the LQ depth camera (z-buffered,
// `lq_from_hq` maps HQ depth-camera points into the LQ depth camera, as in
// alignment.json), and HQ colour sampled for every target pixel the HQ colour camera
// sees unoccluded. Keeps its warpers (precomputed rays) for a stream of frames; Make()
// is const and may run on many threads at once.
// "points" / "mesh", the names of --warp and of the manifest's options.warp.
std::string WarpMethodName(WarpMethod method);
WarpMethod ParseWarpMethod(const std::string& name);  // InputError when unknown

// Targets d0 and d1 (CV_32FC1, metres, 0 = none) of two HQ frames in one LQ view, the
// instant `weight1` (0..1) of the way from frame 0 to frame 1: (1 − w)·d0 + w·d1 where both
// have a target within `tolerance` (relative to d0) of each other, d0 elsewhere (0 stays
// 0). `blended` (optional) counts the pixels interpolated.
cv::Mat BlendTargetsInTime(const cv::Mat& d0, const cv::Mat& d1, double weight1, double tolerance,
                           int* blended = nullptr);

class GroundTruthMaker {
 public:
  GroundTruthMaker(const RecordingMetadata& lq, const RecordingMetadata& hq,
                   const Rigid3d& lq_from_hq, const GroundTruthOptions& options);
  struct Target {
    cv::Mat depth_m;  // CV_32FC1, LQ depth camera size
    cv::Mat color;    // CV_8UC3, same size; 0 where no target or hidden from the HQ colour camera
  };
  Target Make(const cv::Mat& hq_depth_m, const cv::Mat& hq_color) const;
  // The target at an LQ instant between HQ frame 0 (the nearer) and HQ frame 1, `weight1`
  // (in [0, 1]) of the way from 0 to 1: Make() of frame 0, its depth interpolated towards
  // frame 1's target where the two agree (BlendTargetsInTime, options.time_blend_tolerance).
  // The colour is frame 0's.
  Target MakeBetween(const cv::Mat& hq_depth0_m, const cv::Mat& hq_color0,
                     const cv::Mat& hq_depth1_m, double weight1) const;
  // LQ colour in the LQ depth camera's view (lq_view.h: as is, resized or resampled).
  cv::Mat LqColorInDepthView(const cv::Mat& lq_color, const cv::Mat& lq_depth_m) const {
    return lq_color_view_.InDepthView(lq_color, lq_depth_m);
  }
  bool LqColorNeedsResampling() const { return lq_color_view_.mode() != LqColorMode::kAsIs; }

 private:
  cv::Mat TargetDepth(const cv::Mat& hq_depth_m) const;  // the depth part of Make()
  RecordingMetadata lq_, hq_;
  GroundTruthOptions options_;
  Rigid3d lq_from_hq_, hq_color_from_lq_;
  DepthWarper hq_to_lq_, hq_to_hq_color_, lq_to_hq_color_;
  LqColorRegistration lq_color_view_;
};

// --- The builder. ---

struct DatasetPair {
  std::filesystem::path lq, hq, alignment;
  std::filesystem::path mask_dir;  // for MaskSource::kFolder
};

struct BuildDatasetOptions {
  double max_gap_s =
      0.015;  // keep pairs with |t_lq − (t_hq + Δ)| <= this (paper: 15 ms, 5 ms to fine-tune)
  int frame_stride = 1;  // consider every n-th LQ frame (neighbouring frames are near-duplicates)
  // kRange (the default): what the LQ measures within [range.min_m, range.max_m], which
  // inference makes from the LQ depth alone; kNone scores and trains on every pixel, also
  // where the target reaches past the LQ's range (docs/dataset.md#masks---mask).
  MaskSource mask_source = MaskSource::kRange;
  // The target check (DatasetSample::lq_disagreeing_pixels): a target pixel disagrees with
  // the LQ when they differ by more than this x the LQ depth; a sequence with more than
  // warn_disagreeing_share of its compared pixels disagreeing is named in a warning.
  double lq_gross_bound = 0.3;
  double warn_disagreeing_share = kTargetCheckWarnShare;
  DepthRangeMaskOptions range;
  GroundTruthOptions ground_truth;
  FoldOptions folds;
  bool force = false;  // replace an existing dataset / discard a partial build with other inputs
  // --shard K/N: build only the pairs k with k % N == K, as part N of a build of all of them
  // (names and folds are those of the whole list); `pairdepth dataset merge` joins the N
  // shards into the dataset one build of the list makes (MergeDatasetShards).
  int shard_index = 0, shard_count = 1;
  // Called before each sample; returning true stops the build at that point, leaving a
  // partial build that the next call with the same inputs resumes (as after a kill).
  std::function<bool()> stop_requested;
  void Check() const;
  Json ToJson() const;  // the options that shape the output
};

struct BuildDatasetReport {
  DatasetManifest manifest;  // complete only when `complete`
  bool complete = false;
  size_t built = 0;    // samples written by this call
  size_t resumed = 0;  // samples a previous, interrupted call had finished
  double seconds = 0;
};

// Builds the dataset at `out`. The work happens in "<out>.partial/": every sample's files
// are written atomically, and a log of finished samples lets a later call with the same
// inputs and options skip them after a kill. The manifest is written last and the folder
// renamed to `out`, so `out` never holds a partial dataset. InputError (naming the file)
// for unusable input: unreadable recordings, an alignment made for another pair, missing
// mask files, no LQ frame within the gap, `out` taken without force.
BuildDatasetReport BuildDataset(const std::vector<DatasetPair>& pairs,
                                const std::filesystem::path& out,
                                const BuildDatasetOptions& options);

// --- Shards (BuildDatasetOptions::shard_*). ---

// "K/N" (0 <= K < N) as index and count; InputError naming --shard otherwise.
void ParseShard(const std::string& text, int* index, int* count);

struct MergeReport {
  size_t shards = 0, sequences = 0, samples = 0;
};
// Joins the shards of one build (each made with --shard K/N of the same pairs and options,
// every K once) into `out`: the sequences back in the pairs' order, each shard's sample
// files copied as they are, and the manifest one build of all the pairs writes. Staged;
// `out` taken is refused without `force`. InputError naming the shard for a folder that is
// not a shard, shards of different builds, a missing or repeated shard.
MergeReport MergeDatasetShards(const std::vector<std::filesystem::path>& shards,
                               const std::filesystem::path& out, bool force);

// The sequence names the builder gives pairs: the LQ folder's name, or its parent's when
// the folder is called "lq" (sim/seq003/lq -> seq003); repeats get "-2", "-3", ...
std::vector<std::string> SequenceNames(const std::vector<DatasetPair>& pairs);

// A contact sheet of `count` samples spread over the dataset, one row each:
// LQ colour | LQ depth | target | |LQ − target| heat-map (with its colour bar), the
// target pixels that disagree with the LQ (DatasetSample::lq_disagreeing_pixels) in
// magenta; and when any sample has such pixels, one more row: the sample with the most.
cv::Mat MakeDatasetContactSheet(const std::filesystem::path& dataset_dir,
                                const DatasetManifest& manifest, int count = 4);

}  // namespace pairdepth
