#include "pairdepth/nn/temporal_unet.h"

#include <gtest/gtest.h>

#include "pairdepth/nn/model_io.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

namespace fs = std::filesystem;

class TemporalUNetTest : public ::testing::Test {
 protected:
  void SetUp() override {
    torch::set_num_threads(1);
    torch::manual_seed(0);
  }
};

TemporalInput RandomFrame(int64_t n, int64_t h, int64_t w) {
  TemporalInput in;
  in.frame.color = torch::rand({n, 3, h, w});
  in.frame.depth_m = (1.0 + 2.0 * torch::rand({n, 1, h, w})) * torch::rand({n, 1, h, w}).gt(0.1);
  in.frame.mask = torch::rand({n, 1, h, w}).gt(0.3).to(torch::kFloat32);
  in.first_level_m = 1.0 + 2.0 * torch::rand({n, 1, h, w});
  return in;
}

// Batch element b of a frame, as a batch of one.
TemporalInput Row(const TemporalInput& in, int64_t b) {
  TemporalInput one;
  one.frame.color = in.frame.color.slice(0, b, b + 1);
  one.frame.depth_m = in.frame.depth_m.slice(0, b, b + 1);
  one.frame.mask = in.frame.mask.slice(0, b, b + 1);
  one.first_level_m = in.first_level_m.slice(0, b, b + 1);
  return one;
}

// Moves the head off its zero start and shakes every weight, so the network's output
// depends on its state.
void Perturb(TemporalUNet& model) {
  torch::NoGradGuard no_grad;
  for (auto& p : model->parameters()) p.add_(0.05 * torch::randn_like(p));
}

// A width-4, 2-level L with perturbed weights in eval mode: small, and its output depends
// on its state.
TemporalUNet SmallStatefulModel() {
  TemporalUNetOptions o;
  o.width = 4;
  o.levels = 2;
  TemporalUNet model(o);
  Perturb(model);
  model->eval();
  return model;
}

TEST_F(TemporalUNetTest, CellOutputAndStateShapes) {
  ConvLstmCell cell(5, 7);
  const torch::Tensor x = torch::rand({2, 5, 9, 11});
  const ConvLstmState s1 = cell->forward(x, {});
  EXPECT_EQ(s1.h.sizes(), torch::IntArrayRef({2, 7, 9, 11}));
  EXPECT_EQ(s1.c.sizes(), torch::IntArrayRef({2, 7, 9, 11}));
  // h = o·tanh(c) lies in (-1, 1).
  EXPECT_LT(s1.h.abs().max().item<float>(), 1.0f);
  const ConvLstmState s2 = cell->forward(x, s1);
  EXPECT_EQ(s2.h.sizes(), s1.h.sizes());
  EXPECT_FALSE(torch::allclose(s2.c, s1.c));  // the state carries over
  // The forget gate's bias starts at 1, the others at 0.
  const torch::Tensor bias = cell->gates->bias;
  EXPECT_TRUE(torch::equal(bias.slice(0, 7, 14), torch::ones({7})));
  EXPECT_EQ(bias.slice(0, 0, 7).abs().sum().item<float>(), 0.0f);
  EXPECT_EQ(cell->gates->weight.sizes(), torch::IntArrayRef({28, 12, 3, 3}));
  EXPECT_THROW(cell->forward(torch::rand({2, 5, 8, 11}), s1), CheckError);
}

