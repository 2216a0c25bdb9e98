#include "pairdepth/sim/simulator.h"

#include <gtest/gtest.h>

#include <cmath>
#include <sstream>

#include "pairdepth/geometry/testing.h"
#include "pairdepth/io/image_io.h"
#include "pairdepth/io/readers.h"
#include "pairdepth/io/recording_stats.h"
#include "pairdepth/sim/noise_json.h"
#include "pairdepth/sim/testing.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/parallel.h"
#include "pairdepth/util/testing.h"

namespace fs = std::filesystem;

namespace pairdepth {
namespace {

SimulateOptions TinyOptions(uint64_t seed) {
  SimulateOptions options;
  options.preset = "tiny";
  options.seed = seed;
  options.seconds = 2.0;
  return options;
}

// Every file under `root`, relative, sorted, with its bytes.
std::vector<std::pair<std::string, std::string>> AllFiles(const fs::path& root) {
  std::vector<std::pair<std::string, std::string>> files;
  for (const auto& item : fs::recursive_directory_iterator(root)) {
    if (item.is_regular_file()) {
      files.emplace_back(fs::relative(item.path(), root).string(), ReadFileBytes(item.path()));
    }
  }
  std::sort(files.begin(), files.end());
  return files;
}

class SimulatorTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new ScopedTempDir();
    SimulateOptions options = TinyOptions(5);
    options.sequences = 2;
    options.preview = true;
    result_ = new SimulateResult(Simulate(dir_->path() / "sim", options));
  }
  static void TearDownTestSuite() {
    delete result_;
    delete dir_;
  }
  static fs::path Sim() { return dir_->path() / "sim"; }
  static ScopedTempDir* dir_;
  static SimulateResult* result_;
};
ScopedTempDir* SimulatorTest::dir_ = nullptr;
SimulateResult* SimulatorTest::result_ = nullptr;

TEST_F(SimulatorTest, WritesTheDocumentedLayout) {
  ASSERT_EQ(result_->sequences.size(), 2u);
  for (const char* seq : {"seq000", "seq001"}) {
    for (const char* part : {"lq/recording.json", "lq/frames.csv", "hq/recording.json",
                             "hq/frames.csv", "truth.json", "preview.png"}) {
      EXPECT_TRUE(fs::is_regular_file(Sim() / seq / part)) << seq << "/" << part;
    }
    // Only chair-turn takes have a true surface and subject poses.
    EXPECT_FALSE(fs::exists(Sim() / seq / "truth" / "surface.ply"));
    EXPECT_FALSE(fs::exists(Sim() / seq / "truth" / "subject_poses.txt"));
  }
  EXPECT_TRUE(fs::is_regular_file(Sim() / "simulation.json"));
  // Staging leaves nothing beside the output.
  for (const auto& item : fs::directory_iterator(dir_->path())) {
    EXPECT_EQ(item.path().filename(), "sim");
  }
}

TEST_F(SimulatorTest, RecordingsAreOrdinaryRecordings) {
  const Recording lq = OpenRecording(Sim() / "seq000" / "lq");
  const Recording hq = OpenRecording(Sim() / "seq000" / "hq");
  EXPECT_EQ(lq.source_format(), "native");
  EXPECT_EQ(lq.metadata().depth_camera.width, 80);
  EXPECT_EQ(lq.metadata().depth_camera.height, 60);
  EXPECT_TRUE(lq.metadata().IsRegistered());
  EXPECT_EQ(hq.metadata().depth_camera.width, 64);
  EXPECT_EQ(hq.metadata().color_camera.width, 160);
  EXPECT_NEAR(hq.metadata().color_from_depth.translation.norm(), 0.052, 0.002);
  RecordingStatsOptions stats_options;
  stats_options.sample_frames = 0;  // decode and validate every frame
  const RecordingStats lq_stats = ComputeRecordingStats(lq, stats_options);
  const RecordingStats hq_stats = ComputeRecordingStats(hq, stats_options);
  EXPECT_NEAR(lq_stats.timing.fps_nominal, 30.0, 0.5);
  EXPECT_NEAR(hq_stats.timing.fps_nominal, 30.0, 0.5);
  // The far walls lie beyond the LQ sensor's range; most of the HQ view is in range.
  EXPECT_GT(lq_stats.depth.valid_share, 0.1);
  EXPECT_GT(hq_stats.depth.valid_share, 0.4);
  EXPECT_GT(lq_stats.depth.median_m, 0.8);
  EXPECT_LT(lq_stats.depth.median_m, 4.5);
}

