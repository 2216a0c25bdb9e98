#pragma once
// One rig over many takes (`pairdepth align --pair LQ HQ --pair ... --out-dir DIR`): each
// take is aligned alone (its own Δ and lq_from_hq, with honest σ), then one lq_from_hq is
// solved jointly over the takes' inlier correspondences with a Δ per take. A take whose
// own extrinsic disagrees with the joint solution of the *other* takes by more than
// `max_sigma` (the rig was moved, knocked or re-mounted between takes) is named and left
// out, worst first, instead of being averaged in; its alignment keeps its own solution.

#include <filesystem>
#include <string>
#include <vector>

#include "pairdepth/align/aligner.h"

namespace pairdepth {

struct RigTake {
  const Recording* lq = nullptr;
  const Recording* hq = nullptr;
  std::string name;  // for messages and the output folder
};

struct RigTakeResult {
  std::string name;
  bool aligned = false;  // its own alignment succeeded
  std::string refusal;   // why not, when not
  AlignmentResult own;   // its own solution (when aligned)
  bool in_joint = false;
  std::string excluded_reason;
  // Its own extrinsic against the joint solution of the other takes: the rotation and
  // translation distances and the larger of the two in units of their combined σ.
  double rotation_distance_deg = 0.0, translation_distance_m = 0.0, distance_sigma = 0.0;
  double joint_time_offset_s = 0.0, joint_time_offset_std_s = 0.0;
};

struct RigResult {
  Rigid3d lq_from_hq;
  double rotation_std_deg = 0.0, translation_std_m = 0.0;  // the larger of the two below
  double covariance_rotation_std_deg = 0.0, covariance_translation_std_m = 0.0;
  int spread_takes = 0;  // takes left out in turn for the spread (0: fewer than 3)
  double spread_rotation_std_deg = 0.0, spread_translation_std_m = 0.0;
  int spread_tile_groups = 0;  // the image's 3 × 3 tiles left out in turn, all takes
  double spread_tile_rotation_std_deg = 0.0, spread_tile_translation_std_m = 0.0;
  bool determined = true;                  // false only with AlignOptions::keep_undetermined
  std::string extrinsic_source = "joint";  // or the file of a given extrinsic
  std::vector<RigTakeResult> takes;
  std::vector<std::string> warnings;
  int JointTakes() const;
};

// Throws AlignmentRefused when no take aligns, or when the joint extrinsic is not
// determined (σ above AlignOptions' bounds) unless keep_undetermined. Takes are aligned
// alone with keep_undetermined: each joins the joint solve.
RigResult AlignRig(const std::vector<RigTake>& takes, const AlignOptions& options,
                   double max_sigma = 3.0);

// The "rig moved" test's distance of one take from the other takes' joint solution, in σ:
// the larger of the rotation and translation distances over σ(own) ⊕ σ(others). The
// others' σ is the joint solution's honest σ -- the larger of its covariance and its
// image-tile spread -- widened by √(n/(n−1)) for the one take fewer (`takes` = n, the takes
// in the joint solve). Not the covariance alone (often ten times too small), and not the
// spread over takes (which measures the very disagreement under test).
struct ExtrinsicSigma {
  double rotation_deg = 0.0, translation_m = 0.0;
};
double TakeDistanceSigma(double rotation_distance_deg, double translation_distance_m,
                         const ExtrinsicSigma& own, const ExtrinsicSigma& joint_covariance,
                         const ExtrinsicSigma& joint_tile_spread, size_t takes);

// The alignment.json of take k: the joint extrinsic and σ with the take's joint Δ, or its
// own solution (with a warning) when it is not in the joint solve.
AlignmentResult RigTakeAlignment(const RigResult& rig, size_t k);

inline constexpr const char* kRigFormatName = "pairdepth-rig";
// rig.json; `alignment_files[k]` is take k's alignment.json relative to rig.json ("" when
// none was written).
Json RigToJson(const RigResult& rig, const std::vector<std::string>& alignment_files);

}  // namespace pairdepth
