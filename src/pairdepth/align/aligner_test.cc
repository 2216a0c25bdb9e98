// End-to-end tests of the aligner on short simulated pairs with known truth (the default
// preset: the tiny one is too small for keypoints), and its refusals and input errors.

#include "pairdepth/align/aligner.h"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <opencv2/imgcodecs.hpp>

#include "pairdepth/geometry/rigid3d.h"
#include "pairdepth/io/image_io.h"
#include "pairdepth/io/recording_writer.h"
#include "pairdepth/sim/simulator.h"
#include "pairdepth/util/logging.h"
#include "pairdepth/util/testing.h"

namespace fs = std::filesystem;

namespace pairdepth {
namespace {

// Fast settings: few frames, one re-matching round.
AlignOptions FastOptions() {
  AlignOptions options;
  options.frames = 24;
  options.rematch_iterations = 1;
  return options;
}

class AlignerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    InitTestProcess();
    dir_ = new ScopedTempDir();
    SimulateOptions options;
    options.seed = 5;
    options.seconds = 2.0;
    Simulate(dir_->path() / "sim", options);
    truth_ = new SimulationTruth(ReadSimulationTruth(dir_->path() / "sim" / "seq000"));
  }
  static void TearDownTestSuite() {
    delete truth_;
    delete dir_;
  }
  static Recording Lq() { return ReadNativeRecording(dir_->path() / "sim" / "seq000" / "lq"); }
  static Recording Hq() { return ReadNativeRecording(dir_->path() / "sim" / "seq000" / "hq"); }
  // The same recording with its timestamps shifted (the clock offset changes by -shift).
  static Recording Shifted(const Recording& r, double shift_s) {
    std::vector<FrameEntry> frames = r.frames();
    for (FrameEntry& f : frames) f.timestamp_s += shift_s;
    return Recording(r.root(), r.metadata(), frames, r.source_format());
  }

  static ScopedTempDir* dir_;
  static SimulationTruth* truth_;
};
ScopedTempDir* AlignerTest::dir_ = nullptr;
SimulationTruth* AlignerTest::truth_ = nullptr;

TEST_F(AlignerTest, RecoversTheClockOffsetAndTheRig) {
  const AlignmentResult r = AlignRecordings(Lq(), Hq(), FastOptions());
  // Both simulated clocks stamp with 1-3 ms of noise; fitted to their frame grids they
  // give Δ to a few tenths of a millisecond (measured 0.29 ms; 1.67 ms from the stamps).
  EXPECT_TRUE(r.lq_clock.used && r.hq_clock.used);
  EXPECT_NEAR(r.time_offset_s, truth_->time_offset_s, 0.001);
  EXPECT_LT(RotationDifferenceDeg(r.lq_from_hq, truth_->lq_from_hq), 0.1);
  EXPECT_LT(TranslationDifferenceM(r.lq_from_hq, truth_->lq_from_hq), 0.005);
  EXPECT_GT(r.inliers, 500);
  EXPECT_GT(r.moving_correspondences, 50);
  EXPECT_EQ(r.quadratic_correspondences, 0);  // the chord by default
  EXPECT_LT(r.median_px, 1.0);
  EXPECT_GT(r.confidence, 0.05);
  EXPECT_GT(r.time_offset_std_s, 0.0);
  // The loss curve spans the default ±60 ms window, its minimum near the truth.
  ASSERT_GT(r.loss_curve.size(), 100u);
  EXPECT_NEAR(r.loss_curve.front().time_offset_s, -0.06, 1e-9);
  EXPECT_NEAR(r.loss_curve.back().time_offset_s, 0.06, 1e-9);
  const auto best =
      std::min_element(r.loss_curve.begin(), r.loss_curve.end(),
                       [](const auto& a, const auto& b) { return a.loss_px < b.loss_px; });
  EXPECT_NEAR(best->time_offset_s, truth_->time_offset_s, 0.005);
  EXPECT_EQ(r.frames.size(), 24u);
  for (const AlignedFrame& f : r.frames) EXPECT_EQ(f.hq1, f.hq0 + 1);

  // alignment.json round trip.
  ScopedTempDir out;
  WriteJsonFile(out / "alignment.json", AlignmentToJson(r, FastOptions()), false);
  const AlignmentResult back = ReadAlignment(out / "alignment.json");
  EXPECT_DOUBLE_EQ(back.time_offset_s, r.time_offset_s);
  EXPECT_LT(RotationDifferenceDeg(back.lq_from_hq, r.lq_from_hq), 1e-9);
  EXPECT_LT(TranslationDifferenceM(back.lq_from_hq, r.lq_from_hq), 1e-12);
  EXPECT_EQ(back.loss_curve.size(), r.loss_curve.size());
  EXPECT_EQ(back.lq_frames, Lq().NumFrames());
  EXPECT_EQ(back.frames.size(), r.frames.size());

  // The pictures.
  const cv::Mat plot = PlotLossCurve(r);
  EXPECT_EQ(plot.type(), CV_8UC3);
  EXPECT_GT(plot.cols, 500);
  const cv::Mat overlay = MakeAlignmentOverlay(Lq(), Hq(), r, 2);
  EXPECT_EQ(overlay.type(), CV_8UC3);
  EXPECT_GT(overlay.rows, 300);
}

