#pragma once
// The network methods of the evaluation (`unet:MODEL`, `temporal:MODELS`): eval/ knows only the
// built-in raw and filter methods and stays free of LibTorch; the trained models plug in here,
// above both eval/ and infer/, for `pairdepth eval` and `pairdepth demo` alike.

#include "pairdepth/eval/methods.h"

namespace pairdepth {

// Registers "unet:MODEL_DIR": the first-level UNet of a model folder or of a stack's U
// (infer/Denoiser), multiplied by the sample's mask as the paper's inference does; and
// "temporal:MODELS_DIR": a stack's U then L, streamed over each run of consecutive samples
// (infer/TemporalDenoiser), also multiplied by the mask.
void RegisterModelMethods(MethodRegistry* registry);

}  // namespace pairdepth
