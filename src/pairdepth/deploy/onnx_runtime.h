#pragma once
// A second runtime for exported models: OpenCV DNN (cv::dnn::readNetFromONNX, OpenCV 4.6
// from Debian, already a dependency of pairdepth). Validates that an export means what
// LibTorch computes without any pairdepth code on the path: `pairdepth export --check`, the
// export tests and bench_export run the model through it.
//
// OpenCV 4.6 needs static shapes and FP32 tensors, so the model is first specialised to
// the input sizes given (onnx_graph.h SpecializeInputShapes) and FP16 weights are widened
// (WidenFloat16); both are in memory only.

#include <onnx/onnx_pb.h>

#include <map>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace pairdepth {

class OpenCvOnnxNet {
 public:
  // `input_shapes`: every graph input's sizes (NCHW). InputError (naming `what`) when
  // OpenCV cannot import the model, with OpenCV's message: for an op it lacks, that names
  // the node.
  OpenCvOnnxNet(const onnx::ModelProto& model,
                const std::map<std::string, std::vector<int64_t>>& input_shapes,
                const std::string& what);
  ~OpenCvOnnxNet();
  OpenCvOnnxNet(OpenCvOnnxNet&&) noexcept;

  // Runs one pass: `inputs` maps every graph input to a float blob of its shape (cv::Mat
  // with dims = rank, CV_32F, as cv::dnn::blobFromImage makes); returns the named outputs
  // as blobs (deep copies). InputError on a failure inside OpenCV.
  std::map<std::string, cv::Mat> Run(const std::map<std::string, cv::Mat>& inputs,
                                     const std::vector<std::string>& outputs);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// A CV_32F blob [1, channels, H, W] from a CV_32FC1 image (channels 1) or, for colour, a
// CV_8UC3 BGR image as RGB in [0, 1] (what the exported graph takes).
cv::Mat DepthBlob(const cv::Mat& depth_m);
cv::Mat ColorBlob(const cv::Mat& color_bgr);
// A mask image (CV_8UC1, nonzero = foreground; empty = all) as a 0/1 blob of `size`.
cv::Mat MaskBlob(const cv::Mat& mask, cv::Size size);
// A zero blob of these dims.
cv::Mat ZeroBlob(const std::vector<int64_t>& dims);
// The [1,1,H,W] blob's plane as a CV_32FC1 image (a copy).
cv::Mat BlobPlane(const cv::Mat& blob);

}  // namespace pairdepth
