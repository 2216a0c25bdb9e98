// The export means what LibTorch computes: every variant (fixed and dynamic size, with and
// without a mask, the old plain hole fill, FP16, the temporal stack's streaming step) run
// by OpenCV DNN matches `pairdepth denoise`'s Denoiser on frames with holes, odd sizes
// included; the stack's state round trip over a recording matches `denoise --temporal`;
// bad model folders are refused by name and a refused export writes nothing.

#include "pairdepth/deploy/onnx_export.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cstring>
#include <opencv2/imgproc.hpp>

#include "pairdepth/deploy/export_check.h"
#include "pairdepth/deploy/onnx_graph.h"
#include "pairdepth/deploy/onnx_runtime.h"
#include "pairdepth/infer/denoiser.h"
#include "pairdepth/infer/temporal_denoiser.h"
#include "pairdepth/io/recording.h"
#include "pairdepth/nn/model_io.h"
#include "pairdepth/sim/simulator.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/logging.h"
#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

namespace fs = std::filesystem;

constexpr double kFp32ToleranceM = 1e-4;  // the 0.1 mm
constexpr double kFp16ToleranceM = 2e-3;

Json RangeMask() {
  return Json{{"source", "range"}, {"min_m", 0.3}, {"max_m", 2.5}, {"close_radius_px", 3}};
}

class OnnxExportTest : public ::testing::Test {
 protected:
  void SetUp() override {
    torch::set_num_threads(1);
    cv::setNumThreads(1);
    InitTestProcess();
    torch::manual_seed(3);
    cv::RNG rng(11);
    for (int t = 0; t < 4; ++t) {
      cv::Mat color(29, 41, CV_8UC3), depth(29, 41, CV_32FC1), holes(29, 41, CV_8UC1);
      rng.fill(color, cv::RNG::UNIFORM, 0, 256);
      rng.fill(depth, cv::RNG::UNIFORM, 0.8, 2.4);
      cv::GaussianBlur(depth, depth, cv::Size(7, 7), 2.0);
      rng.fill(holes, cv::RNG::UNIFORM, 0, 100);
      depth.setTo(0.0f, holes < 12);                // scattered holes
      depth(cv::Rect(3 + t, 4, 9, 6)).setTo(0.0f);  // a large one
      depth(cv::Rect(0, 0, 41, 2)).setTo(0.0f);     // a missing border
      colors_.push_back(color);
      depths_.push_back(depth);
    }
    mask_ = cv::Mat::zeros(29, 41, CV_8UC1);
    mask_(cv::Rect(6, 3, 27, 24)).setTo(255);
  }

  // A UNet with perturbed weights and BatchNorm statistics far from the identity (so that
  // folding them into the convolutions matters), saved with `training`.
  fs::path MakeUNet(const std::string& name, UNetOptions options, const Json& training) {
    UNet u(options, InputNormalization{1.6, 0.4, {0.45, 0.5, 0.55}, {0.2, 0.25, 0.3}});
    {
      torch::NoGradGuard no_grad;
      for (auto& p : u->parameters()) p.add_(0.05 * torch::randn_like(p));
      for (auto& item : u->named_buffers()) {
        const std::string& key = item.key();
        torch::Tensor& buffer = item.value();
        if (key.find("running_mean") != std::string::npos)
          buffer.copy_(0.1 * torch::randn_like(buffer));
        if (key.find("running_var") != std::string::npos)
          buffer.copy_(0.5 + torch::rand_like(buffer));
      }
      // A strong static distortion (up to about 10 % at 2 m), so that the graph's
      // correction of the LQ depth is checked, not just present.
      if (options.has_depth_correction()) {
        u->set_depth_correction(0.03 * torch::randn_like(u->depth_correction()));
      }
    }
    const fs::path folder = dir_.path() / name;
    SaveModel(folder, u, training, Json{{"val_rmse_mm", 12.5}}, false);
    return folder;
  }