// --quadratic-motion: most moving points are tracked into a third HQ frame and Δ stays
// as good (measured 1762 of 2032, 0.34 ms).
TEST_F(AlignerTest, TheParabolaTracksMostMovingPointsIntoAThirdFrame) {
  AlignOptions options = FastOptions();
  options.quadratic_motion = true;
  const AlignmentResult r = AlignRecordings(Lq(), Hq(), options);
  EXPECT_NEAR(r.time_offset_s, truth_->time_offset_s, 0.001);
  EXPECT_LT(RotationDifferenceDeg(r.lq_from_hq, truth_->lq_from_hq), 0.1);
  EXPECT_GT(r.quadratic_correspondences, r.moving_correspondences * 3 / 4);
}

// A clock whose stamps jump part-way (a stamping thread that fell behind for good) is no
// frame grid: it is used as stamped, says why, and the pair still aligns.
TEST_F(AlignerTest, AClockOffItsFrameGridIsUsedAsStamped) {
  const Recording lq = Lq();
  std::vector<FrameEntry> frames = lq.frames();
  for (size_t i = frames.size() / 2; i < frames.size(); ++i) frames[i].timestamp_s += 0.008;
  const Recording jumped(lq.root(), lq.metadata(), frames, lq.source_format());
  const AlignmentResult r = AlignRecordings(jumped, Hq(), FastOptions());
  EXPECT_FALSE(r.lq_clock.regular);
  EXPECT_FALSE(r.lq_clock.used);
  EXPECT_NE(r.lq_clock.reason.find("drift"), std::string::npos) << r.lq_clock.reason;
  EXPECT_TRUE(r.hq_clock.used);
  // Half the frames are 8 ms late: Δ lands between the halves' offsets.
  EXPECT_GT(r.time_offset_s, truth_->time_offset_s - 0.002);
  EXPECT_LT(r.time_offset_s, truth_->time_offset_s + 0.010);
  EXPECT_EQ(r.lq_first_timestamp_s, frames.front().timestamp_s);
}

TEST_F(AlignerTest, MotionCrossCorrelationFindsAnOffsetBeyondTheWindow) {
  // Move the HQ clock by 0.7 s: Δ grows by 0.7 s, far outside ±60 ms.
  const Recording hq = Shifted(Hq(), -0.7);
  AlignOptions options = FastOptions();
  options.max_offset_s = 1.0;
  const AlignmentResult r = AlignRecordings(Lq(), hq, options);
  EXPECT_TRUE(r.presearch_used);
  EXPECT_NEAR(r.presearch_offset_s, truth_->time_offset_s + 0.7, 0.05);
  EXPECT_NEAR(r.time_offset_s, truth_->time_offset_s + 0.7, 0.002);
}

