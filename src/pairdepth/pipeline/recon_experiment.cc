#include "pairdepth/pipeline/recon_experiment.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <opencv2/imgproc.hpp>
#include <optional>

#include "pairdepth/geometry/mesh.h"
#include "pairdepth/infer/denoiser.h"
#include "pairdepth/infer/temporal_denoiser.h"
#include "pairdepth/io/html.h"
#include "pairdepth/io/image_io.h"
#include "pairdepth/io/recording.h"
#include "pairdepth/io/visualize.h"
#include "pairdepth/recon/fusion.h"
#include "pairdepth/recon/mesh_io.h"
#include "pairdepth/recon/poses.h"
#include "pairdepth/recon/render.h"
#include "pairdepth/sim/simulator.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/logging.h"
#include "pairdepth/util/progress.h"

namespace pairdepth {
namespace fs = std::filesystem;

namespace {

// What one method gives for the fused frames, and where it was seen from.
struct MethodFrames {
  std::string method;
  PinholeCamera camera;
  std::vector<FusionFrame> frames;
  std::vector<Rigid3d> subject_from_camera;  // true poses
};

// The take's inputs the experiment reads once.
struct ChairTurnTake {
  SimulationTruth truth;
  Recording lq, hq;
  TriangleMesh surface;                // at LQ frame 0, LQ camera 0 coordinates
  std::vector<PoseSample> lq_poses;    // subject_from_lq per LQ frame, at capture times
  std::vector<size_t> chosen;          // fused LQ frames
  std::vector<FusionFrame> lq_frames;  // the chosen frames' raw LQ input (mask = subject)
};

ChairTurnTake LoadTake(const ReconExperimentOptions& options) {
  ChairTurnTake take;
  const fs::path surface = options.take / "truth" / "surface.ply";
  const fs::path poses = options.take / "truth" / "subject_poses.txt";
  if (!fs::exists(surface) || !fs::exists(poses)) {
    THROW_INPUT_ERROR << options.take.string()
                      << ": not a chair-turn take (no truth/surface.ply and "
                         "truth/subject_poses.txt; make one with `pairdepth simulate --scene "
                         "chair-turn`)";
  }
  take.truth = ReadSimulationTruth(options.take);
  take.lq = ReadNativeRecording(options.take / "lq");
  take.hq = ReadNativeRecording(options.take / "hq");
  take.surface = ReadMesh(surface);
  const std::vector<PoseSample> recorded = ReadTumTrajectory(poses);
  if (recorded.size() != take.lq.NumFrames() || take.truth.lq_frames.size() != recorded.size()) {
    THROW_INPUT_ERROR << poses.string() << ": " << recorded.size() << " poses for "
                      << take.lq.NumFrames() << " LQ frames";
  }
  // The same poses at the true capture times, so that HQ frames (another clock) can be
  // placed by interpolation.
  for (size_t i = 0; i < recorded.size(); ++i) {
    take.lq_poses.push_back(
        {take.truth.lq_frames[i].capture_time_s, recorded[i].world_from_camera});
  }
  take.chosen = ChooseFrames(take.lq.NumFrames(), options.frames, 0);
  for (size_t i : take.chosen) {
    FusionFrame frame;
    frame.timestamp_s = take.lq.frames()[i].timestamp_s;
    frame.depth_m = take.lq.ReadDepthMeters(i);
    frame.color_bgr = take.lq.ReadColor(i);
    frame.mask = take.truth.ReadMask(i);
    take.lq_frames.push_back(frame);
  }
  return take;
}

MethodFrames LqMethod(const ChairTurnTake& take, const std::string& method) {
  MethodFrames m;
  m.method = method;
  m.camera = take.lq.metadata().depth_camera;
  m.frames = take.lq_frames;
  for (size_t i : take.chosen) m.subject_from_camera.push_back(take.lq_poses[i].world_from_camera);
  return m;
}

// The background is removed first (the subject's mask), then the hole-aware filter runs,
// as a user fusing a subject would: filtered over the whole frame, the subject's silhouette
// would mix with the floor and the chair's surroundings.
MethodFrames FilterMethodFrames(const ChairTurnTake& take, const FilterParams& params) {
  MethodFrames m = LqMethod(take, FilterMethodName(params.method));
  for (FusionFrame& f : m.frames) {
    cv::Mat subject = cv::Mat::zeros(f.depth_m.size(), CV_32FC1);
    f.depth_m.copyTo(subject, f.mask);
    f.depth_m = FilterDepth(subject, f.color_bgr, params);
  }
  return m;
}

// The network's depth away from the LQ's holes (infer KeepMeasuredDepth, when
// hole_margin >= 0), or all of it.
cv::Mat KeepMeasured(cv::Mat denoised, const cv::Mat& lq_depth, int hole_margin) {
  if (hole_margin >= 0) KeepMeasuredDepth(lq_depth, hole_margin, &denoised);
  return denoised;
}

MethodFrames UNetMethodFrames(const ChairTurnTake& take, const fs::path& model, int hole_margin) {
  const Denoiser denoiser(model);
  MethodFrames m = LqMethod(take, "unet");
  for (FusionFrame& f : m.frames) {
    f.depth_m = KeepMeasured(denoiser.Denoise(f.color_bgr, f.depth_m, f.mask, true), f.depth_m,
                             hole_margin);
  }
  return m;
}

// L carries state from frame to frame, so the whole take streams through it up to the
// last fused frame, as `pairdepth denoise --temporal` would run it.
MethodFrames StackMethodFrames(const ChairTurnTake& take, const fs::path& stack, int hole_margin) {
  TemporalDenoiser denoiser(stack);
  MethodFrames m = LqMethod(take, "unet+L");
  size_t next = 0;
  for (size_t i = 0; i <= take.chosen.back(); ++i) {
    const cv::Mat color = take.lq.ReadColor(i);
    const cv::Mat depth = take.lq.ReadDepthMeters(i);
    const cv::Mat mask = take.truth.ReadMask(i);
    const cv::Mat out = denoiser.Next(color, depth, mask, take.lq.frames()[i].timestamp_s, true);
    if (i == take.chosen[next]) m.frames[next++].depth_m = KeepMeasured(out, depth, hole_margin);
  }
  return m;
}

// The HQ depth frame captured closest to each fused LQ frame, seen from the HQ depth
// camera, its pose from the subject's motion at its own capture time. Its subject mask
// (the simulator writes none in the HQ view): the pixels within the depth range whose
// point, in the subject's frame, lies within kHqMaskDistanceM of the true surface — the
// subject and nothing around it (the floor under the chair), with room for the HQ's noise.
constexpr double kHqMaskDistanceM = 0.03;
MethodFrames HqMethodFrames(const ChairTurnTake& take, const ReconExperimentOptions& options) {
  MethodFrames m;
  m.method = "hq";
  m.camera = take.hq.metadata().depth_camera;
  Eigen::AlignedBox3d box;
  for (const Eigen::Vector3d& v : take.surface.vertices) box.extend(v);
  box.min() -= Eigen::Vector3d::Constant(0.1);
  box.max() += Eigen::Vector3d::Constant(0.1);
  const std::vector<ClockFrame>& hq = take.truth.hq_frames;
  // The candidate pixels of every frame, measured against the true surface in one query
  // (one Embree scene of the 250k-triangle surface instead of one per frame).
  std::vector<Eigen::Vector3d> points;
  std::vector<std::pair<size_t, cv::Point>> pixels;  // frame, pixel
  for (size_t i : take.chosen) {
    const double t = take.truth.lq_frames[i].capture_time_s;
    size_t best = 0;
    for (size_t k = 1; k < hq.size(); ++k) {
      if (std::abs(hq[k].capture_time_s - t) < std::abs(hq[best].capture_time_s - t)) best = k;
    }
    const std::optional<Rigid3d> subject_from_lq =
        PoseAt(take.lq_poses, hq[best].capture_time_s, 0.1);
    THROW_CHECK_MSG(subject_from_lq.has_value(), "no subject pose at HQ frame " << best);
    const Rigid3d subject_from_hq = *subject_from_lq * take.truth.lq_from_hq;
    FusionFrame f;
    f.timestamp_s = take.hq.frames()[best].timestamp_s;
    f.depth_m = take.hq.ReadDepthMeters(best);
    f.mask = cv::Mat::zeros(f.depth_m.size(), CV_8UC1);
    for (int v = 0; v < f.depth_m.rows; ++v) {
      for (int u = 0; u < f.depth_m.cols; ++u) {
        const float z = f.depth_m.at<float>(v, u);
        if (!(z >= options.min_depth_m && z <= options.max_depth_m)) continue;
        const Eigen::Vector3d p = subject_from_hq * m.camera.Unproject(Eigen::Vector2d(u, v), z);
        if (!box.contains(p)) continue;
        points.push_back(p);
        pixels.push_back({m.frames.size(), cv::Point(u, v)});
      }
    }
    m.frames.push_back(f);
    m.subject_from_camera.push_back(subject_from_hq);
  }
  const std::vector<double> distance = PointsToSurfaceDistance(points, take.surface);
  for (size_t k = 0; k < pixels.size(); ++k) {
    if (distance[k] <= kHqMaskDistanceM) {
      m.frames[pixels[k].first].mask.at<uint8_t>(pixels[k].second) = 255;
    }
  }
  return m;
}

double RotationErrorDeg(const Rigid3d& a, const Rigid3d& b) {
  return a.rotation.angularDistance(b.rotation) * 180.0 / M_PI;
}

// The mesh in the subject's frame at LQ frame 0 (where the truth is): fusion returns it in
// the first fused camera's frame.
TriangleMesh InSubjectFrame(TriangleMesh mesh, const Rigid3d& subject_from_first) {
  for (Eigen::Vector3d& v : mesh.vertices) v = subject_from_first * v;
  return mesh;
}

}  // namespace

ReconExperimentResult RunReconExperiment(const ReconExperimentOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  CheckHoleMargin(options.hole_margin_px);
  std::unique_ptr<StagedDirectory> staged;
  if (!options.out.empty()) {
    CheckOutputPathFree(options.out, options.force);
    staged = std::make_unique<StagedDirectory>(options.out, options.force);
  }
  const ChairTurnTake take = LoadTake(options);
  std::vector<MethodFrames> methods;
  methods.push_back(LqMethod(take, "raw"));
  for (const FilterParams& p : options.filters) methods.push_back(FilterMethodFrames(take, p));
  const int hole_margin = options.fuse_hole_fill ? -1 : options.hole_margin_px;
  if (!options.model.empty()) methods.push_back(UNetMethodFrames(take, options.model, hole_margin));
  if (!options.stack.empty())
    methods.push_back(StackMethodFrames(take, options.stack, hole_margin));
  if (options.hq) methods.push_back(HqMethodFrames(take, options));

  ReconExperimentResult result;
  result.frames = take.chosen;
  result.edge_margin_px = options.edge_margin_px;
  result.fuse_hole_fill = options.fuse_hole_fill;
  result.hole_margin_px = std::max(hole_margin, 0);
  struct Fused {
    ReconRow row;
    TriangleMesh mesh;
  };
  std::vector<Fused> fused;
  const TriangleMesh* hq_mesh = nullptr;
  const size_t meshes = methods.size() * (options.track ? 2 : 1) - (options.track && options.hq);
  std::optional<ProgressBar> bar;
  if (options.progress) bar.emplace("fuse", meshes, "meshes");
  for (const MethodFrames& m : methods) {
    for (const bool tracked : {false, true}) {
      if (tracked && (!options.track || m.method == "hq")) continue;
      FusionOptions fusion;
      fusion.poses = tracked ? PoseMode::kStatic : PoseMode::kGiven;
      fusion.min_depth_m = options.min_depth_m;
      fusion.max_depth_m = options.max_depth_m;
      fusion.voxel_m = options.voxel_m;
      fusion.edge_margin_px = options.edge_margin_px;
      FusionResult r;
      try {
        r = FuseFrames(m.camera, m.frames, tracked ? std::vector<Rigid3d>{} : m.subject_from_camera,
                       fusion);
      } catch (const InputError& e) {
        // A method whose depth leaves nothing to fuse is a row of the table, not the end of
        // the experiment.
        spdlog::warn("{} ({} poses): {}", m.method, tracked ? "tracked" : "true", e.what());
        r.tracking_converged = false;
        r.world_from_camera.assign(m.frames.size(), Rigid3d::Identity());
      }
      Fused f;
      f.row.method = m.method;
      f.row.poses = tracked ? "tracked" : "true";
      f.row.fuse_seconds = r.seconds;
      f.row.tracking_converged = r.tracking_converged;
      if (tracked) {
        // Tracked poses start at the first frame's camera; the truth's at the subject's
        // frame, which is LQ camera 0, so both are comparable as they are.
        const Rigid3d first_true = m.subject_from_camera[0];
        for (size_t k = 0; k < r.world_from_camera.size(); ++k) {
          const Rigid3d truth = first_true.Inverse() * m.subject_from_camera[k];
          f.row.tracking_rotation_error_deg = std::max(
              f.row.tracking_rotation_error_deg, RotationErrorDeg(r.world_from_camera[k], truth));
          f.row.tracking_translation_error_m =
              std::max(f.row.tracking_translation_error_m,
                       (r.world_from_camera[k].translation - truth.translation).norm());
        }
      }
      f.mesh = InSubjectFrame(r.mesh, m.subject_from_camera[0]);
      f.row.triangles = f.mesh.triangles.size();
      fused.push_back(std::move(f));
      if (bar) bar->Advance();
    }
  }
  if (bar) bar->Finish();
  for (const Fused& f : fused) {
    if (f.row.method == "hq" && f.row.poses == "true") hq_mesh = &f.mesh;
  }

  const PinholeCamera& lq_camera = take.lq.metadata().depth_camera;
  std::vector<Tile> heat_tiles, shaded_tiles;
  for (Fused& f : fused) {
    if (f.mesh.triangles.empty()) {
      spdlog::warn("{} ({} poses): the fused mesh is empty", f.row.method, f.row.poses);
      result.rows.push_back(f.row);
      continue;
    }
    const MeshDistanceResult to_truth = ComputeMeshDistance(f.mesh, take.surface);
    f.row.to_truth = to_truth.a_to_b;
    f.row.truth_to_mesh = to_truth.b_to_a;
    if (hq_mesh != nullptr && &f.mesh != hq_mesh) {
      f.row.to_hq = ComputeMeshDistance(f.mesh, *hq_mesh).a_to_b;
    }
    if (staged) {
      const std::string stem = f.row.method + "_" + f.row.poses;
      f.row.mesh_file = stem + ".ply";
      WritePlyMesh(staged->path() / f.row.mesh_file, f.mesh,
                   {"pairdepth chair-turn experiment: " + f.row.method + ", " + f.row.poses +
                    " poses, subject frame at LQ frame 0"});
      const TriangleMesh heat =
          ColorByDistance(f.mesh, to_truth.a_vertex_distance_m, options.heat_max_m);
      f.row.heatmap_file = stem + "_heat.ply";
      WritePlyMesh(staged->path() / f.row.heatmap_file, heat);
      char caption[160];
      std::snprintf(caption, sizeof(caption), "%s, %s poses: %.1f mm", f.row.method.c_str(),
                    f.row.poses.c_str(), 1e3 * f.row.to_truth.mean_m);
      heat_tiles.push_back({RenderMesh(heat, lq_camera, Rigid3d::Identity()), caption});
      shaded_tiles.push_back(
          {RenderMesh(f.mesh, lq_camera, Rigid3d::Identity()), f.row.method + ", " + f.row.poses});
    }
    result.rows.push_back(f.row);
  }
  if (staged) {
    heat_tiles.push_back(
        {RenderMesh(take.surface, lq_camera, Rigid3d::Identity()), "true surface"});
    cv::Mat sheet = MakeContactSheet(heat_tiles, 4, 360);
    const cv::Mat bar_image =
        ColorBar(sheet.rows, 24, cv::COLORMAP_INFERNO,
                 std::to_string(std::lround(options.heat_max_m * 1e3)) + " mm", "0 mm", 80);
    cv::hconcat(sheet, bar_image, sheet);
    result.sheet_file = "distance_to_truth.png";
    WriteImage(staged->path() / result.sheet_file, sheet, true);
    result.renderings_file = "renderings.png";
    WriteImage(staged->path() / result.renderings_file, MakeContactSheet(shaded_tiles, 4, 360),
               true);
  }
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (staged) {
    WriteFileAtomic(staged->path() / "recon.md", ReconTableMarkdown(result), true);
    WriteJsonFile(staged->path() / "recon.json", ReconExperimentToJson(result), true);
    staged->Commit();
  }
  return result;
}

std::vector<FilterParams> TunedFiltersFromReport(const fs::path& report_json,
                                                 const std::vector<std::string>& names) {
  const Json report = ReadJsonFile(report_json);
  std::vector<FilterParams> filters;
  try {
    for (const Json& m : report.at("methods")) {
      const std::string name = m.value("name", "");
      if (std::find(names.begin(), names.end(), name) == names.end()) continue;
      filters.push_back(ParseFilterParamsJson(m.at("info").at("params"), report_json.string()));
    }
  } catch (const Json::exception& e) {
    THROW_INPUT_ERROR << report_json.string() << ": " << e.what();
  }
  if (filters.empty()) {
    THROW_INPUT_ERROR << report_json.string() << ": no tuned filter in the report";
  }
  return filters;
}

namespace {
// The share of the true surface within beyond_m of the mesh, or "—" when not measured.
std::string CoveredText(const ReconRow& r) {
  if (r.truth_to_mesh.points == 0) return "—";
  char text[32];
  std::snprintf(text, sizeof(text), "%.1f %%", 100.0 * (1.0 - r.truth_to_mesh.share_beyond));
  return text;
}
}  // namespace

std::string ReconTableMarkdown(const ReconExperimentResult& result) {
  std::string out =
      "| method | poses | tracked | mean to truth (mm) | median | 95 % | beyond 10 mm | mean to HQ "
      "(mm) | median to HQ | truth covered | triangles |\n"
      "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|\n";
  char line[512];
  for (const ReconRow& r : result.rows) {
    std::string tracked = "—";
    if (r.poses == "tracked") {
      std::snprintf(line, sizeof(line), "%s (%.1f°, %.0f mm)", r.tracking_converged ? "yes" : "no",
                    r.tracking_rotation_error_deg, 1e3 * r.tracking_translation_error_m);
      tracked = line;
    }
    char hq_mean[32] = "—", hq_median[32] = "—";
    if (r.to_hq.points > 0) {
      std::snprintf(hq_mean, sizeof(hq_mean), "%.2f", 1e3 * r.to_hq.mean_m);
      std::snprintf(hq_median, sizeof(hq_median), "%.2f", 1e3 * r.to_hq.median_m);
    }
    std::snprintf(line, sizeof(line),
                  "| %s | %s | %s | %.2f | %.2f | %.2f | %.1f %% | %s | %s | %s | %zu |\n",
                  r.method.c_str(), r.poses.c_str(), tracked.c_str(), 1e3 * r.to_truth.mean_m,
                  1e3 * r.to_truth.median_m, 1e3 * r.to_truth.p95_m,
                  100.0 * r.to_truth.share_beyond, hq_mean, hq_median, CoveredText(r).c_str(),
                  r.triangles);
    out += line;
  }
  return out;
}

namespace {
DistanceSummary SummaryFromJson(const Json& j) {
  DistanceSummary s;
  s.points = j.at("points").get<size_t>();
  s.mean_m = 1e-3 * j.at("mean_mm").get<double>();
  s.median_m = 1e-3 * j.at("median_mm").get<double>();
  s.p95_m = 1e-3 * j.at("p95_mm").get<double>();
  s.rms_m = 1e-3 * j.at("rms_mm").get<double>();
  s.share_beyond = j.at("share_beyond").get<double>();
  return s;
}

Json SummaryJson(const DistanceSummary& s) {
  return {{"points", s.points},      {"mean_mm", 1e3 * s.mean_m}, {"median_mm", 1e3 * s.median_m},
          {"p95_mm", 1e3 * s.p95_m}, {"rms_mm", 1e3 * s.rms_m},   {"share_beyond", s.share_beyond}};
}
}  // namespace

Json ReconExperimentToJson(const ReconExperimentResult& result) {
  Json rows = Json::array();
  for (const ReconRow& r : result.rows) {
    Json row = {{"method", r.method},       {"poses", r.poses},
                {"triangles", r.triangles}, {"to_truth", SummaryJson(r.to_truth)},
                {"fuse_s", r.fuse_seconds}, {"mesh", r.mesh_file},
                {"heatmap", r.heatmap_file}};
    if (r.to_hq.points > 0) row["to_hq"] = SummaryJson(r.to_hq);
    if (r.truth_to_mesh.points > 0) row["truth_to_mesh"] = SummaryJson(r.truth_to_mesh);
    if (r.poses == "tracked") {
      row["tracking"] = {{"converged", r.tracking_converged},
                         {"worst_rotation_error_deg", r.tracking_rotation_error_deg},
                         {"worst_translation_error_mm", 1e3 * r.tracking_translation_error_m}};
    }
    rows.push_back(row);
  }
  return {{"format", "pairdepth-recon-experiment"},
          {"version", 1},
          {"frames", result.frames},
          {"edge_margin_px", result.edge_margin_px},
          {"fuse_hole_fill", result.fuse_hole_fill},
          {"hole_margin_px", result.hole_margin_px},
          {"seconds", result.seconds},
          {"rows", rows},
          {"distance_to_truth_png", result.sheet_file},
          {"renderings_png", result.renderings_file}};
}

ReconExperimentResult ReadReconExperiment(const fs::path& path) {
  const Json json = ReadJsonFile(path);
  ReconExperimentResult result;
  try {
    if (json.value("format", "") != "pairdepth-recon-experiment") {
      THROW_INPUT_ERROR << path.string() << ": not a pairdepth-recon-experiment file";
    }
    result.frames = json.at("frames").get<std::vector<size_t>>();
    result.seconds = json.at("seconds").get<double>();
    // Absent in files of versions before the edge margin: those fused every pixel and the
    // hole fill.
    result.edge_margin_px = json.value("edge_margin_px", 0);
    result.fuse_hole_fill = json.value("fuse_hole_fill", true);
    result.hole_margin_px = json.value("hole_margin_px", 0);
    result.sheet_file = json.at("distance_to_truth_png").get<std::string>();
    result.renderings_file = json.at("renderings_png").get<std::string>();
    for (const Json& j : json.at("rows")) {
      ReconRow r;
      r.method = j.at("method").get<std::string>();
      r.poses = j.at("poses").get<std::string>();
      r.triangles = j.at("triangles").get<size_t>();
      r.to_truth = SummaryFromJson(j.at("to_truth"));
      if (j.contains("to_hq")) r.to_hq = SummaryFromJson(j.at("to_hq"));
      if (j.contains("truth_to_mesh")) r.truth_to_mesh = SummaryFromJson(j.at("truth_to_mesh"));
      r.fuse_seconds = j.at("fuse_s").get<double>();
      r.mesh_file = j.at("mesh").get<std::string>();
      r.heatmap_file = j.at("heatmap").get<std::string>();
      if (j.contains("tracking")) {
        const Json& t = j.at("tracking");
        r.tracking_converged = t.at("converged").get<bool>();
        r.tracking_rotation_error_deg = t.at("worst_rotation_error_deg").get<double>();
        r.tracking_translation_error_m = 1e-3 * t.at("worst_translation_error_mm").get<double>();
      }
      result.rows.push_back(r);
    }
  } catch (const Json::exception& e) {
    THROW_INPUT_ERROR << path.string() << ": " << e.what();
  }
  return result;
}

std::string FusedPixelsText(const ReconExperimentResult& result) {
  std::string text;
  if (result.edge_margin_px > 0) {
    text = "Pixels within " + std::to_string(result.edge_margin_px) +
           " px of the mask's edge or behind a depth step are left out of every method's "
           "frames. ";
  }
  text += result.fuse_hole_fill
              ? "The networks' hole fill is fused with the rest of their output."
              : "The networks' depth is fused where the LQ measured depth, " +
                    std::to_string(result.hole_margin_px) +
                    " px or more from its holes (their hole fill, and what sees it, left out).";
  return text;
}

std::string ReconSectionHtml(const ReconExperimentResult& result, const fs::path& out) {
  TextTable table;
  table.header = {"method",
                  "poses",
                  "tracking",
                  "mean to truth (mm)",
                  "median (mm)",
                  "95 % (mm)",
                  "beyond 10 mm",
                  "mean to HQ mesh (mm)",
                  "true surface covered"};
  char cell[96];
  for (const ReconRow& r : result.rows) {
    std::vector<std::string> row = {r.method, r.poses};
    if (r.poses == "tracked") {
      std::snprintf(cell, sizeof(cell), "%s (worst %.1f°, %.0f mm)",
                    r.tracking_converged ? "converged" : "lost", r.tracking_rotation_error_deg,
                    1e3 * r.tracking_translation_error_m);
      row.push_back(cell);
    } else {
      row.push_back("true poses");
    }
    for (const double v : {r.to_truth.mean_m, r.to_truth.median_m, r.to_truth.p95_m}) {
      std::snprintf(cell, sizeof(cell), "%.2f", 1e3 * v);
      row.push_back(cell);
    }
    std::snprintf(cell, sizeof(cell), "%.1f %%", 100.0 * r.to_truth.share_beyond);
    row.push_back(cell);
    if (r.to_hq.points > 0) {
      std::snprintf(cell, sizeof(cell), "%.2f", 1e3 * r.to_hq.mean_m);
      row.push_back(cell);
    } else {
      row.push_back("—");
    }
    row.push_back(CoveredText(r));
    table.rows.push_back(row);
  }
  std::string html =
      "<h2 id=\"reconstruction\">Reconstruction (the paper's section 6)</h2>\n<p>A person "
      "turning through 90° on an office chair in front of the fixed LQ camera (a simulated "
      "chair-turn take, so the true surface is known), " +
      std::to_string(result.frames.size()) +
      " evenly spaced frames of each method's depth fused into a TSDF mesh (Open3D) with the "
      "true poses and with tracking of the masked subject; each mesh's distance to the true "
      "surface and to the HQ mesh, and the share of the true surface within 10 mm of the mesh "
      "(pairdepth mesh-distance). " +
      FusedPixelsText(result) + "</p>\n" + ToHtml(table) + "\n";
  const auto image = [&](const std::string& file, const std::string& caption) {
    if (file.empty()) return std::string();
    const cv::Mat picture = ReadColorImage(out / file);
    return "<figure><img style=\"max-width:100%;height:auto\" alt=\"" + HtmlEscape(caption) +
           "\" src=\"" + PngDataUri(picture) + "\"><figcaption>" + HtmlEscape(caption) +
           "</figcaption></figure>\n";
  };
  html += image(result.sheet_file,
                "Each mesh from the first camera, coloured by its distance to the true surface "
                "(0–44 mm), and the true surface");
  html += image(result.renderings_file, "The fused meshes, shaded, in their own colours");
  return html;
}

}  // namespace pairdepth
