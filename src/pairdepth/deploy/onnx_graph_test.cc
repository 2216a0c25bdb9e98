// The graph builder writes models the ONNX checker accepts; shape folding turns a dynamic
// graph into one OpenCV DNN 4.6 runs with the same results; FP16 weights round and widen
// back exactly; unreadable model files are refused by name.

#include "pairdepth/deploy/onnx_graph.h"

#include <gtest/gtest.h>

#include <opencv2/core.hpp>

#include "pairdepth/deploy/onnx_runtime.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

namespace fs = std::filesystem;
constexpr int kFloat = onnx::TensorProto_DataType_FLOAT;

// y = x replicate-padded to a multiple of 8, sizes computed from Shape(x) (dynamic) as the
// exporter does, then cropped back; z = the padded tensor.
onnx::ModelProto PadCropModel() {
  OnnxGraphBuilder b("pad_crop");
  const std::string x = b.Input("x", kFloat, {1, 1, "H", "W"}, "input");
  const std::string hw = b.Node("Slice", {b.Node("Shape", {x}), b.Int64({2}), b.Int64({4})});
  const std::string m = b.Int64({8, 8});
  const std::string padded =
      b.Node("Mul", {b.Node("Div", {b.Node("Add", {hw, b.Int64({7, 7})}), m}), m});
  const std::string total = b.Node("Sub", {padded, hw});
  const std::string before = b.Node("Div", {total, b.Int64({2, 2})});
  const std::string after = b.Node("Sub", {total, before});
  const std::string pads =
      b.Node("Concat", {b.Int64({0, 0}), before, b.Int64({0, 0}), after}, {{"axis", int64_t{0}}});
  const std::string z = b.Node("Pad", {x, pads}, {{"mode", std::string("edge")}});
  const std::string y = b.Node("Slice", {z, before, b.Node("Add", {before, hw}), b.Int64({2, 3})});
  b.Output(z, "z", kFloat, {1, 1, "Hp", "Wp"}, "padded");
  b.Output(y, "y", kFloat, {1, 1, "H", "W"}, "cropped back");
  return b.Finish(13, "test", {{"k", "v"}}, "test model");
}

TEST(OnnxGraph, BuiltModelPassesTheCheckerAndKeepsItsMetadata) {
  const onnx::ModelProto model = PadCropModel();
  CheckOnnxModel(model, "pad_crop");
  EXPECT_EQ(OnnxMetadata(model).at("k"), "v");
  EXPECT_EQ(model.opset_import(0).version(), 13);
  EXPECT_EQ(OnnxValueDims(model, "x"), (std::vector<int64_t>{1, 1, -1, -1}));
  // Opsets the graph's ops do not have in this form are refused.
  OnnxGraphBuilder b("g");
  EXPECT_TRUE(Contains(InputErrorMessage([&] { b.Finish(12, "test", {}, ""); }), "--opset 12"));
  // A graph the checker refuses (a node reading a tensor nobody makes) is an InputError.
  OnnxGraphBuilder bad("bad");
  const std::string x = bad.Input("x", kFloat, {1}, "");
  bad.Output(bad.Node("Add", {x, "nowhere"}), "y", kFloat, {1}, "");
  EXPECT_TRUE(Contains(
      InputErrorMessage([&] { CheckOnnxModel(bad.Finish(13, "t", {}, ""), "bad"); }), "checker"));
}

TEST(OnnxGraph, SpecializingFoldsTheShapeArithmeticAndOpenCvRunsIt) {
  const onnx::ModelProto model = PadCropModel();
  const onnx::ModelProto pinned = SpecializeInputShapes(model, {{"x", {1, 1, 13, 21}}});
  CheckOnnxModel(pinned, "pinned");
  for (const auto& node : pinned.graph().node()) {
    EXPECT_NE(node.op_type(), "Shape");
    EXPECT_NE(node.op_type(), "Div");  // all integer arithmetic became constants
  }
  EXPECT_EQ(OnnxValueDims(pinned, "x"), (std::vector<int64_t>{1, 1, 13, 21}));
  cv::Mat image(13, 21, CV_32FC1);
  cv::randu(image, 0.0, 1.0);
  OpenCvOnnxNet net(model, {{"x", {1, 1, 13, 21}}}, "test");
  auto out = net.Run({{"x", DepthBlob(image)}}, {"y", "z"});
  EXPECT_EQ(cv::norm(BlobPlane(out["y"]), image, cv::NORM_INF), 0.0);
  const cv::Mat z = BlobPlane(out["z"]);
  ASSERT_EQ(z.rows, 16);
  ASSERT_EQ(z.cols, 24);
  // 3 rows of padding: 1 above, 2 below; 3 columns: 1 left, 2 right; replicated.
  EXPECT_EQ(z.at<float>(0, 0), image.at<float>(0, 0));
  EXPECT_EQ(z.at<float>(15, 23), image.at<float>(12, 20));
  EXPECT_EQ(z.at<float>(1, 1), image.at<float>(0, 0));
  EXPECT_EQ(z.at<float>(14, 22), image.at<float>(12, 20));
  // A size that contradicts a fixed dim is refused.
  EXPECT_TRUE(Contains(InputErrorMessage([&] {
                         SpecializeInputShapes(model, {{"x", {2, 1, 8, 8}}});
                       }),
                       "fixed at 1"));
}

