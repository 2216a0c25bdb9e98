#include "pairdepth/nn/unet.h"

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>

#include "pairdepth/nn/losses.h"
#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

class UNetTest : public ::testing::Test {
 protected:
  void SetUp() override {
    torch::set_num_threads(1);
    torch::manual_seed(0);
  }
};

UNetInput RandomInput(int64_t n, int64_t h, int64_t w) {
  UNetInput input;
  input.color = torch::rand({n, 3, h, w});
  input.depth_m = 1.0 + 2.0 * torch::rand({n, 1, h, w});
  input.mask = torch::rand({n, 1, h, w}).gt(0.3).to(torch::kFloat32);
  return input;
}

UNetOptions Tiny(int width) {
  UNetOptions options;
  options.width = width;
  return options;
}

TEST_F(UNetTest, OutputHasTheInputSizeForAnySize) {
  UNet model(Tiny(2));
  for (const auto& [n, h, w] : std::vector<std::tuple<int64_t, int64_t, int64_t>>{
           {1, 37, 53}, {2, 37, 53}, {1, 1, 1}, {1, 5, 3}, {1, 16, 32}, {1, 480, 640}}) {
    const torch::Tensor out = PredictDepth(model, RandomInput(n, h, w), /*apply_mask=*/false);
    EXPECT_EQ(out.sizes(), torch::IntArrayRef({n, 1, h, w})) << h << "x" << w;
    EXPECT_TRUE(torch::isfinite(out).all().item<bool>());
  }
}

TEST_F(UNetTest, UntrainedResidualModelReturnsTheInputDepth) {
  UNet model(Tiny(4));
  const UNetInput input = RandomInput(1, 37, 53);
  EXPECT_TRUE(torch::equal(PredictDepth(model, input, false), input.depth_m));
  // With the mask applied, background becomes 0 and the foreground keeps its depth.
  const torch::Tensor masked = PredictDepth(model, input, /*apply_mask=*/true);
  EXPECT_TRUE(torch::equal(masked, input.depth_m * input.mask));
}

// The depth correction (nn/unet.h CorrectDepth) acts on the LQ depth before the network: an
// untrained residual model returns the corrected depth, at each pixel the grid's bilinear
// value at the pixel's place in its frame (a crop gets its region's, a mirrored crop its
// mirrored region's).
TEST_F(UNetTest, TheDepthCorrectionCorrectsTheLqDepthWhereEachPixelCameFrom) {
  UNetOptions o = Tiny(4);
  o.fill_holes = false;
  o.depth_correction_cols = 4;
  o.depth_correction_rows = 3;
  UNet model(o);
  EXPECT_TRUE(torch::equal(model->depth_correction(), torch::zeros({1, 1, 3, 4})));
  const torch::Tensor grid = 0.02 * torch::arange(12, torch::kFloat32).view({1, 1, 3, 4}) - 0.1;
  model->set_depth_correction(grid);
  EXPECT_THROW(model->set_depth_correction(torch::zeros({1, 1, 4, 3})), std::exception);
  // A 9 x 12 frame: cell (r, c)'s centre is pixel (3r + 1, 3c + 1)'s.
  UNetInput input = RandomInput(1, 9, 12);
  input.depth_m.index_put_({0, 0, 4, 7}, 0.0f);  // a hole
  const torch::Tensor out = PredictDepth(model, input, false);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 4; ++c) {
      const float z = input.depth_m[0][0][3 * r + 1][3 * c + 1].item<float>();
      const float k = grid[0][0][r][c].item<float>();
      EXPECT_NEAR(out[0][0][3 * r + 1][3 * c + 1].item<float>(), z / (1 + k * z), 1e-6)
          << r << "," << c;
    }
  }
  EXPECT_EQ(out[0][0][4][7].item<float>(), 0.0f);
  // Between two cell centres the field is interpolated: pixel (1, 2) is 1/3 of the way
  // from cell (0, 0)'s centre to (0, 1)'s.
  const float z = input.depth_m[0][0][1][2].item<float>();
  const float k = (2 * grid[0][0][0][0].item<float>() + grid[0][0][0][1].item<float>()) / 3;
  EXPECT_NEAR(out[0][0][1][2].item<float>(), z / (1 + k * z), 1e-6);

  // A crop, and the same crop mirrored with its pixels' sources: the whole frame's values.
  UNetInput crop;
  crop.color = input.color.slice(2, 3, 9).slice(3, 2, 10);
  crop.depth_m = input.depth_m.slice(2, 3, 9).slice(3, 2, 10);
  crop.mask = input.mask.slice(2, 3, 9).slice(3, 2, 10);
  crop.xy = MeshGrid(6, 8, 9, 12, 3, 2);
  const torch::Tensor whole = out.slice(2, 3, 9).slice(3, 2, 10);
  EXPECT_TRUE(torch::allclose(PredictDepth(model, crop, false), whole, 1e-6, 1e-6));
  UNetInput mirrored = crop;
  mirrored.color = crop.color.flip({3});
  mirrored.depth_m = crop.depth_m.flip({3});
  mirrored.mask = crop.mask.flip({3});
  mirrored.source_xy = crop.xy.flip({3});
  EXPECT_TRUE(torch::allclose(PredictDepth(model, mirrored, false), whole.flip({3}), 1e-6, 1e-6));
  // Without the sources, the mirrored pixels get the unmirrored field: not the same.
  mirrored.source_xy = torch::Tensor();
  EXPECT_FALSE(torch::allclose(PredictDepth(model, mirrored, false), whole.flip({3}), 1e-4, 1e-4));

  // Bad grids are refused by name.
  UNetOptions half = Tiny(4);
  half.depth_correction_cols = 4;
  EXPECT_TRUE(Contains(InputErrorMessage([&] { half.Check(); }), "architecture.depth_correction"));
}

