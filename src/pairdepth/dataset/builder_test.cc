// The dataset builder: exact targets under known transforms, the time-gap filter, folds,
// resuming after an interruption, input errors, and target accuracy on a simulated pair
// with the true alignment.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <opencv2/imgproc.hpp>

#include "pairdepth/alignment/alignment.h"
#include "pairdepth/dataset/dataset.h"
#include "pairdepth/dataset/target_accuracy.h"
#include "pairdepth/dataset/true_alignment.h"
#include "pairdepth/io/image_io.h"
#include "pairdepth/io/recording_writer.h"
#include "pairdepth/sim/noise.h"
#include "pairdepth/sim/simulator.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/logging.h"
#include "pairdepth/util/testing.h"

namespace fs = std::filesystem;

namespace pairdepth {
namespace {

constexpr double kOffsetS = 0.02;  // t_lq = t_hq + Δ
// HQ frame j is captured g[j] after LQ frame j: the pair's gap is −g[j].
const double kGapS[] = {0.0, 0.004, -0.014, 0.0149, 0.0151, -0.016, 0.0045, 0.0, 0.010, -0.0152};
constexpr int kFrames = 10;

PinholeCamera Camera(int w, int h, double f) {
  return PinholeCamera::FromIntrinsics(w, h, f, f, w / 2.0, h / 2.0);
}

// HQ depth: a plane at 2 m with a 1 m box in the middle third.
cv::Mat HqDepth(const PinholeCamera& cam) {
  cv::Mat d(cam.height, cam.width, CV_32FC1, cv::Scalar(2.0f));
  d(cv::Rect(cam.width / 3, cam.height / 3, cam.width / 3, cam.height / 3)).setTo(1.0f);
  return d;
}

// A hand-made pair: HQ (own colour camera beside its depth camera) 25 cm in front of LQ
// along the optical axis, so HQ depth z appears at z + 0.25 m in the LQ view.
class BuilderTest : public ::testing::Test {
 protected:
  void SetUp() override {
    InitTestProcess();
    root_ = dir_.path();
    RecordingMetadata lq;
    lq.sensor = "test LQ";
    lq.depth_camera = lq.color_camera = Camera(64, 48, 60.0);
    RecordingMetadata hq;
    hq.sensor = "test HQ";
    hq.depth_camera = Camera(52, 44, 40.0);
    hq.color_camera = Camera(96, 72, 80.0);
    hq.color_from_depth.translation = Eigen::Vector3d(0.05, 0.0, 0.0);
    {
      RecordingWriter w(root_ / "pair" / "lq", lq, RecordingWriterOptions{});
      for (int i = 0; i < kFrames; ++i) {
        cv::Mat color(48, 64, CV_8UC3, cv::Scalar(20 * i, 100, 200));
        cv::Mat depth(48, 64, CV_32FC1, cv::Scalar(2.3f));
        w.AddFrame(10.0 + i / 30.0, color, depth);
      }
      w.Finish();
    }
    {
      RecordingWriter w(root_ / "pair" / "hq", hq, RecordingWriterOptions{});
      for (int j = 0; j < kFrames; ++j) {
        cv::Mat color(72, 96, CV_8UC3, cv::Scalar(200, 50, 10 * j));
        w.AddFrame(10.0 + j / 30.0 - kOffsetS + kGapS[j], color, HqDepth(hq.depth_camera));
      }
      w.Finish();
    }
    lq_from_hq_.translation = Eigen::Vector3d(0.0, 0.0, 0.25);
    WriteAlignment(root_ / "pair" / "alignment.json", lq_from_hq_, kOffsetS);
  }

  void WriteAlignment(const fs::path& path, const Rigid3d& lq_from_hq, double offset_s,
                      int lq_frames = kFrames) const {
    Alignment a;
    a.time_offset_s = offset_s;
    a.lq_from_hq = lq_from_hq;
    a.lq_path = (root_ / "pair" / "lq").string();
    a.hq_path = (root_ / "pair" / "hq").string();
    a.lq_frames = lq_frames;
    a.hq_frames = kFrames;
    a.lq_first_timestamp_s = 10.0;
    a.hq_first_timestamp_s = 10.0 - kOffsetS;
    WriteJsonFile(path, AlignmentToJson(a), true);
  }

