// Inference: an untrained residual model returns its input depth exactly (so every pixel of
// the output can be checked), masks from the model's training settings or a folder, the
// recording written with the input's frames, timestamps and colour bytes, and clear errors
// for bad model folders and flags.

#include "pairdepth/infer/denoiser.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <algorithm>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "pairdepth/dataset/dataset.h"
#include "pairdepth/dataset/lq_view.h"
#include "pairdepth/io/image_io.h"
#include "pairdepth/io/recording_writer.h"
#include "pairdepth/nn/losses.h"
#include "pairdepth/nn/model_io.h"
#include "pairdepth/sim/simulator.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/logging.h"
#include "pairdepth/util/parallel.h"
#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

namespace fs = std::filesystem;

double MaxAbsDiff(const cv::Mat& a, const cv::Mat& b) { return cv::norm(a, b, cv::NORM_INF); }

// The simulated tiny take is made once for all tests (it is the slow part).
class DenoiserTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    torch::set_num_threads(1);
    InitTestProcess();
    sim_dir_ = new ScopedTempDir();
    SimulateOptions options;
    options.preset = "tiny";
    options.seconds = 1.0;
    options.seed = 3;
    Simulate(sim_dir_->path() / "sim", options);
  }
  static void TearDownTestSuite() {
    delete sim_dir_;
    sim_dir_ = nullptr;
  }
  static fs::path SimLq() { return sim_dir_->path() / "sim" / "seq000" / "lq"; }
  static fs::path SimHq() { return sim_dir_->path() / "sim" / "seq000" / "hq"; }

  void SetUp() override {
    torch::manual_seed(0);
    cv::RNG rng(7);
    color_ = cv::Mat(37, 53, CV_8UC3);
    rng.fill(color_, cv::RNG::UNIFORM, 0, 256);
    depth_ = cv::Mat(37, 53, CV_32FC1);
    rng.fill(depth_, cv::RNG::UNIFORM, 0.5, 3.0);
    depth_(cv::Rect(10, 10, 5, 4)).setTo(0.0f);  // a hole
    mask_ = cv::Mat::zeros(37, 53, CV_8UC1);
    mask_(cv::Rect(0, 0, 30, 37)).setTo(255);
  }

  // An untrained model (its residual head starts at zero: output = input depth).
  fs::path UntrainedModel(const std::string& name, const Json& training = Json::object()) {
    UNetOptions options;
    options.width = 2;
    UNet model(options);
    SaveModel(dir_ / name, model, training, Json::object(), false);
    return dir_ / name;
  }

  // A model trained a few Adam steps to add 5 cm to the depth.
  fs::path TrainedModel(const std::string& name) {
    UNetOptions options;
    options.width = 2;
    UNet model(options);
    const UNetInput input = UNetInputFromMats(color_, depth_, mask_);
    torch::optim::Adam adam(model->parameters(), torch::optim::AdamOptions(1e-2));
    model->train();
    for (int step = 0; step < 5; ++step) {
      adam.zero_grad();
      MaskedL1Loss(model->forward(input), input.depth_m + 0.05, input.mask).backward();
      adam.step();
    }
    SaveModel(dir_ / name, model, Json::object(), Json::object(), false);
    return dir_ / name;
  }

  static ScopedTempDir* sim_dir_;
  ScopedTempDir dir_;
  cv::Mat color_, depth_, mask_;
};

ScopedTempDir* DenoiserTest::sim_dir_ = nullptr;

