// Streaming inference with a stack (U then L): frame by frame it equals the networks run
// by hand with one carried state, the state resets after a gap, memory stays flat, the
// recording path writes what Next() returns, and stacks that do not belong together or
// lack L are refused with the file named.

#include "pairdepth/infer/temporal_denoiser.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include "pairdepth/dataset/lq_view.h"
#include "pairdepth/io/recording.h"
#include "pairdepth/nn/model_io.h"
#include "pairdepth/nn/temporal_unet.h"
#include "pairdepth/sim/simulator.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/logging.h"
#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

namespace fs = std::filesystem;

class TemporalDenoiserTest : public ::testing::Test {
 protected:
  void SetUp() override {
    torch::set_num_threads(1);
    InitTestProcess();
    torch::manual_seed(0);
    cv::RNG rng(5);
    for (int t = 0; t < 6; ++t) {
      cv::Mat color(29, 41, CV_8UC3), depth(29, 41, CV_32FC1);
      rng.fill(color, cv::RNG::UNIFORM, 0, 256);
      rng.fill(depth, cv::RNG::UNIFORM, 0.8, 2.5);
      depth(cv::Rect(3, 4, 5, 3)).setTo(0.0f);
      colors_.push_back(color);
      depths_.push_back(depth);
    }
    mask_ = cv::Mat::zeros(29, 41, CV_8UC1);
    mask_(cv::Rect(5, 0, 30, 29)).setTo(255);
  }

  // A stack of a (perturbed) UNet and a perturbed L that belong together.
  fs::path MakeStack(const std::string& name, double max_step_gap_s = 0.1,
                     double median_sample_interval_s = 1.0 / 30) {
    const fs::path stack = dir_.path() / name;
    UNetOptions uo;
    uo.width = 2;
    uo.levels = 2;
    UNet u(uo);
    TemporalUNetOptions lo;
    lo.width = 3;
    lo.levels = 2;
    TemporalUNet l(lo);
    {
      torch::NoGradGuard no_grad;
      for (auto& p : u->parameters()) p.add_(0.02 * torch::randn_like(p));
      for (auto& p : l->parameters()) p.add_(0.05 * torch::randn_like(p));
    }
    const ModelInfo ui = SaveModel(stack / "U", u, Json::object(), Json::object(), false);
    SaveTemporalModel(stack / "L", l,
                      Json{{"stack", {{"U_fnv1a64", ui.weights_fnv1a64}}},
                           {"max_step_gap_s", max_step_gap_s},
                           {"median_sample_interval_s", median_sample_interval_s}},
                      Json::object(), false);
    return stack;
  }

  ScopedTempDir dir_;
  std::vector<cv::Mat> colors_, depths_;
  cv::Mat mask_;
};

TEST_F(TemporalDenoiserTest, StreamEqualsTheNetworksRunByHandWithOneState) {
  const fs::path stack = MakeStack("s");
  TemporalDenoiserOptions o;
  o.denoiser.channels_last = false;
  TemporalDenoiser denoiser(stack, o);
  EXPECT_DOUBLE_EQ(denoiser.reset_gap_s(), 0.1);
  LoadedModel u = LoadModel(stack / "U");
  LoadedTemporalModel l = LoadTemporalModel(stack / "L");
  TemporalState state;
  size_t bytes = 0;
  for (int t = 0; t < 6; ++t) {
    cv::Mat first;
    const cv::Mat out =
        denoiser.Next(colors_[t], depths_[t], mask_, 0.033 * t, /*apply_mask=*/true, &first);
    torch::NoGradGuard no_grad;
    TemporalInput in;
    in.frame = UNetInputFromMats(colors_[t], depths_[t], mask_);
    in.first_level_m = u.model->forward(in.frame).clamp_min(0.0);
    const torch::Tensor ref = l.model->forward(in, &state) * in.frame.mask;
    EXPECT_LT(cv::norm(out, DepthTensorToMat(ref), cv::NORM_INF), 1e-5) << "frame " << t;
    EXPECT_LT(cv::norm(first, DepthTensorToMat(in.first_level_m * in.frame.mask), cv::NORM_INF),
              1e-5);
    // Zero outside the mask, and L is not the identity here.
    EXPECT_EQ(cv::countNonZero(out.colRange(0, 5)), 0);
    EXPECT_GT(cv::norm(out, first, cv::NORM_INF), 1e-4);
    if (t == 0) bytes = denoiser.StateBytes();
    EXPECT_EQ(denoiser.StateBytes(), bytes);  // flat memory
  }
  EXPECT_GT(bytes, 0u);
  EXPECT_EQ(denoiser.streams(), 1u);
  EXPECT_EQ(denoiser.frames_in_stream(), 6u);
}

