// One rig over many takes: the joint solve and the take whose rig was moved.

#include "pairdepth/align/rig.h"

#include <gtest/gtest.h>

#include <cmath>

#include "pairdepth/geometry/rigid3d.h"
#include "pairdepth/sim/simulator.h"
#include "pairdepth/util/logging.h"
#include "pairdepth/util/testing.h"

namespace fs = std::filesystem;

namespace pairdepth {
namespace {

TEST(AlignRig, SolvesOneRigOverTakesAndNamesTheTakeWhoseRigMoved) {
  InitTestProcess();
  ScopedTempDir dir;
  SimulateOptions sim;
  sim.seed = 21;
  sim.seconds = 4.0;  // 2 s takes are the turnaround alone: near-planar, undetermined
  sim.sequences = 2;
  sim.rig = "shared";
  Simulate(dir / "same", sim);
  SimulateOptions other = sim;  // another rig: the same take's rig moved by centimetres
  other.seed = 22;
  other.sequences = 1;
  other.rig = "random";
  Simulate(dir / "moved", other);
  const SimulationTruth truth = ReadSimulationTruth(dir / "same" / "seq000");
  const SimulationTruth moved_truth = ReadSimulationTruth(dir / "moved" / "seq000");
  ASSERT_GT(RotationDifferenceDeg(truth.lq_from_hq, moved_truth.lq_from_hq) +
                1e2 * TranslationDifferenceM(truth.lq_from_hq, moved_truth.lq_from_hq),
            0.5);

  std::vector<Recording> recordings;
  for (const fs::path& seq :
       {dir / "same" / "seq000", dir / "moved" / "seq000", dir / "same" / "seq001"}) {
    recordings.push_back(ReadNativeRecording(seq / "lq"));
    recordings.push_back(ReadNativeRecording(seq / "hq"));
  }
  const std::vector<RigTake> takes = {{&recordings[0], &recordings[1], "monday"},
                                      {&recordings[2], &recordings[3], "tuesday"},
                                      {&recordings[4], &recordings[5], "wednesday"}};
  AlignOptions options;
  options.frames = 48;
  options.rematch_iterations = 1;
  const RigResult rig = AlignRig(takes, options);
  ASSERT_EQ(rig.takes.size(), 3u);
  EXPECT_TRUE(rig.takes[0].in_joint);
  EXPECT_FALSE(rig.takes[1].in_joint);
  EXPECT_TRUE(rig.takes[2].in_joint);
  EXPECT_GT(rig.takes[1].distance_sigma, 3.0);
  EXPECT_TRUE(Contains(rig.takes[1].excluded_reason, "the rig moved"))
      << rig.takes[1].excluded_reason;
  ASSERT_FALSE(rig.warnings.empty());
  EXPECT_TRUE(Contains(rig.warnings[0], "tuesday")) << rig.warnings[0];
  EXPECT_EQ(rig.JointTakes(), 2);
  // The two takes of the one rig agree within their honest σ (no "disagree" warning):
  // the test's σ is the joint solution's tile spread, not its far smaller covariance.
  EXPECT_LT(rig.takes[0].distance_sigma, 3.0);
  EXPECT_LT(rig.takes[2].distance_sigma, 3.0);
  for (const std::string& w : rig.warnings) EXPECT_FALSE(Contains(w, "disagree")) << w;
  // Within 3σ of the truth, and σ small enough to call the rig determined.
  EXPECT_LT(RotationDifferenceDeg(rig.lq_from_hq, truth.lq_from_hq), 3 * rig.rotation_std_deg);
  EXPECT_LT(TranslationDifferenceM(rig.lq_from_hq, truth.lq_from_hq), 3 * rig.translation_std_m);
  EXPECT_TRUE(rig.determined);
  EXPECT_LT(rig.rotation_std_deg, options.max_rotation_std_deg);
  EXPECT_LT(rig.translation_std_m, options.max_translation_std_m);
  // Each take's Δ from the joint solve.
  EXPECT_NEAR(rig.takes[0].joint_time_offset_s, truth.time_offset_s, 0.003);

  // The alignments: the joint rig for the members, its own solution for the moved take.
  const AlignmentResult a0 = RigTakeAlignment(rig, 0);
  EXPECT_LT(RotationDifferenceDeg(a0.lq_from_hq, rig.lq_from_hq), 1e-12);
  EXPECT_TRUE(Contains(a0.extrinsic_source, "joint over 2 takes")) << a0.extrinsic_source;
  const AlignmentResult a1 = RigTakeAlignment(rig, 1);
  EXPECT_LT(RotationDifferenceDeg(a1.lq_from_hq, moved_truth.lq_from_hq), 0.2);
  ASSERT_FALSE(a1.warnings.empty());
  EXPECT_TRUE(Contains(a1.warnings.back(), "not in the joint rig solve")) << a1.warnings.back();

  // rig.json serves as a known extrinsic.
  ScopedTempDir out;
  WriteJsonFile(out / "rig.json",
                RigToJson(rig, {"monday/alignment.json", "tuesday/alignment.json",
                                "wednesday/alignment.json"}),
                false);
  AlignOptions known;
  ReadKnownExtrinsic(out / "rig.json", &known);
  EXPECT_TRUE(known.extrinsic_given);
  EXPECT_LT(RotationDifferenceDeg(known.extrinsic, rig.lq_from_hq), 1e-9);
  EXPECT_NEAR(known.extrinsic_rotation_std_deg, rig.rotation_std_deg, 1e-12);
}

// The "moved" test's σ, on the figures of eval_align --joint 6 --seconds 10 (fitted
// clocks): seq003 was 0.0123° and 0.74 mm from the other five takes' joint solution, its
// own σ 0.011° and 0.237 mm; the joint covariance said 0.002° and 0.06 mm; the tile
// spread here is the six takes' joint σ as eval_align printed it (0.009°, 0.41 mm).
TEST(TakeDistanceSigma, ComparesWithTheJointSolutionsHonestSigmaNotItsCovariance) {
  const ExtrinsicSigma own{0.011, 0.000237}, covariance{0.002, 0.00006}, tiles{0.009, 0.00041};
  const double d = TakeDistanceSigma(0.0123, 0.00074, own, covariance, tiles, 6);
  // Honestly 1.5σ away: the translation over √(0.237² + (0.41·√(6/5))²) mm.
  EXPECT_NEAR(d, 0.74 / std::hypot(0.237, 0.41 * std::sqrt(1.2)), 1e-6);
  EXPECT_LT(d, 3.0);
  // Against the covariance alone the same take is beyond 3σ (the false "rig moved").
  EXPECT_GT(TakeDistanceSigma(0.0123, 0.00074, own, covariance, covariance, 6), 3.0);
  // A rig moved by 3.2° and 56 mm is far beyond, whatever the spread.
  EXPECT_GT(TakeDistanceSigma(3.2, 0.056, own, covariance, tiles, 3), 50.0);
  // Two takes: the other take's data alone is √2 less certain than the joint solution.
  EXPECT_NEAR(TakeDistanceSigma(0.0, 0.001, {0.0, 0.0}, {0.0, 0.001}, {0.0, 0.0}, 2),
              1.0 / std::sqrt(2.0), 1e-9);
}

}  // namespace
}  // namespace pairdepth