// A library leaves the process's settings alone (util/process.h): constructing a Denoiser
// does not change glibc's malloc thresholds; InitProcess, which `pairdepth` and the bench
// programs call, keeps freed memory (util/process_test.cc). Registered before the
// fixture's tests, so nothing in this process has set it yet.
TEST(DenoiserMemoryTest, ConstructingADenoiserLeavesTheAllocatorAlone) {
#if !defined(__GLIBC__)
  GTEST_SKIP() << "the malloc thresholds are glibc's";
#endif
  if (MallocReplacedBySanitizer()) {
    GTEST_SKIP() << "AddressSanitizer replaces malloc: glibc's thresholds do not apply";
  }
  constexpr size_t kBytes = 48u << 20;  // above glibc's largest adaptive threshold, 32 MiB
  const double before = PageFaultsPerMallocCycle(kBytes, 2);
  if (before < 1000.0) {
    GTEST_SKIP() << "freed memory is already retained in this process (" << before
                 << " faults per cycle): MALLOC_* settings in the environment?";
  }
  ScopedTempDir dir;
  UNetOptions options;
  options.width = 2;
  UNet model(options);
  SaveModel(dir / "model", model, Json::object(), Json::object(), false);
  const Denoiser denoiser(dir / "model", DenoiserOptions{});
  const double after = PageFaultsPerMallocCycle(kBytes, 2);
  ASSERT_GE(after, 0.0) << "allocation failed";
  EXPECT_GT(after, 0.5 * before) << "constructing a Denoiser changed the process's allocator";
}

TEST_F(DenoiserTest, UntrainedResidualModelReturnsInputDepthOnTheMask) {
  const Denoiser denoiser(UntrainedModel("model"));
  EXPECT_EQ(denoiser.training_mask().source, MaskSource::kNone);  // no training.mask section
  const cv::Mat masked = denoiser.Denoise(color_, depth_, mask_, true);
  ASSERT_EQ(masked.type(), CV_32FC1);
  ASSERT_EQ(masked.size(), depth_.size());
  // The untrained residual model returns its input: the LQ depth with its holes filled
  // from around them (nn FillDepthHoles); measured pixels exactly.
  const cv::Mat valid = depth_ > 0.0f;
  cv::Mat expected = cv::Mat::zeros(depth_.size(), CV_32FC1);
  depth_.copyTo(expected, mask_ & valid);
  cv::Mat masked_valid = cv::Mat::zeros(depth_.size(), CV_32FC1);
  masked.copyTo(masked_valid, valid);
  EXPECT_EQ(MaxAbsDiff(masked_valid, expected), 0.0);
  EXPECT_EQ(cv::countNonZero(masked(cv::Rect(30, 0, 23, 37))), 0);  // outside the mask
  EXPECT_EQ(cv::countNonZero(masked(cv::Rect(10, 10, 5, 4))), 20);  // the hole is filled

  const cv::Mat full = denoiser.Denoise(color_, depth_, mask_, false);
  cv::Mat full_valid = cv::Mat::zeros(depth_.size(), CV_32FC1);
  full.copyTo(full_valid, valid);
  cv::Mat depth_valid = cv::Mat::zeros(depth_.size(), CV_32FC1);
  depth_.copyTo(depth_valid, valid);
  EXPECT_EQ(MaxAbsDiff(full_valid, depth_valid), 0.0);
  EXPECT_EQ(cv::countNonZero(full), static_cast<int>(full.total()));  // every pixel answered
  // Any size: 1×1 and odd sizes pad to 16 and crop back.
  const cv::Mat one =
      denoiser.Denoise(color_(cv::Rect(0, 0, 1, 1)), depth_(cv::Rect(0, 0, 1, 1)), cv::Mat(), true);
  EXPECT_EQ(one.at<float>(0, 0), depth_.at<float>(0, 0));
}

TEST_F(DenoiserTest, TrainedModelChangesDepthAndMatchesTheTrainingForwardPass) {
  const fs::path folder = TrainedModel("model");
  const Denoiser denoiser(folder);
  const cv::Mat out = denoiser.Denoise(color_, depth_, mask_, true);
  cv::Mat diff;
  cv::absdiff(out, depth_, diff);
  const double mean_change_m = cv::mean(diff, mask_ & (depth_ > 0.0f))[0];
  EXPECT_GT(mean_change_m, 0.005);  // it moved towards +5 cm
  EXPECT_LT(mean_change_m, 0.2);
  EXPECT_EQ(cv::countNonZero(out(cv::Rect(30, 0, 23, 37))), 0);
  cv::Mat negative = out < 0.0f;
  EXPECT_EQ(cv::countNonZero(negative), 0);

  // Same as the nn library's own inference on the NCHW model (channels-last and the
  // masking agree to float rounding).
  LoadedModel loaded = LoadModel(folder);
  const cv::Mat reference =
      DepthTensorToMat(PredictDepth(loaded.model, UNetInputFromMats(color_, depth_, mask_), true));
  EXPECT_LT(MaxAbsDiff(out, reference), 1e-5);
  DenoiserOptions nchw;
  nchw.channels_last = false;
  EXPECT_LT(MaxAbsDiff(Denoiser(folder, nchw).Denoise(color_, depth_, mask_, true), reference),
            1e-6);
}

