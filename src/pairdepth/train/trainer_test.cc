// The trainer on a small simulated dataset (two 1 s default takes): it learns, writes a complete
// model folder, and a run stopped part-way and resumed ends with the same bytes as an uninterrupted
// one.

#include "pairdepth/train/trainer.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>

#include "pairdepth/alignment/alignment.h"
#include "pairdepth/dataset/dataset.h"
#include "pairdepth/dataset/depth_correction.h"
#include "pairdepth/dataset/torch_dataset.h"
#include "pairdepth/nn/model_io.h"
#include "pairdepth/nn/unet.h"
#include "pairdepth/sim/simulator.h"
#include "pairdepth/train/test_dataset.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/logging.h"
#include "pairdepth/util/testing.h"

namespace fs = std::filesystem;

namespace pairdepth {
namespace {

class TrainerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    InitTestProcess();
    torch::set_num_threads(1);
    dir_ = new ScopedTempDir();
    BuildSimulatedTestDataset(dir_->path(), 2, 1.0, 2, 1);
  }
  static void TearDownTestSuite() { delete dir_; }

  // Every sample of the test dataset, decoded.
  static SampleStore AllSamples(const DatasetManifest& manifest) {
    std::vector<const DatasetSample*> samples;
    for (const DatasetSample& s : manifest.samples) samples.push_back(&s);
    return SampleStore(Dataset(), &manifest, samples, 1ull << 30);
  }

  static TrainOptions Small() {
    TrainOptions o;
    o.architecture.width = 4;
    o.architecture.levels = 2;
    o.crop = 48;
    o.batch = 4;
    o.steps = 12;
    o.steps_per_epoch = 4;
    o.checkpoint_every = 2;
    o.val_frames = 4;
    o.learning_rate = 3e-3;
    return o;
  }
  static fs::path Dataset() { return dir_->path() / "ds"; }
  static ScopedTempDir* dir_;
};
ScopedTempDir* TrainerTest::dir_ = nullptr;

TEST_F(TrainerTest, LearnsAndWritesACompleteModelFolder) {
  TrainOptions o = Small();
  o.steps = 240;
  o.steps_per_epoch = 40;
  o.learning_rate = 3e-3;
  o.checkpoint_every = 50;
  // The demo's recipe: warmed up, then annealed.
  o.lr_schedule = "cosine";
  o.warmup_steps = 40;
  const fs::path out = dir_->path() / "model";
  const TrainReport r = TrainUNet(Dataset(), out, o);
  ASSERT_TRUE(r.complete);
  ASSERT_EQ(r.log.size(), 6u);
  // The residual UNet starts as the identity on hole-filled depth: its first epoch's
  // validation is about the filled LQ error, and it learns away from it (measured 28.5 ->
  // 25.2 mm over 240 steps; the train L1 of 40 steps of 4 crops is too noisy to judge by).
  EXPECT_LT(r.best_val_rmse_mm, 0.95 * r.log.front().val_rmse_mm)
      << r.log.front().val_rmse_mm << " -> " << r.best_val_rmse_mm;
  EXPECT_TRUE(NotLearningWarning(r.log, r.best_val_rmse_mm).empty());
  EXPECT_GT(r.best_val_rmse_mm, 0.0);
  EXPECT_TRUE(fs::is_regular_file(out / "model.json"));
  EXPECT_TRUE(fs::is_regular_file(out / "weights.pt"));
  EXPECT_TRUE(fs::is_regular_file(out / "loss.png"));
  EXPECT_FALSE(fs::exists(out / "checkpoint"));
  EXPECT_FALSE(fs::exists(dir_->path() / "model.partial"));
  const std::string csv = ReadTextFile(out / "training_log.csv");
  EXPECT_EQ(csv.substr(0, csv.find('\n')), "epoch,step,train_l1_m,val_rmse_mm,val_mae_mm,lr");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 7);
  const ModelInfo info = ReadModelInfo(out);
  EXPECT_EQ(info.architecture.width, 4);
  EXPECT_EQ(info.training["mask"]["source"], "folder");
  EXPECT_EQ(info.training["sequences"].size(), 2u);  // P1 and P2 of two sequences
  EXPECT_NEAR(info.metrics["val_rmse_mm"].get<double>(), r.best_val_rmse_mm, 1e-9);
  // The input normalisation comes from the data (the tiny room: about 2 m away).
  EXPECT_GT(info.normalization.depth_offset_m, 1.0);
  EXPECT_LT(info.normalization.depth_offset_m, 4.0);

  EXPECT_TRUE(Contains(InputErrorMessage([&] { TrainUNet(Dataset(), out, o); }),
                       "already exists; pass --force"));
}