TEST_F(TemporalUNetTest, NetworkStateHasOneCellPerStageAtPaddedSize) {
  TemporalUNetOptions o;
  o.width = 4;
  o.levels = 3;
  TemporalUNet model(o);
  TemporalState state;
  const torch::Tensor out = model->forward(RandomFrame(1, 37, 53), &state);
  EXPECT_EQ(out.sizes(), torch::IntArrayRef({1, 1, 37, 53}));
  ASSERT_EQ(state.cells.size(), 7u);  // 4 encoder levels + 3 decoder levels
  EXPECT_EQ(state.height, 40);
  EXPECT_EQ(state.width, 56);
  for (int l = 0; l <= 3; ++l) {
    EXPECT_EQ(state.cells[l].h.sizes(), torch::IntArrayRef({1, 4 << l, 40 >> l, 56 >> l})) << l;
  }
  for (int l = 2; l >= 0; --l) {
    EXPECT_EQ(state.cells[4 + (2 - l)].c.sizes(), torch::IntArrayRef({1, 4 << l, 40 >> l, 56 >> l}))
        << l;
  }
  // Memory stays flat: the state of frame 50 is as big as that of frame 1.
  const size_t bytes = state.Bytes();
  {
    torch::NoGradGuard no_grad;
    for (int t = 0; t < 50; ++t) model->forward(RandomFrame(1, 37, 53), &state);
  }
  EXPECT_EQ(state.Bytes(), bytes);
  // Another frame size starts a fresh state of that size.
  model->forward(RandomFrame(1, 16, 16), &state);
  EXPECT_EQ(state.height, 16);
  EXPECT_EQ(state.cells[0].h.size(3), 16);
}

TEST_F(TemporalUNetTest, UntrainedModelReturnsTheFirstLevelPrediction) {
  TemporalUNet model(TemporalUNetOptions{});
  TemporalState state;
  for (int t = 0; t < 3; ++t) {
    const TemporalInput in = RandomFrame(2, 24, 20);
    EXPECT_TRUE(torch::allclose(model->forward(in, &state), in.first_level_m, 0.0, 1e-6));
  }
}

TEST_F(TemporalUNetTest, StreamingEqualsTheWindowForwardAndUsesThePast) {
  TemporalUNet model = SmallStatefulModel();
  std::vector<TemporalInput> window;
  for (int t = 0; t < 4; ++t) window.push_back(RandomFrame(2, 21, 30));
  torch::NoGradGuard no_grad;
  const std::vector<torch::Tensor> batched = model->ForwardWindow(window);
  ASSERT_EQ(batched.size(), 4u);
  // Frame by frame, one window element at a time and each batch element on its own.
  for (int64_t b = 0; b < 2; ++b) {
    TemporalState state;
    for (int t = 0; t < 4; ++t) {
      const torch::Tensor streamed = model->forward(Row(window[t], b), &state);
      const double diff = (streamed - batched[t].slice(0, b, b + 1)).abs().max().item<double>();
      EXPECT_LT(diff, 1e-5) << "batch " << b << " step " << t;
    }
  }
  // The past matters: a different first frame changes the last frame's output, and a
  // reset state gives another output than the carried one.
  std::vector<TemporalInput> other = window;
  other[0] = RandomFrame(2, 21, 30);
  const torch::Tensor changed = model->ForwardWindow(other)[3];
  EXPECT_GT((changed - batched[3]).abs().max().item<double>(), 1e-4);
  TemporalState fresh;
  const torch::Tensor alone = model->forward(window[3], &fresh);
  EXPECT_GT((alone - batched[3]).abs().max().item<double>(), 1e-4);
}