TEST_F(DenoiserTest, ReadsTheTrainingMaskFromModelJson) {
  const Json training = {
      {"mask", {{"source", "range"}, {"min_m", 0.4}, {"max_m", 1.7}, {"close_radius_px", 2}}}};
  const Denoiser denoiser(UntrainedModel("model", training));
  MaskSettings expected;
  expected.source = MaskSource::kRange;
  expected.range.min_m = 0.4;
  expected.range.max_m = 1.7;
  expected.range.close_radius_px = 2;
  EXPECT_EQ(denoiser.training_mask(), expected);
  EXPECT_EQ(denoiser.ModelSummary()["training_mask"], MaskSettingsToJson(expected));

  const Json bad = {{"mask", {{"source", "segmenter"}}}};
  const std::string message = InputErrorMessage([&] { Denoiser d(UntrainedModel("bad", bad)); });
  EXPECT_TRUE(Contains(message, "model.json: training.mask.source")) << message;
  const Json bad_range = {{"mask", {{"source", "range"}, {"min_m", 2.0}, {"max_m", 1.0}}}};
  const std::string range_message =
      InputErrorMessage([&] { Denoiser d(UntrainedModel("bad2", bad_range)); });
  EXPECT_TRUE(Contains(range_message, "model.json: training.mask: mask range [2, 1]"))
      << range_message;
}

TEST_F(DenoiserTest, MaskSettingsFromTheDatasetOptions) {
  BuildDatasetOptions build;
  build.mask_source = MaskSource::kRange;
  build.range.min_m = 0.6;
  build.range.max_m = 2.2;
  build.range.close_radius_px = 5;
  const Json options = build.ToJson();
  const MaskSettings settings =
      MaskSettingsFromDatasetOptions(JsonField("manifest.json", &options));
  EXPECT_EQ(settings.source, MaskSource::kRange);
  EXPECT_EQ(settings.range.min_m, 0.6);
  EXPECT_EQ(settings.range.max_m, 2.2);
  EXPECT_EQ(settings.range.close_radius_px, 5);
  const Json json = MaskSettingsToJson(settings);
  EXPECT_EQ(MaskSettingsFromJson(JsonField("model.json", &json)), settings);
}

TEST_F(DenoiserTest, MaskFlagsOverrideTheModelsSource) {
  MaskSettings model;
  model.source = MaskSource::kRange;
  model.range.min_m = 0.7;
  EXPECT_EQ(ResolveMaskSettings(model, "", "").source, MaskSource::kRange);
  EXPECT_EQ(ResolveMaskSettings(model, "", "").range.min_m, 0.7);
  EXPECT_EQ(ResolveMaskSettings(model, "none", "").source, MaskSource::kNone);
  fs::create_directories(dir_ / "masks");
  EXPECT_EQ(ResolveMaskSettings(model, "folder", dir_ / "masks").source, MaskSource::kFolder);

  EXPECT_TRUE(Contains(InputErrorMessage([&] { ResolveMaskSettings(model, "folder", ""); }),
                       "pass --mask-dir"));
  MaskSettings folder_model;
  folder_model.source = MaskSource::kFolder;
  EXPECT_TRUE(Contains(InputErrorMessage([&] { ResolveMaskSettings(folder_model, "", ""); }),
                       "--mask folder (the model's mask source): pass --mask-dir"));
  EXPECT_TRUE(Contains(InputErrorMessage([&] { ResolveMaskSettings(model, "", dir_ / "masks"); }),
                       "only used with --mask folder, but the mask source is range"));
  EXPECT_TRUE(Contains(InputErrorMessage([&] { ResolveMaskSettings(model, "people", ""); }),
                       "--mask 'people': expected none, range or folder"));
  EXPECT_TRUE(
      Contains(InputErrorMessage([&] { ResolveMaskSettings(model, "folder", dir_ / "nope"); }),
               "nope: mask folder not found"));
}