  DatasetPair Pair() const {
    return {root_ / "pair" / "lq", root_ / "pair" / "hq", root_ / "pair" / "alignment.json", {}};
  }

  ScopedTempDir dir_;
  fs::path root_;
  Rigid3d lq_from_hq_;
};

TEST_F(BuilderTest, TargetsAreTheHqDepthInTheLqViewWithTheNearestSurfaceWinning) {
  const BuildDatasetReport report = BuildDataset({Pair()}, root_ / "ds", {});
  ASSERT_TRUE(report.complete);
  const DatasetManifest m = ReadManifest(root_ / "ds");
  ASSERT_FALSE(m.samples.empty());
  const PinholeCamera lq = Camera(64, 48, 60.0);
  for (const DatasetSample& s : m.samples) {
    const SampleImages im = LoadSample(root_ / "ds", m, s);
    int valid = 0, near = 0;
    for (int y = 0; y < lq.height; ++y) {
      for (int x = 0; x < lq.width; ++x) {
        const float z = im.target_depth_m.at<float>(y, x);
        if (z == 0.0f) continue;
        ++valid;
        // Every target is one of the two surfaces, moved 25 cm, to the 1 mm unit.
        const bool is_near = std::abs(z - 1.25f) < 6e-4f;
        EXPECT_TRUE(is_near || std::abs(z - 2.25f) < 6e-4f) << z << " at " << x << "," << y;
        near += is_near;
        // The box's silhouette: in the LQ view it spans pixels whose ray meets the box.
        // Its centre pixel sees the box, never the plane behind it (z-buffer).
      }
    }
    EXPECT_NEAR(im.target_depth_m.at<float>(24, 32), 1.25f, 6e-4f);
    EXPECT_GT(valid, 0.3 * lq.width * lq.height);
    EXPECT_GT(near, 0);
    // Target colour exists exactly where the target does (the HQ colour camera sees every
    // surface here), and it is the HQ colour (B = 200).
    for (int y = 0; y < lq.height; ++y) {
      for (int x = 0; x < lq.width; ++x) {
        const cv::Vec3b c = im.target_color.at<cv::Vec3b>(y, x);
        if (im.target_depth_m.at<float>(y, x) == 0.0f) {
          EXPECT_EQ(c, cv::Vec3b(0, 0, 0));
        } else if (x > 2 && x < lq.width - 3) {
          EXPECT_NEAR(c[0], 200, 2) << x << "," << y;
        }
      }
    }
    // The LQ inputs are the recording's own files.
    EXPECT_NEAR(im.lq_depth_m.at<float>(10, 10), 2.3f, 1e-6f);
    EXPECT_EQ(cv::countNonZero(im.mask), lq.width * lq.height);  // mask source none
  }
}

TEST_F(BuilderTest, GapFilterKeepsExactlyThePairsWithinTheGap) {
  const BuildDatasetReport r15 = BuildDataset({Pair()}, root_ / "ds15", {});
  std::vector<long long> kept;
  for (const DatasetSample& s : r15.manifest.samples) {
    kept.push_back(s.lq_index);
    EXPECT_EQ(s.hq_index, s.lq_index);
    EXPECT_NEAR(s.dt_s, -kGapS[s.lq_index], 1e-9);
  }
  EXPECT_EQ(kept, (std::vector<long long>{0, 1, 2, 3, 6, 7, 8}));
  EXPECT_EQ(r15.manifest.sequences[0].over_gap, 3u);

  BuildDatasetOptions fine;
  fine.max_gap_s = 0.005;
  const BuildDatasetReport r5 = BuildDataset({Pair()}, root_ / "ds5", fine);
  kept.clear();
  for (const DatasetSample& s : r5.manifest.samples) kept.push_back(s.lq_index);
  EXPECT_EQ(kept, (std::vector<long long>{0, 1, 6, 7}));

  BuildDatasetOptions strided;
  strided.frame_stride = 2;
  const BuildDatasetReport r2 = BuildDataset({Pair()}, root_ / "ds2", strided);
  kept.clear();
  for (const DatasetSample& s : r2.manifest.samples) kept.push_back(s.lq_index);
  EXPECT_EQ(kept, (std::vector<long long>{0, 2, 6, 8}));
  EXPECT_EQ(r2.manifest.sequences[0].over_gap, 1u);  // frame 4 of 0, 2, 4, 6, 8
}

std::map<std::string, std::string> FolderBytes(const fs::path& dir) {
  std::map<std::string, std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file()) files[fs::relative(e.path(), dir).string()] = ReadTextFile(e.path());
  }
  return files;
}

