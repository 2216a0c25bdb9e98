// pairdepth export --model MODEL --out model.onnx [--opset N] [--height H --width W |
//                  --dynamic] [--fp16] [--temporal] [--check REC]:
// a trained model (or a stack's U -> L streaming step) as a self-contained ONNX graph, and
// with --check its outputs through OpenCV DNN compared with LibTorch's over a recording.

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <opencv2/core/version.hpp>

#include "pairdepth/deploy/export_check.h"
#include "pairdepth/deploy/onnx_export.h"
#include "pairdepth/deploy/onnx_graph.h"
#include "pairdepth/exe/command.h"
#include "pairdepth/exe/output.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/parallel.h"

namespace pairdepth {
namespace {

namespace fs = std::filesystem;

// The largest difference a check accepts, mm (docs/deploy.md).
constexpr double kFp32ToleranceMm = 0.1;
constexpr double kFp16ToleranceMm = 2.0;

class ExportCommand : public Command {
 public:
  std::string Name() const override { return "export"; }
  std::string Description() const override {
    return "Export a trained model folder (or, with --temporal, a stack's U followed by one "
           "streaming step of L) to ONNX, with the hole fill, normalisation and padding inside "
           "the graph; --check REC runs it in OpenCV DNN against LibTorch";
  }
  void Register(CLI::App* app) override {
    app->add_option("--model", model_, "Model folder (model.json + weights.pt), or a stack folder")
        ->required();
    app->add_option("--out", out_,
                    "The .onnx file to write (with --temporal also <name>.stream.json)")
        ->required();
    app->add_flag("--temporal", options_.temporal,
                  "Export the stack: U then one step of L, its state as explicit inputs and "
                  "outputs");
    app->add_flag("--force", force_, "Replace the output files if they exist");
    OptionsBinder& b = NewBinder(app);
    b.Add("opset", &options_.opset, "ONNX opset, 13 to 17");
    b.Add("height", &options_.height, "A fixed input height (with --width); default: dynamic");
    b.Add("width", &options_.width, "A fixed input width (with --height)");
    b.Add("dynamic", &dynamic_,
          "Symbolic N, H, W (the default when no size is given; frames up to 8192 px a side)");
    b.Add("fp16", &options_.fp16,
          "FP16 weights and network body (half the file); inputs, outputs, hole fill and "
          "residual stay FP32");
    b.Add("check", &check_,
          "Run the export in OpenCV DNN over this recording's LQ frames and compare with "
          "LibTorch; the export is written only if the largest difference is within 0.1 mm "
          "(FP32) or 2 mm (FP16)");
    b.Add("check-frames", &check_frames_,
          "--check: this many frames (evenly spaced; the first N for --temporal); 0 = all");
    b.Add("mask", &check_options_.mask,
          "--check: the mask to feed (none, range, folder; default the model's training mask)");
    b.Add("mask-dir", &mask_dir_, "--check with --mask folder: one mask image per frame");
    AddRecordingReaderOptions(b, &reader_options_);
  }