TEST_F(DenoiserTest, BadModelFoldersAndDevicesFailWithTheFileNamed) {
  const std::string missing = InputErrorMessage([&] { Denoiser d(dir_ / "nothing-here"); });
  EXPECT_TRUE(Contains(missing, "nothing-here")) << missing;

  const fs::path corrupt = UntrainedModel("corrupt");
  WriteTestFile(corrupt / "model.json", "{\"architecture\": ");
  const std::string json_message = InputErrorMessage([&] { Denoiser d(corrupt); });
  EXPECT_TRUE(Contains(json_message, (corrupt / "model.json").string())) << json_message;

  const fs::path truncated = UntrainedModel("truncated");
  const std::string weights = ReadFileBytes(truncated / "weights.pt");
  WriteTestFile(truncated / "weights.pt", weights.substr(0, weights.size() / 2));
  const std::string weights_message = InputErrorMessage([&] { Denoiser d(truncated); });
  EXPECT_TRUE(Contains(weights_message, (truncated / "weights.pt").string())) << weights_message;

  DenoiserOptions tpu;
  tpu.device = "tpu";
  EXPECT_TRUE(Contains(InputErrorMessage([&] { Denoiser d(truncated, tpu); }),
                       "--device 'tpu': expected cpu or cuda"));
  if (!torch::cuda::is_available()) {
    DenoiserOptions cuda;
    cuda.device = "cuda";
    EXPECT_TRUE(Contains(InputErrorMessage([&] { Denoiser d(truncated, cuda); }),
                         "--device cuda: CUDA is not available"));
  }
}

