#include "pairdepth/alignment/alignment.h"

#include <cmath>

#include "pairdepth/util/check.h"

namespace pairdepth {

Alignment KnownAlignment(const Recording& lq, const Recording& hq, double time_offset_s,
                         const Rigid3d& lq_from_hq) {
  THROW_CHECK(lq.NumFrames() > 0 && hq.NumFrames() > 0);
  Alignment a;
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

Json SpreadToJson(const Alignment::Spread& s) {
  return {{"groups", s.groups},
          {"time_offset_s", Sigma(s.time_offset_std_s)},
          {"rotation_deg", Sigma(s.rotation_std_deg)},
          {"translation_m", Sigma(s.translation_std_m)}};
}

// "uncertainty": the covariance's σs and the two leave-one-group-out spreads.
Json UncertaintyToJson(const Alignment& r) {
  return {{"covariance",
           {{"time_offset_s", Sigma(r.covariance_time_offset_std_s)},
            {"rotation_deg", Sigma(r.covariance_rotation_std_deg)},
            {"translation_m", Sigma(r.covariance_translation_std_m)},
            {"rotation_translation_correlation", Sigma(r.rotation_translation_correlation)}}},
          {"spread",
           {{"frame_blocks", SpreadToJson(r.spread_blocks)},
            {"image_tiles", SpreadToJson(r.spread_tiles)}}}};
}

Json LossCurveToJson(const std::vector<LossCurvePoint>& loss_curve) {
  Json curve = Json::array();
  for (const LossCurvePoint& p : loss_curve) {
    curve.push_back({{"time_offset_s", p.time_offset_s},
                     {"loss_px", p.loss_px},
                     {"correspondences", p.correspondences}});
  }
  return curve;
}

Json FramesToJson(const std::vector<AlignedFrame>& aligned) {
  Json frames = Json::array();
  for (const AlignedFrame& f : aligned) {
    frames.push_back({{"lq", f.lq},
                      {"hq0", f.hq0},
                      {"hq1", f.hq1},
                      {"alpha", f.alpha},
                      {"correspondences", f.correspondences},
                      {"inliers", f.inliers},
                      {"median_px", f.median_px}});
  }
  return frames;
}

Json StageSecondsToJson(const std::vector<std::pair<std::string, double>>& stages) {
  Json timing = Json::object();
  for (const auto& [name, seconds] : stages) timing[name] = seconds;
  return timing;
}

Json ClockToJson(const Alignment::Clock& c) {
  Json j = {{"regular", c.regular},
            {"used", c.used},
            {"frame_jitter_s", c.frame_jitter_s},
            {"outliers", c.outliers}};
  if (c.regular) {
    j["period_s"] = c.period_s;
    j["noise_s"] = c.noise_s;
  } else {
    j["reason"] = c.reason;
  }
  return j;
}

Json RecordingsToJson(const Alignment& r) {
  return {{"lq",
           {{"path", r.lq_path},
            {"frames", r.lq_frames},
            {"first_timestamp_s", r.lq_first_timestamp_s}}},
          {"hq",
           {{"path", r.hq_path},
            {"frames", r.hq_frames},
            {"first_timestamp_s", r.hq_first_timestamp_s}}}};
}

}  // namespace

Json AlignmentToJson(const Alignment& r) {
  return {
      {"format", kAlignmentFormatName},
      {"version", 1},
      {"time_offset_s", r.time_offset_s},
      {"time_offset_std_s", Sigma(r.time_offset_std_s)},
      {"time_offset_source", r.time_offset_source},
      {"lq_from_hq", Rigid3dToJson(r.lq_from_hq)},
      {"lq_from_hq_std",
       {{"rotation_deg", Sigma(r.rotation_std_deg)},
        {"translation_m", Sigma(r.translation_std_m)}}},
      {"extrinsic_source", r.extrinsic_source},
      {"extrinsic_determined", r.extrinsic_determined},
      {"warnings", r.warnings},
      {"uncertainty", UncertaintyToJson(r)},
      {"inlier_depth_m",
       {{"median", r.inlier_depth_median_m},
        {"p10", r.inlier_depth_p10_m},
        {"p90", r.inlier_depth_p90_m}}},
      {"confidence", r.time_offset_source == "given" ? Json(nullptr) : Json(r.confidence)},
      {"loss_curve", LossCurveToJson(r.loss_curve)},
      {"residuals",
       {{"median_px", r.median_px},
        {"p90_px", r.p90_px},
        {"correspondences", r.correspondences},
        {"inliers", r.inliers},
        {"moving_correspondences", r.moving_correspondences},
        {"quadratic_correspondences", r.quadratic_correspondences}}},
      {"frames", FramesToJson(r.frames)},
      {"presearch",
       {{"used", r.presearch_used},
        {"time_offset_s", r.presearch_offset_s},
        {"peak_correlation", r.presearch_peak}}},
      {"rematch_iterations", r.rematch_iterations},
      {"clocks",
       {{"lq", ClockToJson(r.lq_clock)},
        {"hq", ClockToJson(r.hq_clock)},
        {"time_offset_std_s", r.clock_time_offset_std_s}}},
      {"recordings", RecordingsToJson(r)},
      {"timing_s", StageSecondsToJson(r.stage_seconds)},
      {"cpu_timing_s", StageSecondsToJson(r.stage_cpu_seconds)},
  };
}

namespace {

// The fields of Δ and the extrinsic that a file may leave out (older or hand-written
// alignments): their σs, sources, the determined flag and the warnings.
void ReadEstimateDetails(const JsonField& f, Alignment* r) {
  if (f.Has("time_offset_std_s")) r->time_offset_std_s = f["time_offset_std_s"].FiniteDouble();
  if (f.Has("confidence") && !f["confidence"].value().is_null())
    r->confidence = f["confidence"].FiniteDouble();
  if (f.Has("time_offset_source")) {
    r->time_offset_source = f["time_offset_source"].String();
    if (r->time_offset_source != "given" && r->time_offset_source != "estimated")
      f["time_offset_source"].Fail("expected \"given\" or \"estimated\"");
  }
  if (f.Has("lq_from_hq_std")) {
    r->rotation_std_deg = f["lq_from_hq_std"]["rotation_deg"].FiniteDouble();
    r->translation_std_m = f["lq_from_hq_std"]["translation_m"].FiniteDouble();
  }
  if (f.Has("extrinsic_source")) r->extrinsic_source = f["extrinsic_source"].String();
  if (f.Has("extrinsic_determined")) {
    if (!f["extrinsic_determined"].value().is_boolean())
      f["extrinsic_determined"].Fail("expected true or false");
    r->extrinsic_determined = f["extrinsic_determined"].value().get<bool>();
  }
  if (f.Has("warnings")) {
    for (size_t i = 0; i < f["warnings"].ArraySize(); ++i)
      r->warnings.push_back(f["warnings"][i].String());
  }
}

// The loss curve, the residuals and the aligned frames (their Δ brackets).
void ReadSolveDetails(const JsonField& f, Alignment* r) {
  if (f.Has("loss_curve")) {
    const JsonField curve = f["loss_curve"];
    for (size_t i = 0; i < curve.ArraySize(); ++i) {
      LossCurvePoint p;
      p.time_offset_s = curve[i]["time_offset_s"].FiniteDouble();
      p.loss_px = curve[i]["loss_px"].FiniteDouble();
      p.correspondences = static_cast<int>(curve[i]["correspondences"].Integer());
      r->loss_curve.push_back(p);
    }
  }
  if (f.Has("residuals")) {
    const JsonField res = f["residuals"];
    r->median_px = res["median_px"].FiniteDouble();
    r->p90_px = res["p90_px"].FiniteDouble();
    r->correspondences = static_cast<int>(res["correspondences"].Integer());
    r->inliers = static_cast<int>(res["inliers"].Integer());
  }
  if (f.Has("frames")) {
    const JsonField frames = f["frames"];
    for (size_t i = 0; i < frames.ArraySize(); ++i) {
      AlignedFrame a;
      a.lq = static_cast<size_t>(frames[i]["lq"].Integer());
      a.hq0 = static_cast<size_t>(frames[i]["hq0"].Integer());
      a.hq1 = static_cast<size_t>(frames[i]["hq1"].Integer());
      a.alpha = frames[i]["alpha"].FiniteDouble();
      r->frames.push_back(a);
    }
  }
}

void ReadRecordings(const JsonField& f, Alignment* r) {
  if (!f.Has("recordings")) return;
  const JsonField rec = f["recordings"];
  r->lq_path = rec["lq"]["path"].String();
  r->hq_path = rec["hq"]["path"].String();
  r->lq_frames = static_cast<size_t>(rec["lq"]["frames"].Integer());
  r->hq_frames = static_cast<size_t>(rec["hq"]["frames"].Integer());
  r->lq_first_timestamp_s = rec["lq"]["first_timestamp_s"].FiniteDouble();
  r->hq_first_timestamp_s = rec["hq"]["first_timestamp_s"].FiniteDouble();
}

}  // namespace

Alignment ReadAlignment(const std::filesystem::path& path) {
  const Json root = ReadJsonFile(path);
  const JsonField f(path.string(), &root);
  if (f["format"].String() != kAlignmentFormatName) {
    f["format"].Fail(std::string("expected \"") + kAlignmentFormatName + "\"");
  }
  if (f["version"].Integer() != 1) f["version"].Fail("unsupported version (expected 1)");
  Alignment r;
  r.time_offset_s = f["time_offset_s"].FiniteDouble();
  r.lq_from_hq = ParseRigid3dJson(f["lq_from_hq"]);
  ReadEstimateDetails(f, &r);
  ReadSolveDetails(f, &r);
  ReadRecordings(f, &r);
  return r;
}

}  // namespace pairdepth
