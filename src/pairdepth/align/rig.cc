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

}  // namespace

RigResult AlignRig(const std::vector<RigTake>& takes, const AlignOptions& options,
                   double max_sigma) {
  THROW_CHECK(!takes.empty());
  THROW_CHECK_GT(max_sigma, 0.0);
  RigResult rig;
  // 1. Each take alone. A take whose extrinsic is not determined alone still joins the
  // joint solve: other takes' geometry fixes what its own cannot (its large σ keeps it
  // from being called moved).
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
      rig.warnings.push_back("take " + t.name + " " + t.excluded_reason);
      spdlog::warn("align: take {} refused: {}", t.name, t.refusal);
    }
    rig.takes.push_back(std::move(t));
  }
  if (std::none_of(rig.takes.begin(), rig.takes.end(),
                   [](const RigTakeResult& t) { return t.aligned; })) {
    std::string reasons;
    for (const RigTakeResult& t : rig.takes) reasons += "\n  " + t.name + ": " + t.refusal;
    throw AlignmentRefused("no take aligned:" + reasons);
  }

  RefineOptions refine;
  refine.robust_scale_px = options.robust_scale_px;
  refine.frame_time_jitter_s = options.frame_jitter_s;
  refine.hq_frame_time_jitter_s = options.hq_frame_jitter_s;
  refine.refine_time_offset = !options.time_offset_given;
  refine.refine_extrinsic = !options.extrinsic_given;

  if (options.extrinsic_given) {
    // Nothing joint to solve: every take used the known rig.
    rig.lq_from_hq = options.extrinsic;
    rig.rotation_std_deg = options.extrinsic_rotation_std_deg;
    rig.translation_std_m = options.extrinsic_translation_std_m;
    rig.extrinsic_source = options.extrinsic_source;
    for (RigTakeResult& t : rig.takes) {
      if (!t.aligned) continue;
      t.joint_time_offset_s = t.own.time_offset_s;
      t.joint_time_offset_std_s = t.own.time_offset_std_s;
    }
    return rig;
  }

  // 2. The joint solve; leave out the take furthest from the others, while one is beyond
  // max_sigma.
  while (true) {
    std::vector<size_t> members;
    for (size_t k = 0; k < rig.takes.size(); ++k) {
      if (rig.takes[k].in_joint) members.push_back(k);
    }
    THROW_CHECK(!members.empty());
    std::vector<TakeCorrespondences> data;
    size_t start = members.front();
    for (size_t m = 0; m < members.size(); ++m) {
      const RigTakeResult& t = rig.takes[members[m]];
      TakeCorrespondences d;
      d.correspondences = t.own.final_correspondences;
      for (Correspondence& c : d.correspondences) c.group = static_cast<int>(m);
      d.projection = t.own.projection;
      d.time_offset_s = t.own.time_offset_s;
      d.refine_time_offset = !options.time_offset_given;
      data.push_back(std::move(d));
      if (t.own.inliers > rig.takes[start].own.inliers) start = members[m];
    }
    refine.compute_covariance = true;
    const RigRefineResult joint = RefineRig(data, rig.takes[start].own.lq_from_hq, refine);
    rig.lq_from_hq = joint.lq_from_hq;
    rig.covariance_rotation_std_deg = joint.rotation_std_deg;
    rig.covariance_translation_std_m = joint.translation_std_m;
    for (size_t m = 0; m < members.size(); ++m) {
      RigTakeResult& t = rig.takes[members[m]];
      t.joint_time_offset_s = joint.time_offset_s[m];
      t.joint_time_offset_std_s =
          options.time_offset_given ? 0.0
                                    : std::max(joint.time_offset_std_s[m], t.own.time_offset_std_s);
    }
    rig.spread_takes = 0;
    rig.spread_rotation_std_deg = rig.spread_translation_std_m = 0.0;
    // The spread over the image's 3 × 3 tiles, all takes together (how much the joint
    // geometry rests on one region of the view).
    {
      std::vector<TakeCorrespondences> tiled = data;
      for (size_t m = 0; m < members.size(); ++m) {
        const RigTakeResult& t = rig.takes[members[m]];
        const int w = t.own.projection.color_camera.width;
        const int h = t.own.projection.color_camera.height;
        for (Correspondence& c : tiled[m].correspondences) {
          c.group = ImageTile3x3(c.lq_pixel, w, h);
        }
      }
      const SolutionSpread tiles = JackknifeSpread(tiled, joint, refine);
      rig.spread_tile_groups = tiles.groups;
      rig.spread_tile_rotation_std_deg = tiles.rotation_std_deg;
      rig.spread_tile_translation_std_m = tiles.translation_std_m;
    }
    if (members.size() < 2) {
      rig.warnings.push_back("one take in the joint solve: nothing to check it against");
      break;
    }
    // Each take against the others' joint solution (leave-one-take-out solves; with two
    // takes, the other take's data alone).
    const SolutionSpread spread = JackknifeSpread(data, joint, refine);
    std::vector<Rigid3d> others(members.size());
    if (spread.groups == static_cast<int>(members.size())) {
      rig.spread_takes = spread.groups;
      rig.spread_rotation_std_deg = spread.rotation_std_deg;
      rig.spread_translation_std_m = spread.translation_std_m;
      for (size_t m = 0; m < members.size(); ++m) others[m] = spread.solutions[m].lq_from_hq;
    } else {
      for (size_t m = 0; m < members.size(); ++m) {
        std::vector<TakeCorrespondences> rest;
        for (size_t n = 0; n < members.size(); ++n) {
          if (n != m) rest.push_back(data[n]);
        }
        RefineOptions quick = refine;
        quick.compute_covariance = false;
        others[m] = RefineRig(rest, joint.lq_from_hq, quick).lq_from_hq;
      }
    }
    size_t worst = 0;
    double worst_sigma = -1.0;
    for (size_t m = 0; m < members.size(); ++m) {
      RigTakeResult& t = rig.takes[members[m]];
      t.rotation_distance_deg = RotationDifferenceDeg(t.own.lq_from_hq, others[m]);
      t.translation_distance_m = TranslationDifferenceM(t.own.lq_from_hq, others[m]);
      // The others' solution is at least as uncertain as the joint one.
      const double sr =
          Combined(t.own.rotation_std_deg, std::max(joint.rotation_std_deg, 1e-6));
      const double st =
          Combined(t.own.translation_std_m, std::max(joint.translation_std_m, 1e-9));
      t.distance_sigma = std::max(t.rotation_distance_deg / sr, t.translation_distance_m / st);
      if (t.distance_sigma > worst_sigma) {
        worst_sigma = t.distance_sigma;
        worst = m;
      }
    }
    if (worst_sigma <= max_sigma) break;
    if (members.size() == 2) {
      // Two takes that disagree: which one moved cannot be told.
      const RigTakeResult& a = rig.takes[members[0]];
      const RigTakeResult& b = rig.takes[members[1]];
      rig.warnings.push_back("takes " + a.name + " and " + b.name + " disagree by " +
                             FormatDouble(std::round(worst_sigma * 10) / 10) +
                             " sigma: the rig moved between them (a third take tells which)");
      spdlog::warn("align: {}", rig.warnings.back());
      break;
    }
    RigTakeResult& moved = rig.takes[members[worst]];
    moved.in_joint = false;
    char reason[256];
    std::snprintf(reason, sizeof(reason),
                  "its own extrinsic is %.1f sigma from the other takes' (%.3f deg, %.1f mm): "
                  "the rig moved",
                  moved.distance_sigma, moved.rotation_distance_deg,
                  moved.translation_distance_m * 1e3);
    moved.excluded_reason = reason;
    rig.warnings.push_back("take " + moved.name + ": " + reason);
    spdlog::warn("align: take {}: {}", moved.name, reason);
  }
  rig.rotation_std_deg = std::max({rig.covariance_rotation_std_deg, rig.spread_rotation_std_deg,
                                   rig.spread_tile_rotation_std_deg});
  rig.translation_std_m = std::max({rig.covariance_translation_std_m, rig.spread_translation_std_m,
                                    rig.spread_tile_translation_std_m});
  if (rig.rotation_std_deg > options.max_rotation_std_deg ||
      rig.translation_std_m > options.max_translation_std_m) {
    char what[512];
    std::snprintf(what, sizeof(what),
                  "the joint extrinsic over %d takes is not determined: its 1-sigma "
                  "uncertainty is %.3f deg and %.1f mm (--max-rotation-std %.2f deg, "
                  "--max-translation-std-mm %.0f)",
                  rig.JointTakes(), rig.rotation_std_deg, rig.translation_std_m * 1e3,
                  options.max_rotation_std_deg, options.max_translation_std_m * 1e3);
    if (!options.keep_undetermined) {
      throw AlignmentRefused(std::string(what) +
                             ": record takes with texture at several depths across the view "
                             "(--keep-undetermined writes it, flagged)");
    }
    rig.determined = false;
    rig.warnings.push_back(what);
  }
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
    Json j = {{"name", t.name},
              {"lq", t.own.lq_path},
              {"hq", t.own.hq_path},
              {"alignment", alignment_files[k].empty() ? Json(nullptr) : Json(alignment_files[k])},
              {"aligned", t.aligned},
              {"in_joint", t.in_joint},
              {"excluded_reason", t.excluded_reason.empty() ? Json(nullptr) : Json(t.excluded_reason)}};
    if (t.aligned) {
      j["own"] = {{"lq_from_hq", Rigid3dToJson(t.own.lq_from_hq)},
                  {"lq_from_hq_std",
                   {{"rotation_deg", t.own.rotation_std_deg},
                    {"translation_m", t.own.translation_std_m}}},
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