TEST_F(UNetTest, InputReachesEveryEncoderLevel) {
  // The paper's extra skips: encoder level l > 0 sees level l-1's features plus the 7 input
  // channels pooled to its resolution.
  const int width = 3;
  UNet model(Tiny(width));
  const auto params = model->named_parameters();
  EXPECT_EQ(params["enc0.conv1.weight"].size(1), kUNetInputChannels);
  for (int l = 1; l <= 4; ++l) {
    const std::string name = "enc" + std::to_string(l) + ".conv1.weight";
    ASSERT_TRUE(params.contains(name)) << name;
    EXPECT_EQ(params[name].size(1), (width << (l - 1)) + kUNetInputChannels) << name;
    EXPECT_EQ(params[name].size(0), width << l) << name;
  }
  EXPECT_FALSE(params.contains("enc5.conv1.weight"));  // four downsamplings
  // Once the head leaves its zero start, every input pixel's depth affects the output.
  UNetInput input = RandomInput(1, 32, 32);
  input.depth_m.requires_grad_(true);
  model->train();
  {
    torch::NoGradGuard no_grad;
    model->named_parameters()["head.weight"].fill_(0.1);  // leave the identity start
  }
  model->forward(input).sum().backward();
  EXPECT_GT(input.depth_m.grad().abs().min().item<float>(), 0.0f);
}

TEST_F(UNetTest, MeshGridOfACropIsTheSliceOfTheFullFrame) {
  const torch::Tensor full = MeshGrid(48, 64, 48, 64);
  EXPECT_EQ(full.sizes(), torch::IntArrayRef({1, 2, 48, 64}));
  // Pixel centres: the first column's x is -1 + 1/W, the last row's y is 1 - 1/H.
  EXPECT_NEAR(full[0][0][0][0].item<float>(), -1.0 + 1.0 / 64, 1e-6);
  EXPECT_NEAR(full[0][1][47][5].item<float>(), 1.0 - 1.0 / 48, 1e-6);
  EXPECT_NEAR(full[0][0][10][31].item<float>() + full[0][0][10][32].item<float>(), 0.0, 1e-6);
  const torch::Tensor crop = MeshGrid(20, 16, 48, 64, /*y0=*/7, /*x0=*/30);
  EXPECT_TRUE(torch::allclose(crop, full.slice(2, 7, 27).slice(3, 30, 46), 0.0, 1e-6));
  EXPECT_FALSE(CheckErrorMessage([] { MeshGrid(20, 16, 48, 64, 30, 0); }).empty());
}