TEST_F(DenoiserTest, DenoiseRecordingKeepsFramesTimestampsAndColourBytes) {
  const Recording in = ReadNativeRecording(SimLq());
  ASSERT_GT(in.NumFrames(), 20u);
  DenoiseOptions options;
  options.model = UntrainedModel("model");
  options.full_frame = true;
  const fs::path out = dir_ / "out";
  const DenoiseReport report = DenoiseRecording(in, out, options);
  EXPECT_EQ(report.frames, in.NumFrames());
  EXPECT_GT(report.frames_per_s, 0.0);
  EXPECT_EQ(report.mask.source, MaskSource::kNone);
  EXPECT_DOUBLE_EQ(report.mean_mask_share, 1.0);

  const Recording result = ReadNativeRecording(out);
  ASSERT_EQ(result.NumFrames(), in.NumFrames());
  EXPECT_EQ(ReadFileBytes(out / "frames.csv"), ReadFileBytes(SimLq() / "frames.csv"));
  EXPECT_EQ(RecordingMetadataToJson(result.metadata()), RecordingMetadataToJson(in.metadata()));
  for (size_t i = 0; i < in.NumFrames(); ++i) {
    EXPECT_EQ(result.frames()[i].index, in.frames()[i].index);
    EXPECT_EQ(result.frames()[i].timestamp_s, in.frames()[i].timestamp_s);
    EXPECT_EQ(ReadFileBytes(result.ColorPath(i)), ReadFileBytes(in.ColorPath(i))) << i;
    // Untrained residual model, full frame: measured depth comes back unit for unit (holes
    // come back filled).
    const cv::Mat in_depth = in.ReadDepthMeters(i), valid = in_depth > 0.0f;
    cv::Mat out_valid = cv::Mat::zeros(in_depth.size(), CV_32FC1);
    result.ReadDepthMeters(i).copyTo(out_valid, valid);
    EXPECT_EQ(MaxAbsDiff(out_valid, in_depth), 0.0) << i;
  }
  const Json provenance = ReadJsonFile(out / "denoise.json");
  const ModelInfo info = ReadModelInfo(options.model);
  EXPECT_EQ(provenance["model"]["weights_fnv1a64"], info.weights_fnv1a64);
  EXPECT_EQ(provenance["model"]["weights_bytes"], info.weights_bytes);
  EXPECT_EQ(provenance["model"]["model_json_fnv1a64"],
            Fnv1a64Hex(ReadFileBytes(options.model / "model.json")));
  EXPECT_EQ(provenance["model"]["folder"], fs::absolute(options.model).lexically_normal().string());
  EXPECT_EQ(provenance["mask"]["source"], "none");
  EXPECT_EQ(provenance["full_frame"], true);
  EXPECT_EQ(provenance["frames"], in.NumFrames());

  // Never overwritten without force; with force replaced.
  const std::string message = InputErrorMessage([&] { DenoiseRecording(in, out, options); });
  EXPECT_TRUE(Contains(message, "already exists; pass --force")) << message;
  options.force = true;
  options.full_frame = false;
  options.mask = "range";
  EXPECT_EQ(DenoiseRecording(in, out, options).mask.source, MaskSource::kRange);
  EXPECT_EQ(ReadJsonFile(out / "denoise.json")["full_frame"], false);

  // --keep-holes: the same prediction where the input measured depth away from its holes;
  // every hole and its 2-pixel rim left empty (the untrained model fills them otherwise).
  options.full_frame = true;
  options.mask = "";
  options.keep_holes = true;
  const fs::path kept = dir_ / "kept";
  DenoiseRecording(in, kept, options);
  options.keep_holes = false;
  const fs::path filled = dir_ / "filled";
  DenoiseRecording(in, filled, options);
  EXPECT_EQ(ReadJsonFile(kept / "denoise.json")["keep_holes"], true);
  EXPECT_EQ(ReadJsonFile(kept / "denoise.json")["hole_margin_px"], 2);
  EXPECT_EQ(ReadJsonFile(filled / "denoise.json")["keep_holes"], false);
  const Recording kept_rec = ReadNativeRecording(kept), filled_rec = ReadNativeRecording(filled);
  size_t holes = 0, filled_holes = 0;
  const cv::Mat disc = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(5, 5));
  for (size_t i = 0; i < in.NumFrames(); i += 5) {
    const cv::Mat in_depth = in.ReadDepthMeters(i), k = kept_rec.ReadDepthMeters(i),
                  f = filled_rec.ReadDepthMeters(i);
    const cv::Mat hole = in_depth <= 0.0f;
    cv::Mat near_hole;
    cv::dilate(hole, near_hole, disc, cv::Point(-1, -1), 1, cv::BORDER_CONSTANT, cv::Scalar(0));
    holes += cv::countNonZero(hole);
    filled_holes += cv::countNonZero(hole & (f > 0.0f));
    EXPECT_EQ(cv::countNonZero(near_hole & (k > 0.0f)), 0) << i;
    EXPECT_GT(cv::countNonZero(near_hole & ~hole & (f > 0.0f)), 0) << i;  // the rim cleared
    cv::Mat away_k = cv::Mat::zeros(in_depth.size(), CV_32FC1), away_f = away_k.clone();
    k.copyTo(away_k, ~near_hole);
    f.copyTo(away_f, ~near_hole);
    EXPECT_EQ(MaxAbsDiff(away_k, away_f), 0.0) << i;
  }
  EXPECT_GT(holes, 1000u);
  EXPECT_GT(filled_holes, holes / 2);
}