TEST_F(SimulatorTest, TruthReproducesEachSensorsTimestamps) {
  for (const SimulatedSequence& s : result_->sequences) {
    const SimulationTruth truth = ReadSimulationTruth(s.folder);
    EXPECT_EQ(truth.time_offset_s, s.time_offset_s);
    EXPECT_LE(std::abs(truth.time_offset_s), 0.06);
    EXPECT_NEAR_RIGID(truth.lq_from_hq, s.lq_from_hq, 1e-9, 1e-12);
    const double baseline = truth.lq_from_hq.translation.norm();
    EXPECT_GE(baseline, 0.03);
    EXPECT_LE(baseline, 0.15);
    const Recording lq = ReadNativeRecording(s.folder / "lq");
    const Recording hq = ReadNativeRecording(s.folder / "hq");
    ASSERT_EQ(truth.lq_frames.size(), lq.NumFrames());
    ASSERT_EQ(truth.hq_frames.size(), hq.NumFrames());
    // Each sensor's timestamp = its epoch + capture time + jitter, and the LQ epoch is
    // the HQ epoch + Δ: so t_lq - Δ and t_hq of one capture time agree to the jitter.
    const Json json = ReadJsonFile(s.folder / "truth.json");
    const double lq_epoch = json["lq"]["epoch_s"].get<double>();
    const double hq_epoch = json["hq"]["epoch_s"].get<double>();
    EXPECT_NEAR(lq_epoch - hq_epoch, truth.time_offset_s, 1e-9);
    for (size_t i = 0; i < lq.NumFrames(); ++i) {
      EXPECT_EQ(lq.frames()[i].timestamp_s, truth.lq_frames[i].timestamp_s);
      EXPECT_EQ(lq.frames()[i].index, truth.lq_frames[i].index);
      EXPECT_LT(std::abs(lq.frames()[i].timestamp_s - lq_epoch - truth.lq_frames[i].capture_time_s),
                5 * truth.lq_jitter_s);
    }
    for (size_t j = 0; j < hq.NumFrames(); ++j) {
      EXPECT_EQ(hq.frames()[j].timestamp_s, truth.hq_frames[j].timestamp_s);
      EXPECT_LT(std::abs(hq.frames()[j].timestamp_s - hq_epoch - truth.hq_frames[j].capture_time_s),
                5 * truth.hq_jitter_s);
    }
    EXPECT_GE(truth.lq_jitter_s, 0.001);
    EXPECT_LE(truth.lq_jitter_s, 0.003);
  }
}

TEST_F(SimulatorTest, CleanDepthIsTheNoiselessLqView) {
  const fs::path folder = Sim() / "seq000";
  const SimulationTruth truth = ReadSimulationTruth(folder);
  const Recording lq = ReadNativeRecording(folder / "lq");
  std::vector<double> errors;
  size_t figure_pixels = 0, figure_valid = 0;
  for (size_t i = 0; i < lq.NumFrames(); i += 10) {
    const cv::Mat noisy = lq.ReadDepthMeters(i);
    const cv::Mat clean = truth.ReadCleanDepth(i);
    const cv::Mat mask = truth.ReadMask(i);
    ASSERT_EQ(clean.size(), noisy.size());
    figure_pixels += cv::countNonZero(mask);
    figure_valid += cv::countNonZero(mask & (noisy > 0));
    for (int y = 0; y < noisy.rows; ++y) {
      for (int x = 0; x < noisy.cols; ++x) {
        const float n = noisy.at<float>(y, x), c = clean.at<float>(y, x);
        if (n > 0 && c > 0) errors.push_back(std::abs(n - c) / (c * c));
      }
    }
  }
  ASSERT_GT(errors.size(), 500u);
  std::sort(errors.begin(), errors.end());
  // The LQ error grows like z^2 with sigma ~ 1.5 mm + 3.5 mm z^2: normalised by z^2 the
  // median absolute error stays within a few sigma (and is not zero: noise was added).
  const double median = errors[errors.size() / 2];
  EXPECT_GT(median, 0.0005);
  EXPECT_LT(median, 0.02);
  // The person, 1-3 m away, keeps most of its LQ depth (holes at edges, dark clothing).
  ASSERT_GT(figure_pixels, 100u);
  const double figure_share = static_cast<double>(figure_valid) / figure_pixels;
  EXPECT_GT(figure_share, 0.4);
  EXPECT_LT(figure_share, 0.98);
}

