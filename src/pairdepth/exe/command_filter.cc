// pairdepth filter --method bf|jbf|rgf [--params JSON] --in REC --out REC: runs one of the
// classic filter baselines over every depth frame of a recording.

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>

#include "pairdepth/exe/command.h"
#include "pairdepth/filters/filters.h"
#include "pairdepth/io/recording_writer.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/parallel.h"
#include "pairdepth/util/progress.h"
#include "pairdepth/util/strings.h"
#include "pairdepth/warp/warp.h"

namespace pairdepth {
namespace {

namespace fs = std::filesystem;

class FilterCommand : public Command {
 public:
  std::string Name() const override { return "filter"; }
  std::string Description() const override {
    return "Filter every depth frame of a recording with a classic baseline: bilateral (bf), "
           "colour-guided joint bilateral (jbf) or rolling guidance (rgf); holes stay holes";
  }
  void Register(CLI::App* app) override {
    app->add_option("--in", in_, "Input recording (a folder, or an .mkv / .bag file)")->required();
    app->add_option("--out", out_, "Output native recording folder (refused if it exists)")
        ->required();
    app->add_flag("--force", force_, "Replace the output folder if it exists");
    OptionsBinder& b = NewBinder(app);
    b.Add("method", &method_, "Filter: bf, jbf or rgf (required)");
    b.Add("params", &params_,
          "Parameters: inline JSON ('{\"sigma_color_m\": 0.02}') or a JSON file (a search "
          "result's \"params\" are used); missing keys keep the defaults (docs/filters.md)");
    AddRecordingReaderOptions(b, &reader_options_);
  }

  int Run() override {
    if (method_.empty()) THROW_INPUT_ERROR << "--method: required (bf, jbf or rgf)";
    const FilterMethod method = ParseFilterMethod(method_, "--method");
    const FilterParams params = LoadFilterParams(params_, method);
    reader_options_.Check();
    std::error_code ec;
    if (fs::exists(out_) && fs::equivalent(in_, out_, ec)) {
      THROW_INPUT_ERROR << out_ << ": --out is the input recording; write to another folder";
    }
    CheckOutputPathFree(out_, force_);
    const Recording recording = OpenRecording(in_, reader_options_);
    const RecordingMetadata& meta = recording.metadata();
    const auto start = std::chrono::steady_clock::now();

    // JBF's guide is the colour seen from the depth camera. A registered recording's colour
    // is that already; otherwise each depth pixel's point is projected into the colour
    // camera and the colour sampled there (occluded points get 0, as do holes).
    const bool needs_guide = FilterMethodNeedsGuide(method);
    std::unique_ptr<DepthWarper> depth_to_color;
    if (needs_guide && !meta.IsRegistered()) {
      depth_to_color = std::make_unique<DepthWarper>(meta.depth_camera, meta.color_camera);
    }

    // Colour files are copied unchanged when they share one extension the writer takes;
    // otherwise the decoded colour is written as PNG (lossless either way).
    const std::string color_extension = CopyableColorExtension(recording);
    const bool copy_color = color_extension == ".png" || color_extension == ".jpg";
    RecordingWriter writer(out_, meta,
                           RecordingWriterOptions{force_, copy_color ? color_extension : ".png"});
    std::vector<long long> indices;
    for (const FrameEntry& f : recording.frames()) indices.push_back(f.index);
    writer.DeclareFrames(recording.Timestamps(), indices);
    ProgressBar progress("filter " + FilterMethodName(method), recording.NumFrames(), "frames");
    ParallelFor(0, recording.NumFrames(), [&](size_t i) {
      const RgbdFrame frame = recording.ReadFrame(i);
      cv::Mat guide;
      if (needs_guide) {
        if (depth_to_color) {
          const cv::Mat color_view_depth_m =
              depth_to_color->Warp(frame.depth_m, meta.color_from_depth);
          guide = depth_to_color->SampleColor(frame.depth_m, frame.color, meta.color_from_depth,
                                              &color_view_depth_m);
        } else {
          guide = frame.color;
        }
      }
      const cv::Mat filtered_m = FilterDepth(frame.depth_m, guide, params);
      if (copy_color) {
        writer.WriteFrameCopyingColor(i, recording.ColorPath(i), filtered_m);
      } else {
        writer.WriteFrame(i, frame.color, filtered_m);
      }
      progress.Advance();
    });
    progress.Finish();
    // Provenance beside the frames: what made this recording.
    WriteJsonFile(writer.staging_path() / "filter.json",
                  Json{{"format", "pairdepth-filter"},
                       {"source", fs::absolute(in_).lexically_normal().string()},
                       {"params", FilterParamsToJson(params)}},
                  false);
    writer.Finish();
    const double elapsed_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::printf("filtered %zu frames with %s %s in %.1f s (%.1f frames/s)\nwrote %s\n",
                recording.NumFrames(), FilterMethodName(method).c_str(),
                FilterParamsToJson(params).dump().c_str(), elapsed_s,
                recording.NumFrames() / std::max(1e-9, elapsed_s), out_.c_str());
    return 0;
  }

 private:
  std::string in_, out_;
  bool force_ = false;
  std::string method_;
  std::string params_;
  RecordingReaderOptions reader_options_;
};

}  // namespace

std::unique_ptr<Command> MakeFilterCommand() { return std::make_unique<FilterCommand>(); }

}  // namespace pairdepth