// One hole, one NaN and one infinity in a measured frame: each clears itself and the
// pixels within the margin (Euclidean), nothing else.
TEST(KeepMeasuredDepth, ClearsTheHolesAndTheirRim) {
  cv::Mat input(40, 40, CV_32FC1, cv::Scalar(1.5f));
  input.at<float>(10, 10) = 0.0f;
  input.at<float>(30, 30) = std::numeric_limits<float>::quiet_NaN();
  input.at<float>(10, 30) = std::numeric_limits<float>::infinity();
  cv::Mat denoised(40, 40, CV_32FC1, cv::Scalar(1.4f));
  cv::Mat zero_margin = denoised.clone();
  EXPECT_EQ(KeepMeasuredDepth(input, 0, &zero_margin), 3u);
  EXPECT_EQ(zero_margin.at<float>(10, 10), 0.0f);
  EXPECT_EQ(zero_margin.at<float>(10, 11), 1.4f);
  const size_t cleared = KeepMeasuredDepth(input, 2, &denoised);
  EXPECT_EQ(cleared, static_cast<size_t>(40 * 40 - cv::countNonZero(denoised)));
  for (const cv::Point hole : {cv::Point(10, 10), cv::Point(30, 30), cv::Point(30, 10)}) {
    EXPECT_EQ(denoised.at<float>(hole), 0.0f);
    EXPECT_EQ(denoised.at<float>(hole + cv::Point(2, 0)), 0.0f);  // 2 px away
    EXPECT_EQ(denoised.at<float>(hole + cv::Point(0, -2)), 0.0f);
    EXPECT_EQ(denoised.at<float>(hole + cv::Point(1, 1)), 0.0f);  // 1.4 px
    EXPECT_EQ(denoised.at<float>(hole + cv::Point(3, 0)), 1.4f);  // 3 px
    EXPECT_EQ(denoised.at<float>(hole + cv::Point(2, 2)), 1.4f);  // 2.8 px
  }
  EXPECT_GT(cleared, 3u * 9u);
  EXPECT_LT(cleared, 3u * 25u);
}

TEST_F(DenoiserTest, TheModelsRangeMaskIsAppliedAsInTraining) {
  const Recording in = ReadNativeRecording(SimLq());
  // Up to the first frame's median depth: a part of the frame, never all of it.
  const cv::Mat first = in.ReadDepthMeters(0);
  std::vector<float> valid;
  for (auto it = first.begin<float>(); it != first.end<float>(); ++it) {
    if (*it > 0.0f) valid.push_back(*it);
  }
  ASSERT_GT(valid.size(), 100u);
  std::nth_element(valid.begin(), valid.begin() + valid.size() / 2, valid.end());
  MaskSettings mask;
  mask.source = MaskSource::kRange;
  mask.range.min_m = 0.3;
  mask.range.max_m = valid[valid.size() / 2];
  mask.range.close_radius_px = 2;
  DenoiseOptions options;
  options.model = UntrainedModel("model", Json{{"mask", MaskSettingsToJson(mask)}});
  const DenoiseReport report = DenoiseRecording(in, dir_ / "out", options);
  EXPECT_EQ(report.mask, mask);
  EXPECT_GT(report.mean_mask_share, 0.05);
  EXPECT_LT(report.mean_mask_share, 0.9);
  const Recording result = ReadNativeRecording(dir_ / "out");
  for (size_t i = 0; i < in.NumFrames(); i += 5) {
    const cv::Mat depth = in.ReadDepthMeters(i);
    const cv::Mat in_mask = DepthRangeMask(depth, mask.range);
    const cv::Mat out = result.ReadDepthMeters(i);
    // Measured pixels in the mask come back as they were, nothing outside the mask does
    // (holes inside it come back filled).
    cv::Mat expected = cv::Mat::zeros(depth.size(), CV_32FC1), got = expected.clone();
    depth.copyTo(expected, in_mask & (depth > 0.0f));
    out.copyTo(got, depth > 0.0f);
    EXPECT_EQ(MaxAbsDiff(got, expected), 0.0) << i;
    EXPECT_EQ(cv::countNonZero((out > 0.0f) & (in_mask == 0)), 0) << i;
  }
  EXPECT_EQ(ReadJsonFile(dir_ / "out" / "denoise.json")["mask"], MaskSettingsToJson(mask));
}