TEST_F(AlignerTest, RefusesAStaticScene) {
  // Every frame shows the same moment: nothing moves, so no offset can be told apart.
  const Recording lq = Lq(), hq = Hq();
  std::vector<FrameEntry> lq_frames = lq.frames(), hq_frames = hq.frames();
  for (FrameEntry& f : lq_frames) f.color = lq.frames()[20].color, f.depth = lq.frames()[20].depth;
  for (FrameEntry& f : hq_frames) f.color = hq.frames()[20].color, f.depth = hq.frames()[20].depth;
  const Recording still_lq(lq.root(), lq.metadata(), lq_frames, lq.source_format());
  const Recording still_hq(hq.root(), hq.metadata(), hq_frames, hq.source_format());
  try {
    AlignRecordings(still_lq, still_hq, FastOptions());
    FAIL() << "a static scene was aligned";
  } catch (const AlignmentRefused& e) {
    EXPECT_TRUE(Contains(e.what(), "cannot fix the clock offset")) << e.what();
    EXPECT_TRUE(Contains(e.what(), "static")) << e.what();
  }
}

TEST_F(AlignerTest, RefusesATexturelessPair) {
  // Blank colour (a white wall) with valid depth: no keypoints, no extrinsic.
  ScopedTempDir dir;
  for (const auto& [name, source] : {std::pair("lq", Lq()), std::pair("hq", Hq())}) {
    const RecordingMetadata& meta = source.metadata();
    RecordingWriterOptions writer_options;
    RecordingWriter writer(dir / name, meta, writer_options);
    const cv::Mat color(meta.color_camera.height, meta.color_camera.width, CV_8UC3,
                        cv::Scalar(200, 200, 200));
    const cv::Mat depth(meta.depth_camera.height, meta.depth_camera.width, CV_32FC1,
                        cv::Scalar(2.0f));
    for (size_t i = 0; i < source.NumFrames(); ++i) {
      writer.AddFrame(source.frames()[i].timestamp_s, color, depth);
    }
    writer.Finish();
  }
  try {
    AlignRecordings(ReadNativeRecording(dir / "lq"), ReadNativeRecording(dir / "hq"),
                    FastOptions());
    FAIL() << "a textureless pair was aligned";
  } catch (const AlignmentRefused& e) {
    EXPECT_TRUE(Contains(e.what(), "cannot fix the extrinsic")) << e.what();
  }
}

TEST_F(AlignerTest, RefusesRecordingsThatDoNotOverlapInTime) {
  const std::string message =
      InputErrorMessage([&] { AlignRecordings(Lq(), Shifted(Hq(), 100.0), FastOptions()); });
  EXPECT_TRUE(Contains(message, "do not overlap in time")) << message;
  EXPECT_TRUE(Contains(message, "--max-offset")) << message;
}

TEST_F(AlignerTest, RejectsEmptyHqDepthAndBadTimelines) {
  // HQ depth all zero: keypoints cannot be lifted.
  ScopedTempDir dir;
  const Recording hq = Hq();
  {
    RecordingWriter writer(dir / "hq", hq.metadata(), RecordingWriterOptions());
    const cv::Mat empty(hq.metadata().depth_camera.height, hq.metadata().depth_camera.width,
                        CV_32FC1, cv::Scalar(0.0f));
    for (size_t i = 0; i < hq.NumFrames(); ++i) {
      writer.AddFrame(hq.frames()[i].timestamp_s, hq.ReadColor(i), empty);
    }
    writer.Finish();
  }
  const std::string message = InputErrorMessage(
      [&] { AlignRecordings(Lq(), ReadNativeRecording(dir / "hq"), FastOptions()); });
  EXPECT_TRUE(Contains(message, "HQ depth has no valid pixel")) << message;
  EXPECT_TRUE(Contains(message, (dir / "hq").string())) << message;

  // Timestamps that go backwards (possible for a Recording built in code).
  std::vector<FrameEntry> frames = Lq().frames();
  std::swap(frames[3].timestamp_s, frames[4].timestamp_s);
  const Recording bad(Lq().root(), Lq().metadata(), frames, "native");
  const std::string timeline =
      InputErrorMessage([&] { AlignRecordings(bad, Hq(), FastOptions()); });
  EXPECT_TRUE(Contains(timeline, "frame 4: timestamp")) << timeline;
}

