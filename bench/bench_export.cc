// Exported models (deploy/onnx_export.h) in OpenCV DNN next to LibTorch, measured in the
// same run so the ratio survives a loaded machine.
//
//   ./build/bin/bench_export [--models STACK] [--frames 10] [--threads 2]
//                            [--width 640 --height 480]
//
// Without --models it saves a stack with perturbed random weights (U: width 8, levels 4;
// L: width 8, levels 3, the `pairdepth demo` sizes) in a temporary folder: speed does not
// depend on the weights, and perturbed ones make the printed differences meaningful.
// Prints ms/frame for U and for one U+L step in each runtime (fixed-size FP32 exports), the
// largest difference between the runtimes, the file sizes FP32/FP16, and the export time.

#include <unistd.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "bench_stack.h"
#include "bench_util.h"
#include "pairdepth/deploy/onnx_export.h"
#include "pairdepth/deploy/onnx_runtime.h"
#include "pairdepth/infer/denoiser.h"
#include "pairdepth/infer/temporal_denoiser.h"
#include "pairdepth/nn/model_io.h"
#include "pairdepth/util/timer.h"

namespace {

using pairdepth::SecondsSince;
using pairdepth::bench::LoadAverage;
using pairdepth::bench::UpperMedian;

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("Exported ONNX models in OpenCV DNN next to LibTorch");
  pairdepth::bench::StackBenchArgs args;
  args.frames = 10;
  pairdepth::bench::AddStackBenchOptions(app, &args);
  CLI11_PARSE(app, argc, argv);
  if (!pairdepth::bench::CheckStackBenchArgs(args, "bench_export")) return 2;
  pairdepth::bench::InitBenchProcess(0);
  const std::string& models = args.models;
  const int frames = args.frames, threads = args.threads, width = args.width, height = args.height;
  cv::setNumThreads(threads);

  pairdepth::bench::BenchTempFolder temp("bench_export");
  const fs::path stack = models.empty()
                             ? pairdepth::bench::SaveBenchStack(temp.path / "stack", true)
                             : fs::path(models);

  // Exports: U and the stack step at the frame size, FP32 and FP16.
  pairdepth::ExportOptions eo;
  eo.model = stack;
  eo.height = height;
  eo.width = width;
  Clock::time_point t0 = Clock::now();
  const pairdepth::OnnxExport u32 = pairdepth::BuildOnnxExport(eo);
  const double export_u_s = SecondsSince(t0);
  eo.fp16 = true;
  const pairdepth::OnnxExport u16 = pairdepth::BuildOnnxExport(eo);
  eo.fp16 = false;
  eo.temporal = true;
  t0 = Clock::now();
  const pairdepth::OnnxExport s32 = pairdepth::BuildOnnxExport(eo);
  const double export_s_s = SecondsSince(t0);
  eo.fp16 = true;
  const pairdepth::OnnxExport s16 = pairdepth::BuildOnnxExport(eo);

  std::vector<cv::Mat> colors, depths;
  pairdepth::bench::RandomFrames(width, height, 4, &colors, &depths);
  const cv::Mat mask(height, width, CV_8UC1, cv::Scalar(255));

  pairdepth::DenoiserOptions dopt;
  dopt.threads = threads;
  const pairdepth::Denoiser single(stack, dopt);
  pairdepth::TemporalDenoiserOptions topt;
  topt.denoiser = dopt;
  pairdepth::TemporalDenoiser streaming(stack, topt);
  const auto u_shapes = pairdepth::OnnxInputShapes(u32.model, u32.stream, 1, height, width);
  const auto s_shapes = pairdepth::OnnxInputShapes(s32.model, s32.stream, 1, height, width);
  pairdepth::OpenCvOnnxNet u_net(u32.model, u_shapes, "U");
  pairdepth::OpenCvOnnxNet s_net(s32.model, s_shapes, "U+L");
  std::vector<std::string> s_outputs{"denoised"};
  std::map<std::string, cv::Mat> state;
  for (const auto& s : s32.stream.at("state")) {
    s_outputs.push_back(s.at("output").get<std::string>());
    state[s.at("input").get<std::string>()] =
        pairdepth::ZeroBlob(s_shapes.at(s.at("input").get<std::string>()));
  }

  std::vector<double> lt_u, cv_u, lt_s, cv_s;
  double max_u = 0, max_s = 0;
  for (int i = 0; i <= frames; ++i) {  // frame 0 warms up
    const cv::Mat& c = colors[i % 4];
    const cv::Mat& d = depths[i % 4];
    const std::map<std::string, cv::Mat> frame{{"depth", pairdepth::DepthBlob(d)},
                                               {"color", pairdepth::ColorBlob(c)}};
    t0 = Clock::now();
    const cv::Mat a = single.Denoise(c, d, mask, true);
    const double t_lu = SecondsSince(t0);
    t0 = Clock::now();
    const cv::Mat b = pairdepth::BlobPlane(u_net.Run(frame, {"denoised"}).at("denoised"));
    const double t_cu = SecondsSince(t0);
    t0 = Clock::now();
    const cv::Mat sa = streaming.Next(c, d, mask, i / 30.0, true);
    const double t_ls = SecondsSince(t0);
    std::map<std::string, cv::Mat> in = frame;
    for (const auto& [k, v] : state) in[k] = v;
    t0 = Clock::now();
    std::map<std::string, cv::Mat> out = s_net.Run(in, s_outputs);
    const double t_cs = SecondsSince(t0);
    for (const auto& s : s32.stream.at("state")) {
      state[s.at("input").get<std::string>()] = out.at(s.at("output").get<std::string>());
    }
    max_u = std::max(max_u, cv::norm(a, b, cv::NORM_INF));
    max_s = std::max(max_s, cv::norm(sa, pairdepth::BlobPlane(out.at("denoised")), cv::NORM_INF));
    if (i == 0) continue;
    lt_u.push_back(t_lu);
    cv_u.push_back(t_cu);
    lt_s.push_back(t_ls);
    cv_s.push_back(t_cs);
  }
  const auto ms = [](const std::vector<double>& v) { return 1e3 * UpperMedian(v); };
  const auto mb = [](const pairdepth::OnnxExport& e) { return e.model.ByteSizeLong() / 1e6; };
  std::printf("bench_export: %dx%d, %d frames, %d threads, load average %s, OpenCV %s\n", width,
              height, frames, threads, LoadAverage().c_str(), CV_VERSION);
  std::printf("stack: %s\n",
              models.empty() ? "random (U width 8 levels 4, L width 8 levels 3)" : stack.c_str());
  std::printf("%-16s %12s %12s %8s %14s %9s %9s\n", "", "LibTorch ms", "OpenCV ms", "OpenCV/LT",
              "max diff mm", "FP32 MB", "FP16 MB");
  std::printf("%-16s %12.1f %12.1f %8.2f %14.5f %9.2f %9.2f\n", "U", ms(lt_u), ms(cv_u),
              ms(cv_u) / ms(lt_u), 1e3 * max_u, mb(u32), mb(u16));
  std::printf("%-16s %12.1f %12.1f %8.2f %14.5f %9.2f %9.2f\n", "U+L (one step)", ms(lt_s),
              ms(cv_s), ms(cv_s) / ms(lt_s), 1e3 * max_s, mb(s32), mb(s16));
  std::printf("export (build + check of the graph): U %.2f s, U+L %.2f s\n", export_u_s,
              export_s_s);
  return 0;
}
