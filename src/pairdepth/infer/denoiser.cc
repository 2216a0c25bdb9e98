// Denoiser: a loaded model folder applied to one frame. The only TU of infer/ that
// includes LibTorch.

#include "pairdepth/infer/denoiser.h"

#include <torch/cuda.h>
#include <torch/torch.h>

#include <limits>
#include <opencv2/imgproc.hpp>

#include "pairdepth/infer/temporal_denoiser.h"
#include "pairdepth/nn/model_io.h"
#include "pairdepth/nn/unet.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"

namespace pairdepth {

namespace fs = std::filesystem;

struct Denoiser::Impl {
  fs::path folder;
  std::string device_name;
  torch::Device device{torch::kCPU};
  UNet model{nullptr};
  ModelInfo info;
  MaskSettings mask;
  std::string model_json_fnv1a64;
};

namespace {

torch::Device ParseDevice(const std::string& name) {
  if (name == "cpu") return torch::Device(torch::kCPU);
  if (name == "cuda") {
    if (!torch::cuda::is_available()) {
      THROW_INPUT_ERROR << "--device cuda: CUDA is not available (this LibTorch was built "
                           "without CUDA, or no GPU is visible); use --device cpu";
    }
    return torch::Device(torch::kCUDA);
  }
  THROW_INPUT_ERROR << "--device '" << name << "': expected cpu or cuda";
}

}  // namespace

Denoiser::Denoiser(const fs::path& model_folder, const DenoiserOptions& options)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.device = ParseDevice(options.device);  // before the (slower) load: fail fast
  m.device_name = options.device;
  THROW_CHECK_GE(options.threads, 0);
  if (options.threads > 0) torch::set_num_threads(options.threads);
  // A stack folder (train --stage all) stands for its first-level U.
  m.folder = SingleFrameModelFolder(model_folder);
  LoadedModel loaded = LoadModel(m.folder, m.device);
  m.model = loaded.model;
  m.info = std::move(loaded.info);
  if (options.channels_last) ToChannelsLast(m.model);
  m.model->eval();
  const fs::path json_file = m.folder / kModelJsonFile;
  m.model_json_fnv1a64 = Fnv1a64Hex(ReadTextFile(json_file));
  if (m.info.training.is_object() && m.info.training.contains("mask")) {
    m.mask = MaskSettingsFromJson(
        JsonField(json_file.string(), &m.info.training.at("mask"), "training.mask"));
  }
}

Denoiser::~Denoiser() = default;
Denoiser::Denoiser(Denoiser&&) noexcept = default;
Denoiser& Denoiser::operator=(Denoiser&&) noexcept = default;

cv::Mat Denoiser::Denoise(const cv::Mat& color_bgr, const cv::Mat& depth_m, const cv::Mat& mask,
                          bool apply_mask) const {
  THROW_CHECK_EQ(color_bgr.type(), CV_8UC3);
  THROW_CHECK_EQ(depth_m.type(), CV_32FC1);
  THROW_CHECK_MSG(color_bgr.size() == depth_m.size(), "colour " << color_bgr.size()
                                                                << " must be in the depth view, "
                                                                << depth_m.size());
  THROW_CHECK(!depth_m.empty());
  const UNetInput input = UNetInputFromMats(color_bgr, depth_m, mask).To(impl_->device);
  c10::InferenceMode inference;
  UNet model = impl_->model;  // shares the module; eval mode, never changed here
  torch::Tensor out = model->forward(input).nan_to_num(0.0, 0.0, 0.0);
  torch::Tensor keep = out > 0.0;
  if (apply_mask) keep = keep.logical_and(input.mask > 0.5);
  out = torch::where(keep, out, torch::zeros_like(out));
  return DepthTensorToMat(out);
}

const fs::path& Denoiser::model_folder() const { return impl_->folder; }
const MaskSettings& Denoiser::training_mask() const { return impl_->mask; }
const std::string& Denoiser::device() const { return impl_->device_name; }

Json Denoiser::ModelSummary() const {
  const ModelInfo& info = impl_->info;
  Json summary = {{"folder", fs::absolute(impl_->folder).lexically_normal().string()},
                  {"model_json_fnv1a64", impl_->model_json_fnv1a64},
                  {"weights_bytes", info.weights_bytes},
                  {"weights_fnv1a64", info.weights_fnv1a64},
                  {"parameter_count", info.parameter_count},
                  {"architecture", UNetOptionsToJson(info.architecture)},
                  {"training_mask", MaskSettingsToJson(impl_->mask)}};
  // What the fitted depth correction does (model.json's training section), for the report.
  if (info.training.contains("depth_correction")) {
    summary["depth_correction"] = info.training["depth_correction"];
  }
  return summary;
}

double Denoiser::ForwardFlops(int height, int width) const {
  return impl_->model->ForwardFlops(height, width);
}

void CheckHoleMargin(int margin_px) {
  if (margin_px < 0 || margin_px > 50) {
    THROW_INPUT_ERROR << "--hole-margin: " << margin_px << " px is outside [0, 50]";
  }
}

size_t KeepMeasuredDepth(const cv::Mat& input_depth_m, int margin_px, cv::Mat* denoised_m) {
  THROW_CHECK(input_depth_m.type() == CV_32FC1 && denoised_m->type() == CV_32FC1 &&
              input_depth_m.size() == denoised_m->size());
  THROW_CHECK_GE(margin_px, 0);
  // NaN compares false: a hole; so is infinity.
  cv::Mat unmeasured = ~(input_depth_m > 0.0f);
  unmeasured.setTo(255, input_depth_m == std::numeric_limits<float>::infinity());
  if (margin_px > 0) {
    cv::dilate(unmeasured, unmeasured,
               cv::getStructuringElement(cv::MORPH_ELLIPSE,
                                         cv::Size(2 * margin_px + 1, 2 * margin_px + 1)),
               cv::Point(-1, -1), 1, cv::BORDER_CONSTANT, cv::Scalar(0));
  }
  const size_t cleared = static_cast<size_t>(cv::countNonZero(unmeasured & (*denoised_m > 0.0f)));
  denoised_m->setTo(0.0f, unmeasured);
  return cleared;
}

}  // namespace pairdepth