// The LQ sensor's static distortion (dataset/depth_correction.h) is fitted from the training
// pairs before the first step, kept with the weights, and corrects the LQ depth the way the
// CPU reference does. The simulated sensor reads every disparity 0.03 px too large (f 594
// px, b 2 cm: 1/z off by 0.0025 1/m) and has a static low-frequency pattern.
TEST_F(TrainerTest, FitsTheSensorsStaticDepthDistortionFromTheTrainingPairs) {
  TrainOptions o = Small();
  o.steps = 2;
  EXPECT_EQ(o.depth_correction_cell_px, 16);  // on by default
  const fs::path out = dir_->path() / "model-corrected";
  ASSERT_TRUE(TrainUNet(Dataset(), out, o).complete);
  const LoadedModel loaded = LoadModel(out);
  const ModelInfo& info = loaded.info;
  EXPECT_EQ(info.architecture.depth_correction_cols, 40);  // 640 x 480 in 16 px cells
  EXPECT_EQ(info.architecture.depth_correction_rows, 30);
  const Json& fit = info.training["depth_correction"];
  ASSERT_TRUE(fit.is_object()) << info.training.dump();
  EXPECT_NEAR(fit["global_offset_per_m"].get<double>(), -0.0025, 0.001) << fit.dump();  // -0.00184
  EXPECT_GT(fit["rms_change_mm_at_2m"].get<double>(), 3.0) << fit.dump();

  // The model's field equals the CPU reference's.
  DepthCorrection cpu;
  const torch::Tensor grid = loaded.model->depth_correction().contiguous();
  cpu.inverse_offset_per_m =
      cv::Mat(30, 40, CV_32FC1, const_cast<float*>(grid.data_ptr<float>())).clone();
  const DatasetManifest manifest = ReadManifest(Dataset());
  const SampleImages images = LoadSample(Dataset(), manifest, manifest.samples.back());
  const cv::Mat expected = ApplyDepthCorrection(images.lq_depth_m, cpu);
  const UNetInput input = UNetInputFromMats(images.lq_color, images.lq_depth_m, images.mask);
  const torch::Tensor xy = MeshGrid(480, 640, 480, 640);
  const cv::Mat got = DepthTensorToMat(CorrectDepth(input.depth_m, grid, xy));
  EXPECT_LT(cv::norm(got, expected, cv::NORM_INF), 1e-5);

  // And it takes the systematic part out of the LQ error on a validation frame (the end of
  // a take, not fitted on).
  double raw2 = 0, fixed2 = 0;
  for (int y = 0; y < 480; ++y) {
    for (int x = 0; x < 640; ++x) {
      const float t = images.target_depth_m.at<float>(y, x), z = images.lq_depth_m.at<float>(y, x);
      if (!(t > 0) || !(z > 0) || std::abs(t - z) > 0.2) continue;
      raw2 += std::pow(z - t, 2);
      fixed2 += std::pow(expected.at<float>(y, x) - t, 2);
    }
  }
  EXPECT_LT(std::sqrt(fixed2 / raw2), 0.97) << std::sqrt(fixed2 / raw2);  // measured 0.930

  // --depth-correction-cell 0: none, and model.json says nothing of one.
  o.depth_correction_cell_px = 0;
  ASSERT_TRUE(TrainUNet(Dataset(), dir_->path() / "model-plain", o).complete);
  const ModelInfo plain = ReadModelInfo(dir_->path() / "model-plain");
  EXPECT_FALSE(plain.architecture.has_depth_correction());
  EXPECT_FALSE(plain.training.contains("depth_correction"));
  EXPECT_FALSE(ReadJsonFile(dir_->path() / "model-plain" / "model.json")["architecture"].contains(
      "depth_correction"));
}