TEST_F(AlignerTest, AGivenClockOffsetSolvesTheRigAlone) {
  AlignOptions options = FastOptions();
  options.time_offset_given = true;
  options.time_offset_s = truth_->time_offset_s;
  const AlignmentResult r = AlignRecordings(Lq(), Hq(), options);
  EXPECT_EQ(r.time_offset_s, truth_->time_offset_s);
  EXPECT_EQ(r.time_offset_std_s, 0.0);
  EXPECT_EQ(r.time_offset_source, "given");
  EXPECT_LT(RotationDifferenceDeg(r.lq_from_hq, truth_->lq_from_hq), 0.1);
  EXPECT_LT(TranslationDifferenceM(r.lq_from_hq, truth_->lq_from_hq), 0.005);
  EXPECT_GT(r.inliers, 500);
  EXPECT_TRUE(r.loss_curve.empty());
  EXPECT_GT(r.rotation_std_deg, 0.0);
  const Json json = AlignmentToJson(r, options);
  EXPECT_EQ(json["time_offset_source"], "given");
  EXPECT_TRUE(json["confidence"].is_null());
  ScopedTempDir out;
  WriteJsonFile(out / "alignment.json", json, false);
  const AlignmentResult back = ReadAlignment(out / "alignment.json");
  EXPECT_EQ(back.time_offset_source, "given");
  EXPECT_DOUBLE_EQ(back.time_offset_s, truth_->time_offset_s);
  EXPECT_TRUE(back.extrinsic_determined);
}

// Re-matched LQ keypoints moved onto the reprojected HQ patch (Lucas–Kanade on
// contrast-normalised grey) sit nearer where the rig puts their points: the median
// residual drops by more than a third (measured 0.16 -> 0.08 px), and the rig stays within
// the tolerances of the truth.
TEST_F(AlignerTest, RefinedKeypointsSitNearerWhereTheRigProjectsTheirPoints) {
  AlignOptions options = FastOptions();
  options.time_offset_given = true;
  options.time_offset_s = truth_->time_offset_s;
  const AlignmentResult refined = AlignRecordings(Lq(), Hq(), options);
  options.refine_keypoints = false;
  const AlignmentResult plain = AlignRecordings(Lq(), Hq(), options);
  EXPECT_LT(refined.median_px, 0.65 * plain.median_px)
      << refined.median_px << " px against " << plain.median_px << " px";
  EXPECT_GT(refined.inliers, 0.95 * plain.inliers);
  EXPECT_LT(RotationDifferenceDeg(refined.lq_from_hq, truth_->lq_from_hq), 0.1);
  EXPECT_LT(TranslationDifferenceM(refined.lq_from_hq, truth_->lq_from_hq), 0.005);
  EXPECT_EQ(AlignmentToJson(refined, AlignOptions())["options"]["refine_keypoints"], true);
  EXPECT_EQ(AlignmentToJson(plain, options)["options"]["refine_keypoints"], false);
}