TEST_F(BuilderTest, ResumingAnInterruptedBuildGivesTheSameBytes) {
  BuildDataset({Pair()}, root_ / "clean", {});

  BuildDatasetOptions options;
  int calls = 0;
  options.stop_requested = [&calls] { return ++calls > 3; };
  const BuildDatasetReport first = BuildDataset({Pair()}, root_ / "resumed", options);
  EXPECT_FALSE(first.complete);
  EXPECT_EQ(first.built, 3u);
  EXPECT_FALSE(fs::exists(root_ / "resumed"));  // never a partial dataset under the name
  ASSERT_TRUE(fs::exists(root_ / "resumed.partial" / "progress.jsonl"));
  // A kill in the middle of a log write leaves a torn last line.
  {
    std::ofstream log(root_ / "resumed.partial" / "progress.jsonl", std::ios::app);
    log << "{\"sequence\": \"pa";
  }
  const BuildDatasetReport second = BuildDataset({Pair()}, root_ / "resumed", {});
  ASSERT_TRUE(second.complete);
  EXPECT_EQ(second.resumed, 3u);
  EXPECT_EQ(second.built, 4u);
  EXPECT_FALSE(fs::exists(root_ / "resumed.partial"));
  EXPECT_EQ(FolderBytes(root_ / "clean"), FolderBytes(root_ / "resumed"));
}

TEST_F(BuilderTest, RefusesTakenOutputsAndOtherPartialBuilds) {
  fs::create_directories(root_ / "taken");
  WriteTestFile(root_ / "taken" / "mine.txt", "user data");
  EXPECT_TRUE(Contains(InputErrorMessage([&] { BuildDataset({Pair()}, root_ / "taken", {}); }),
                       "already exists; pass --force"));
  EXPECT_EQ(ReadTextFile(root_ / "taken" / "mine.txt"), "user data");

  BuildDatasetOptions stop_now;
  stop_now.stop_requested = [] { return true; };
  BuildDataset({Pair()}, root_ / "ds", stop_now);
  BuildDatasetOptions other;
  other.max_gap_s = 0.005;
  EXPECT_TRUE(Contains(InputErrorMessage([&] { BuildDataset({Pair()}, root_ / "ds", other); }),
                       "unfinished build of other inputs or options"));
  other.force = true;
  EXPECT_TRUE(BuildDataset({Pair()}, root_ / "ds", other).complete);
  EXPECT_EQ(ReadManifest(root_ / "ds").samples.size(), 4u);
}

TEST_F(BuilderTest, BadInputFailsClearly) {
  // An alignment made for another pair.
  WriteAlignment(root_ / "other.json", lq_from_hq_, kOffsetS, /*lq_frames=*/900);
  DatasetPair pair = Pair();
  pair.alignment = root_ / "other.json";
  std::string message = InputErrorMessage([&] { BuildDataset({pair}, root_ / "ds", {}); });
  EXPECT_TRUE(Contains(message, "other.json: was made for another pair")) << message;

  // Δ that leaves no LQ frame within the gap.
  WriteAlignment(root_ / "far.json", lq_from_hq_, kOffsetS + 5.0);
  pair.alignment = root_ / "far.json";
  message = InputErrorMessage([&] { BuildDataset({pair}, root_ / "ds", {}); });
  EXPECT_TRUE(Contains(message, "no LQ frame has an HQ frame within 15.0 ms")) << message;

  // Masks from a folder, but none given, or one that lacks a frame's mask.
  BuildDatasetOptions masks;
  masks.mask_source = MaskSource::kFolder;
  message = InputErrorMessage([&] { BuildDataset({Pair()}, root_ / "ds", masks); });
  EXPECT_TRUE(Contains(message, "--mask-dir")) << message;
  fs::create_directories(root_ / "masks");
  pair = Pair();
  pair.mask_dir = root_ / "masks";
  message = InputErrorMessage([&] { BuildDataset({pair}, root_ / "ds", masks); });
  EXPECT_TRUE(Contains(message, "masks: no mask for LQ frame 0 (expected 000000.png)")) << message;

  // A frame file gone missing.
  fs::remove(root_ / "pair" / "hq" / "depth" / "000004.png");
  message = InputErrorMessage([&] { BuildDataset({Pair()}, root_ / "ds", {}); });
  EXPECT_TRUE(Contains(message, "000004.png")) << message;

  EXPECT_FALSE(fs::exists(root_ / "ds"));
}

