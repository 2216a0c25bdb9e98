#pragma once
// `pairdepth export --check REC`: the exported graph run by a second runtime (OpenCV DNN,
// onnx_runtime.h) over a recording's frames, against LibTorch (`pairdepth denoise`'s own
// Denoiser / TemporalDenoiser) on the same inputs. For the temporal stack the ONNX side
// runs the streaming loop the side file describes (state fed back, zeros on reset), so the
// check also proves that loop.

#include <onnx/onnx_pb.h>

#include <filesystem>
#include <string>
#include <vector>

#include "pairdepth/io/recording.h"
#include "pairdepth/util/json.h"

namespace pairdepth {

struct ExportCheckOptions {
  std::filesystem::path model;  // the model (or stack) folder the export came from
  bool temporal = false;
  std::string mask;                // "" = the model's training mask, else none/range/folder
  std::filesystem::path mask_dir;  // for a folder mask
  size_t max_frames = 0;           // 0 = every frame; else this many evenly spaced (single
                                   // frame) or the first this many (a stream)
  int threads = 0;                 // both runtimes' threads; 0 = leave them
};

struct ExportCheckReport {
  size_t frames = 0;
  double max_abs_diff_mm = 0;           // largest |ONNX - LibTorch| over every pixel of every frame
  double mean_abs_diff_mm = 0;          // over pixels where either has depth
  double max_first_level_diff_mm = 0;   // the stack: U's output
  size_t streams = 0;                   // the stack: how many times the state started
  std::vector<double> frame_max_mm;     // per frame
  double libtorch_s = 0, opencv_s = 0;  // inference time in each runtime (whole check)
  Json ToJson() const;
};

// Runs the check. `stream` is the export's stream spec (null for a single-frame model).
// InputError naming the recording when a fixed-size export does not fit its frames.
ExportCheckReport CheckOnnxExport(const onnx::ModelProto& model, const Json& stream,
                                  const Recording& recording, const ExportCheckOptions& options);

}  // namespace pairdepth