// With Δ given the robust start matches a quarter of the frames (the direct matches only
// start re-matching, which finds every frame's correspondences): the solution lands where
// the start from every frame does, far inside either's σ.
TEST_F(AlignerTest, AGivenOffsetStartsFromAQuarterOfTheFramesAndLandsWhereAllFramesDo) {
  AlignOptions options;
  options.frames = 0;        // every frame of the 2 s take paired within 20 ms (two 30 fps
  options.max_gap_s = 0.02;  // clocks are at most 16.7 ms apart): more than 4 blocks' worth
  options.time_offset_given = true;
  options.time_offset_s = truth_->time_offset_s;
  const AlignmentResult quarter = AlignRecordings(Lq(), Hq(), options);
  options.start_stride = 1;
  const AlignmentResult all = AlignRecordings(Lq(), Hq(), options);
  const int used = static_cast<int>(all.frames.size());
  ASSERT_GE(used, 4 * options.block_length);
  EXPECT_EQ(all.start_frames, used);
  EXPECT_EQ(quarter.start_frames, (used + 3) / 4);
  const double dr = RotationDifferenceDeg(quarter.lq_from_hq, all.lq_from_hq);
  const double dt = TranslationDifferenceM(quarter.lq_from_hq, all.lq_from_hq);
  EXPECT_LT(dr, 0.25 * all.rotation_std_deg) << dr << "°";
  EXPECT_LT(dt, 0.25 * all.translation_std_m) << dt * 1e3 << " mm";
  EXPECT_LT(RotationDifferenceDeg(quarter.lq_from_hq, truth_->lq_from_hq), 0.1);
  EXPECT_LT(TranslationDifferenceM(quarter.lq_from_hq, truth_->lq_from_hq), 0.005);
  EXPECT_NEAR(quarter.inliers, all.inliers, 0.02 * all.inliers);
  EXPECT_EQ(AlignmentToJson(quarter, options)["options"]["start_frames_used"], (used + 3) / 4);
  // Without re-matching the direct matches are the answer: every frame is a start frame.
  options.start_stride = 4;
  options.rematch_iterations = 0;
  EXPECT_EQ(AlignRecordings(Lq(), Hq(), options).start_frames, used);
}

TEST_F(AlignerTest, AGivenOffsetOutsideTheOverlapIsRefusedWithOneLine) {
  AlignOptions options = FastOptions();
  options.time_offset_given = true;
  options.time_offset_s = 100.0;
  const std::string message = InputErrorMessage([&] { AlignRecordings(Lq(), Hq(), options); });
  EXPECT_TRUE(Contains(message, "--time-offset 100 s pairs no LQ frame")) << message;
  EXPECT_TRUE(Contains(message, "within 15 ms")) << message;
  EXPECT_EQ(message.find('\n'), std::string::npos) << message;
}

TEST_F(AlignerTest, AKnownExtrinsicEstimatesTheClockOffsetOnly) {
  AlignOptions options = FastOptions();
  options.extrinsic_given = true;
  options.extrinsic = truth_->lq_from_hq;
  options.extrinsic_source = "rig.json";
  const AlignmentResult r = AlignRecordings(Lq(), Hq(), options);
  EXPECT_NEAR(r.time_offset_s, truth_->time_offset_s, 0.002);
  EXPECT_EQ(r.time_offset_source, "estimated");
  EXPECT_EQ(r.extrinsic_source, "rig.json");
  EXPECT_LT(RotationDifferenceDeg(r.lq_from_hq, truth_->lq_from_hq), 1e-9);
  EXPECT_LT(TranslationDifferenceM(r.lq_from_hq, truth_->lq_from_hq), 1e-12);
  EXPECT_GT(r.time_offset_std_s, 0.0);
}

