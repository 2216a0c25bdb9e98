// pairdepth info RECORDING: what a recording holds and how regular its timing is.

#include <cstdio>

#include "pairdepth/alignment/timeline.h"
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
    // Whether the stamps lie on one capture grid (what `align --regular-clocks` fits).
    const ClockFit clock = FitRegularClock(recording.Timestamps());
    if (json_) {
      Json info = RecordingInfoToJson(recording, stats);
      info["capture_clock"] = {{"regular", clock.regular}};
      if (clock.regular) {
        info["capture_clock"]["period_s"] = clock.period_s;
        info["capture_clock"]["noise_s"] = clock.noise_s;
        info["capture_clock"]["outliers"] = clock.outliers;
      } else {
        info["capture_clock"]["reason"] = clock.reason;
      }
      PrintText(info.dump(2), true);
    } else {
      std::string text = RecordingInfoToText(recording, stats);
      char line[512];
      if (clock.regular) {
        std::snprintf(line, sizeof(line),
                      "capture clock regular: %.3f fps, stamps scatter %.2f ms about the frame "
                      "grid (%d off it)\n",
                      1.0 / clock.period_s, clock.noise_s * 1e3, clock.outliers);
      } else {
        std::snprintf(line, sizeof(line), "capture clock not regular: %s\n", clock.reason.c_str());
      }
      PrintText(text + line);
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