TEST(OnnxGraph, Float16WeightsRoundToNearestAndWidenExactly) {
  OnnxGraphBuilder b("half");
  const std::string x = b.Input("x", kFloat, {1, 1, 2, 2}, "");
  const std::vector<float> values{1.0f, 0.1f, -3.14159f, 1e-3f};
  const std::string w = b.Weight("w", values, {1, 1, 2, 2}, true);
  const std::string xh = b.Node("Cast", {x}, {{"to", int64_t{onnx::TensorProto_DataType_FLOAT16}}});
  const std::string y = b.Node("Cast", {b.Node("Mul", {xh, w})}, {{"to", int64_t{kFloat}}});
  b.Output(y, "y", kFloat, {1, 1, 2, 2}, "");
  const onnx::ModelProto model = b.Finish(13, "t", {}, "");
  CheckOnnxModel(model, "half");
  EXPECT_TRUE(HasFloat16(model));
  const onnx::ModelProto wide = WidenFloat16(model);
  EXPECT_FALSE(HasFloat16(wide));
  OpenCvOnnxNet net(model, {}, "test");
  cv::Mat ones(2, 2, CV_32FC1, cv::Scalar(1.0f));
  const cv::Mat got = BlobPlane(net.Run({{"x", DepthBlob(ones)}}, {"y"}).at("y"));
  for (int i = 0; i < 4; ++i) {
    const float expected = static_cast<float>(cv::float16_t(values[i]));
    EXPECT_EQ(got.at<float>(i / 2, i % 2), expected);
    EXPECT_NEAR(expected, values[i], std::abs(values[i]) * 1e-3);  // 11-bit mantissa
  }
}

TEST(OnnxGraph, FloatConstantsAreNeverSharedSoOpenCvDividesEachOnce) {
  // OpenCV DNN 4.6 inverts a Div's constant divisor in place: with one initializer for
  // both divisions the second multiplied by 4 instead of dividing.
  OnnxGraphBuilder b("div");
  const std::string x = b.Input("x", kFloat, {1, 1, 2, 2}, "");
  const std::string c1 = b.Float({4.0f}, {1, 1, 1, 1});
  const std::string c2 = b.Float({4.0f}, {1, 1, 1, 1});
  EXPECT_NE(c1, c2);
  b.Output(b.Node("Div", {x, c1}), "y1", kFloat, {1, 1, 2, 2}, "");
  b.Output(b.Node("Div", {x, c2}), "y2", kFloat, {1, 1, 2, 2}, "");
  OpenCvOnnxNet net(b.Finish(13, "t", {}, ""), {}, "test");
  cv::Mat eight(2, 2, CV_32FC1, cv::Scalar(8.0f));
  auto out = net.Run({{"x", DepthBlob(eight)}}, {"y1", "y2"});
  EXPECT_FLOAT_EQ(BlobPlane(out["y1"]).at<float>(1, 1), 2.0f);
  EXPECT_FLOAT_EQ(BlobPlane(out["y2"]).at<float>(1, 1), 2.0f);
}

TEST(OnnxGraph, UnreadableModelFilesAreRefusedByName) {
  ScopedTempDir dir;
  EXPECT_TRUE(Contains(InputErrorMessage([&] { ReadOnnxModel(dir / "none.onnx"); }),
                       "none.onnx: file not found"));
  WriteTestFile(dir / "text.onnx", "this is not protobuf \xff\xff\xff");
  EXPECT_TRUE(Contains(InputErrorMessage([&] { ReadOnnxModel(dir / "text.onnx"); }), "text.onnx"));
  // Truncated: half of a real model.
  const onnx::ModelProto model = PadCropModel();
  WriteOnnxModel(model, dir / "full.onnx", false);
  EXPECT_EQ(ReadOnnxModel(dir / "full.onnx").graph().node_size(), model.graph().node_size());
  const std::string bytes = ReadFileBytes(dir / "full.onnx");
  WriteTestFile(dir / "half.onnx", bytes.substr(0, bytes.size() / 2));
  EXPECT_TRUE(Contains(InputErrorMessage([&] { ReadOnnxModel(dir / "half.onnx"); }), "half.onnx"));
  // Never replaced without overwrite.
  EXPECT_TRUE(Contains(InputErrorMessage([&] { WriteOnnxModel(model, dir / "full.onnx", false); }),
                       "full.onnx"));
}

}  // namespace
}  // namespace pairdepth