TEST_F(AlignerTest, SigmaIncludesTheSpreadOfTheSolutionAndCoversTheError) {
  AlignOptions options = FastOptions();
  options.frames = 40;  // 5 blocks: the spread is over frame blocks too
  const AlignmentResult r = AlignRecordings(Lq(), Hq(), options);
  EXPECT_EQ(r.spread_blocks.groups, 5);
  EXPECT_GE(r.spread_tiles.groups, 5);
  EXPECT_GT(r.spread_blocks.rotation_std_deg, 0.0);
  EXPECT_GT(r.spread_tiles.rotation_std_deg, 0.0);
  EXPECT_GE(r.rotation_std_deg, r.covariance_rotation_std_deg);
  EXPECT_GE(r.rotation_std_deg, r.spread_blocks.rotation_std_deg);
  EXPECT_GE(r.rotation_std_deg, r.spread_tiles.rotation_std_deg);
  EXPECT_GE(r.time_offset_std_s, r.covariance_time_offset_std_s);
  EXPECT_GT(r.rotation_translation_correlation, 0.0);
  EXPECT_LE(r.rotation_translation_correlation, 1.0);
  // Honest: the errors lie within 3σ.
  EXPECT_LT(std::abs(r.time_offset_s - truth_->time_offset_s), 3 * r.time_offset_std_s);
  EXPECT_LT(RotationDifferenceDeg(r.lq_from_hq, truth_->lq_from_hq), 3 * r.rotation_std_deg);
  EXPECT_LT(TranslationDifferenceM(r.lq_from_hq, truth_->lq_from_hq), 3 * r.translation_std_m);
}

// Issue 8's take: the tiny preset's first 2 s (the person turning on the spot, the wall
// beyond the HQ's range), which once aligned 3.3° and 141 mm off reporting ±0.04°.
TEST(AlignDegenerate, ANearPlanarTakeIsRefusedAsNotDetermined) {
  InitTestProcess();
  ScopedTempDir dir;
  SimulateOptions sim;
  sim.preset = "tiny";
  sim.seed = 1;
  sim.seconds = 2.0;
  Simulate(dir / "sim", sim);
  const fs::path seq = dir / "sim" / "seq000";
  const Recording lq = ReadNativeRecording(seq / "lq"), hq = ReadNativeRecording(seq / "hq");
  try {
    AlignRecordings(lq, hq, AlignOptions());
    FAIL() << "the degenerate take was aligned";
  } catch (const AlignmentRefused& e) {
    EXPECT_TRUE(Contains(e.what(), "cannot fix the extrinsic")) << e.what();
  }
  AlignOptions options;
  options.min_inliers = 20;
  try {
    AlignRecordings(lq, hq, options);
    FAIL() << "the degenerate take was aligned";
  } catch (const AlignmentRefused& e) {
    EXPECT_TRUE(Contains(e.what(), "the extrinsic is not determined")) << e.what();
  }
  // Written with the flag and the reason when asked to.
  options.keep_undetermined = true;
  options.min_moving = 1;
  options.min_confidence = 0.0;
  options.max_time_offset_std_s = 1.0;
  const AlignmentResult r = AlignRecordings(lq, hq, options);
  EXPECT_FALSE(r.extrinsic_determined);
  ASSERT_EQ(r.warnings.size(), 1u);
  EXPECT_TRUE(Contains(r.warnings[0], "not determined")) << r.warnings[0];
  EXPECT_GT(r.rotation_std_deg, 0.5);
  EXPECT_FALSE(AlignmentToJson(r, options)["extrinsic_determined"].get<bool>());
}

// One LQ and one HQ frame of the same instant (a still pair), simulated.
TEST(AlignStill, ASingleFramePairAlignsWithAGivenOffset) {
  InitTestProcess();
  ScopedTempDir dir;
  SimulateOptions sim;
  sim.seed = 3;
  sim.seconds = 10.0;
  sim.still = true;
  sim.time_offset = "0";
  Simulate(dir / "sim", sim);
  const fs::path seq = dir / "sim" / "seq000";
  const SimulationTruth truth = ReadSimulationTruth(seq);
  const Recording lq = ReadNativeRecording(seq / "lq"), hq = ReadNativeRecording(seq / "hq");
  ASSERT_EQ(lq.NumFrames(), 1u);
  ASSERT_EQ(hq.NumFrames(), 1u);
  // Without Δ the pair cannot be aligned, and the message says how.
  const std::string message = InputErrorMessage([&] { AlignRecordings(lq, hq, AlignOptions()); });
  EXPECT_TRUE(Contains(message, "--time-offset 0")) << message;
  AlignOptions options;
  options.time_offset_given = true;
  options.time_offset_s = 0.0;
  const AlignmentResult r = AlignRecordings(lq, hq, options);
  EXPECT_EQ(r.frames.size(), 1u);
  EXPECT_EQ(r.frames[0].hq0, 0u);
  EXPECT_EQ(r.frames[0].hq1, 0u);
  EXPECT_EQ(r.spread_blocks.groups, 0);  // one frame: no blocks
  EXPECT_GE(r.spread_tiles.groups, 3);
  const double er = RotationDifferenceDeg(r.lq_from_hq, truth.lq_from_hq);
  const double et = TranslationDifferenceM(r.lq_from_hq, truth.lq_from_hq);
  EXPECT_LT(er, 0.15);
  EXPECT_LT(et, 0.005);
  EXPECT_LT(er, 3 * r.rotation_std_deg);
  EXPECT_LT(et, 3 * r.translation_std_m);
}