TEST_F(BuilderTest, MasksFromAFolderAndFromTheDepthRange) {
  fs::create_directories(root_ / "masks");
  for (int i = 0; i < kFrames; ++i) {
    cv::Mat mask(48, 64, CV_8UC1, cv::Scalar(0));
    mask(cv::Rect(10, 10, 20, 20)).setTo(255);
    char name[32];
    std::snprintf(name, sizeof name, "%06d.png", i);
    WriteImage(root_ / "masks" / name, mask, true);
  }
  BuildDatasetOptions options;
  options.mask_source = MaskSource::kFolder;
  DatasetPair pair = Pair();
  pair.mask_dir = root_ / "masks";
  const BuildDatasetReport r = BuildDataset({pair}, root_ / "ds", options);
  for (const DatasetSample& s : r.manifest.samples) {
    const SampleImages im = LoadSample(root_ / "ds", r.manifest, s);
    EXPECT_EQ(cv::countNonZero(im.mask), 400);
    EXPECT_EQ(im.mask.at<uint8_t>(15, 15), 255);
    EXPECT_NEAR(s.mask_share, 400.0 / (64 * 48), 1e-12);
  }
  // A depth range that excludes the LQ's 2.3 m everywhere masks nothing.
  options.mask_source = MaskSource::kRange;
  options.range.max_m = 2.0;
  const BuildDatasetReport empty = BuildDataset({Pair()}, root_ / "ds2", options);
  for (const DatasetSample& s : empty.manifest.samples) EXPECT_EQ(s.mask_share, 0.0);
}

TEST(SequenceNames, UsesTheTakeFolderAndKeepsNamesUnique) {
  const std::vector<DatasetPair> pairs = {{"sim/seq000/lq", "sim/seq000/hq", "a.json", {}},
                                          {"takes/kitchen", "takes/kitchen-hq", "b.json", {}},
                                          {"other/seq000/lq/", "x", "c.json", {}}};
  EXPECT_EQ(SequenceNames(pairs), (std::vector<std::string>{"seq000", "kitchen", "seq000-2"}));
}

TargetAccuracy MeasureTargets(const fs::path& dataset, const BuildDatasetReport& r,
                              const SimulationTruth& truth) {
  const HqDepthNoise hq_noise{HqDepthNoiseOptions{}};
  return MeasureTargetAccuracy(
      dataset, r.manifest, [&](const DatasetSample& s) { return truth.ReadCleanDepth(s.lq_frame); },
      [&](double z) { return hq_noise.AxialSigmaM(z); });
}