TEST_F(SimulatorTest, PreviewShowsFiveColumnsOfThreeFrames) {
  const cv::Mat preview = ReadColorImage(Sim() / "seq000" / "preview.png");
  EXPECT_GT(preview.cols, preview.rows);
  EXPECT_GT(preview.rows, 3 * 120);
}

TEST(Simulator, SameSeedGivesByteIdenticalOutputAnyThreadCount) {
  ScopedTempDir dir;
  SetNumThreads(1);
  Simulate(dir / "a", TinyOptions(11));
  SetNumThreads(2);
  Simulate(dir / "b", TinyOptions(11));
  Simulate(dir / "c", TinyOptions(12));
  SetNumThreads(0);
  const auto a = AllFiles(dir / "a");
  const auto b = AllFiles(dir / "b");
  const auto c = AllFiles(dir / "c");
  ASSERT_GT(a.size(), 50u);
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].first, b[i].first);
    EXPECT_TRUE(a[i].second == b[i].second) << a[i].first << " differs";
  }
  EXPECT_NE(ReadFileBytes(dir / "a" / "seq000" / "truth.json"),
            ReadFileBytes(dir / "c" / "seq000" / "truth.json"));
}

TEST(Simulator, FixedTimeOffsetOfAnySize) {
  ScopedTempDir dir;
  SimulateOptions options = TinyOptions(3);
  options.seconds = 1.0;
  options.time_offset = "-2.5";
  const SimulateResult result = Simulate(dir / "sim", options);
  EXPECT_EQ(result.sequences[0].time_offset_s, -2.5);
  EXPECT_EQ(ReadSimulationTruth(dir / "sim" / "seq000").time_offset_s, -2.5);
}

TEST(Simulator, RefusesToOverwriteAndLeavesTheFolderAlone) {
  ScopedTempDir dir;
  WriteTestFile(dir / "sim" / "mine.txt", "keep");
  SimulateOptions options = TinyOptions(3);
  options.seconds = 0.5;
  EXPECT_TRUE(Contains(InputErrorMessage([&] { Simulate(dir / "sim", options); }), "--force"));
  EXPECT_EQ(ReadFileBytes(dir / "sim" / "mine.txt"), "keep");
  options.force = true;
  Simulate(dir / "sim", options);
  EXPECT_FALSE(fs::exists(dir / "sim" / "mine.txt"));
  EXPECT_TRUE(fs::exists(dir / "sim" / "seq000" / "truth.json"));
}

// --lq-noise reaches the sensor: without white noise, low-frequency field and calibration
// offset, what is left of the LQ error is the disparity rounding, at most half a level
// (z^2 / (2 f b subpixel)); the defaults exceed that on most pixels. The parameters are
// recorded in truth.json, which LoadLqNoise reads back.
TEST(Simulator, LqNoiseOverridesReachTheSensorAndTheTruth) {
  ScopedTempDir dir;
  SimulateOptions options = TinyOptions(4);
  options.seconds = 0.5;
  options.lq_noise = LoadLqNoise(
      R"({"sigma0_m": 0, "sigma2_per_m": 0, "lowfreq_ratio": 0, "disparity_offset_px": 0})");
  Simulate(dir / "quiet", options);
  Simulate(dir / "default", TinyOptions(4));
  // The share of valid pixels whose error exceeds half a disparity level (plus float slack).
  auto beyond_rounding = [](const fs::path& take) {
    const SimulationTruth truth = ReadSimulationTruth(take);
    const Recording lq = ReadNativeRecording(take / "lq");
    const double fb_sub = lq.metadata().depth_camera.fx * 0.02 * 8.0;
    size_t valid = 0, beyond = 0;
    for (size_t i = 0; i < lq.NumFrames(); ++i) {
      const cv::Mat noisy = lq.ReadDepthMeters(i), clean = truth.ReadCleanDepth(i);
      for (int y = 0; y < noisy.rows; ++y) {
        for (int x = 0; x < noisy.cols; ++x) {
          const double n = noisy.at<float>(y, x), c = clean.at<float>(y, x);
          if (n <= 0 || c <= 0) continue;
          ++valid;
          // The farther half level from the noisy depth's level k = f b subpixel / n, plus
          // 1 mm for the recordings' PNG16 rounding.
          if (std::abs(n - c) > fb_sub / (fb_sub / n - 0.5) - n + 1e-3) ++beyond;
        }
      }
    }
    EXPECT_GT(valid, 1000u);
    return static_cast<double>(beyond) / std::max<size_t>(valid, 1);
  };
  EXPECT_LT(beyond_rounding(dir / "quiet" / "seq000"), 0.01);
  EXPECT_GT(beyond_rounding(dir / "default" / "seq000"), 0.15);
  const LqDepthNoiseOptions read = LoadLqNoise((dir / "quiet" / "seq000" / "truth.json").string());
  EXPECT_EQ(read.sigma0_m, 0.0);
  EXPECT_EQ(read.lowfreq_ratio, 0.0);
  EXPECT_EQ(read.sigma2_per_m, 0.0);
  EXPECT_EQ(read.lowfreq_temporal_share, LqDepthNoiseOptions().lowfreq_temporal_share);
}

