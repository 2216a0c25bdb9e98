#include "pairdepth/pipeline/model_methods.h"

#include <filesystem>
#include <memory>

#include "pairdepth/infer/denoiser.h"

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

}  // namespace

void RegisterModelMethods(MethodRegistry* registry) {
  registry->Register("unet", "unet:MODEL_DIR", MethodArgument::kRequired,
                     [](const std::string& argument, const MethodContext&) {
                       return std::make_unique<UNetMethod>(argument);
                     });
}

}  // namespace pairdepth
