// pairdepth info RECORDING: what a recording holds and how regular its timing is.

#include "pairdepth/exe/command.h"
#include "pairdepth/exe/output.h"
#include "pairdepth/io/recording_stats.h"

namespace pairdepth {
namespace {

class InfoCommand : public Command {
 public:
  std::string Name() const override { return "info"; }
  std::string Description() const override {
    return "Print a recording's sensor, cameras, frame timing (rate, jitter, gaps, dropped "
           "frames) and depth statistics";
  }
  void Register(CLI::App* app) override {
    app->add_option("recording", path_,
                    "Recording: a folder (native, TUM, Open3D, Stray Scanner) or a file (Azure "
                    "Kinect / Orbbec "
                    ".mkv, ROS 1 .bag)")
        ->required();
    app->add_flag("--json", json_, "Print JSON instead of text");
    OptionsBinder& binder = NewBinder(app);
    AddRecordingReaderOptions(binder, &reader_);
    binder.Add("sample-frames", &stats_.sample_frames,
               "Frames decoded for the depth statistics, evenly spread; 0 = all");
    binder.Add("gap-factor", &stats_.gap_factor,
               "An interval longer than this times the median is a gap (dropped frames)");
  }
  int Run() override {
    const Recording recording = OpenRecording(path_, reader_);
    const RecordingStats stats = ComputeRecordingStats(recording, stats_);
    if (json_) {
      PrintText(RecordingInfoToJson(recording, stats).dump(2), true);
    } else {
      PrintText(RecordingInfoToText(recording, stats));
    }
    return 0;
  }

 private:
  std::string path_;
  bool json_ = false;
  RecordingReaderOptions reader_;
  RecordingStatsOptions stats_;
};

}  // namespace

std::unique_ptr<Command> MakeInfoCommand() { return std::make_unique<InfoCommand>(); }

}  // namespace pairdepth