TEST(Simulator, BadLqNoiseNamesTheParameter) {
  ScopedTempDir dir;
  auto message = [](const std::string& arg) {
    return InputErrorMessage([&] { LoadLqNoise(arg); });
  };
  EXPECT_TRUE(
      Contains(message(R"({"lowfreq_share": 1})"), "unknown LQ noise parameter \"lowfreq_share\""))
      << message(R"({"lowfreq_share": 1})");
  EXPECT_TRUE(Contains(message(R"({"lowfreq_temporal_share": 2})"), "lowfreq_temporal_share"));
  EXPECT_TRUE(Contains(message(R"({"lowfreq_temporal_share": 2})"), "[0, 1]"));
  EXPECT_TRUE(Contains(message(R"({"sigma0_m": "big"})"), "sigma0_m"));
  EXPECT_TRUE(Contains(message(R"({"shadow_band_px": 2.5})"), "shadow_band_px"));
  EXPECT_TRUE(Contains(message(R"([1, 2])"), "must be a JSON object")) << message("[1, 2]");
  EXPECT_TRUE(Contains(message(R"({"sigma0_m": )"), "--lq-noise"));
  EXPECT_TRUE(Contains(message((dir / "none.json").string()), "none.json"));
  WriteTestFile(dir / "noise.json", R"({"grazing_dropout": -0.5})");
  const std::string file_message = message((dir / "noise.json").string());
  EXPECT_TRUE(Contains(file_message, "noise.json")) << file_message;
  EXPECT_TRUE(Contains(file_message, "grazing_dropout")) << file_message;
  // Empty: the defaults.
  EXPECT_EQ(LqNoiseToJson(LoadLqNoise("")), LqNoiseToJson(LqDepthNoiseOptions()));
  // And through the options' own check.
  SimulateOptions options;
  options.lq_noise.subpixel = 0;
  EXPECT_TRUE(Contains(InputErrorMessage([&] { options.Check(); }), "--lq-noise"));
}

// ---- The chair-turn take ---------------------------------------------------------------

