#pragma once
// Writes a native recording (docs/formats.md) frame by frame. Everything goes into a staging
// folder that becomes the output folder only on Finish(), so an interrupted write (an
// exception, Ctrl-C) never leaves a half recording under the final name, and an existing
// folder is replaced only with force, only once the new one is complete.

#include <filesystem>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "pairdepth/io/recording.h"
#include "pairdepth/util/files.h"

namespace pairdepth {

struct RecordingWriterOptions {
  bool force = false;                    // replace an existing output folder
  std::string color_extension = ".png";  // ".png" (lossless) or ".jpg"
};

class RecordingWriter {
 public:
  RecordingWriter(const std::filesystem::path& out_folder, RecordingMetadata metadata,
                  RecordingWriterOptions options = {});

  // Encodes and writes one frame. color: CV_8UC3 of color_camera's size; depth_m: CV_32FC1
  // metres of depth_camera's size (0 = missing). Timestamps must increase.
  void AddFrame(double timestamp_s, const cv::Mat& color, const cv::Mat& depth_m);

  // Copies one frame's existing files byte for byte (no re-encoding loss), after checking
  // that the depth is a complete 16-bit PNG and the colour a complete PNG/JPEG of the
  // metadata's sizes. Depth values are kept in their unit (metadata.depth_unit_m).
  void AddFrameFiles(double timestamp_s, const std::filesystem::path& color_file,
                     const std::filesystem::path& depth_file);

  // For parallel writers: declares every frame up front (timestamps must increase;
  // `indices` are the sensor's frame counters, increasing, or empty for 0, 1, 2, ...).
  // WriteFrame(i, ...) may then be called from several threads at once, exactly once per
  // frame, in any order. Cannot be mixed with AddFrame/AddFrameFiles.
  void DeclareFrames(const std::vector<double>& timestamps_s,
                     const std::vector<long long>& indices = {});
  void WriteFrame(size_t i, const cv::Mat& color, const cv::Mat& depth_m);
  // WriteFrame with the colour copied byte for byte from `color_file` (no re-encoding
  // loss), for commands that change only the depth. Its extension must be the writer's
  // color_extension (".jpeg" counts as ".jpg"); the caller has decoded and checked it.
  void WriteFrameCopyingColor(size_t i, const std::filesystem::path& color_file,
                              const cv::Mat& depth_m);

  // WriteFrame with the colour given as an encoded image file's bytes (a container's JPEG
  // frame), written unchanged; the caller has decoded and checked them. The writer's
  // color_extension must be that file type's.
  void WriteFrameWithEncodedColor(size_t i, const std::vector<uint8_t>& color_bytes,
                                  const cv::Mat& depth_m);

  size_t NumFrames() const { return frames_.size(); }
  // The staging folder (valid until Finish), for writing extra files beside the frames.
  const std::filesystem::path& staging_path() const { return staged_->path(); }

  // Writes recording.json and frames.csv and moves the folder into place.
  void Finish();

 private:
  void CheckTimestamp(double timestamp_s) const;
  // A declared, unwritten slot i and a depth image of the depth camera's size (CheckError).
  void CheckSlotAndDepth(size_t i, const cv::Mat& depth_m) const;
  // The entry of the next frame slot: files color/NNNNNN<ext> and depth/NNNNNN.png.
  FrameEntry NextEntry(long long index, double timestamp_s,
                       const std::string& color_extension) const;

  RecordingMetadata metadata_;
  RecordingWriterOptions options_;
  std::unique_ptr<StagedDirectory> staged_;
  void CheckImages(const cv::Mat& color, const cv::Mat& depth_m) const;

  std::vector<FrameEntry> frames_;
  std::vector<char> written_;  // per declared frame: WriteFrame done
  bool declared_ = false;
  bool finished_ = false;
};

// The file stem of frame slot i in a native recording ("000042"); files written beside a
// recording's frames (the simulator's truth) use the same names.
std::string FrameFileStem(size_t slot);

// The colour extension (".png" or ".jpg") shared by every colour file of `recording`, so
// that a command changing only the depth copies the colour files byte for byte; empty when
// they differ, are of another type, or the frames come from a container file (the decoded
// colour is then written as PNG).
std::string CopyableColorExtension(const Recording& recording);

// Writes `recording` (any source format) as a native recording, copying the frame files
// (a container file's frames are decoded and written: depth PNG16, colour PNG).
// Shows progress. Returns the number of frames written.
size_t WriteNativeRecording(const Recording& recording, const std::filesystem::path& out_folder,
                            const RecordingWriterOptions& options);

}  // namespace pairdepth
