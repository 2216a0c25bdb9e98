#include "pairdepth/align/rig.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>

#include "pairdepth/util/check.h"
#include "pairdepth/util/strings.h"

namespace pairdepth {

int RigResult::JointTakes() const {
  return static_cast<int>(
      std::count_if(takes.begin(), takes.end(), [](const RigTakeResult& t) { return t.in_joint; }));
}

namespace {

double Combined(double a, double b) { return std::sqrt(a * a + b * b); }

// 1. Each take alone, into rig->takes. A take whose extrinsic is not determined alone
// still joins the joint solve: other takes' geometry fixes what its own cannot (its large
// σ keeps it from being called moved). AlignmentRefused when no take aligns.
void AlignTakesAlone(const std::vector<RigTake>& takes, const AlignOptions& options,
                     RigResult* rig) {
  AlignOptions each = options;
  each.keep_undetermined = true;
  for (size_t k = 0; k < takes.size(); ++k) {
    RigTakeResult t;
    t.name = takes[k].name;
    spdlog::info("align: take {} of {} ({})", k + 1, takes.size(), t.name);
    try {
      t.own = AlignRecordings(*takes[k].lq, *takes[k].hq, each);
      t.aligned = true;
      t.in_joint = true;
    } catch (const AlignmentRefused& e) {
      t.refusal = e.what();
      t.excluded_reason = "refused: " + t.refusal;
      rig->warnings.push_back("take " + t.name + " " + t.excluded_reason);
      spdlog::warn("align: take {} refused: {}", t.name, t.refusal);
    }
    rig->takes.push_back(std::move(t));
  }
  if (std::none_of(rig->takes.begin(), rig->takes.end(),
                   [](const RigTakeResult& t) { return t.aligned; })) {
    std::string reasons;
    for (const RigTakeResult& t : rig->takes) reasons += "\n  " + t.name + ": " + t.refusal;
    throw AlignmentRefused("no take aligned:" + reasons);
  }
}

// With the extrinsic given there is nothing joint to solve: every take used the known rig
// and keeps its own Δ.
void UseGivenExtrinsic(const AlignOptions& options, RigResult* rig) {
  rig->lq_from_hq = options.extrinsic;
  rig->rotation_std_deg = options.extrinsic_rotation_std_deg;
  rig->translation_std_m = options.extrinsic_translation_std_m;
  rig->extrinsic_source = options.extrinsic_source;
  for (RigTakeResult& t : rig->takes) {
    if (!t.aligned) continue;
    t.joint_time_offset_s = t.own.time_offset_s;
    t.joint_time_offset_std_s = t.own.time_offset_std_s;
  }
}

// The takes in the joint solve (positions in rig.takes).
std::vector<size_t> JointMembers(const RigResult& rig) {
  std::vector<size_t> members;
  for (size_t k = 0; k < rig.takes.size(); ++k) {
    if (rig.takes[k].in_joint) members.push_back(k);
  }
  THROW_CHECK(!members.empty());
  return members;
}

// The members' final correspondences, grouped by take, and (*start) the member with the
// most inliers, whose extrinsic starts the joint solve.
std::vector<TakeCorrespondences> JointData(const RigResult& rig, const std::vector<size_t>& members,
                                           const AlignOptions& options, size_t* start) {
  std::vector<TakeCorrespondences> data;
  *start = members.front();
  for (size_t m = 0; m < members.size(); ++m) {
    const RigTakeResult& t = rig.takes[members[m]];
    TakeCorrespondences d;
    d.correspondences = t.own.final_correspondences;
    for (Correspondence& c : d.correspondences) c.group = static_cast<int>(m);
    d.projection = t.own.projection;
    d.time_offset_s = t.own.time_offset_s;
    d.refine_time_offset = !options.time_offset_given;
    data.push_back(std::move(d));
    if (t.own.inliers > rig.takes[*start].own.inliers) *start = members[m];
  }
  return data;
}

// The joint solution into `rig`: the extrinsic, its covariance σ and each member's Δ.
void RecordJointSolution(const RigRefineResult& joint, const std::vector<size_t>& members,
                         const AlignOptions& options, RigResult* rig) {
  rig->lq_from_hq = joint.lq_from_hq;
  rig->covariance_rotation_std_deg = joint.rotation_std_deg;
  rig->covariance_translation_std_m = joint.translation_std_m;
  for (size_t m = 0; m < members.size(); ++m) {
    RigTakeResult& t = rig->takes[members[m]];
    t.joint_time_offset_s = joint.time_offset_s[m];
    t.joint_time_offset_std_s = options.time_offset_given
                                    ? 0.0
                                    : std::max(joint.time_offset_std_s[m], t.own.time_offset_std_s);
  }
}

// The spread over the image's 3 × 3 tiles, all takes together (how much the joint
// geometry rests on one region of the view), into `rig`.
void MeasureTileSpread(std::vector<TakeCorrespondences> tiled, const RigRefineResult& joint,
                       const RefineOptions& refine, RigResult* rig) {
  for (TakeCorrespondences& take : tiled) {
    const int w = take.projection.color_camera.width;
    const int h = take.projection.color_camera.height;
    for (Correspondence& c : take.correspondences) c.group = ImageTile3x3(c.lq_pixel, w, h);
  }
  const SolutionSpread tiles = JackknifeSpread(tiled, joint, refine);
  rig->spread_tile_groups = tiles.groups;
  rig->spread_tile_rotation_std_deg = tiles.rotation_std_deg;
  rig->spread_tile_translation_std_m = tiles.translation_std_m;
}

// Each member's "others" solution: the joint extrinsic without that take (leave-one-take-
// out solves; with two takes, the other take's data alone). Their spread goes into `rig`
// when every solve succeeded.
std::vector<Rigid3d> OthersSolutions(const std::vector<TakeCorrespondences>& data,
                                     const RigRefineResult& joint, const RefineOptions& refine,
                                     RigResult* rig) {
  const size_t members = data.size();
  const SolutionSpread spread = JackknifeSpread(data, joint, refine);
  std::vector<Rigid3d> others(members);
  if (spread.groups == static_cast<int>(members)) {
    rig->spread_takes = spread.groups;
    rig->spread_rotation_std_deg = spread.rotation_std_deg;
    rig->spread_translation_std_m = spread.translation_std_m;
    for (size_t m = 0; m < members; ++m) others[m] = spread.solutions[m].lq_from_hq;
    return others;
  }
  for (size_t m = 0; m < members; ++m) {
    std::vector<TakeCorrespondences> rest;
    for (size_t n = 0; n < members; ++n) {
      if (n != m) rest.push_back(data[n]);
    }
    RefineOptions quick = refine;
    quick.compute_covariance = false;
    others[m] = RefineRig(rest, joint.lq_from_hq, quick).lq_from_hq;
  }
  return others;
}

// Each member's distance from the others' solution (TakeDistanceSigma) into rig->takes;
// returns the member (position in `members`) furthest away and (*worst_sigma) its
// distance (-1 when no distance is a number). On 6 simulated 10 s takes the joint
// covariance said 0.06 mm against a tile spread of 0.6 mm: with the covariance alone a
// take 0.74 mm from the others, 1.5σ honestly, was called 3.0σ away and left out as moved.
size_t FurthestTake(const std::vector<size_t>& members, const std::vector<Rigid3d>& others,
                    const RigRefineResult& joint, RigResult* rig, double* worst_sigma) {
  size_t worst = 0;
  *worst_sigma = -1.0;
  const ExtrinsicSigma covariance{joint.rotation_std_deg, joint.translation_std_m};
  const ExtrinsicSigma tiles{rig->spread_tile_rotation_std_deg, rig->spread_tile_translation_std_m};
  for (size_t m = 0; m < members.size(); ++m) {
    RigTakeResult& t = rig->takes[members[m]];
    t.rotation_distance_deg = RotationDifferenceDeg(t.own.lq_from_hq, others[m]);
    t.translation_distance_m = TranslationDifferenceM(t.own.lq_from_hq, others[m]);
    t.distance_sigma = TakeDistanceSigma(t.rotation_distance_deg, t.translation_distance_m,
                                         {t.own.rotation_std_deg, t.own.translation_std_m},
                                         covariance, tiles, members.size());
    if (t.distance_sigma > *worst_sigma) {
      *worst_sigma = t.distance_sigma;
      worst = m;
    }
  }
  return worst;
}

// Takes `moved` out of the joint solve, with the reason.
void LeaveOutMovedTake(RigTakeResult* moved, RigResult* rig) {
  moved->in_joint = false;
  char reason[256];
  std::snprintf(reason, sizeof(reason),
                "its own extrinsic is %.1f sigma from the other takes' (%.3f deg, %.1f mm): "
                "the rig moved",
                moved->distance_sigma, moved->rotation_distance_deg,
                moved->translation_distance_m * 1e3);
  moved->excluded_reason = reason;
  rig->warnings.push_back("take " + moved->name + ": " + reason);
  spdlog::warn("align: take {}: {}", moved->name, reason);
}

// 2. One joint solve over the takes in it, its spreads and each take's distance from the
// others. Returns true when a take beyond max_sigma was left out (solve again).
bool JointRound(const AlignOptions& options, const RefineOptions& refine, double max_sigma,
                RigResult* rig) {
  const std::vector<size_t> members = JointMembers(*rig);
  size_t start = 0;
  const std::vector<TakeCorrespondences> data = JointData(*rig, members, options, &start);
  const RigRefineResult joint = RefineRig(data, rig->takes[start].own.lq_from_hq, refine);
  RecordJointSolution(joint, members, options, rig);
  rig->spread_takes = 0;
  rig->spread_rotation_std_deg = rig->spread_translation_std_m = 0.0;
  MeasureTileSpread(data, joint, refine, rig);
  if (members.size() < 2) {
    rig->warnings.push_back("one take in the joint solve: nothing to check it against");
    return false;
  }
  const std::vector<Rigid3d> others = OthersSolutions(data, joint, refine, rig);
  double worst_sigma = -1.0;
  const size_t worst = FurthestTake(members, others, joint, rig, &worst_sigma);
  if (worst_sigma <= max_sigma) return false;
  if (members.size() == 2) {
    // Two takes that disagree: which one moved cannot be told.
    const RigTakeResult& a = rig->takes[members[0]];
    const RigTakeResult& b = rig->takes[members[1]];
    rig->warnings.push_back("takes " + a.name + " and " + b.name + " disagree by " +
                            FormatDouble(std::round(worst_sigma * 10) / 10) +
                            " sigma: the rig moved between them (a third take tells which)");
    spdlog::warn("align: {}", rig->warnings.back());
    return false;
  }
  LeaveOutMovedTake(&rig->takes[members[worst]], rig);
  return true;
}

// 3. The joint σ (the largest of the covariance's and the spreads') and its verdict:
// AlignmentRefused above the bounds, or flagged with keep_undetermined.
void JudgeJointExtrinsic(const AlignOptions& options, RigResult* rig) {
  rig->rotation_std_deg = std::max({rig->covariance_rotation_std_deg, rig->spread_rotation_std_deg,
                                    rig->spread_tile_rotation_std_deg});
  rig->translation_std_m =
      std::max({rig->covariance_translation_std_m, rig->spread_translation_std_m,
                rig->spread_tile_translation_std_m});
  if (!(rig->rotation_std_deg > options.max_rotation_std_deg ||
        rig->translation_std_m > options.max_translation_std_m)) {
    return;
  }
  char what[512];
  std::snprintf(what, sizeof(what),
                "the joint extrinsic over %d takes is not determined: its 1-sigma "
                "uncertainty is %.3f deg and %.1f mm (--max-rotation-std %.2f deg, "
                "--max-translation-std-mm %.0f)",
                rig->JointTakes(), rig->rotation_std_deg, rig->translation_std_m * 1e3,
                options.max_rotation_std_deg, options.max_translation_std_m * 1e3);
  if (!options.keep_undetermined) {
    throw AlignmentRefused(std::string(what) +
                           ": record takes with texture at several depths across the view "
                           "(--keep-undetermined writes it, flagged)");
  }
  rig->determined = false;
  rig->warnings.push_back(what);
}

}  // namespace

double TakeDistanceSigma(double rotation_distance_deg, double translation_distance_m,
                         const ExtrinsicSigma& own, const ExtrinsicSigma& joint_covariance,
                         const ExtrinsicSigma& joint_tile_spread, size_t takes) {
  const double n = static_cast<double>(takes);
  const double fewer = std::sqrt(n / std::max(1.0, n - 1.0));
  const double others_r =
      fewer * std::max({joint_covariance.rotation_deg, joint_tile_spread.rotation_deg, 1e-6});
  const double others_t =
      fewer * std::max({joint_covariance.translation_m, joint_tile_spread.translation_m, 1e-9});
  return std::max(rotation_distance_deg / Combined(own.rotation_deg, others_r),
                  translation_distance_m / Combined(own.translation_m, others_t));
}

RigResult AlignRig(const std::vector<RigTake>& takes, const AlignOptions& options,
                   double max_sigma) {
  THROW_CHECK(!takes.empty());
  THROW_CHECK_GT(max_sigma, 0.0);
  RigResult rig;
  AlignTakesAlone(takes, options, &rig);
  if (options.extrinsic_given) {
    UseGivenExtrinsic(options, &rig);
    return rig;
  }
  RefineOptions refine;
  refine.robust_scale_px = options.robust_scale_px;
  // The frames' time-error priors each take was solved with (narrower on a regular
  // clock, whose fitted instants its correspondences carry): the widest of the takes'.
  refine.frame_time_jitter_s = 0.0;
  refine.hq_frame_time_jitter_s = 0.0;
  for (const RigTakeResult& t : rig.takes) {
    if (!t.aligned) continue;
    refine.frame_time_jitter_s =
        std::max(refine.frame_time_jitter_s, t.own.lq_clock.frame_jitter_s);
    refine.hq_frame_time_jitter_s =
        std::max(refine.hq_frame_time_jitter_s, t.own.hq_clock.frame_jitter_s);
  }
  refine.refine_time_offset = !options.time_offset_given;
  refine.refine_extrinsic = !options.extrinsic_given;
  refine.compute_covariance = true;
  // Leave out the take furthest from the others while one is beyond max_sigma.
  while (JointRound(options, refine, max_sigma, &rig)) {
  }
  JudgeJointExtrinsic(options, &rig);
  return rig;
}

AlignmentResult RigTakeAlignment(const RigResult& rig, size_t k) {
  THROW_CHECK_LT(k, rig.takes.size());
  const RigTakeResult& t = rig.takes[k];
  THROW_CHECK(t.aligned);
  AlignmentResult a = t.own;
  if (!t.in_joint) {
    a.warnings.push_back("not in the joint rig solve: " + t.excluded_reason);
    return a;
  }
  a.lq_from_hq = rig.lq_from_hq;
  a.rotation_std_deg = rig.rotation_std_deg;
  a.translation_std_m = rig.translation_std_m;
  a.time_offset_s = t.joint_time_offset_s;
  a.time_offset_std_s = t.joint_time_offset_std_s;
  a.extrinsic_determined = rig.determined;
  a.warnings.clear();
  if (!rig.determined) a.warnings.push_back("the joint extrinsic is not determined (rig.json)");
  a.extrinsic_source = rig.extrinsic_source == "joint"
                           ? "rig.json (joint over " + std::to_string(rig.JointTakes()) + " takes)"
                           : rig.extrinsic_source;
  return a;
}

Json RigToJson(const RigResult& rig, const std::vector<std::string>& alignment_files) {
  THROW_CHECK_EQ(alignment_files.size(), rig.takes.size());
  Json takes = Json::array();
  for (size_t k = 0; k < rig.takes.size(); ++k) {
    const RigTakeResult& t = rig.takes[k];
    Json j = {
        {"name", t.name},
        {"lq", t.own.lq_path},
        {"hq", t.own.hq_path},
        {"alignment", alignment_files[k].empty() ? Json(nullptr) : Json(alignment_files[k])},
        {"aligned", t.aligned},
        {"in_joint", t.in_joint},
        {"excluded_reason", t.excluded_reason.empty() ? Json(nullptr) : Json(t.excluded_reason)}};
    if (t.aligned) {
      j["own"] = {
          {"lq_from_hq", Rigid3dToJson(t.own.lq_from_hq)},
          {"lq_from_hq_std",
           {{"rotation_deg", t.own.rotation_std_deg}, {"translation_m", t.own.translation_std_m}}},
          {"time_offset_s", t.own.time_offset_s},
          {"time_offset_std_s", t.own.time_offset_std_s}};
      j["distance_from_others"] = {{"rotation_deg", t.rotation_distance_deg},
                                   {"translation_m", t.translation_distance_m},
                                   {"sigma", t.distance_sigma}};
      j["joint_time_offset_s"] = t.joint_time_offset_s;
      j["joint_time_offset_std_s"] = t.joint_time_offset_std_s;
    }
    takes.push_back(j);
  }
  return {{"format", kRigFormatName},
          {"version", 1},
          {"lq_from_hq", Rigid3dToJson(rig.lq_from_hq)},
          {"lq_from_hq_std",
           {{"rotation_deg", rig.rotation_std_deg}, {"translation_m", rig.translation_std_m}}},
          {"extrinsic_source", rig.extrinsic_source},
          {"uncertainty",
           {{"covariance",
             {{"rotation_deg", rig.covariance_rotation_std_deg},
              {"translation_m", rig.covariance_translation_std_m}}},
            {"spread",
             {{"takes",
               {{"groups", rig.spread_takes},
                {"rotation_deg", rig.spread_rotation_std_deg},
                {"translation_m", rig.spread_translation_std_m}}},
              {"image_tiles",
               {{"groups", rig.spread_tile_groups},
                {"rotation_deg", rig.spread_tile_rotation_std_deg},
                {"translation_m", rig.spread_tile_translation_std_m}}}}}}},
          {"extrinsic_determined", rig.determined},
          {"joint_takes", rig.JointTakes()},
          {"takes", takes},
          {"warnings", rig.warnings}};
}

}  // namespace pairdepth