// Reads truth/subject_poses.txt: timestamps and poses.
void ReadSubjectPoses(const fs::path& path, std::vector<double>* times,
                      std::vector<Rigid3d>* poses) {
  std::istringstream text(ReadTextFile(path));
  std::string line;
  while (std::getline(text, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream words(line);
    double t, x, y, z, qx, qy, qz, qw;
    ASSERT_TRUE(static_cast<bool>(words >> t >> x >> y >> z >> qx >> qy >> qz >> qw)) << line;
    times->push_back(t);
    poses->push_back(Rigid3d::FromXyzw({qx, qy, qz, qw}, {x, y, z}));
  }
}

// (b), (d) A tiny chair-turn take: the surface and subject poses in truth/, the clean depth
// of every LQ frame mapped by its pose onto frame 0's surface, the turn through the arc.
TEST(Simulator, ChairTurnTakeHasTheTrueSurfaceAndTheSubjectsPoses) {
  ScopedTempDir dir;
  SimulateOptions options;
  options.preset = "tiny";
  options.scene = "chair-turn";
  options.seed = 4;
  options.turn_arc_deg = 90.0;
  const SimulateResult result = Simulate(dir / "sim", options);
  const fs::path take = result.sequences.at(0).folder;
  const SimulationTruth truth = ReadSimulationTruth(take);
  const Recording lq = ReadNativeRecording(take / "lq");
  EXPECT_GT(lq.frames().size(), 90u);  // 3.2-4 s at 30 fps less drops

  std::vector<std::string> comments;
  const TriangleMesh surface =
      testing_mesh::ReadWrittenPly(take / "truth" / "surface.ply", &comments);
  surface.Check();
  EXPECT_GT(surface.triangles.size(), 10000u);
  ASSERT_EQ(comments.size(), 3u);
  EXPECT_NE(comments[1].find("LQ frame 0"), std::string::npos);
  EXPECT_NE(comments[2].find("LQ camera coordinates"), std::string::npos);

  std::vector<double> times;
  std::vector<Rigid3d> poses;
  ReadSubjectPoses(take / "truth" / "subject_poses.txt", &times, &poses);
  ASSERT_EQ(poses.size(), lq.frames().size());
  for (size_t i = 0; i < poses.size(); ++i) {
    EXPECT_NEAR(times[i], lq.frames()[i].timestamp_s, 1e-6);
  }
  EXPECT_LT(RotationDifferenceDeg(poses.front(), Rigid3d::Identity()), 1e-9);
  EXPECT_NEAR(RotationDifferenceDeg(poses.front(), poses.back()), 90.0, 0.5);

  const Json json = ReadJsonFile(take / "truth.json");
  EXPECT_EQ(json["scene"], "chair-turn");
  EXPECT_EQ(json["chair_turn"]["arc_deg"], 90.0);
  const Eigen::Vector3d axis(json["chair_turn"]["axis_direction_lq"][0].get<double>(),
                             json["chair_turn"]["axis_direction_lq"][1].get<double>(),
                             json["chair_turn"]["axis_direction_lq"][2].get<double>());
  const Eigen::Vector3d point(json["chair_turn"]["axis_point_lq"][0].get<double>(),
                              json["chair_turn"]["axis_point_lq"][1].get<double>(),
                              json["chair_turn"]["axis_point_lq"][2].get<double>());
  EXPECT_NEAR(axis.norm(), 1.0, 1e-9);
  EXPECT_LT(axis.y(), -0.9);  // world up is image up, the camera pitched down a little
  EXPECT_GT(point.z(), 1.3);
  EXPECT_LT(point.z(), 1.7);
  // Each pose is a rotation about that axis: it keeps the axis' points.
  for (const Rigid3d& pose : poses) {
    EXPECT_LT((pose * point - point).norm(), 1e-6);
    EXPECT_LT((pose * (point + axis) - (point + axis)).norm(), 1e-6);
  }

  // Frame i's clean figure depth, moved by pose i, lies on frame 0's surface.
  const PinholeCamera camera = PresetCameras("tiny").lq;
  const testing_mesh::MeshDistance distance(surface);
  std::vector<double> all;
  for (size_t i = 0; i < poses.size(); i += 10) {
    const cv::Mat depth = truth.ReadCleanDepth(i), mask = truth.ReadMask(i);
    for (int v = 0; v < depth.rows; ++v) {
      for (int u = 0; u < depth.cols; ++u) {
        if (mask.at<uint8_t>(v, u) == 0) continue;
        const Eigen::Vector3d p = camera.Unproject(Eigen::Vector2d(u, v), depth.at<float>(v, u));
        all.push_back(distance(poses[i] * p));
      }
    }
  }
  ASSERT_GT(all.size(), 5000u);
  EXPECT_LE(testing_mesh::Median(all), 0.0005);
  EXPECT_LE(*std::max_element(all.begin(), all.end()), 0.0015);
}

TEST(Simulator, ChairTurnOptionsAreChecked) {
  SimulateOptions options;
  options.scene = "chair-turn";
  options.turn_arc_deg = 5.0;
  EXPECT_THROW(options.Check(), InputError);
  options.turn_arc_deg = 360.0;
  EXPECT_NO_THROW(options.Check());
  options.still = true;
  EXPECT_THROW(options.Check(), InputError);
  options.still = false;
  options.scene = "chair";
  EXPECT_THROW(options.Check(), InputError);
}

TEST(SimulateOptions, CheckNamesTheFlag) {
  SimulateOptions options;
  options.preset = "huge";
  EXPECT_TRUE(Contains(InputErrorMessage([&] { options.Check(); }), "--preset"));
  options = SimulateOptions();
  options.time_offset = "soon";
  EXPECT_TRUE(Contains(InputErrorMessage([&] { options.Check(); }), "--time-offset"));
  options = SimulateOptions();
  options.sequences = 0;
  EXPECT_TRUE(Contains(InputErrorMessage([&] { options.Check(); }), "--sequences"));
}

}  // namespace
}  // namespace pairdepth
