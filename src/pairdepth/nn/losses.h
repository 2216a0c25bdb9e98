#pragma once
// The training loss of the paper (section 5, "Losses"): L1 between predicted and target
// depth on the pixels where the target has a measurement (> 0) and the foreground mask is
// set. All tensors are float [N,1,H,W] (or any equal shapes), depth in metres.

#include <torch/torch.h>

namespace pairdepth {

// The pixels that count: target > 0 and mask > 0.5. Bool tensor of the same shape.
torch::Tensor LossMask(const torch::Tensor& target_m, const torch::Tensor& mask);

// Mean |prediction - target| in metres over LossMask(target, mask). Pixels outside it get
// exactly zero gradient, even where the prediction is NaN or infinite. With no such pixel
// the loss is 0 with zero gradient (never NaN). Returns a scalar on the inputs' device.
torch::Tensor MaskedL1Loss(const torch::Tensor& prediction_m, const torch::Tensor& target_m,
                           const torch::Tensor& mask);

}  // namespace pairdepth