// A hand-made recording whose colour camera is the depth camera at twice the resolution
// (the "resize" registration), with an odd depth size, and masks from a folder.
TEST_F(DenoiserTest, FolderMasksAndAColourCameraAtAnotherResolution) {
  RecordingMetadata meta;
  meta.sensor = "test";
  meta.depth_camera = PinholeCamera::FromIntrinsics(45, 35, 40.0, 40.0, 22.5, 17.5);
  meta.color_camera = meta.depth_camera.Rescaled(90, 70);
  ASSERT_EQ(LqColorModeFor(meta), LqColorMode::kResize);
  const fs::path rec = dir_ / "rec";
  {
    RecordingWriter writer(rec, meta);
    for (int i = 0; i < 4; ++i) {
      cv::Mat color(70, 90, CV_8UC3, cv::Scalar(20 * i, 100, 200));
      cv::Mat depth(35, 45, CV_32FC1, cv::Scalar(1.0f + 0.25f * i));
      writer.AddFrame(0.1 * i, color, depth);
    }
    writer.Finish();
  }
  const Recording in = ReadNativeRecording(rec);
  const fs::path masks = dir_ / "masks";
  fs::create_directories(masks);
  for (size_t i = 0; i < in.NumFrames(); ++i) {
    cv::Mat mask = cv::Mat::zeros(35, 45, CV_8UC1);
    mask(cv::Rect(0, 0, 10 + 5 * static_cast<int>(i), 35)).setTo(255);
    WriteImage(masks / in.DepthPath(i).filename(), mask, false);
  }
  DenoiseOptions options;
  options.model = UntrainedModel("model");
  options.mask = "folder";
  options.mask_dir = masks;
  DenoiseRecording(in, dir_ / "out", options);
  const Recording result = ReadNativeRecording(dir_ / "out");
  for (size_t i = 0; i < in.NumFrames(); ++i) {
    const cv::Mat depth = result.ReadDepthMeters(i);
    const int width = 10 + 5 * static_cast<int>(i);
    EXPECT_EQ(cv::countNonZero(depth(cv::Rect(0, 0, width, 35))), width * 35) << i;
    EXPECT_EQ(cv::countNonZero(depth(cv::Rect(width, 0, 45 - width, 35))), 0) << i;
    EXPECT_EQ(ReadFileBytes(result.ColorPath(i)), ReadFileBytes(in.ColorPath(i)));
  }
  EXPECT_EQ(ReadJsonFile(dir_ / "out" / "denoise.json")["mask"]["mask_dir"],
            fs::absolute(masks).lexically_normal().string());

  // A missing mask: one message naming the folder and the frame, no output left.
  fs::remove(masks / in.DepthPath(2).filename());
  const std::string message =
      InputErrorMessage([&] { DenoiseRecording(in, dir_ / "out2", options); });
  EXPECT_TRUE(Contains(message, masks.string() + ": no mask for frame 2")) << message;
  EXPECT_FALSE(fs::exists(dir_ / "out2"));

  // A mask of the wrong size for the last frame: found only when that frame is read, on
  // the I/O thread while the network runs (one thread: chunks of 2 frames). The error
  // comes through and the staged output is removed.
  WriteImage(masks / in.DepthPath(2).filename(), cv::Mat::zeros(35, 45, CV_8UC1), false);
  WriteImage(masks / in.DepthPath(3).filename(), cv::Mat::zeros(20, 20, CV_8UC1), true);
  const int saved_threads = GetNumThreads();
  SetNumThreads(1);
  const std::string size_message =
      InputErrorMessage([&] { DenoiseRecording(in, dir_ / "out2", options); });
  SetNumThreads(saved_threads);
  EXPECT_TRUE(Contains(size_message, in.DepthPath(3).filename().string())) << size_message;
  EXPECT_FALSE(fs::exists(dir_ / "out2"));
  for (const auto& entry : fs::directory_iterator(dir_.path())) {
    EXPECT_FALSE(Contains(entry.path().filename().string(), "partial")) << entry.path();
  }
}