// A simulated pair (default preset, 1 s) with its true alignment: the targets match the
// simulator's clean depth within the HQ sensor's noise; the clean-ups matter.
TEST(BuilderSimulated, TargetsMatchTheCleanDepthWithinHqNoise) {
  InitTestProcess();
  ScopedTempDir dir;
  SimulateOptions sim;
  sim.seed = 3;
  sim.seconds = 1.0;
  Simulate(dir.path() / "sim", sim);
  const fs::path seq = dir.path() / "sim" / "seq000";
  const SimulationTruth truth = ReadSimulationTruth(seq);
  WriteTrueAlignment(seq, {}, false);
  const std::vector<DatasetPair> pairs = {
      {seq / "lq", seq / "hq", seq / "alignment.json", seq / "truth" / "mask"}};

  BuildDatasetOptions options;
  options.mask_source = MaskSource::kFolder;
  options.ground_truth.warp.method = WarpMethod::kPoints;  // the paper's warp first...
  options.ground_truth.time_blend_tolerance = 0.0;         // ...and its nearest HQ frame
  const BuildDatasetReport r = BuildDataset(pairs, dir.path() / "ds", options);
  ASSERT_TRUE(r.complete);
  ASSERT_GT(r.manifest.samples.size(), 10u);
  const TargetAccuracy sparse = MeasureTargets(dir.path() / "ds", r, truth);
  std::printf(
      "--warp points: median RMSE %.2f mm, %.0f %% of frames within HQ sigma + 2 mm, %.0f %% of "
      "the figure with a target\n",
      sparse.median_rmse_m * 1e3, 100 * sparse.share_within, 100 * sparse.valid_share);
  // Measured: 2.9 mm, 68 %, 30 % (the sparse 512x424 source leaves pin-holes).
  EXPECT_LT(sparse.median_rmse_m, 0.004);
  EXPECT_GE(sparse.share_within, 0.5);
  EXPECT_GT(sparse.valid_share, 0.25);

  // Splats close the pin-holes at a small cost in accuracy (measured 4.3 mm, 86 %).
  options.ground_truth.warp.splat_radius = 1;
  const BuildDatasetReport splat = BuildDataset(pairs, dir.path() / "splat", options);
  const TargetAccuracy dense = MeasureTargets(dir.path() / "splat", splat, truth);
  EXPECT_LT(dense.median_rmse_m, 0.006);
  EXPECT_GT(dense.valid_share, 0.8);

  // The mesh warp: a dense target, exact at pixel centres, with the hidden-surface test
  // instead of the see-through one. More accurate and more than twice the coverage.
  options.ground_truth.warp.splat_radius = 0;
  options.ground_truth.warp.method = WarpMethod::kMesh;
  const BuildDatasetReport mesh_built = BuildDataset(pairs, dir.path() / "mesh", options);
  EXPECT_EQ(mesh_built.manifest.options.at("warp"), "mesh");
  const TargetAccuracy mesh = MeasureTargets(dir.path() / "mesh", mesh_built, truth);
  std::printf(
      "--warp mesh: median RMSE %.2f mm, %.0f %% of frames within HQ sigma + 2 mm, %.0f %% "
      "of the figure with a target\n",
      mesh.median_rmse_m * 1e3, 100 * mesh.share_within, 100 * mesh.valid_share);
  EXPECT_LT(mesh.median_rmse_m, 0.8 * sparse.median_rmse_m);
  EXPECT_GT(mesh.share_within, sparse.share_within);
  EXPECT_GT(mesh.valid_share, 2 * sparse.valid_share);
  // The 5 ms subset counts exactly the scored frames whose HQ frame is within 5 ms.
  size_t within_5ms = 0;
  for (const DatasetSample& s : mesh_built.manifest.samples)
    within_5ms += std::abs(s.dt_s) <= 0.005;
  EXPECT_GT(mesh.frames_5ms, 0u);
  EXPECT_LE(mesh.frames_5ms, within_5ms);
  EXPECT_GE(mesh.frames_5ms + (mesh_built.manifest.samples.size() - mesh.frames), within_5ms);
  std::printf("--warp mesh, frames within 5 ms of their HQ frame: %.0f %% within the bound\n",
              100 * mesh.share_within_5ms);

  // The default build: the mesh, interpolated between the two HQ frames around each LQ
  // instant (measured 1.56 mm against 1.65; 68 % within the bound against 71 %, one frame
  // of 28: the stamps' 1-3 ms of noise decide the weights on this 1 s take, and
  // ground_truth_test measures the interpolation with exact instants).
  BuildDatasetOptions defaults;
  defaults.mask_source = MaskSource::kFolder;
  const BuildDatasetReport blend_built = BuildDataset(pairs, dir.path() / "blend", defaults);
  const TargetAccuracy blend = MeasureTargets(dir.path() / "blend", blend_built, truth);
  std::printf("default (mesh, --time-blend 0.05): median RMSE %.2f mm, %.0f %% within the bound\n",
              blend.median_rmse_m * 1e3, 100 * blend.share_within);
  EXPECT_LT(blend.median_rmse_m, mesh.median_rmse_m);
  EXPECT_GE(blend.share_within, mesh.share_within - 0.05);
  size_t interpolated = 0;
  for (const DatasetSample& s : blend_built.manifest.samples) {
    if (s.hq_index2 < 0) continue;
    ++interpolated;
    EXPECT_EQ(std::abs(s.hq_index2 - s.hq_index), 1);
    EXPECT_GT(s.hq_weight2, 0.0);
    EXPECT_LE(s.hq_weight2, 0.5 + 1e-9);
  }
  EXPECT_GT(interpolated, blend_built.manifest.samples.size() * 9 / 10);
  options.ground_truth.warp.method = WarpMethod::kPoints;

  // Without the clean-ups (the paper's plain z-buffer) background seen through the
  // pin-holes and flying pixels dominate: measured over 100 mm.
  options.ground_truth.hq_edge_jump = 0.0;
  options.ground_truth.see_through_radius = 0;
  const BuildDatasetReport plain = BuildDataset(pairs, dir.path() / "plain", options);
  const TargetAccuracy raw = MeasureTargets(dir.path() / "plain", plain, truth);
  EXPECT_GT(raw.median_rmse_m, 5 * sparse.median_rmse_m);
}

