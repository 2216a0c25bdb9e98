#pragma once
// `pairdepth export`: a trained model folder (or a stack's U followed by one step of L) as a
// self-contained ONNX graph, built from the weights and model.json (no Python, no tracing).
//
// The graph takes what `pairdepth denoise` takes and gives what it writes (docs/deploy.md):
//   inputs   depth  float [N,1,H,W] LQ depth in metres, 0 = no depth
//            color  float [N,3,H,W] LQ colour registered to the depth view, RGB in [0, 1]
//            mask   float [N,1,H,W] 1 = foreground: only for a model trained with a mask
//                   (model.json training.mask source range or folder; metadata "mask")
//   outputs  denoised      float [N,1,H,W] denoised depth in metres, 0 where the model gives
//                        none and, with a mask input, outside the mask (denoise's default)
//            denoised_full the same without the mask multiply (denoise --full-frame); only
//                        with a mask input
// Inside the graph: the hole fill the model was trained with (push-pull, within the mask or
// not; a model.json written before the mask-aware fill exports with its plain fill), the
// input normalisation, the XY channels, the replicate padding to the network's multiple,
// the BatchNorm-folded network, the crop back and the residual.
//
// The temporal stack (--temporal) exports U followed by one step of L. L's recurrent state
// is explicit: inputs h<k>, c<k> (one pair per ConvLSTM cell, at that cell's padded
// resolution) and previous_first_level, previous_output (the previous frame's channels
// 9-10 carry, [N,1,H,W]); outputs <name>_out of the same shapes, fed back as the next
// frame's inputs, plus first_level (U's depth). All-zero state is a fresh stream:
// exactly what `denoise --temporal` starts from. A JSON side file (model.stream.json)
// lists the state tensors, their shapes, and the reset rule (the gap rule `denoise
// --temporal` uses).
//
// Fixed (--height/--width) or dynamic (N, H and W symbolic; frames up to 8192 px a side)
// sizes; FP32, or FP16 weights and network body with FP32 inputs, outputs, hole fill and
// residual (--fp16). Every export passes the ONNX checker before it is written; an
// architecture the exporter does not know is refused by name.

#include <onnx/onnx_pb.h>

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "pairdepth/util/json.h"

namespace pairdepth {

inline constexpr int kDefaultOnnxOpset = 13;
// The push-pull hole fill of a dynamic export has this many levels: enough for frames up
// to 2^13 = 8192 pixels a side (a fixed export has exactly as many as its size needs).
inline constexpr int kDynamicFillLevels = 13;
inline constexpr const char* kStreamSpecSuffix = ".stream.json";

struct ExportOptions {
  std::filesystem::path model;  // a model folder, or a stack folder
  bool temporal = false;        // the stack: U followed by one step of L
  int opset = kDefaultOnnxOpset;
  int height = 0, width = 0;  // a fixed size (batch 1), both > 0; both 0 = dynamic (N too)
  bool fp16 = false;
  void Check() const;
};

// What an export is: the model and, for the stack, the stream spec (the side file's JSON).
struct OnnxExport {
  onnx::ModelProto model;
  Json stream = nullptr;  // null for a single-frame model
  bool has_mask_input = false;
  int64_t parameters = 0;  // scalars of the weights written (after BatchNorm folding)
};

// Builds and checks the export (InputError naming the model folder's file for a missing or
// damaged model, an unknown architecture, or a stack whose L does not belong to its U).
OnnxExport BuildOnnxExport(const ExportOptions& options);

// Writes model.onnx (and, for the stack, <out minus .onnx>.stream.json) atomically; an
// existing file is replaced only with `force` (checked before any work). Returns the
// files written.
std::vector<std::filesystem::path> WriteOnnxExport(const OnnxExport& exported,
                                                   const std::filesystem::path& out, bool force);
// The side file's path for a model path.
std::filesystem::path StreamSpecPath(const std::filesystem::path& onnx_file);

// The shapes of every graph input for a frame of height × width (batch N): what a runtime
// needs to allocate the state and what the OpenCV check pins. From the model's own input
// dims and, for the state, the stream spec's rules.
std::map<std::string, std::vector<int64_t>> OnnxInputShapes(const onnx::ModelProto& model,
                                                            const Json& stream, int64_t batch,
                                                            int64_t height, int64_t width);

}  // namespace pairdepth
