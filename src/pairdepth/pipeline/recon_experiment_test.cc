#include "pairdepth/pipeline/recon_experiment.h"

#include <gtest/gtest.h>

#include "pairdepth/sim/simulator.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

// A short chair-turn take at the real resolutions: raw LQ depth, one filter and the HQ
// depth fused from 5 frames, with the true poses and tracked; every mesh is near the true
// surface, the HQ's nearest, and the folder holds what the report shows.
TEST(ReconExperimentTest, FusesEachMethodAndMeasuresItAgainstTheTruth) {
  ScopedTempDir dir;
  SimulateOptions sim;
  sim.scene = "chair-turn";
  sim.seconds = 1.2;
  sim.turn_arc_deg = 40;
  Simulate(dir / "sim", sim);
  ReconExperimentOptions options;
  options.take = dir / "sim" / SimulatedSequenceName(0);
  FilterParams rgf;
  rgf.method = FilterMethod::kRollingGuidance;
  options.filters = {rgf};
  options.frames = 5;
  options.out = dir / "recon";
  options.progress = false;
  const ReconExperimentResult result = RunReconExperiment(options);
  ASSERT_EQ(result.frames.size(), 5u);
  ASSERT_EQ(result.rows.size(), 5u);  // raw, rgf: true and tracked; hq: true
  const auto row = [&](const std::string& method, const std::string& poses) {
    for (const ReconRow& r : result.rows) {
      if (r.method == method && r.poses == poses) return r;
    }
    ADD_FAILURE() << method << " " << poses;
    return ReconRow();
  };
  const ReconRow raw = row("raw", "true"), hq = row("hq", "true"), rgf_row = row("rgf", "true");
  for (const ReconRow& r : result.rows) {
    EXPECT_GT(r.triangles, 10000u) << r.method << " " << r.poses;
    EXPECT_GT(r.to_truth.mean_m, 0.0) << r.method;
    EXPECT_LT(r.to_truth.mean_m, 0.015) << r.method << " " << r.poses;
  }
  EXPECT_LT(hq.to_truth.mean_m, raw.to_truth.mean_m);  // the HQ sensor is the better one
  EXPECT_LT(hq.to_truth.median_m, 0.0015);
  EXPECT_GT(raw.to_hq.points, 0u);
  EXPECT_EQ(hq.to_hq.points, 0u);  // not measured against itself
  EXPECT_LT(rgf_row.to_truth.median_m, raw.to_truth.median_m);
  const ReconRow tracked = row("raw", "tracked");
  EXPECT_LT(tracked.tracking_rotation_error_deg, 5.0);
  // How much of the true surface each mesh covers: the take shows the subject's front over
  // a 40° turn, so neither all nor nothing.
  for (const ReconRow& r : result.rows) {
    EXPECT_GT(r.truth_to_mesh.points, 10000u) << r.method;
    EXPECT_GT(1.0 - r.truth_to_mesh.share_beyond, 0.15) << r.method << " " << r.poses;
    EXPECT_LT(1.0 - r.truth_to_mesh.share_beyond, 0.9) << r.method << " " << r.poses;
  }
  EXPECT_EQ(result.edge_margin_px, 2);
  EXPECT_FALSE(result.fuse_hole_fill);

  for (const char* file : {"recon.md", "recon.json", "distance_to_truth.png", "renderings.png",
                           "raw_true.ply", "hq_true.ply", "rgf_tracked_heat.ply"}) {
    EXPECT_TRUE(std::filesystem::is_regular_file(dir / "recon" / file)) << file;
  }
  const ReconExperimentResult read = ReadReconExperiment(dir / "recon" / "recon.json");
  ASSERT_EQ(read.rows.size(), result.rows.size());
  EXPECT_NEAR(read.rows[0].to_truth.mean_m, result.rows[0].to_truth.mean_m, 1e-9);
  EXPECT_EQ(ReconTableMarkdown(read), ReconTableMarkdown(result));
  EXPECT_TRUE(Contains(ReconTableMarkdown(read), "| truth covered |"));
  EXPECT_EQ(read.edge_margin_px, 2);
  EXPECT_FALSE(read.fuse_hole_fill);
  EXPECT_EQ(read.hole_margin_px, 2);
  EXPECT_NEAR(read.rows[0].truth_to_mesh.share_beyond, result.rows[0].truth_to_mesh.share_beyond,
              1e-12);
  const std::string html = ReconSectionHtml(read, dir / "recon");
  EXPECT_TRUE(Contains(html, "id=\"reconstruction\""));
  EXPECT_TRUE(Contains(html, "Pixels within 2 px of the mask's edge"));
  EXPECT_EQ(html.find("data:image/png;base64,", html.find("data:image/png;base64,") + 1) !=
                std::string::npos,
            true);

  // Fused with every pixel, the meshes keep the rims the margin leaves out: more of the
  // truth covered, and the HQ mesh's flying pixels at the silhouette put it farther from
  // the true surface.
  options.edge_margin_px = 0;
  options.track = false;
  options.out = dir / "recon_all_pixels";
  const ReconExperimentResult all = RunReconExperiment(options);
  ASSERT_EQ(all.rows.size(), 3u);  // raw, rgf, hq: true poses
  const ReconRow& raw_all = all.rows.at(0);
  const ReconRow& hq_all = all.rows.at(2);
  ASSERT_EQ(raw_all.method, "raw");
  ASSERT_EQ(hq_all.method, "hq");
  std::printf("edge margin 0 / 2: raw %.2f / %.2f mm (covers %.1f / %.1f %%), hq %.2f / %.2f mm\n",
              1e3 * raw_all.to_truth.mean_m, 1e3 * raw.to_truth.mean_m,
              100 * (1 - raw_all.truth_to_mesh.share_beyond),
              100 * (1 - raw.truth_to_mesh.share_beyond), 1e3 * hq_all.to_truth.mean_m,
              1e3 * hq.to_truth.mean_m);
  EXPECT_GT(raw_all.triangles, raw.triangles);
  EXPECT_GT(1.0 - raw_all.truth_to_mesh.share_beyond, 1.0 - raw.truth_to_mesh.share_beyond);
  EXPECT_LT(hq.to_truth.mean_m, 0.9 * hq_all.to_truth.mean_m);
  EXPECT_EQ(ReadReconExperiment(options.out / "recon.json").edge_margin_px, 0);
  options.edge_margin_px = 2;
  options.track = true;
  options.out = dir / "recon";

  // Nothing is replaced without force; a take that is not a chair-turn take is refused.
  EXPECT_TRUE(Contains(InputErrorMessage([&] { RunReconExperiment(options); }),
                       "already exists; pass --force"));
  options.take = dir / "sim";
  options.out = dir / "recon2";
  EXPECT_TRUE(
      Contains(InputErrorMessage([&] { RunReconExperiment(options); }), "not a chair-turn take"));
  EXPECT_FALSE(std::filesystem::exists(dir / "recon2"));
}

}  // namespace
}  // namespace pairdepth
