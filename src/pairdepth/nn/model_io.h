#pragma once
// The model folder (docs/design.md "Model"; format in docs/formats.md):
//
//   model/
//     model.json   architecture (UNetOptions), input normalisation, the weights' size and
//                  checksum, and free-form "training" and "metrics" sections
//     weights.pt   every parameter and buffer, written with torch's serializer (torch::save)
//
// A model folder is all `pairdepth denoise` needs. Both files are written atomically (temp
// name + rename), weights first; model.json names the weights' size and FNV-1a checksum, so
// a folder caught between the two renames (or with a replaced / truncated weights file)
// fails to load with a clear message instead of loading weights that do not belong to it.
// Every loading failure is one InputError naming the file and the problem.

#include <torch/torch.h>

#include <filesystem>
#include <string>

#include "pairdepth/nn/temporal_unet.h"
#include "pairdepth/nn/unet.h"
#include "pairdepth/util/digest.h"
#include "pairdepth/util/json.h"

namespace pairdepth {

inline constexpr const char* kModelJsonFile = "model.json";
inline constexpr const char* kModelWeightsFile = "weights.pt";

// What every model.json says besides the architecture.
struct ModelRecord {
  InputNormalization normalization;
  Json training = Json::object();  // free-form, filled by the trainer (dataset, folds, options)
  Json metrics = Json::object();   // free-form, filled by the trainer (validation RMSE, ...)
  int64_t weights_bytes = 0;       // size of weights.pt (set by SaveModel / ReadModelInfo)
  std::string weights_fnv1a64;     // its checksum, 16 hex digits
  int64_t parameter_count = 0;     // number of trainable scalars
};

// What a first-level UNet's model.json says.
struct ModelInfo : ModelRecord {
  UNetOptions architecture;
};

// Writes `model` (its architecture, normalisation, parameters and buffers, moved to the CPU)
// and the training/metrics sections into `folder`, creating it if needed. If the folder
// already holds a model.json or weights.pt, they are replaced only when `overwrite`
// (a trainer's checkpoints pass true); otherwise InputError "... already exists; pass
// --force". Returns the ModelInfo written.
ModelInfo SaveModel(const std::filesystem::path& folder, UNet& model, const Json& training,
                    const Json& metrics, bool overwrite);

// Reads and validates folder/model.json only (no weights).
ModelInfo ReadModelInfo(const std::filesystem::path& folder);

struct LoadedModel {
  UNet model{nullptr};  // in eval mode, on the requested device
  ModelInfo info;
};

// Reads model.json, builds the UNet it describes and loads weights.pt into it, checking the
// size and checksum against model.json and every tensor's name and shape against the
// architecture (a missing, extra or mis-shaped tensor is an error, never silently resized).
LoadedModel LoadModel(const std::filesystem::path& folder,
                      const torch::Device& device = torch::kCPU);

// model.json's "architecture" / "normalization" sections, and back (the trainer's
// checkpoints reuse them). FromJson errors name `file` and the field.
Json UNetOptionsToJson(const UNetOptions& options);
UNetOptions UNetOptionsFromJson(const JsonField& field);
Json InputNormalizationToJson(const InputNormalization& normalization);
InputNormalization InputNormalizationFromJson(const JsonField& field);

// --- The second-level temporal model (temporal_unet.h): the same folder layout and checks,
// architecture type "temporal-unet". ReadModelInfo/LoadModel refuse such a folder (it is
// not a first-level UNet) and ReadTemporalModelInfo/LoadTemporalModel a UNet's.
inline constexpr const char* kTemporalModelType = "temporal-unet";

// model.json's architecture.type: "unet" or "temporal-unet" (InputError as ReadModelInfo
// for a folder that is not a model).
std::string ReadModelType(const std::filesystem::path& folder);

struct TemporalModelInfo : ModelRecord {
  TemporalUNetOptions architecture;
};
TemporalModelInfo SaveTemporalModel(const std::filesystem::path& folder, TemporalUNet& model,
                                    const Json& training, const Json& metrics, bool overwrite);
TemporalModelInfo ReadTemporalModelInfo(const std::filesystem::path& folder);
struct LoadedTemporalModel {
  TemporalUNet model{nullptr};  // in eval mode, on the requested device
  TemporalModelInfo info;
};
LoadedTemporalModel LoadTemporalModel(const std::filesystem::path& folder,
                                      const torch::Device& device = torch::kCPU);
Json TemporalUNetOptionsToJson(const TemporalUNetOptions& options);
TemporalUNetOptions TemporalUNetOptionsFromJson(const JsonField& field);

}  // namespace pairdepth
