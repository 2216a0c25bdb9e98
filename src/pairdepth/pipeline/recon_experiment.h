#pragma once
// The paper's section 6 on a simulated chair-turn take (`pairdepth simulate --scene
// chair-turn`): a person turning rigidly on an office chair in front of a fixed LQ camera,
// so the true surface is exact. Evenly spaced LQ frames (the paper: 7) of each method —
// raw LQ, tuned filters, the UNet, the stack U → L — and the HQ depth are fused into
// meshes (recon/fusion.h) with the true poses and with tracking of the masked subject,
// and every mesh is compared with the true surface and with the HQ mesh
// (recon/mesh_distance.h). bench/eval_recon prints the table; the demo shows the
// renderings.

#include <filesystem>
#include <string>
#include <vector>

#include "pairdepth/filters/filters.h"
#include "pairdepth/infer/denoiser.h"
#include "pairdepth/recon/fusion.h"
#include "pairdepth/recon/mesh_distance.h"
#include "pairdepth/util/json.h"

namespace pairdepth {

struct ReconExperimentOptions {
  std::filesystem::path take;         // a simulated chair-turn take: lq/, hq/, truth/ (surface.ply,
                                      // subject_poses.txt, mask/)
  std::filesystem::path model;        // a UNet folder, or empty
  std::filesystem::path stack;        // a U → L stack folder, or empty
  std::vector<FilterParams> filters;  // tuned filters to fuse (named by their method)
  int frames = 7;                     // evenly spaced LQ frames, first and last included
  double min_depth_m = 0.3, max_depth_m = 2.5;  // kept depth range (with the subject mask)
  double voxel_m = 0.0;                         // 0 = recon's default
  // Every frame's pixels this close to an edge are not fused (FusionOptions::edge_margin_px).
  int edge_margin_px = FusionOptions{}.edge_margin_px;
  // The UNet's and the stack's depth is fused where the LQ measured depth and
  // hole_margin_px or more from its holes (infer KeepMeasuredDepth, as `pairdepth denoise
  // --keep-holes` writes it); true fuses the hole fill too, as the paper fused the
  // network's whole output. The filters keep holes either way.
  bool fuse_hole_fill = false;
  int hole_margin_px = DenoiseOptions{}.hole_margin_px;
  bool track = true;          // also fuse with poses from tracking (--static)
  bool hq = true;             // fuse the HQ depth too (true poses)
  double heat_max_m = 0.044;  // the heat-maps' colour scale (the paper's 0–44 mm)
  std::filesystem::path out;  // meshes, renderings and the table; empty = none
  bool force = false;         // replace an existing `out`
  bool progress = true;
};

struct ReconRow {
  std::string method;  // raw, bf, jbf, rgf, unet, unet+L, hq
  std::string poses;   // "true" or "tracked"
  bool tracking_converged = true;
  double tracking_rotation_error_deg = 0.0;  // tracked: worst frame against the truth
  double tracking_translation_error_m = 0.0;
  size_t triangles = 0;
  DistanceSummary to_truth;  // the mesh's points to the true surface
  DistanceSummary to_hq;     // to the HQ mesh (true poses); points = 0 without one
  // The true surface's points to the mesh: its share_beyond is the part of the truth the
  // mesh does not cover (within MeshDistanceOptions::beyond_m). The truth is the whole
  // subject, back included, so no mesh covers it all: the HQ row is the reference.
  DistanceSummary truth_to_mesh;
  double fuse_seconds = 0.0;
  std::string mesh_file;     // relative to `out`
  std::string heatmap_file;  // relative to `out`
};

struct ReconExperimentResult {
  std::vector<ReconRow> rows;
  std::vector<size_t> frames;  // the fused LQ frames
  int edge_margin_px = 0;      // as fused
  bool fuse_hole_fill = false;
  int hole_margin_px = 0;  // as fused (0 with fuse_hole_fill)
  double seconds = 0.0;
  std::string sheet_file;       // relative to `out`: the renderings with true poses, coloured
                                // by distance to the truth
  std::string renderings_file;  // relative to `out`: the shaded renderings (colour)
};

// Runs the experiment. InputError naming the file for a take that is not a chair-turn
// take (no truth/surface.ply or subject_poses.txt), a model or stack that cannot be
// loaded; an existing `out` is refused without options.force. `out` is written staged.
ReconExperimentResult RunReconExperiment(const ReconExperimentOptions& options);

// The tuned parameters of the filters named in `names` ("bf", "jbf", "rgf") from a
// `pairdepth eval` report.json, in the report's order. InputError naming the file when
// none of them is there.
std::vector<FilterParams> TunedFiltersFromReport(const std::filesystem::path& report_json,
                                                 const std::vector<std::string>& names);

// What the frames' pixels fused were, as one or two sentences (the edge margin, the hole
// fill).
std::string FusedPixelsText(const ReconExperimentResult& result);
// The table as Markdown (mm), one row per mesh.
std::string ReconTableMarkdown(const ReconExperimentResult& result);
Json ReconExperimentToJson(const ReconExperimentResult& result);
// recon.json read back (the rows and the file names); InputError naming `path` when it is
// not one.
ReconExperimentResult ReadReconExperiment(const std::filesystem::path& path);
// The report's section for the experiment: the table, the renderings coloured by distance
// to the truth and the shaded ones (read from `out`), as self-contained HTML.
std::string ReconSectionHtml(const ReconExperimentResult& result, const std::filesystem::path& out);

}  // namespace pairdepth