  int Run() override {
    if (dynamic_ && (options_.height > 0 || options_.width > 0)) {
      THROW_INPUT_ERROR << "--dynamic and --height/--width: choose one";
    }
    options_.model = model_;
    options_.Check();
    const fs::path out = out_;
    if (out.extension() != ".onnx") {
      THROW_INPUT_ERROR << "--out " << out_ << ": expected a file name ending in .onnx";
    }
    std::error_code ec;
    const fs::path folder = out.parent_path().empty() ? fs::path(".") : out.parent_path();
    if (!fs::is_directory(folder, ec)) {
      THROW_INPUT_ERROR << "--out " << out_ << ": folder " << folder.string() << " does not exist";
    }
    CheckOutputPathFree(out, force_);
    if (options_.temporal) CheckOutputPathFree(StreamSpecPath(out), force_);
    if (check_.empty() &&
        (check_frames_ != 0 || !check_options_.mask.empty() || !mask_dir_.empty())) {
      THROW_INPUT_ERROR << "--check-frames, --mask and --mask-dir: only used with --check REC";
    }
    if (check_frames_ < 0) THROW_INPUT_ERROR << "--check-frames: need >= 0";
    std::unique_ptr<Recording> recording;
    if (!check_.empty()) {  // before the export: fail fast
      reader_options_.Check();
      recording = std::make_unique<Recording>(OpenRecording(check_, reader_options_));
      const PinholeCamera& depth = recording->metadata().depth_camera;
      if (options_.height > 0 &&
          (depth.height != options_.height || depth.width != options_.width)) {
        THROW_INPUT_ERROR << "--check " << check_ << ": its depth frames are " << depth.height
                          << "x" << depth.width << ", the export's fixed size is "
                          << options_.height << "x" << options_.width
                          << " (export at the recording's size, or --dynamic)";
      }
    }

    OnnxExport exported = BuildOnnxExport(options_);
    if (recording) {
      check_options_.model = model_;
      check_options_.temporal = options_.temporal;
      check_options_.mask_dir = mask_dir_;
      check_options_.max_frames = static_cast<size_t>(check_frames_);
      check_options_.threads = GetNumThreads();
      const ExportCheckReport r =
          CheckOnnxExport(exported.model, exported.stream, *recording, check_options_);
      const double tolerance = options_.fp16 ? kFp16ToleranceMm : kFp32ToleranceMm;
      char stack[128] = "";
      if (options_.temporal) {
        std::snprintf(stack, sizeof stack, "; U's output %.4f mm; %zu stream(s)",
                      r.max_first_level_diff_mm, r.streams);
      }
      Print(
          "check over %zu frames of %s: largest |OpenCV DNN - LibTorch| %.4f mm (mean %.5f mm "
          "over pixels with depth)%s; %.1f ms/frame in OpenCV DNN %s, %.1f ms/frame in "
          "LibTorch\n",
          r.frames, check_.c_str(), r.max_abs_diff_mm, r.mean_abs_diff_mm, stack,
          1e3 * r.opencv_s / static_cast<double>(r.frames), CV_VERSION,
          1e3 * r.libtorch_s / static_cast<double>(r.frames));
      if (!(r.max_abs_diff_mm <= tolerance)) {
        THROW_INPUT_ERROR << "export check failed: the largest difference " << r.max_abs_diff_mm
                          << " mm exceeds " << tolerance << " mm; nothing was written";
      }
      onnx::StringStringEntryProto* entry = exported.model.add_metadata_props();
      entry->set_key("opencv_dnn_check");
      Json record = r.ToJson();
      record["recording"] = fs::absolute(check_).lexically_normal().string();
      entry->set_value(record.dump());
    }
    Print("exported %s%s: %d nodes, %lld parameters (BatchNorm folded), opset %d, %s, %s\n",
          model_.c_str(), options_.temporal ? " (U -> L streaming step)" : "",
          exported.model.graph().node_size(), static_cast<long long>(exported.parameters),
          options_.opset, options_.fp16 ? "fp16" : "fp32",
          options_.height > 0
              ? (std::to_string(options_.height) + "x" + std::to_string(options_.width)).c_str()
              : "dynamic size");
    for (const fs::path& file : WriteOnnxExport(exported, out, force_)) {
      Print("wrote %s (%.2f MB)\n", file.c_str(), static_cast<double>(fs::file_size(file)) / 1e6);
    }
    return 0;
  }

 private:
  std::string model_, out_, check_, mask_dir_;
  bool force_ = false, dynamic_ = false;
  int check_frames_ = 0;
  ExportOptions options_;
  ExportCheckOptions check_options_;
  RecordingReaderOptions reader_options_;
};

}  // namespace

std::unique_ptr<Command> MakeExportCommand() { return std::make_unique<ExportCommand>(); }

}  // namespace pairdepth
