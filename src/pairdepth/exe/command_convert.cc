// pairdepth convert IN OUT: any supported layout -> a native recording.

#include <spdlog/spdlog.h>

#include "pairdepth/exe/command.h"
#include "pairdepth/exe/output.h"
#include "pairdepth/io/recording_writer.h"
#include "pairdepth/util/files.h"

namespace pairdepth {
namespace {

class ConvertCommand : public Command {
 public:
  std::string Name() const override { return "convert"; }
  std::string Description() const override {
    return "Convert a recording (a TUM RGB-D, Open3D or Stray Scanner folder, an Azure Kinect / "
           "Orbbec .mkv, a ROS 1 .bag, or a native recording) into a native pairdepth recording";
  }
  void Register(CLI::App* app) override {
    app->add_option("input", input_, "Input recording: a folder, or an .mkv / .bag file")
        ->required();
    app->add_option("output", output_, "Output folder (must not exist unless --force)")->required();
    app->add_flag("--force", force_, "Replace the output folder if it exists");
    AddRecordingReaderOptions(NewBinder(app), &reader_);
  }
  int Run() override {
    // Fail before any work if the output is taken.
    CheckOutputPathFree(output_, force_);
    const Recording recording = OpenRecording(input_, reader_);
    spdlog::info("{}: {} recording, {} frames", input_, recording.source_format(),
                 recording.NumFrames());
    RecordingWriterOptions writer_options;
    writer_options.force = force_;
    const size_t frames = WriteNativeRecording(recording, output_, writer_options);
    // Read back what was written, so a broken output is reported now, not later.
    const Recording written = ReadNativeRecording(output_);
    written.ReadFrame(0);
    Print("wrote %s: %zu frames, %s\n", output_.c_str(), frames,
          recording.metadata().sensor.c_str());
    return 0;
  }

 private:
  std::string input_;
  std::string output_;
  bool force_ = false;
  RecordingReaderOptions reader_;
};

}  // namespace

std::unique_ptr<Command> MakeConvertCommand() { return std::make_unique<ConvertCommand>(); }

}  // namespace pairdepth