// Training streams restart one row at a time (train/temporal_trainer.cc): a reset row must
// go on exactly as a fresh state would, and the other rows exactly as if nothing happened.
TEST_F(TemporalUNetTest, ResetRowsRestartsOnlyThoseRows) {
  TemporalUNet model = SmallStatefulModel();
  torch::NoGradGuard no_grad;
  std::vector<TemporalInput> frames;
  for (int t = 0; t < 4; ++t) frames.push_back(RandomFrame(2, 19, 27));
  TemporalState both, row0;
  for (int t = 0; t < 3; ++t) {
    model->forward(frames[t], &both);
    model->forward(Row(frames[t], 0), &row0);
  }
  both.ResetRows({false, true});
  const torch::Tensor out = model->forward(frames[3], &both);
  TemporalState fresh;
  const torch::Tensor kept = model->forward(Row(frames[3], 0), &row0);
  const torch::Tensor restarted = model->forward(Row(frames[3], 1), &fresh);
  EXPECT_LT((out.slice(0, 0, 1) - kept).abs().max().item<double>(), 1e-5);
  EXPECT_LT((out.slice(0, 1, 2) - restarted).abs().max().item<double>(), 1e-5);
  // Without the reset, row 1 would have remembered its past.
  TemporalState carried;
  for (int t = 0; t < 3; ++t) model->forward(Row(frames[t], 1), &carried);
  EXPECT_GT((model->forward(Row(frames[3], 1), &carried) - restarted).abs().max().item<double>(),
            1e-4);
  EXPECT_THROW(both.ResetRows({true}), InputError);
  TemporalState empty;
  EXPECT_NO_THROW(empty.ResetRows({true, false, true}));
}

TEST_F(TemporalUNetTest, GradientsReachEveryFrameOfTheWindow) {
  TemporalUNetOptions o;
  o.width = 3;
  o.levels = 2;
  TemporalUNet model(o);
  Perturb(model);
  std::vector<TemporalInput> window;
  for (int t = 0; t < 4; ++t) {
    window.push_back(RandomFrame(1, 16, 16));
    window.back().frame.color.requires_grad_(true);
  }
  // A loss on the last step alone back-propagates through the state to the first frame.
  model->ForwardWindow(window)[3].sum().backward();
  for (int t = 0; t < 3; ++t) {
    ASSERT_TRUE(window[t].frame.color.grad().defined()) << t;
    EXPECT_GT(window[t].frame.color.grad().abs().sum().item<double>(), 0.0) << t;
  }
}

// Channels 9-10: the first-level prediction's change since the previous frame and the
// previous output's lag behind it, in units of 5 cm, clipped, 0 without a previous frame.
TEST_F(TemporalUNetTest, PreviousFrameChannelsAreTheChangesInFiveCentimetreUnits) {
  TemporalUNetOptions o;
  o.width = 3;
  o.levels = 2;
  EXPECT_EQ(o.InputChannels(), 11);
  TemporalUNet model(o);
  Perturb(model);
  model->eval();
  torch::NoGradGuard no_grad;
  TemporalInput in = RandomFrame(1, 8, 8);
  in.frame.mask = torch::ones({1, 1, 8, 8});
  TemporalState state;
  EXPECT_EQ(PreviousFrameChannels(in.first_level_m, state).abs().sum().item<double>(), 0.0);
  const torch::Tensor out = model->forward(in, &state);
  ASSERT_TRUE(state.previous_first_level_m.defined());
  EXPECT_TRUE(torch::equal(state.previous_first_level_m, in.first_level_m));
  EXPECT_TRUE(torch::equal(state.previous_output_m, out));
  // The next frame: +1 cm everywhere, +20 cm (clipped) at one pixel, missing at another.
  torch::Tensor next = in.first_level_m + 0.01;
  next[0][0][2][3] += 0.19;
  next[0][0][5][5] = 0.0;
  const torch::Tensor c = PreviousFrameChannels(next, state);
  ASSERT_EQ(c.sizes(), torch::IntArrayRef({1, 2, 8, 8}));
  EXPECT_NEAR(c[0][0][0][0].item<double>(), 0.2, 1e-4);
  EXPECT_NEAR(c[0][0][2][3].item<double>(), 1.0, 1e-6);
  EXPECT_EQ(c[0][0][5][5].item<double>(), 0.0);
  EXPECT_EQ(c[0][1][5][5].item<double>(), 0.0);
  const double lag = ((out[0][0][1][1] - next[0][0][1][1]) / 0.05).clamp(-1, 1).item<double>();
  EXPECT_NEAR(c[0][1][1][1].item<double>(), lag, 1e-4);
  // The state's previous frame counts in its bytes and goes with a reset.
  EXPECT_GE(state.Bytes(), 2u * 64u * sizeof(float));
  state.Reset();
  EXPECT_FALSE(state.previous_first_level_m.defined());
  // Without the option the network has the paper's 9 input channels.
  o.previous_inputs = false;
  EXPECT_EQ(o.InputChannels(), 9);
  TemporalUNet plain(o);
  EXPECT_EQ(plain->named_parameters()["enc_conv0.weight"].size(1), 9);
  EXPECT_EQ(model->named_parameters()["enc_conv0.weight"].size(1), 11);
}

