// pairdepth filter --method bf|jbf|rgf [--params JSON] --in REC --out REC: runs one of the
// classic filter baselines over every depth frame of a recording.

#include <filesystem>
#include <memory>

#include "pairdepth/exe/command.h"
#include "pairdepth/exe/output.h"
#include "pairdepth/filters/filters.h"
#include "pairdepth/infer/denoiser.h"
#include "pairdepth/util/files.h"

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
    CheckOutputPathFree(out_, force_);  // before reading the input: fail fast
    const Recording recording = OpenRecording(in_, reader_options_);
    const DenoiseReport report = FilterRecording(recording, out_, params, force_);
    Print("filtered %zu frames with %s %s in %.1f s (%.1f frames/s)\nwrote %s\n", report.frames,
          FilterMethodName(method).c_str(), FilterParamsToJson(params).dump().c_str(),
          report.seconds, report.frames_per_s, out_.c_str());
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