  fs::path MakeStack(const std::string& name, const Json& training) {
    UNetOptions uo;
    uo.width = 3;
    uo.levels = 2;
    uo.depth_correction_cols = 4;
    uo.depth_correction_rows = 3;
    const fs::path stack = dir_.path() / name;
    const fs::path u_folder = MakeUNet(name + "_u", uo, training);
    fs::create_directories(stack);
    fs::rename(u_folder, stack / "U");
    TemporalUNetOptions lo;
    lo.width = 3;
    lo.levels = 2;
    // The normalisation of U, as a trained stack has (both fit to the same dataset): the
    // graph then divides by the same constants twice, which OpenCV DNN 4.6 got wrong when
    // the two Div nodes shared one initializer (onnx_graph.cc Float).
    // L corrects the LQ depth it sees with U's grid, as a trained stack's L does.
    lo.depth_correction_cols = 4;
    lo.depth_correction_rows = 3;
    TemporalUNet l(lo, InputNormalization{1.6, 0.4, {0.45, 0.5, 0.55}, {0.2, 0.25, 0.3}});
    {
      torch::NoGradGuard no_grad;
      for (auto& p : l->parameters()) p.add_(0.05 * torch::randn_like(p));
    }
    l->set_depth_correction(LoadModel(stack / "U").model->depth_correction());
    Json lt = training;
    lt["stack"] = {{"U_fnv1a64", ReadModelInfo(stack / "U").weights_fnv1a64}};
    lt["max_step_gap_s"] = 0.1;
    SaveTemporalModel(stack / "L", l, lt, Json{{"val_rmse_mm", 11.0}}, false);
    return stack;
  }

  // OpenCV DNN's output `name` for frame t at the frames' size.
  static cv::Mat RunOpenCv(OpenCvOnnxNet& net, const cv::Mat& color, const cv::Mat& depth,
                           const cv::Mat& mask, bool mask_input, const std::string& output) {
    std::map<std::string, cv::Mat> in{{"depth", DepthBlob(depth)}, {"color", ColorBlob(color)}};
    if (mask_input) in["mask"] = MaskBlob(mask, depth.size());
    return BlobPlane(net.Run(in, {output}).at(output));
  }

  // Largest difference over the frames between the export and the Denoiser.
  double MaxDifference(const fs::path& model, const OnnxExport& exported, int height, int width,
                       bool full_frame) {
    DenoiserOptions o;
    o.channels_last = false;
    const Denoiser denoiser(model, o);
    OpenCvOnnxNet net(exported.model,
                      OnnxInputShapes(exported.model, exported.stream, 1, height, width), "test");
    double worst = 0;
    for (size_t t = 0; t < depths_.size(); ++t) {
      // A model trained without a mask sees all pixels as foreground (denoise's mask none).
      cv::Mat color = colors_[t], depth = depths_[t];
      cv::Mat mask =
          exported.has_mask_input ? mask_ : cv::Mat(mask_.size(), CV_8UC1, cv::Scalar(255));
      if (height != depth.rows || width != depth.cols) {
        cv::resize(color, color, {width, height}, 0, 0, cv::INTER_NEAREST);
        cv::resize(depth, depth, {width, height}, 0, 0, cv::INTER_NEAREST);
        cv::resize(mask, mask, {width, height}, 0, 0, cv::INTER_NEAREST);
      }
      const cv::Mat expected = denoiser.Denoise(color, depth, mask, !full_frame);
      const cv::Mat got = RunOpenCv(net, color, depth, mask, exported.has_mask_input,
                                    full_frame ? "denoised_full" : "denoised");
      worst = std::max(worst, cv::norm(expected, got, cv::NORM_INF));
      // Not a trivially equal pair: the network changes the depth it is given.
      EXPECT_GT(cv::norm(expected, depth, cv::NORM_INF), 1e-3);
    }
    return worst;
  }

  ScopedTempDir dir_;
  std::vector<cv::Mat> colors_, depths_;
  cv::Mat mask_;
};