// The HQ take's colour is not registered to its depth: the network gets the colour
// resampled through the depth, the same image the dataset builder stores.
TEST_F(DenoiserTest, UnregisteredColourIsResampledLikeTheDataset) {
  const Recording hq = ReadNativeRecording(SimHq());
  ASSERT_EQ(LqColorModeFor(hq.metadata()), LqColorMode::kWarp);
  const RgbdFrame frame = hq.ReadFrame(3);
  const cv::Mat view = LqColorInDepthView(hq.metadata(), frame.color, frame.depth_m);
  ASSERT_EQ(view.size(), frame.depth_m.size());
  const GroundTruthMaker maker(hq.metadata(), hq.metadata(), Rigid3d(), GroundTruthOptions{});
  EXPECT_EQ(cv::norm(view, maker.LqColorInDepthView(frame.color, frame.depth_m), cv::NORM_INF),
            0.0);
  cv::Mat no_depth_colour;
  cv::cvtColor(view, no_depth_colour, cv::COLOR_BGR2GRAY);
  EXPECT_EQ(cv::countNonZero(no_depth_colour & (frame.depth_m == 0.0f)), 0);

  DenoiseOptions options;
  options.model = UntrainedModel("model");
  options.full_frame = true;
  DenoiseRecording(hq, dir_ / "out", options);
  const Recording result = ReadNativeRecording(dir_ / "out");
  {
    // Measured pixels come back as they were (holes come back filled).
    cv::Mat got = cv::Mat::zeros(frame.depth_m.size(), CV_32FC1);
    result.ReadDepthMeters(3).copyTo(got, frame.depth_m > 0.0f);
    EXPECT_EQ(MaxAbsDiff(got, frame.depth_m), 0.0);
  }
  EXPECT_EQ(ReadFileBytes(result.ColorPath(3)), ReadFileBytes(hq.ColorPath(3)));
}

// `pairdepth filter`'s loop: every frame through the filter, the recording's layout kept,
// the JBF guided by the colour in the depth view exactly as the dataset (and the
// evaluation's JBF) sees it.
TEST_F(DenoiserTest, FilterRecordingFiltersEveryFrameInTheRecordingsLayout) {
  const Recording hq = ReadNativeRecording(SimHq());  // colour not registered to depth
  FilterParams params;
  params.method = FilterMethod::kJointBilateral;
  params.jbf.sigma_color = 12.0;
  params.jbf.sigma_space_px = 2.0;
  const fs::path out = dir_ / "jbf";
  const DenoiseReport report = FilterRecording(hq, out, params, false);
  EXPECT_EQ(report.frames, hq.NumFrames());
  EXPECT_GT(report.frames_per_s, 0.0);
  const Recording result = ReadNativeRecording(out);
  ASSERT_EQ(result.NumFrames(), hq.NumFrames());
  EXPECT_EQ(ReadFileBytes(out / "frames.csv"), ReadFileBytes(SimHq() / "frames.csv"));
  EXPECT_EQ(RecordingMetadataToJson(result.metadata()), RecordingMetadataToJson(hq.metadata()));
  for (const size_t i : {size_t{0}, size_t{3}, hq.NumFrames() - 1}) {
    const RgbdFrame frame = hq.ReadFrame(i);
    const cv::Mat guide = LqColorInDepthView(hq.metadata(), frame.color, frame.depth_m);
    const cv::Mat expected = FilterDepth(frame.depth_m, guide, params);
    // As written: rounded to the recording's depth unit.
    EXPECT_LE(MaxAbsDiff(result.ReadDepthMeters(i), expected),
              0.5 * hq.metadata().depth_unit_m + 1e-6)
        << i;
    EXPECT_EQ(cv::countNonZero(result.ReadDepthMeters(i) > 0.0f),
              cv::countNonZero(frame.depth_m > 0.0f))
        << i;  // holes stay holes, measured pixels stay measured
    EXPECT_EQ(ReadFileBytes(result.ColorPath(i)), ReadFileBytes(hq.ColorPath(i))) << i;
    EXPECT_GT(MaxAbsDiff(result.ReadDepthMeters(i), frame.depth_m), 1e-3) << i;  // it filtered
  }
  const Json provenance = ReadJsonFile(out / "filter.json");
  EXPECT_EQ(provenance["format"], "pairdepth-filter");
  EXPECT_EQ(provenance["params"], FilterParamsToJson(params));
  EXPECT_EQ(provenance["frames"], hq.NumFrames());
  EXPECT_FALSE(provenance.contains("mask"));
  const std::string message = InputErrorMessage([&] { FilterRecording(hq, out, params, false); });
  EXPECT_TRUE(Contains(message, "already exists; pass --force")) << message;
  EXPECT_EQ(FilterRecording(hq, out, params, true).frames, hq.NumFrames());
}

}  // namespace
}  // namespace pairdepth