TEST(AlignOptions, AShortTakesFeaturesAreTakenWiderInProportionUpToTwice) {
  AlignOptions o;                                 // --frames 128, --feature-width 640
  EXPECT_EQ(ShortTakeFeatureWidth(o, 300), 640);  // a 10 s take fills the budget
  EXPECT_EQ(ShortTakeFeatureWidth(o, 128), 640);
  EXPECT_EQ(ShortTakeFeatureWidth(o, 90), 910);   // a 3 s take: 640 x 128 / 90
  EXPECT_EQ(ShortTakeFeatureWidth(o, 30), 1280);  // at most twice
  o.stride = 3;                                   // 300 frames, every third: 100 used
  EXPECT_EQ(ShortTakeFeatureWidth(o, 300), 819);
  o.stride = 1;
  o.frames = 0;  // every frame: no budget
  EXPECT_EQ(ShortTakeFeatureWidth(o, 30), 640);
  o.frames = 128;
  o.short_take_features = false;
  EXPECT_EQ(ShortTakeFeatureWidth(o, 30), 640);
}

TEST(AlignOptions, RejectsBadValues) {
  AlignOptions options;
  options.max_offset_s = -1;
  EXPECT_TRUE(Contains(InputErrorMessage([&] { options.Check(); }), "--max-offset"));
  options = AlignOptions();
  options.block_length = 1;
  EXPECT_TRUE(Contains(InputErrorMessage([&] { options.Check(); }), "--block-length"));
  options = AlignOptions();
  options.features.type = "brisk";
  EXPECT_TRUE(Contains(InputErrorMessage([&] { options.Check(); }), "unknown feature type"));
  options = AlignOptions();
  options.spread_groups = 2;
  EXPECT_TRUE(Contains(InputErrorMessage([&] { options.Check(); }), "--spread-groups"));
  options = AlignOptions();
  options.start_stride = 0;
  EXPECT_TRUE(Contains(InputErrorMessage([&] { options.Check(); }), "--start-stride"));
  options = AlignOptions();
  options.time_offset_given = true;
  options.time_offset_s = std::nan("");
  EXPECT_TRUE(Contains(InputErrorMessage([&] { options.Check(); }), "--time-offset"));
}

TEST(ReadAlignment, NamesTheFileAndField) {
  ScopedTempDir dir;
  WriteTestFile(dir / "a.json",
                R"({"format": "pairdepth-alignment", "version": 1, "time_offset_s": "x"})");
  const std::string message = InputErrorMessage([&] { ReadAlignment(dir / "a.json"); });
  EXPECT_TRUE(Contains(message, "a.json")) << message;
  EXPECT_TRUE(Contains(message, "time_offset_s")) << message;
  WriteTestFile(dir / "b.json", R"({"format": "pairdepth-recording", "version": 1})");
  EXPECT_TRUE(
      Contains(InputErrorMessage([&] { ReadAlignment(dir / "b.json"); }), "pairdepth-alignment"));
}

}  // namespace
}  // namespace pairdepth