TEST_F(UNetTest, AssembleInputNormalisesEachChannel) {
  InputNormalization norm;
  norm.depth_offset_m = 1.5;
  norm.depth_scale_m = 0.5;
  norm.color_mean = {0.1, 0.2, 0.3};
  norm.color_std = {0.5, 0.25, 0.125};
  UNet model(Tiny(2), norm);
  UNetInput input;
  input.color = torch::full({1, 3, 4, 6}, 0.7f);
  input.depth_m = torch::full({1, 1, 4, 6}, 2.5f);
  input.depth_m[0][0][1][2] = 0.0f;  // a hole
  input.mask = torch::zeros({1, 1, 4, 6});
  input.mask[0][0][3][5] = 1.0f;
  const torch::Tensor x = model->AssembleInput(input);
  ASSERT_EQ(x.sizes(), torch::IntArrayRef({1, 8, 4, 6}));
  EXPECT_NEAR(x[0][0][0][0].item<float>(), (0.7 - 0.1) / 0.5, 1e-5);
  EXPECT_NEAR(x[0][1][0][0].item<float>(), (0.7 - 0.2) / 0.25, 1e-5);
  EXPECT_NEAR(x[0][2][0][0].item<float>(), (0.7 - 0.3) / 0.125, 1e-5);
  EXPECT_NEAR(x[0][3][0][0].item<float>(), (2.5 - 1.5) / 0.5, 1e-5);
  EXPECT_NEAR(x[0][3][1][2].item<float>(), (2.5 - 1.5) / 0.5, 1e-5);  // the hole, filled
  EXPECT_EQ(x[0][4].sum().item<float>(), 23.0f);                      // validity
  EXPECT_EQ(x[0][4][1][2].item<float>(), 0.0f);
  EXPECT_EQ(x[0][5].sum().item<float>(), 1.0f);
  EXPECT_TRUE(torch::allclose(x.slice(1, 6, 8), MeshGrid(4, 6, 4, 6)));
  // Crops carry their own meshgrid.
  input.xy = MeshGrid(4, 6, 40, 60, 10, 20);
  EXPECT_TRUE(torch::allclose(model->AssembleInput(input).slice(1, 6, 8), input.xy));
  // Wrong shapes are a CheckError naming the tensor.
  input.mask = torch::zeros({1, 1, 4, 5});
  EXPECT_TRUE(Contains(CheckErrorMessage([&] { model->AssembleInput(input); }), "mask"));
}

TEST_F(UNetTest, InputFromMatsConvertsBgrToRgbAndKeepsDepth) {
  cv::Mat color(3, 4, CV_8UC3, cv::Scalar(255, 0, 51));  // B=255, G=0, R=51
  cv::Mat depth(3, 4, CV_32FC1, cv::Scalar(1.25f));
  depth.at<float>(2, 3) = 0.0f;
  cv::Mat mask = cv::Mat::zeros(3, 4, CV_8UC1);
  mask.at<uint8_t>(1, 1) = 255;
  const UNetInput input = UNetInputFromMats(color, depth, mask);
  EXPECT_NEAR(input.color[0][0][0][0].item<float>(), 0.2f, 1e-6);  // R
  EXPECT_NEAR(input.color[0][1][0][0].item<float>(), 0.0f, 1e-6);  // G
  EXPECT_NEAR(input.color[0][2][0][0].item<float>(), 1.0f, 1e-6);  // B
  EXPECT_EQ(input.mask.sum().item<float>(), 1.0f);
  EXPECT_EQ(input.mask[0][0][1][1].item<float>(), 1.0f);
  const cv::Mat back = DepthTensorToMat(input.depth_m);
  EXPECT_EQ(cv::norm(back, depth, cv::NORM_INF), 0.0);
  EXPECT_EQ(UNetInputFromMats(color, depth, cv::Mat()).mask.sum().item<float>(), 12.0f);
}