TEST_F(OnnxExportTest, FixedAndDynamicUNetMatchLibTorchInOpenCvDnn) {
  UNetOptions uo;
  uo.width = 4;
  uo.levels = 3;
  uo.depth_correction_cols = 3;  // the trainer's default fits one; 3 x 2 cells of a 29 x 41 frame
  uo.depth_correction_rows = 2;
  const fs::path model = MakeUNet(
      "u", uo,
      Json{{"mask", RangeMask()}, {"dataset", "/data/ds"}, {"sequences", {"seq000", "seq001"}}});
  ExportOptions fixed;
  fixed.model = model;
  fixed.height = 29;
  fixed.width = 41;
  const OnnxExport a = BuildOnnxExport(fixed);
  EXPECT_TRUE(a.has_mask_input);
  EXPECT_EQ(OnnxValueDims(a.model, "depth"), (std::vector<int64_t>{1, 1, 29, 41}));
  EXPECT_LE(MaxDifference(model, a, 29, 41, false), kFp32ToleranceM);
  EXPECT_LE(MaxDifference(model, a, 29, 41, true), kFp32ToleranceM);

  ExportOptions dynamic = fixed;
  dynamic.height = dynamic.width = 0;
  const OnnxExport d = BuildOnnxExport(dynamic);
  EXPECT_EQ(OnnxValueDims(d.model, "depth"), (std::vector<int64_t>{-1, 1, -1, -1}));
  // One graph, several sizes: odd, even, and one that needs no padding.
  for (const auto& [h, w] : {std::pair{29, 41}, std::pair{30, 44}, std::pair{32, 48}}) {
    EXPECT_LE(MaxDifference(model, d, h, w, false), kFp32ToleranceM) << h << "x" << w;
  }
  // The metadata a deployer reads.
  const auto meta = OnnxMetadata(d.model);
  EXPECT_EQ(meta.at("training_dataset"), "\"/data/ds\"");
  EXPECT_EQ(meta.at("training_sequences"), "[\"seq000\",\"seq001\"]");
  EXPECT_EQ(meta.at("validation_rmse_mm"), "12.5");
  EXPECT_NE(meta.at("mask").find("\"range\""), std::string::npos);
  EXPECT_NE(meta.at("input_size").find("dynamic"), std::string::npos);
  EXPECT_NE(meta.at("depth_unit").find("metres"), std::string::npos);
  EXPECT_FALSE(meta.at("pairdepth_version").empty());
  // A fixed export refuses frames of another size, by name.
  EXPECT_THROW(OnnxInputShapes(a.model, a.stream, 1, 30, 41), InputError);

  // Batches: standard ONNX broadcasting over a symbolic N. OpenCV DNN 4.6 cannot broadcast
  // at N > 1, so a batch of 2 is checked by strict shape inference on the pinned graph.
  const onnx::ModelProto two = SpecializeInputShapes(
      d.model, {{"depth", {2, 1, 29, 41}}, {"color", {2, 3, 29, 41}}, {"mask", {2, 1, 29, 41}}});
  CheckOnnxModel(two, "batch of 2");
}

TEST_F(OnnxExportTest, ModelWithoutMaskAndOldPlainFillExportWithTheirOwnInputs) {
  UNetOptions uo;
  uo.width = 3;
  uo.levels = 2;
  uo.fill_within_mask = false;  // a model.json from before the mask-aware fill
  const fs::path old_fill = MakeUNet("old", uo, Json{{"mask", RangeMask()}});
  ExportOptions o;
  o.model = old_fill;
  o.height = 29;
  o.width = 41;
  const OnnxExport e = BuildOnnxExport(o);
  EXPECT_LE(MaxDifference(old_fill, e, 29, 41, false), kFp32ToleranceM);

  uo.fill_within_mask = true;
  uo.residual = false;
  uo.batch_norm = false;
  const fs::path no_mask = MakeUNet("nomask", uo, Json::object());
  o.model = no_mask;
  const OnnxExport n = BuildOnnxExport(o);
  EXPECT_FALSE(n.has_mask_input);
  for (const auto& input : n.model.graph().input()) EXPECT_NE(input.name(), "mask");
  EXPECT_LE(MaxDifference(no_mask, n, 29, 41, false), kFp32ToleranceM);
}

