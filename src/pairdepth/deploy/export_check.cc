#include "pairdepth/deploy/export_check.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <opencv2/core.hpp>

#include "pairdepth/dataset/lq_view.h"
#include "pairdepth/deploy/onnx_export.h"
#include "pairdepth/deploy/onnx_runtime.h"
#include "pairdepth/infer/denoiser.h"
#include "pairdepth/infer/temporal_denoiser.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/progress.h"

namespace pairdepth {

namespace {

using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
}

// Largest and summed |a - b| (metres), and the pixels where either has depth.
struct Diff {
  double max = 0, sum = 0;
  size_t count = 0;
};
Diff Compare(const cv::Mat& a, const cv::Mat& b) {
  THROW_CHECK(a.size() == b.size() && a.type() == CV_32FC1 && b.type() == CV_32FC1);
  Diff d;
  for (int y = 0; y < a.rows; ++y) {
    const float* pa = a.ptr<float>(y);
    const float* pb = b.ptr<float>(y);
    for (int x = 0; x < a.cols; ++x) {
      const double e = std::abs(static_cast<double>(pa[x]) - pb[x]);
      d.max = std::max(d.max, std::isfinite(e) ? e : 1e9);
      if (pa[x] > 0 || pb[x] > 0) {
        d.sum += e;
        ++d.count;
      }
    }
  }
  return d;
}

}  // namespace

Json ExportCheckReport::ToJson() const {
  return Json{{"frames", frames},
              {"max_abs_diff_mm", max_abs_diff_mm},
              {"mean_abs_diff_mm", mean_abs_diff_mm},
              {"max_first_level_diff_mm", max_first_level_diff_mm},
              {"streams", streams},
              {"libtorch_s", libtorch_s},
              {"opencv_s", opencv_s}};
}

ExportCheckReport CheckOnnxExport(const onnx::ModelProto& model, const Json& stream,
                                  const Recording& recording, const ExportCheckOptions& options) {
  const size_t total = recording.NumFrames();
  if (total == 0) THROW_INPUT_ERROR << recording.root().string() << ": the recording has no frames";
  const RecordingMetadata& meta = recording.metadata();
  const int height = meta.depth_camera.height, width = meta.depth_camera.width;
  const std::map<std::string, std::vector<int64_t>> shapes = [&] {
    try {
      return OnnxInputShapes(model, stream, 1, height, width);
    } catch (const InputError& e) {
      THROW_INPUT_ERROR << recording.root().string() << " (" << height << "x" << width
                        << " depth): " << e.what();
    }
  }();
  OpenCvOnnxNet net(model, shapes, "OpenCV DNN check");
  const bool mask_input = shapes.count("mask") > 0;

  DenoiserOptions dopt;
  dopt.threads = options.threads;
  std::unique_ptr<Denoiser> single;
  std::unique_ptr<TemporalDenoiser> temporal;
  MaskSettings training_mask;
  if (options.temporal) {
    TemporalDenoiserOptions topt;
    topt.denoiser = dopt;
    temporal = std::make_unique<TemporalDenoiser>(options.model, topt);
    training_mask = temporal->training_mask();
  } else {
    single = std::make_unique<Denoiser>(options.model, dopt);
    training_mask = single->training_mask();
  }
  if (options.threads > 0) cv::setNumThreads(options.threads);
  const MaskSettings mask_settings =
      ResolveMaskSettings(training_mask, options.mask, options.mask_dir);

  // Which frames: all; a stream's first max_frames; or max_frames evenly spaced.
  std::vector<size_t> frames;
  const size_t n = options.max_frames == 0 ? total : std::min(options.max_frames, total);
  for (size_t k = 0; k < n; ++k) {
    frames.push_back(options.temporal || n == total ? k
                                                    : k * (total - 1) / std::max<size_t>(1, n - 1));
  }

  std::vector<std::string> outputs{"denoised"};
  std::map<std::string, std::string> feedback;  // output -> input
  double gap_s = 0;
  if (options.temporal) {
    outputs.push_back("first_level");
    for (const Json& s : stream.at("state")) {
      outputs.push_back(s.at("output").get<std::string>());
      feedback[s.at("output").get<std::string>()] = s.at("input").get<std::string>();
    }
    gap_s = stream.at("reset").at("gap_s").get<double>();
  }
  std::map<std::string, cv::Mat> state;
  const auto reset_state = [&] {
    state.clear();
    for (const auto& [out, in] : feedback) state[in] = ZeroBlob(shapes.at(in));
  };

  const LqColorRegistration color_view(meta);
  ExportCheckReport report;
  double sum = 0;
  size_t count = 0;
  double last_t = 0;
  bool has_last = false;
  ProgressBar progress("export check", frames.size(), "frames");
  for (size_t i : frames) {
    const RgbdFrame frame = recording.ReadFrame(i);
    const cv::Mat color = color_view.InDepthView(frame.color, frame.depth_m);
    const cv::Mat mask =
        MakeFrameMask(mask_settings, options.mask_dir, recording, i, frame.depth_m);
    const double t = recording.frames()[i].timestamp_s;

    auto start = Clock::now();
    cv::Mat reference, reference_first;
    if (temporal) {
      reference = temporal->Next(color, frame.depth_m, mask, t, true, &reference_first);
    } else {
      reference = single->Denoise(color, frame.depth_m, mask, true);
    }
    report.libtorch_s += Seconds(start);

    std::map<std::string, cv::Mat> inputs{{"depth", DepthBlob(frame.depth_m)},
                                          {"color", ColorBlob(color)}};
    if (mask_input) inputs["mask"] = MaskBlob(mask, frame.depth_m.size());
    if (options.temporal) {
      // The side file's reset rule.
      if (!has_last || t - last_t > gap_s || t < last_t) {
        reset_state();
        ++report.streams;
      }
      has_last = true;
      last_t = t;
      for (const auto& [name, blob] : state) inputs[name] = blob;
    }
    start = Clock::now();
    std::map<std::string, cv::Mat> out = net.Run(inputs, outputs);
    report.opencv_s += Seconds(start);
    for (const auto& [o, in] : feedback) state[in] = out.at(o);

    const Diff d = Compare(BlobPlane(out.at("denoised")), reference);
    report.frame_max_mm.push_back(1e3 * d.max);
    report.max_abs_diff_mm = std::max(report.max_abs_diff_mm, 1e3 * d.max);
    sum += d.sum;
    count += d.count;
    if (temporal) {
      const Diff u = Compare(BlobPlane(out.at("first_level")), reference_first);
      report.max_first_level_diff_mm = std::max(report.max_first_level_diff_mm, 1e3 * u.max);
    }
    ++report.frames;
    progress.Advance();
  }
  progress.Finish();
  report.mean_abs_diff_mm = count > 0 ? 1e3 * sum / static_cast<double>(count) : 0.0;
  return report;
}

}  // namespace pairdepth
