#include "pairdepth/pipeline/model_methods.h"

#include <filesystem>
#include <memory>

#include "pairdepth/infer/denoiser.h"
#include "pairdepth/infer/temporal_denoiser.h"

namespace pairdepth {
namespace {

class UNetMethod : public DepthMethod {
 public:
  explicit UNetMethod(const std::filesystem::path& model) : denoiser_(model) {}
  std::string Name() const override { return "unet"; }
  cv::Mat Predict(const SampleImages& images, const DatasetSample&) override {
    // The sample's mask is the one the dataset (and so the model) was made with.
    return denoiser_.Denoise(images.lq_color, images.lq_depth_m, images.mask, true);
  }
  // One frame at a time: LibTorch already uses every thread inside a frame.
  bool Concurrent() const override { return false; }
  Json Info() const override { return denoiser_.ModelSummary(); }
  std::filesystem::path ModelDir() const override { return denoiser_.model_folder(); }

 private:
  Denoiser denoiser_;
};

// The full two-level model: U then L over each run of consecutive samples, in order, with
// L's state carried (the evaluation calls Reset() at every run's start).
class TemporalMethod : public DepthMethod {
 public:
  explicit TemporalMethod(const std::filesystem::path& stack) : denoiser_(stack) {}
  std::string Name() const override { return "temporal"; }
  cv::Mat Predict(const SampleImages& images, const DatasetSample& sample) override {
    return denoiser_.Next(images.lq_color, images.lq_depth_m, images.mask, sample.lq_timestamp_s,
                          true);
  }
  void Reset() override { denoiser_.Reset(); }
  bool Concurrent() const override { return false; }
  Json Info() const override { return denoiser_.ModelSummary(); }
  std::filesystem::path ModelDir() const override { return denoiser_.stack_folder() / "L"; }

 private:
  TemporalDenoiser denoiser_;
};

}  // namespace

void RegisterModelMethods(MethodRegistry* registry) {
  registry->Register("unet", "unet:MODEL_DIR", MethodArgument::kRequired,
                     [](const std::string& argument, const MethodContext&) {
                       return std::make_unique<UNetMethod>(argument);
                     });
  registry->Register("temporal", "temporal:MODELS_DIR", MethodArgument::kRequired,
                     [](const std::string& argument, const MethodContext&) {
                       return std::make_unique<TemporalMethod>(argument);
                     });
}

}  // namespace pairdepth