TEST_F(UNetTest, ForwardFlopsCountsEveryConvolution) {
  UNetOptions options;
  options.width = 2;
  options.levels = 1;
  UNet model(options);
  // 16×16: enc0 (8→2, 2→2) 3×3 at 256 px, enc1 (2+8→4, 4→4) at 64 px, up0 (4→2, 2×2) over
  // 64 input px, dec0 (4→2, 2→2) at 256 px, head (2→1, 1×1) at 256 px; 2 FLOP per MAC.
  const double expected = 2.0 * 9 * (16 + 4) * 256 + 2.0 * 9 * (40 + 16) * 64 + 2.0 * 4 * 8 * 64 +
                          2.0 * 9 * (8 + 4) * 256 + 2.0 * 2 * 256;
  EXPECT_DOUBLE_EQ(model->ForwardFlops(16, 16), expected);
  EXPECT_DOUBLE_EQ(model->ForwardFlops(15, 15), expected);  // counted at the padded size
}

TEST_F(UNetTest, ChannelsLastWeightsGiveTheSameDepth) {
  UNet model(Tiny(4));
  {
    torch::NoGradGuard no_grad;
    model->named_parameters()["head.weight"].normal_(0.0, 0.1);  // leave the identity start
  }
  const UNetInput input = RandomInput(2, 37, 53);
  const torch::Tensor nchw = PredictDepth(model, input, false);
  ToChannelsLast(model);
  EXPECT_TRUE(model->named_parameters()["enc1.conv1.weight"].is_contiguous(
      torch::MemoryFormat::ChannelsLast));
  const torch::Tensor nhwc = PredictDepth(model, input, false);
  EXPECT_FALSE(torch::equal(nchw, input.depth_m));
  EXPECT_LT((nhwc - nchw).abs().max().item<float>(), 1e-5f);
}

TEST_F(UNetTest, PredictDepthRestoresTrainingMode) {
  UNet model(Tiny(2));
  model->train();
  PredictDepth(model, RandomInput(1, 8, 8), false);
  EXPECT_TRUE(model->is_training());
}

TEST_F(UNetTest, BadOptionsAreRefusedWithTheField) {
  UNetOptions options;
  options.width = 0;
  EXPECT_TRUE(Contains(InputErrorMessage([&] { UNet m(options); }), "architecture.width"));
  InputNormalization norm;
  norm.depth_scale_m = 0.0;
  EXPECT_TRUE(Contains(InputErrorMessage([&] { UNet m(UNetOptions{}, norm); }),
                       "normalization.depth_scale_m"));
}

// A synthetic set of 4 frames, 32×32: a slanted plane with a box (the "person", masked),
// the LQ input is the target plus a systematic ripple, noise and 10% holes; the target has
// 5% holes of its own (ignored by the loss).
struct TinyDataset {
  UNetInput input;
  torch::Tensor target_m;
};

TinyDataset MakeTinyDataset() {
  const int64_t n = 4, h = 32, w = 32;
  const torch::Tensor xy = MeshGrid(h, w, h, w).expand({n, 2, h, w});
  const torch::Tensor x = xy.slice(1, 0, 1), y = xy.slice(1, 1, 2);
  const torch::Tensor tilt = torch::linspace(-0.2, 0.2, n).view({n, 1, 1, 1});
  torch::Tensor target = 2.0 + tilt * x + 0.1 * y;
  const torch::Tensor box = (x.abs() < 0.4).logical_and(y.abs() < 0.6).to(torch::kFloat32);
  target = target - 0.5 * box;
  TinyDataset data;
  data.input.mask = box;
  data.input.color = torch::cat({box, 1 - box, 0.5 + 0.5 * x}, 1);
  torch::Tensor lq = target + 0.05 * torch::sin(6.0 * x) + 0.005 * torch::randn({n, 1, h, w});
  lq = lq * torch::rand({n, 1, h, w}).gt(0.1);
  data.input.depth_m = lq;
  data.target_m = target * torch::rand({n, 1, h, w}).gt(0.05);
  return data;
}