// A model.json from before channels 9-10 (no "previous_inputs", 9 input channels) loads
// as the model it was; 11 channels without the flag is refused.
TEST_F(TemporalUNetTest, AModelJsonWithoutPreviousInputsReadsAsThePapersNine) {
  ScopedTempDir dir;
  TemporalUNetOptions o;
  o.width = 3;
  o.levels = 2;
  o.previous_inputs = false;
  TemporalUNet model(o);
  SaveTemporalModel(dir.path() / "L", model, Json::object(), Json::object(), false);
  Json json = ReadJsonFile(dir.path() / "L" / "model.json");
  json["architecture"].erase("previous_inputs");
  WriteJsonFile(dir.path() / "L" / "model.json", json, true);
  const LoadedTemporalModel loaded = LoadTemporalModel(dir.path() / "L");
  EXPECT_FALSE(loaded.info.architecture.previous_inputs);
  json["architecture"]["input_channels"] = 11;
  WriteJsonFile(dir.path() / "L" / "model.json", json, true);
  const std::string message = InputErrorMessage([&] { LoadTemporalModel(dir.path() / "L"); });
  EXPECT_NE(message.find("input_channels"), std::string::npos) << message;
  EXPECT_NE(message.find("must be 9"), std::string::npos) << message;
}

TEST_F(TemporalUNetTest, ModelFolderRoundTripsAndRefusesTheOtherKind) {
  ScopedTempDir dir;
  TemporalUNetOptions o;
  o.width = 3;
  o.levels = 2;
  InputNormalization n;
  n.depth_offset_m = 1.7;
  TemporalUNet model(o, n);
  Perturb(model);
  model->eval();
  const TemporalModelInfo saved =
      SaveTemporalModel(dir.path() / "L", model, Json{{"k", 1}}, Json::object(), false);
  EXPECT_EQ(ReadModelType(dir.path() / "L"), kTemporalModelType);
  LoadedTemporalModel loaded = LoadTemporalModel(dir.path() / "L");
  EXPECT_TRUE(loaded.info.architecture == o);
  EXPECT_EQ(loaded.info.normalization.depth_offset_m, 1.7);
  EXPECT_EQ(loaded.info.weights_fnv1a64, saved.weights_fnv1a64);
  EXPECT_EQ(loaded.info.training["k"], 1);
  const TemporalInput in = RandomFrame(1, 20, 20);
  torch::NoGradGuard no_grad;
  TemporalState a, b;
  EXPECT_TRUE(torch::equal(model->forward(in, &a), loaded.model->forward(in, &b)));
  // A temporal folder is not a UNet, and the reverse.
  const std::string as_unet = InputErrorMessage([&] { LoadModel(dir.path() / "L"); });
  EXPECT_NE(as_unet.find("architecture.type"), std::string::npos) << as_unet;
  UNet unet(UNetOptions{});
  SaveModel(dir.path() / "U", unet, Json::object(), Json::object(), false);
  const std::string as_temporal = InputErrorMessage([&] { LoadTemporalModel(dir.path() / "U"); });
  EXPECT_NE(as_temporal.find("temporal-unet"), std::string::npos) << as_temporal;
  EXPECT_NE(as_temporal.find("model.json"), std::string::npos) << as_temporal;
}

}  // namespace
}  // namespace pairdepth