TEST_F(TemporalDenoiserTest, StateResetsAfterAGapAndWhenTimeGoesBack) {
  const fs::path stack = MakeStack("s", 0.05);
  TemporalDenoiser carried(stack), fresh(stack);
  for (int t = 0; t < 3; ++t) carried.Next(colors_[t], depths_[t], mask_, 0.033 * t, true);
  // 0.2 s after the last frame: over the 50 ms gap, so a new stream.
  const cv::Mat after_gap = carried.Next(colors_[3], depths_[3], mask_, 0.266, true);
  EXPECT_EQ(carried.streams(), 2u);
  EXPECT_EQ(carried.frames_in_stream(), 1u);
  const cv::Mat alone = fresh.Next(colors_[3], depths_[3], mask_, 5.0, true);
  EXPECT_LT(cv::norm(after_gap, alone, cv::NORM_INF), 1e-6);
  // The next frame within the gap carries on; a frame earlier in time starts over.
  carried.Next(colors_[4], depths_[4], mask_, 0.299, true);
  EXPECT_EQ(carried.streams(), 2u);
  carried.Next(colors_[5], depths_[5], mask_, 0.1, true);
  EXPECT_EQ(carried.streams(), 3u);
  // A forced reset gap of 1 s keeps the 0.2 s jump inside one stream.
  TemporalDenoiserOptions o;
  o.reset_gap_s = 1.0;
  TemporalDenoiser patient(stack, o);
  for (int t = 0; t < 3; ++t) patient.Next(colors_[t], depths_[t], mask_, 0.033 * t, true);
  const cv::Mat kept = patient.Next(colors_[3], depths_[3], mask_, 0.266, true);
  EXPECT_EQ(patient.streams(), 1u);
  EXPECT_GT(cv::norm(kept, alone, cv::NORM_INF), 1e-5);
}

TEST_F(TemporalDenoiserTest, RecordingIsStreamedInOrder) {
  SimulateOptions sim;
  sim.preset = "tiny";
  sim.seconds = 0.4;
  sim.seed = 4;
  Simulate(dir_.path() / "sim", sim);
  const Recording rec = ReadNativeRecording(dir_.path() / "sim" / "seq000" / "lq");
  ASSERT_GE(rec.NumFrames(), 4u);
  const fs::path stack = MakeStack("s");
  TemporalDenoiser denoiser(stack);
  DenoiseOptions options;
  options.mask = "none";
  const DenoiseReport report =
      DenoiseRecordingTemporal(denoiser, rec, dir_.path() / "out", options);
  EXPECT_EQ(report.frames, rec.NumFrames());
  const Recording out = ReadNativeRecording(dir_.path() / "out");
  ASSERT_EQ(out.NumFrames(), rec.NumFrames());
  // Frame by frame through a fresh denoiser gives the written depth (to the depth unit).
  TemporalDenoiser again(stack);
  const LqColorRegistration view(rec.metadata());
  for (size_t i = 0; i < rec.NumFrames(); ++i) {
    const RgbdFrame f = rec.ReadFrame(i);
    const cv::Mat expected =
        again.Next(view.InDepthView(f.color, f.depth_m), f.depth_m, cv::Mat(), f.timestamp_s, true);
    const cv::Mat written = out.ReadFrame(i).depth_m;
    EXPECT_LE(cv::norm(written, expected, cv::NORM_INF), rec.metadata().depth_unit_m * 0.51)
        << "frame " << i;
  }
  const Json record = ReadJsonFile(dir_.path() / "out" / "denoise.json");
  EXPECT_EQ(record["temporal"], true);
  EXPECT_EQ(record["streams"], 1);
  EXPECT_EQ(record["model"]["L"]["weights_fnv1a64"],
            ReadTemporalModelInfo(stack / "L").weights_fnv1a64);
  // The simulator's LQ runs at about 30 fps, as L "trained".
  EXPECT_NEAR(record["sample_interval_s"]["trained"].get<double>(), 1.0 / 30, 1e-9);
  EXPECT_NEAR(record["sample_interval_s"]["recording"].get<double>(), 1.0 / 30, 0.002);
}

TEST(TemporalRateWarning, WarnsOnlyWhenTheFrameRateIsFarFromLsTraining) {
  EXPECT_EQ(TemporalRateWarning(1.0 / 30, 1.0 / 30), "");
  EXPECT_EQ(TemporalRateWarning(1.0 / 30, 1.0 / 25), "");  // 1.2 x
  EXPECT_EQ(TemporalRateWarning(0.0, 1.0 / 30), "");       // an L that does not say
  EXPECT_EQ(TemporalRateWarning(1.0 / 30, 0.0), "");       // a one-frame recording
  // Trained with --frame-stride 2, fed every frame: the message says so and what to do.
  const std::string faster = TemporalRateWarning(2.0 / 30, 1.0 / 30);
  EXPECT_NE(faster.find("66.7 ms apart"), std::string::npos) << faster;
  EXPECT_NE(faster.find("33.3 ms apart"), std::string::npos) << faster;
  EXPECT_NE(faster.find("--frame-stride 1"), std::string::npos) << faster;
  const std::string slower = TemporalRateWarning(1.0 / 30, 1.0 / 15);
  EXPECT_NE(slower.find("more motion"), std::string::npos) << slower;
}

TEST_F(TemporalDenoiserTest, RefusesStacksThatDoNotBelongTogether) {
  const fs::path stack = MakeStack("s");
  // Another U in place of the one L was trained beside.
  UNet other(UNetOptions{});
  SaveModel(stack / "U", other, Json::object(), Json::object(), true);
  const std::string mismatch = InputErrorMessage([&] { TemporalDenoiser d(stack); });
  EXPECT_NE(mismatch.find((stack / "L" / "model.json").string()), std::string::npos) << mismatch;
  EXPECT_NE(mismatch.find("retrain L"), std::string::npos) << mismatch;
  // No L at all.
  fs::remove_all(stack / "L");
  const std::string no_l = InputErrorMessage([&] { TemporalDenoiser d(stack); });
  EXPECT_NE(no_l.find("L/model.json"), std::string::npos) << no_l;
  // A single-frame Denoiser takes the stack folder for its U.
  EXPECT_TRUE(IsStackFolder(stack));
  const Denoiser single(stack);
  EXPECT_EQ(single.model_folder(), stack / "U");
}

}  // namespace
}  // namespace pairdepth