TEST_F(TrainerTest, ResumedRunEqualsAnUninterruptedOne) {
  const fs::path a = dir_->path() / "a", b = dir_->path() / "b";
  TrainUNet(Dataset(), a, Small());

  TrainOptions stopped = Small();
  stopped.stop_after_step = [](int step) { return step == 7; };  // last checkpoint: step 6
  const TrainReport first = TrainUNet(Dataset(), b, stopped);
  EXPECT_FALSE(first.complete);
  EXPECT_FALSE(fs::exists(b));
  EXPECT_TRUE(Contains(InputErrorMessage([&] { TrainUNet(Dataset(), b, Small()); }),
                       "pass --resume to continue it"));
  TrainOptions resume = Small();
  resume.resume = true;
  const TrainReport second = TrainUNet(Dataset(), b, resume);
  ASSERT_TRUE(second.complete);
  EXPECT_EQ(ReadTextFile(a / "weights.pt"), ReadTextFile(b / "weights.pt"));
  EXPECT_EQ(ReadTextFile(a / "training_log.csv"), ReadTextFile(b / "training_log.csv"));

  // Resuming with other options is refused.
  TrainOptions other = Small();
  other.stop_after_step = [](int step) { return step == 3; };
  TrainUNet(Dataset(), dir_->path() / "c", other);
  other.stop_after_step = nullptr;
  other.resume = true;
  other.learning_rate = 1e-2;
  EXPECT_TRUE(Contains(InputErrorMessage([&] { TrainUNet(Dataset(), dir_->path() / "c", other); }),
                       "is a run with another dataset or options"));
}

// --lr-schedule cosine: the rate of the step that ends each epoch is half a cosine from
// --lr to --min-lr over the run, with no plateau reductions; resumed, the same weights.
TEST_F(TrainerTest, CosineScheduleFollowsTheStepsAndResumesExactly) {
  TrainOptions o = Small();
  o.lr_schedule = "cosine";
  o.min_learning_rate = 1e-4;
  const fs::path a = dir_->path() / "cos-a", b = dir_->path() / "cos-b";
  const TrainReport r = TrainUNet(Dataset(), a, o);
  ASSERT_EQ(r.log.size(), 3u);
  for (const EpochLog& e : r.log) {
    // The rate set before step e.step (0-based step e.step - 1).
    const double expected =
        o.min_learning_rate + (o.learning_rate - o.min_learning_rate) * 0.5 *
                                  (1.0 + std::cos(M_PI * (e.step - 1) / o.steps));
    EXPECT_NEAR(e.learning_rate, expected, 1e-12) << "epoch " << e.epoch;
  }
  EXPECT_LT(r.log.back().learning_rate, 0.05 * o.learning_rate);
  EXPECT_EQ(o.ToJson()["lr_schedule"], "cosine");
  EXPECT_FALSE(Small().ToJson().contains("lr_schedule"));  // the default keeps old keys

  TrainOptions stopped = o;
  stopped.stop_after_step = [](int step) { return step == 7; };
  TrainUNet(Dataset(), b, stopped);
  TrainOptions resume = o;
  resume.resume = true;
  ASSERT_TRUE(TrainUNet(Dataset(), b, resume).complete);
  EXPECT_EQ(ReadTextFile(a / "weights.pt"), ReadTextFile(b / "weights.pt"));

  // --warmup-steps: linear up to --lr, then the schedule (here the plateau one).
  TrainOptions warm = Small();
  warm.warmup_steps = 6;
  const TrainReport w = TrainUNet(Dataset(), dir_->path() / "warm", warm);
  ASSERT_EQ(w.log.size(), 3u);
  EXPECT_NEAR(w.log[0].learning_rate, warm.learning_rate * 4 / 6, 1e-12);  // step 4 of 6
  EXPECT_NEAR(w.log[1].learning_rate, warm.learning_rate, 1e-12);
  EXPECT_EQ(warm.ToJson()["warmup_steps"], 6);

  TrainOptions bad = Small();
  bad.lr_schedule = "step";
  EXPECT_TRUE(Contains(InputErrorMessage([&] { bad.Check(); }), "--lr-schedule 'step'"));
}

// A run whose validation never moves from its start is named (demo seed 3's log: 10.78 mm
// in the first epoch, 10.70 mm at best after 1800 steps); one that learns is not.
// Crops are flipped unless turned off (a sensor whose errors are one-sided: projector
// shadows, fixed-pattern error at fixed pixels the meshgrid locates).
TEST_F(TrainerTest, CropsAreFlippedUnlessTurnedOff) {
  EXPECT_TRUE(TrainOptions().flip);
  EXPECT_FALSE(TrainOptions().ToJson().contains("flip"));  // as models made before the option
  TrainOptions unflipped;
  unflipped.flip = false;
  EXPECT_EQ(unflipped.ToJson()["flip"], false);

  const DatasetManifest manifest = ReadManifest(Dataset());
  const SampleStore store = AllSamples(manifest);
  CropOptions options;
  options.crop = 32;
  options.batch = 16;
  EXPECT_TRUE(options.flip);
  CropSampler mirrored(&store, options, 5);
  size_t flipped = 0, total = 0;
  for (int k = 0; k < 4; ++k) {
    for (const bool f : mirrored.Next().flipped) {
      flipped += f ? 1 : 0;
      ++total;
    }
  }
  EXPECT_GT(flipped, total / 4);  // about half: 1/2 each
  EXPECT_LT(flipped, 3 * total / 4);
  options.flip = false;
  CropSampler plain(&store, options, 5);
  for (int k = 0; k < 4; ++k) {
    for (const bool f : plain.Next().flipped) EXPECT_FALSE(f);
  }
}

