// TemporalDenoiser: U then L, frame by frame, carrying L's state. Includes LibTorch.

#include "pairdepth/infer/temporal_denoiser.h"

#include <torch/cuda.h>
#include <torch/torch.h>

#include <algorithm>
#include <iomanip>
#include <sstream>

#include "pairdepth/nn/model_io.h"
#include "pairdepth/nn/temporal_unet.h"
#include "pairdepth/nn/unet.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"

namespace pairdepth {

namespace fs = std::filesystem;

bool IsStackFolder(const fs::path& folder) {
  std::error_code ec;
  return !fs::exists(folder / kModelJsonFile, ec) &&
         fs::is_regular_file(folder / "U" / kModelJsonFile, ec);
}

fs::path SingleFrameModelFolder(const fs::path& folder) {
  return IsStackFolder(folder) ? folder / "U" : folder;
}

struct TemporalDenoiser::Impl {
  fs::path stack;
  std::string device_name;
  torch::Device device{torch::kCPU};
  UNet first{nullptr};
  TemporalUNet second{nullptr};
  ModelInfo first_info;
  TemporalModelInfo second_info;
  MaskSettings mask;
  std::string first_json_fnv, second_json_fnv;
  double reset_gap_s = 0;
  double trained_sample_interval_s = 0;  // 0: L's model.json does not say
  TemporalState state;
  bool has_last = false;
  double last_timestamp_s = 0;
  size_t frames_in_stream = 0, streams = 0;
};

TemporalDenoiser::TemporalDenoiser(const fs::path& stack, const TemporalDenoiserOptions& options)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.stack = stack;
  std::error_code ec;
  if (!fs::is_directory(stack, ec)) {
    THROW_INPUT_ERROR << stack.string() << ": model stack folder does not exist";
  }
  if (!fs::is_regular_file(stack / "L" / kModelJsonFile, ec)) {
    THROW_INPUT_ERROR << (stack / "L" / kModelJsonFile).string()
                      << ": not found; --temporal needs a stack folder with the temporal model L "
                         "(pairdepth train --stage all --out "
                      << stack.string() << ")";
  }
  if (!fs::is_regular_file(stack / "U" / kModelJsonFile, ec)) {
    THROW_INPUT_ERROR << (stack / "U" / kModelJsonFile).string()
                      << ": not found; the stack lacks its first-level UNet U";
  }
  if (options.denoiser.device == "cuda") {
    if (!torch::cuda::is_available()) {
      THROW_INPUT_ERROR << "--device cuda: CUDA is not available (this LibTorch was built "
                           "without CUDA, or no GPU is visible); use --device cpu";
    }
    m.device = torch::Device(torch::kCUDA);
  } else if (options.denoiser.device != "cpu") {
    THROW_INPUT_ERROR << "--device '" << options.denoiser.device << "': expected cpu or cuda";
  }
  m.device_name = options.denoiser.device;
  THROW_CHECK_GE(options.denoiser.threads, 0);
  if (options.denoiser.threads > 0) torch::set_num_threads(options.denoiser.threads);
  if (!(options.reset_gap_s >= 0.0)) THROW_INPUT_ERROR << "--reset-gap-ms: need >= 0";

  LoadedModel first = LoadModel(stack / "U", m.device);
  m.first = first.model;
  m.first_info = first.info;
  if (options.denoiser.channels_last) ToChannelsLast(m.first);
  m.first->eval();
  LoadedTemporalModel second = LoadTemporalModel(stack / "L", m.device);
  m.second = second.model;
  m.second_info = second.info;
  m.second->eval();
  const fs::path l_json = stack / "L" / kModelJsonFile;
  const Json& training = m.second_info.training;
  const JsonField tf(l_json.string(), &training, "training");
  const std::string u_fnv = tf["stack"]["U_fnv1a64"].String();
  if (u_fnv != m.first_info.weights_fnv1a64) {
    THROW_INPUT_ERROR << l_json.string() << ": L was trained beside a U with weights " << u_fnv
                      << ", but " << (stack / "U").string() << " holds "
                      << m.first_info.weights_fnv1a64
                      << "; retrain L (pairdepth train --stage temporal --force)";
  }
  m.reset_gap_s =
      options.reset_gap_s > 0 ? options.reset_gap_s : tf["max_step_gap_s"].PositiveDouble();
  if (tf.Has("median_sample_interval_s")) {
    m.trained_sample_interval_s = std::max(0.0, tf["median_sample_interval_s"].FiniteDouble());
  }
  m.first_json_fnv = Fnv1a64Hex(ReadTextFile(stack / "U" / kModelJsonFile));
  m.second_json_fnv = Fnv1a64Hex(ReadTextFile(l_json));
  if (m.first_info.training.is_object() && m.first_info.training.contains("mask")) {
    m.mask = MaskSettingsFromJson(JsonField((stack / "U" / kModelJsonFile).string(),
                                            &m.first_info.training.at("mask"), "training.mask"));
  }
}

TemporalDenoiser::~TemporalDenoiser() = default;
TemporalDenoiser::TemporalDenoiser(TemporalDenoiser&&) noexcept = default;
TemporalDenoiser& TemporalDenoiser::operator=(TemporalDenoiser&&) noexcept = default;

