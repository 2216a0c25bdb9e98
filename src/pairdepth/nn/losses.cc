#include "pairdepth/nn/losses.h"

#include "pairdepth/util/check.h"

namespace pairdepth {

torch::Tensor LossMask(const torch::Tensor& target_m, const torch::Tensor& mask) {
  THROW_CHECK_MSG(target_m.sizes() == mask.sizes(),
                  "target " << target_m.sizes() << " vs. mask " << mask.sizes());
  return target_m.gt(0.0).logical_and(mask.gt(0.5));
}

torch::Tensor MaskedL1Loss(const torch::Tensor& prediction_m, const torch::Tensor& target_m,
                           const torch::Tensor& mask) {
  THROW_CHECK_MSG(prediction_m.sizes() == target_m.sizes(),
                  "prediction " << prediction_m.sizes() << " vs. target " << target_m.sizes());
  const torch::Tensor valid = LossMask(target_m, mask);
  // Selecting (rather than multiplying by the mask) keeps NaN at excluded pixels out of both
  // the value and the gradient: masked_select's backward scatters into zeros.
  const torch::Tensor diff =
      prediction_m.masked_select(valid) - target_m.detach().masked_select(valid);
  const int64_t count = diff.numel();
  if (count == 0) return diff.sum();  // 0, still attached to the graph, zero gradient
  return diff.abs().sum() / static_cast<double>(count);
}

}  // namespace pairdepth