// Colour jitter scales each crop's channels by one gain each (a brightness and a white
// balance), within its bounds, and leaves depth alone; off, it draws nothing and is not in
// the model's record.
TEST_F(TrainerTest, ColorJitterScalesEachCropsChannels) {
  EXPECT_FALSE(TrainOptions().ToJson().contains("color_jitter"));
  TrainOptions jittered_options;
  jittered_options.color_jitter = 0.3;
  EXPECT_DOUBLE_EQ(jittered_options.ToJson()["color_jitter"].get<double>(), 0.3);
  jittered_options.color_jitter = 1.5;
  EXPECT_TRUE(Contains(InputErrorMessage([&] { jittered_options.Check(); }), "--color-jitter"));

  const DatasetManifest manifest = ReadManifest(Dataset());
  const SampleStore store = AllSamples(manifest);
  CropOptions options;
  options.crop = 32;
  options.batch = 1;
  options.flip = false;
  CropSampler plain(&store, options, 9);
  options.color_jitter = 0.3;
  CropSampler jittered(&store, options, 9);
  const CropBatch a = plain.Next(), b = jittered.Next();  // same crop: positions come first
  ASSERT_EQ(a.y0, b.y0);
  ASSERT_EQ(a.x0, b.x0);
  EXPECT_TRUE(torch::equal(a.depth_m, b.depth_m));
  const float bound = std::exp(1.5f * 0.3f) * 1.0001f;
  bool some_gain_differs = false;
  for (int c = 0; c < 3; ++c) {
    const torch::Tensor x = a.color[0][c], y = b.color[0][c];
    const torch::Tensor usable = x.gt(0.05) & y.lt(0.99);  // not clamped, not near black
    ASSERT_GT(usable.sum().item<int64_t>(), 10);
    const torch::Tensor ratio = y.masked_select(usable) / x.masked_select(usable);
    const float gain = ratio.mean().item<float>();
    EXPECT_LT((ratio - gain).abs().max().item<float>(), 1e-4f) << "channel " << c;
    EXPECT_LE(gain, bound);
    EXPECT_GE(gain, 1.0f / bound);
    some_gain_differs |= std::abs(gain - 1.0f) > 1e-3f;
  }
  EXPECT_TRUE(some_gain_differs);
}

TEST(NotLearningWarning, NamesARunThatStayedAtItsStart) {
  auto log = [](std::vector<double> val) {
    std::vector<EpochLog> out;
    for (size_t k = 0; k < val.size(); ++k) {
      EpochLog e;
      e.epoch = static_cast<int>(k) + 1;
      e.step = 50 * e.epoch;
      e.val_rmse_mm = val[k];
      out.push_back(e);
    }
    return out;
  };
  const std::string stuck = NotLearningWarning(log({10.78, 10.84, 10.79, 10.70}), 10.70);
  EXPECT_TRUE(Contains(stuck, "did not learn")) << stuck;
  EXPECT_TRUE(Contains(stuck, "10.70 mm")) << stuck;
  EXPECT_TRUE(Contains(stuck, "--warmup-steps")) << stuck;
  EXPECT_EQ(NotLearningWarning(log({9.70, 6.16, 4.92}), 4.92), "");
  EXPECT_EQ(NotLearningWarning(log({9.70, 9.69}), 9.69), "");  // too short to say
}

TEST_F(TrainerTest, BadInputFailsClearly) {
  TrainOptions o = Small();
  o.folds = {Fold::kTest};
  EXPECT_TRUE(Contains(InputErrorMessage([&] { TrainUNet(Dataset(), dir_->path() / "x", o); }),
                       "Ptest is the test fold"));
  EXPECT_TRUE(Contains(
      InputErrorMessage([&] { TrainUNet(dir_->path() / "nothing", dir_->path() / "x", Small()); }),
      "manifest.json: not found"));
  o = Small();
  o.device = "tpu";
  EXPECT_TRUE(Contains(InputErrorMessage([&] { TrainUNet(Dataset(), dir_->path() / "x", o); }),
                       "expected cpu or cuda"));
  EXPECT_FALSE(fs::exists(dir_->path() / "x"));
}

}  // namespace
}  // namespace pairdepth