TEST_F(OnnxExportTest, Fp16HalvesTheWeightsAndStaysWithinTwoMillimetres) {
  UNetOptions uo;
  uo.width = 8;
  uo.levels = 3;
  const fs::path model = MakeUNet("u", uo, Json{{"mask", RangeMask()}});
  ExportOptions o;
  o.model = model;
  o.height = 29;
  o.width = 41;
  const OnnxExport full = BuildOnnxExport(o);
  o.fp16 = true;
  const OnnxExport half = BuildOnnxExport(o);
  EXPECT_TRUE(HasFloat16(half.model));
  EXPECT_FALSE(HasFloat16(full.model));
  const double ratio = static_cast<double>(half.model.ByteSizeLong()) /
                       static_cast<double>(full.model.ByteSizeLong());
  EXPECT_LT(ratio, 0.6);
  EXPECT_GT(ratio, 0.45);
  const double diff = MaxDifference(model, half, 29, 41, false);
  EXPECT_LE(diff, kFp16ToleranceM);
  EXPECT_GT(diff, 1e-7);  // the rounding is there: this is not the FP32 model
}

TEST_F(OnnxExportTest, StackStepStreamsLikeDenoiseTemporalOverARecording) {
  SimulateOptions sim;
  sim.preset = "tiny";
  sim.seconds = 0.4;
  sim.seed = 4;
  Simulate(dir_.path() / "sim", sim);
  const Recording rec = ReadNativeRecording(dir_.path() / "sim" / "seq000" / "lq");
  ASSERT_GE(rec.NumFrames(), 10u);
  const fs::path stack = MakeStack("stack", Json{{"mask", RangeMask()}});
  ExportOptions o;
  o.model = stack;
  o.temporal = true;
  for (const char* variant : {"fixed", "dynamic", "fp16"}) {
    const bool dynamic = std::string(variant) == "dynamic";
    o.fp16 = std::string(variant) == "fp16";
    o.height = dynamic ? 0 : rec.metadata().depth_camera.height;
    o.width = dynamic ? 0 : rec.metadata().depth_camera.width;
    const OnnxExport e = BuildOnnxExport(o);
    ASSERT_TRUE(e.stream.is_object());
    EXPECT_DOUBLE_EQ(e.stream["reset"]["gap_s"].get<double>(), 0.1);
    // h, c per cell (2 levels: 5 cells) and the previous-frame pair.
    EXPECT_EQ(e.stream["state"].size(), 12u);
    ExportCheckOptions c;
    c.model = stack;
    c.temporal = true;
    c.max_frames = 10;
    const ExportCheckReport r = CheckOnnxExport(e.model, e.stream, rec, c);
    EXPECT_EQ(r.frames, 10u);
    EXPECT_EQ(r.streams, 1u);
    const double tolerance_mm = 1e3 * (o.fp16 ? kFp16ToleranceM : kFp32ToleranceM);
    EXPECT_LE(r.max_abs_diff_mm, tolerance_mm) << variant;
    EXPECT_LE(r.max_first_level_diff_mm, tolerance_mm) << variant;
    EXPECT_GT(r.mean_abs_diff_mm, 0.0);  // the runtimes differ by rounding, not by nothing
  }
}

