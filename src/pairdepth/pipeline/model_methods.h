#pragma once
// The network methods of the evaluation (`unet:MODEL`): eval/ knows only the built-in raw
// and filter methods and stays free of LibTorch; the trained models plug in here, above
// both eval/ and infer/, for `pairdepth eval` and `pairdepth demo` alike.

#include "pairdepth/eval/methods.h"

namespace pairdepth {

// Registers "unet:MODEL_DIR": the first-level UNet of a model folder (infer/Denoiser),
// multiplied by the sample's mask as the paper's inference does.
void RegisterModelMethods(MethodRegistry* registry);

}  // namespace pairdepth
