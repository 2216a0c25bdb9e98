#include "pairdepth/deploy/onnx_runtime.h"

#include <opencv2/dnn.hpp>
#include <opencv2/imgproc.hpp>

#include "pairdepth/deploy/onnx_graph.h"
#include "pairdepth/util/check.h"

namespace pairdepth {

struct OpenCvOnnxNet::Impl {
  cv::dnn::Net net;
  std::string what;
};

OpenCvOnnxNet::OpenCvOnnxNet(const onnx::ModelProto& model,
                             const std::map<std::string, std::vector<int64_t>>& input_shapes,
                             const std::string& what)
    : impl_(std::make_unique<Impl>()) {
  impl_->what = what;
  onnx::ModelProto pinned = SpecializeInputShapes(model, input_shapes);
  if (HasFloat16(pinned)) pinned = WidenFloat16(pinned);
  std::string bytes;
  THROW_CHECK(pinned.SerializeToString(&bytes));
  try {
    impl_->net = cv::dnn::readNetFromONNX(bytes.data(), bytes.size());
  } catch (const cv::Exception& e) {
    THROW_INPUT_ERROR << what << ": OpenCV DNN " << CV_VERSION
                      << " cannot import the model: " << e.what();
  }
  if (impl_->net.empty()) {
    THROW_INPUT_ERROR << what << ": OpenCV DNN " << CV_VERSION << " imported an empty network";
  }
  impl_->net.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
  impl_->net.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
}

OpenCvOnnxNet::~OpenCvOnnxNet() = default;
OpenCvOnnxNet::OpenCvOnnxNet(OpenCvOnnxNet&&) noexcept = default;

std::map<std::string, cv::Mat> OpenCvOnnxNet::Run(const std::map<std::string, cv::Mat>& inputs,
                                                  const std::vector<std::string>& outputs) {
  std::vector<cv::Mat> blobs;
  try {
    for (const auto& [name, blob] : inputs) impl_->net.setInput(blob, name);
    std::vector<cv::String> names(outputs.begin(), outputs.end());
    impl_->net.forward(blobs, names);
  } catch (const cv::Exception& e) {
    THROW_INPUT_ERROR << impl_->what << ": OpenCV DNN failed to run the model: " << e.what();
  }
  THROW_CHECK_EQ(blobs.size(), outputs.size());
  std::map<std::string, cv::Mat> out;
  for (size_t i = 0; i < outputs.size(); ++i) out[outputs[i]] = blobs[i].clone();
  return out;
}

cv::Mat DepthBlob(const cv::Mat& depth_m) {
  THROW_CHECK_EQ(depth_m.type(), CV_32FC1);
  const int dims[4] = {1, 1, depth_m.rows, depth_m.cols};
  cv::Mat blob(4, dims, CV_32F);
  depth_m.copyTo(cv::Mat(depth_m.rows, depth_m.cols, CV_32F, blob.ptr<float>()));
  return blob;
}

cv::Mat ColorBlob(const cv::Mat& color_bgr) {
  THROW_CHECK_EQ(color_bgr.type(), CV_8UC3);
  // swapRB: BGR -> RGB; scale 1/255; NCHW.
  return cv::dnn::blobFromImage(color_bgr, 1.0 / 255.0, cv::Size(), cv::Scalar(), true, false,
                                CV_32F);
}

cv::Mat MaskBlob(const cv::Mat& mask, cv::Size size) {
  cv::Mat plane(size, CV_32FC1, cv::Scalar(1.0f));
  if (!mask.empty()) {
    THROW_CHECK_EQ(mask.type(), CV_8UC1);
    THROW_CHECK(mask.size() == size);
    plane.setTo(0.0f, mask == 0);
  }
  return DepthBlob(plane);
}

cv::Mat ZeroBlob(const std::vector<int64_t>& dims) {
  std::vector<int> d(dims.begin(), dims.end());
  return cv::Mat(static_cast<int>(d.size()), d.data(), CV_32F, cv::Scalar(0.0f));
}

cv::Mat BlobPlane(const cv::Mat& blob) {
  THROW_CHECK_MSG(blob.dims == 4 && blob.size[0] == 1 && blob.size[1] == 1,
                  "expected a [1,1,H,W] blob");
  return cv::Mat(blob.size[2], blob.size[3], CV_32FC1, const_cast<float*>(blob.ptr<float>()))
      .clone();
}

}  // namespace pairdepth
