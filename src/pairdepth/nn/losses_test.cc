#include "pairdepth/nn/losses.h"

#include <gtest/gtest.h>

#include <limits>

#include "pairdepth/nn/unet.h"
#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

class LossesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    torch::set_num_threads(1);
    torch::manual_seed(0);
  }
};

TEST_F(LossesTest, MeanAbsoluteErrorOverValidMaskedPixels) {
  // 2×2: target valid at three pixels, mask set at three; both at two: |1.5-1|, |2-3|.
  const torch::Tensor pred = torch::tensor({1.5f, 2.0f, 9.0f, 7.0f}).view({1, 1, 2, 2});
  const torch::Tensor target = torch::tensor({1.0f, 3.0f, 0.0f, 2.0f}).view({1, 1, 2, 2});
  const torch::Tensor mask = torch::tensor({1.0f, 1.0f, 1.0f, 0.0f}).view({1, 1, 2, 2});
  EXPECT_FLOAT_EQ(MaskedL1Loss(pred, target, mask).item<float>(), (0.5f + 1.0f) / 2.0f);
  EXPECT_EQ(LossMask(target, mask).sum().item<int64_t>(), 2);
}

TEST_F(LossesTest, MaskedPixelsGetExactlyZeroGradient) {
  const torch::Tensor target =
      (1.0 + torch::rand({2, 1, 9, 11})) * torch::rand({2, 1, 9, 11}).gt(0.2);
  const torch::Tensor mask = torch::rand({2, 1, 9, 11}).gt(0.4).to(torch::kFloat32);
  torch::Tensor pred = (1.0 + torch::rand({2, 1, 9, 11})).requires_grad_(true);
  MaskedL1Loss(pred, target, mask).backward();
  const torch::Tensor valid = LossMask(target, mask);
  const int64_t count = valid.sum().item<int64_t>();
  ASSERT_GT(count, 10);
  const torch::Tensor grad = pred.grad();
  EXPECT_EQ(grad.masked_select(valid.logical_not()).abs().max().item<float>(), 0.0f);
  // Valid pixels: ±1/count.
  EXPECT_TRUE(torch::allclose(grad.masked_select(valid).abs(),
                              torch::full({count}, 1.0f / static_cast<float>(count))));
}

TEST_F(LossesTest, NanOutsideTheMaskStaysOutOfLossAndGradient) {
  const torch::Tensor target = torch::tensor({1.0f, 0.0f, 2.0f}).view({1, 1, 1, 3});
  const torch::Tensor mask = torch::tensor({1.0f, 1.0f, 0.0f}).view({1, 1, 1, 3});
  const float nan = std::numeric_limits<float>::quiet_NaN();
  torch::Tensor pred = torch::tensor({1.25f, nan, nan}).view({1, 1, 1, 3}).requires_grad_(true);
  const torch::Tensor loss = MaskedL1Loss(pred, target, mask);
  loss.backward();
  EXPECT_FLOAT_EQ(loss.item<float>(), 0.25f);
  EXPECT_TRUE(torch::equal(pred.grad(), torch::tensor({1.0f, 0.0f, 0.0f}).view({1, 1, 1, 3})));
}

TEST_F(LossesTest, NoValidPixelGivesZeroLossAndZeroGradient) {
  const torch::Tensor target = torch::zeros({1, 1, 4, 4});  // no measurement anywhere
  const torch::Tensor mask = torch::ones({1, 1, 4, 4});
  torch::Tensor pred = torch::rand({1, 1, 4, 4}).requires_grad_(true);
  const torch::Tensor loss = MaskedL1Loss(pred, target, mask);
  loss.backward();
  EXPECT_EQ(loss.item<float>(), 0.0f);
  EXPECT_EQ(pred.grad().abs().max().item<float>(), 0.0f);
  // Same with an empty mask over valid targets.
  torch::Tensor pred2 = torch::rand({1, 1, 4, 4}).requires_grad_(true);
  const torch::Tensor loss2 =
      MaskedL1Loss(pred2, torch::ones({1, 1, 4, 4}), torch::zeros({1, 1, 4, 4}));
  loss2.backward();
  EXPECT_EQ(loss2.item<float>(), 0.0f);
  EXPECT_EQ(pred2.grad().abs().max().item<float>(), 0.0f);
}

TEST_F(LossesTest, MaskedPixelsOfTheNetworkOutputGetZeroGradient) {
  // Through the UNet: the loss's gradient w.r.t. the prediction is zero outside the mask.
  UNetOptions options;
  options.width = 2;
  UNet model(options);
  UNetInput input;
  input.color = torch::rand({1, 3, 21, 19});
  input.depth_m = 1.0 + torch::rand({1, 1, 21, 19});
  input.mask = torch::rand({1, 1, 21, 19}).gt(0.5).to(torch::kFloat32);
  const torch::Tensor target = input.depth_m + 0.1;
  torch::Tensor pred = model->forward(input);
  pred.retain_grad();
  MaskedL1Loss(pred, target, input.mask).backward();
  EXPECT_EQ(pred.grad().masked_select(input.mask.lt(0.5)).abs().max().item<float>(), 0.0f);
  EXPECT_GT(pred.grad().masked_select(input.mask.gt(0.5)).abs().min().item<float>(), 0.0f);
}

TEST_F(LossesTest, MismatchedShapesAreACheckError) {
  EXPECT_FALSE(CheckErrorMessage([] {
                 MaskedL1Loss(torch::zeros({1, 1, 2, 2}), torch::zeros({1, 1, 2, 3}),
                              torch::zeros({1, 1, 2, 3}));
               }).empty());
}

}  // namespace
}  // namespace pairdepth