TEST_F(UNetTest, TinyModelOverfitsATinyDataset) {
  const TinyDataset data = MakeTinyDataset();
  UNet model(Tiny(4));
  torch::optim::Adam adam(model->parameters(), torch::optim::AdamOptions(1e-2));
  model->train();
  const auto loss_now = [&] {
    return MaskedL1Loss(PredictDepth(model, data.input, false), data.target_m, data.input.mask)
        .item<double>();
  };
  const double initial = loss_now();
  for (int step = 0; step < 300; ++step) {
    adam.zero_grad();
    const torch::Tensor loss =
        MaskedL1Loss(model->forward(data.input), data.target_m, data.input.mask);
    loss.backward();
    adam.step();
  }
  const double final_loss = loss_now();
  std::cout << "masked L1 " << initial << " m -> " << final_loss << " m after 300 Adam steps\n";
  // The 5 cm ripple and the holes (10 %, pre-filled from their neighbours, so their error
  // starts at the ripple's scale, not at 1.5 m) dominate the start; the model must remove
  // the ripple (measured 0.036 -> 0.0047 m).
  EXPECT_GT(initial, 0.02);
  EXPECT_LT(final_loss, initial / 5.0) << "initial " << initial << " final " << final_loss;
}

TEST(FillDepthHoles, KeepsValidDepthAndFillsHolesFromTheirSurroundings) {
  // A tilted plane with a hole in the middle and one at the border.
  torch::Tensor d = torch::arange(0, 40, torch::kFloat32)
                        .view({1, 1, 1, 40})
                        .expand({1, 1, 30, 40})
                        .mul(0.01)
                        .add(1.5)
                        .contiguous();
  torch::Tensor with_holes = d.clone();
  with_holes.slice(2, 10, 16).slice(3, 12, 20).zero_();
  with_holes.slice(2, 0, 3).slice(3, 0, 5).zero_();
  const torch::Tensor filled = FillDepthHoles(with_holes);
  const torch::Tensor valid = with_holes.gt(0);
  EXPECT_TRUE(torch::equal(filled.masked_select(valid), with_holes.masked_select(valid)));
  EXPECT_GT(filled.min().item<float>(), 1.4f);  // no hole left
  // Filled values come from around the hole: within the plane's span across it.
  EXPECT_LT((filled - d).abs().max().item<float>(), 0.1f);
  // A constant surface is filled exactly; an empty frame stays empty.
  torch::Tensor c = torch::full({1, 1, 9, 7}, 2.0f);
  c.slice(2, 2, 5).slice(3, 1, 4).zero_();
  EXPECT_TRUE(torch::allclose(FillDepthHoles(c), torch::full({1, 1, 9, 7}, 2.0f)));
  EXPECT_EQ(FillDepthHoles(torch::zeros({1, 1, 5, 5})).abs().max().item<float>(), 0.0f);
}

// A person at 2 m before a wall at 4 m, with holes along the person's edge: filled from the
// mask's depth they stay on the person; the plain fill blends in the wall.
TEST(FillDepthHoles, WithinTheMaskTheForegroundIsFilledFromTheForegroundOnly) {
  torch::Tensor depth = torch::full({1, 1, 16, 16}, 4.0f);
  torch::Tensor mask = torch::zeros({1, 1, 16, 16});
  depth.slice(3, 0, 10).fill_(2.0f);
  mask.slice(3, 0, 10).fill_(1.0f);
  depth.slice(3, 8, 12).zero_();  // holes on both sides of the silhouette (columns 8-11)
  const torch::Tensor plain = FillDepthHoles(depth);
  const torch::Tensor within = FillDepthHolesWithinMask(depth, mask);
  const torch::Tensor person_holes = within.slice(3, 8, 10);
  EXPECT_TRUE(torch::allclose(person_holes, torch::full_like(person_holes, 2.0f)));
  // The plain fill gives the person's edge the wall's depth (its pyramid block there holds
  // wall pixels only).
  EXPECT_GT(plain.slice(3, 8, 10).min().item<float>(), 3.0f);
  // Outside the mask the holes take all valid depth, as before; valid pixels are unchanged.
  EXPECT_TRUE(torch::equal(within.slice(3, 10, 12), plain.slice(3, 10, 12)));
  const torch::Tensor valid = depth.gt(0);
  EXPECT_TRUE(torch::equal(within.masked_select(valid), depth.masked_select(valid)));
  // A mask without valid depth falls back to the plain fill.
  torch::Tensor empty_person = depth.clone();
  empty_person.slice(3, 0, 10).zero_();
  EXPECT_TRUE(
      torch::equal(FillDepthHolesWithinMask(empty_person, mask), FillDepthHoles(empty_person)));
}

}  // namespace
}  // namespace pairdepth