TEST_F(OnnxExportTest, StackStateResetsAfterAGapAsTheSideFileSays) {
  const fs::path stack = MakeStack("stack", Json{{"mask", RangeMask()}});
  ExportOptions o;
  o.model = stack;
  o.temporal = true;
  o.height = 29;
  o.width = 41;
  const OnnxExport e = BuildOnnxExport(o);
  const auto shapes = OnnxInputShapes(e.model, e.stream, 1, 29, 41);
  OpenCvOnnxNet net(e.model, shapes, "test");
  TemporalDenoiserOptions to;
  to.denoiser.channels_last = false;
  TemporalDenoiser reference(stack, to);
  std::vector<std::string> outputs{"denoised"};
  std::map<std::string, cv::Mat> state;
  for (const Json& s : e.stream["state"]) outputs.push_back(s["output"].get<std::string>());
  const auto zero = [&] {
    for (const Json& s : e.stream["state"]) {
      state[s["input"].get<std::string>()] = ZeroBlob(shapes.at(s["input"].get<std::string>()));
    }
  };
  const double gap = e.stream["reset"]["gap_s"].get<double>();
  const std::vector<double> times{0.0, 0.033, 0.066, 0.5};  // a 0.43 s gap before the last
  double last = 0;
  cv::Mat carried;
  for (size_t t = 0; t < times.size(); ++t) {
    if (t == 0 || times[t] - last > gap) zero();
    last = times[t];
    std::map<std::string, cv::Mat> in{{"depth", DepthBlob(depths_[t])},
                                      {"color", ColorBlob(colors_[t])},
                                      {"mask", MaskBlob(mask_, depths_[t].size())}};
    for (const auto& [k, v] : state) in[k] = v;
    std::map<std::string, cv::Mat> out = net.Run(in, outputs);
    for (const Json& s : e.stream["state"]) {
      state[s["input"].get<std::string>()] = out.at(s["output"].get<std::string>());
    }
    const cv::Mat expected = reference.Next(colors_[t], depths_[t], mask_, times[t], true);
    EXPECT_LE(cv::norm(expected, BlobPlane(out["denoised"]), cv::NORM_INF), kFp32ToleranceM)
        << "frame " << t;
    if (t == 2) {
      // What the last frame would give with the state carried on: not the reset result.
      std::map<std::string, cv::Mat> carry_in = in;
      carry_in["depth"] = DepthBlob(depths_[3]);
      carry_in["color"] = ColorBlob(colors_[3]);
      for (const auto& [k, v] : state) carry_in[k] = v;
      carried = BlobPlane(net.Run(carry_in, {"denoised"}).at("denoised"));
    }
    if (t == 3) {
      EXPECT_GT(cv::norm(carried, BlobPlane(out["denoised"]), cv::NORM_INF), 1e-4);
    }
  }
  EXPECT_EQ(reference.streams(), 2u);
}

TEST_F(OnnxExportTest, MissingOrDamagedModelsAreRefusedByNameAndNothingIsWritten) {
  ExportOptions o;
  o.model = dir_.path() / "absent";
  EXPECT_TRUE(Contains(InputErrorMessage([&] { BuildOnnxExport(o); }), "absent"));

  UNetOptions uo;
  uo.width = 2;
  uo.levels = 1;
  const fs::path model = MakeUNet("u", uo, Json::object());
  // A truncated weights file: refused naming weights.pt (model.json's checksum).
  const fs::path damaged = dir_.path() / "damaged";
  fs::copy(model, damaged);
  const std::string weights = ReadTextFile(damaged / kModelWeightsFile);
  WriteFileAtomic(damaged / kModelWeightsFile, weights.substr(0, weights.size() / 2), true);
  o.model = damaged;
  EXPECT_TRUE(Contains(InputErrorMessage([&] { BuildOnnxExport(o); }), "weights.pt"));
  // model.json that is not JSON.
  const fs::path garbled = dir_.path() / "garbled";
  fs::copy(model, garbled);
  WriteFileAtomic(garbled / kModelJsonFile, "{not json", true);
  o.model = garbled;
  EXPECT_TRUE(Contains(InputErrorMessage([&] { BuildOnnxExport(o); }), "model.json"));
  // --temporal on a single model.
  o.model = model;
  o.temporal = true;
  EXPECT_TRUE(Contains(InputErrorMessage([&] { BuildOnnxExport(o); }), "stack"));
  // Half a size.
  o.temporal = false;
  o.height = 10;
  EXPECT_TRUE(Contains(InputErrorMessage([&] { BuildOnnxExport(o); }), "--width"));

  // An existing file is kept without force; with it, replaced.
  o.height = 0;
  const OnnxExport e = BuildOnnxExport(o);
  const fs::path out = dir_.path() / "model.onnx";
  WriteFileAtomic(out, "user's file", false);
  EXPECT_TRUE(Contains(InputErrorMessage([&] { WriteOnnxExport(e, out, false); }), "model.onnx"));
  EXPECT_EQ(ReadTextFile(out), "user's file");
  WriteOnnxExport(e, out, true);
  EXPECT_EQ(ReadOnnxModel(out).graph().node_size(), e.model.graph().node_size());
}

}  // namespace
}  // namespace pairdepth