// The target check (no truth needed): on a take of the gaps scene (legs together, the far
// wall inside the HQ's range), targets of the wrong surface disagree with the LQ depth; the
// builder counts them per sample and per sequence, the manifest keeps the counts, the
// contact sheet adds the worst sample, and the hidden-surface test leaves far fewer.
TEST(BuilderSimulated, TargetCheckCountsTargetsOffTheLqDepth) {
  InitTestProcess();
  ScopedTempDir dir;
  SimulateOptions sim;
  sim.scene = "gaps";
  sim.seed = 2;
  sim.seconds = 1.5;
  Simulate(dir.path() / "sim", sim);
  const fs::path seq = dir.path() / "sim" / "seq000";
  const SimulationTruth truth = ReadSimulationTruth(seq);
  WriteTrueAlignment(seq, {}, false);
  const std::vector<DatasetPair> pairs = {{seq / "lq", seq / "hq", seq / "alignment.json", {}}};
  BuildDatasetOptions before;  // the paper's points with the see-through test alone
  before.ground_truth.warp.method = WarpMethod::kPoints;
  before.ground_truth.hidden_tolerance = 0.0;
  const BuildDatasetReport old_build = BuildDataset(pairs, dir.path() / "before", before);
  const BuildDatasetReport built = BuildDataset(pairs, dir.path() / "ds", BuildDatasetOptions{});
  const DatasetSequence& q_old = old_build.manifest.sequences[0];
  const DatasetSequence& q = built.manifest.sequences[0];
  std::printf("target pixels > 30 %% off the LQ: %.3f %% before, %.3f %% now\n",
              100 * q_old.DisagreeingShare(), 100 * q.DisagreeingShare());
  EXPECT_GT(q_old.lq_compared_pixels, 100000u);
  EXPECT_GT(q_old.DisagreeingShare(), 0.0005);
  EXPECT_LT(q.DisagreeingShare(), 0.3 * q_old.DisagreeingShare());
  size_t compared = 0, disagreeing = 0;
  for (const DatasetSample& s : old_build.manifest.samples) {
    EXPECT_LE(s.lq_disagreeing_pixels, s.lq_compared_pixels);
    compared += s.lq_compared_pixels;
    disagreeing += s.lq_disagreeing_pixels;
  }
  EXPECT_EQ(compared, q_old.lq_compared_pixels);
  EXPECT_EQ(disagreeing, q_old.lq_disagreeing_pixels);
  // The manifest keeps them.
  const DatasetManifest read = ReadManifest(dir.path() / "before");
  EXPECT_EQ(read.sequences[0].lq_disagreeing_pixels, q_old.lq_disagreeing_pixels);
  EXPECT_EQ(read.samples[3].lq_compared_pixels, old_build.manifest.samples[3].lq_compared_pixels);
  // The contact sheet shows the sample with the most beside the spread ones: one row more.
  const cv::Mat sheet = MakeDatasetContactSheet(dir.path() / "before", read, 2);
  const cv::Mat two_rows = MakeDatasetContactSheet(dir.path() / "ds", built.manifest, 2);
  if (q.lq_disagreeing_pixels == 0) {
    EXPECT_GT(sheet.rows, two_rows.rows);
  }
}

}  // namespace
}  // namespace pairdepth