void TemporalDenoiser::Reset() {
  impl_->state.Reset();
  impl_->has_last = false;
  impl_->frames_in_stream = 0;
}

cv::Mat TemporalDenoiser::Next(const cv::Mat& color_bgr, const cv::Mat& depth_m,
                               const cv::Mat& mask, double timestamp_s, bool apply_mask,
                               cv::Mat* first_level) {
  Impl& m = *impl_;
  THROW_CHECK_EQ(color_bgr.type(), CV_8UC3);
  THROW_CHECK_EQ(depth_m.type(), CV_32FC1);
  THROW_CHECK_MSG(color_bgr.size() == depth_m.size(), "colour " << color_bgr.size()
                                                                << " must be in the depth view, "
                                                                << depth_m.size());
  THROW_CHECK(!depth_m.empty());
  THROW_CHECK_MSG(std::isfinite(timestamp_s), "timestamp " << timestamp_s);
  if (!m.has_last || timestamp_s - m.last_timestamp_s > m.reset_gap_s ||
      timestamp_s < m.last_timestamp_s) {
    m.state.Reset();
    m.frames_in_stream = 0;
    ++m.streams;
  }
  m.has_last = true;
  m.last_timestamp_s = timestamp_s;
  ++m.frames_in_stream;

  TemporalInput input;
  input.frame = UNetInputFromMats(color_bgr, depth_m, mask).To(m.device);
  c10::InferenceMode inference;
  // U's raw output, as the out-of-fold predictions L trained on were stored (clamped >= 0).
  input.first_level_m = m.first->forward(input.frame).nan_to_num(0.0, 0.0, 0.0).clamp_min(0.0);
  torch::Tensor out = m.second->forward(input, &m.state).nan_to_num(0.0, 0.0, 0.0);
  const auto finish = [&](torch::Tensor t) {
    torch::Tensor keep = t > 0.0;
    if (apply_mask) keep = keep.logical_and(input.frame.mask > 0.5);
    return DepthTensorToMat(torch::where(keep, t, torch::zeros_like(t)));
  };
  if (first_level != nullptr) *first_level = finish(input.first_level_m);
  return finish(out);
}

size_t TemporalDenoiser::frames_in_stream() const { return impl_->frames_in_stream; }
size_t TemporalDenoiser::streams() const { return impl_->streams; }
size_t TemporalDenoiser::StateBytes() const { return impl_->state.Bytes(); }
double TemporalDenoiser::reset_gap_s() const { return impl_->reset_gap_s; }
double TemporalDenoiser::trained_sample_interval_s() const {
  return impl_->trained_sample_interval_s;
}

std::string TemporalRateWarning(double trained_interval_s, double recording_interval_s) {
  if (!(trained_interval_s > 0.0) || !(recording_interval_s > 0.0)) return "";
  const double ratio = recording_interval_s / trained_interval_s;
  if (ratio >= 0.7 && ratio <= 1.4) return "";
  std::ostringstream out;
  out << std::fixed << std::setprecision(1) << "L was trained on frames "
      << trained_interval_s * 1e3 << " ms apart, but this recording's are "
      << recording_interval_s * 1e3 << " ms apart: L "
      << (ratio < 1.0 ? "averages over a shorter time than it learnt to; retrain L on a "
                        "dataset of every frame (build-dataset --frame-stride 1)"
                      : "meets more motion between frames than it learnt to; retrain L on "
                        "takes at this frame rate (or with a larger --frame-stride)");
  return out.str();
}
const fs::path& TemporalDenoiser::stack_folder() const { return impl_->stack; }
const MaskSettings& TemporalDenoiser::training_mask() const { return impl_->mask; }
const std::string& TemporalDenoiser::device() const { return impl_->device_name; }

Json TemporalDenoiser::ModelSummary() const {
  const Impl& m = *impl_;
  const auto member = [](const fs::path& folder, const std::string& json_fnv, int64_t bytes,
                         const std::string& fnv, int64_t params, const Json& architecture) {
    return Json{{"folder", fs::absolute(folder).lexically_normal().string()},
                {"model_json_fnv1a64", json_fnv},
                {"weights_bytes", bytes},
                {"weights_fnv1a64", fnv},
                {"parameter_count", params},
                {"architecture", architecture}};
  };
  return {{"stack", fs::absolute(m.stack).lexically_normal().string()},
          {"U", member(m.stack / "U", m.first_json_fnv, m.first_info.weights_bytes,
                       m.first_info.weights_fnv1a64, m.first_info.parameter_count,
                       UNetOptionsToJson(m.first_info.architecture))},
          {"L", member(m.stack / "L", m.second_json_fnv, m.second_info.weights_bytes,
                       m.second_info.weights_fnv1a64, m.second_info.parameter_count,
                       TemporalUNetOptionsToJson(m.second_info.architecture))},
          {"reset_gap_s", m.reset_gap_s},
          {"training_mask", MaskSettingsToJson(m.mask)}};
}

double TemporalDenoiser::ForwardFlops(int height, int width) const {
  return impl_->first->ForwardFlops(height, width) + impl_->second->ForwardFlops(height, width);
}

}  // namespace pairdepth
