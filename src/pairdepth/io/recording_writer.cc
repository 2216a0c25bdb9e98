#include "pairdepth/io/recording_writer.h"

#include <cmath>
#include <cstdio>

#include "pairdepth/io/image_io.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/parallel.h"
#include "pairdepth/util/progress.h"
#include "pairdepth/util/strings.h"

namespace fs = std::filesystem;

namespace pairdepth {

RecordingWriter::RecordingWriter(const fs::path& out_folder, RecordingMetadata metadata,
                                 RecordingWriterOptions options)
    : metadata_(std::move(metadata)), options_(std::move(options)) {
  metadata_.depth_camera.Check();
  metadata_.color_camera.Check();
  THROW_CHECK_GT(metadata_.depth_unit_m, 0.0);
  THROW_CHECK_MSG(options_.color_extension == ".png" || options_.color_extension == ".jpg",
                  "color_extension must be .png or .jpg");
  staged_ = std::make_unique<StagedDirectory>(out_folder, options_.force);
  fs::create_directory(staged_->path() / "color");
  fs::create_directory(staged_->path() / "depth");
}

std::string FrameFileStem(size_t slot) {
  char stem[32];
  std::snprintf(stem, sizeof(stem), "%06zu", slot);
  return stem;
}

FrameEntry RecordingWriter::NextEntry(long long index, double timestamp_s,
                                      const std::string& color_extension) const {
  FrameEntry entry;
  entry.index = index;
  entry.timestamp_s = timestamp_s;
  const std::string stem = FrameFileStem(frames_.size());
  entry.color = "color/" + stem + color_extension;
  entry.depth = "depth/" + stem + ".png";
  return entry;
}

void RecordingWriter::CheckTimestamp(double timestamp_s) const {
  THROW_CHECK(!finished_);
  THROW_CHECK_MSG(std::isfinite(timestamp_s), "timestamp must be finite");
  if (!frames_.empty()) {
    THROW_CHECK_MSG(
        timestamp_s > frames_.back().timestamp_s,
        "timestamps must increase: " << timestamp_s << " after " << frames_.back().timestamp_s);
  }
}

void RecordingWriter::CheckImages(const cv::Mat& color, const cv::Mat& depth_m) const {
  THROW_CHECK_EQ(color.type(), CV_8UC3);
  THROW_CHECK_EQ(color.cols, metadata_.color_camera.width);
  THROW_CHECK_EQ(color.rows, metadata_.color_camera.height);
  THROW_CHECK_EQ(depth_m.type(), CV_32FC1);
  THROW_CHECK_EQ(depth_m.cols, metadata_.depth_camera.width);
  THROW_CHECK_EQ(depth_m.rows, metadata_.depth_camera.height);
}

void RecordingWriter::AddFrame(double timestamp_s, const cv::Mat& color, const cv::Mat& depth_m) {
  THROW_CHECK(!declared_);
  CheckTimestamp(timestamp_s);
  CheckImages(color, depth_m);
  FrameEntry entry =
      NextEntry(static_cast<long long>(frames_.size()), timestamp_s, options_.color_extension);
  WriteImage(staged_->path() / entry.color, color, /*overwrite=*/false);
  WriteDepthMetersPng16(staged_->path() / entry.depth, depth_m, metadata_.depth_unit_m,
                        /*overwrite=*/false);
  frames_.push_back(std::move(entry));
}

void RecordingWriter::AddFrameFiles(double timestamp_s, const fs::path& color_file,
                                    const fs::path& depth_file) {
  THROW_CHECK(!declared_);
  CheckTimestamp(timestamp_s);
  // Decode once to validate; the bytes are then copied unchanged.
  const cv::Mat depth = ReadDepthPng16(depth_file);
  if (depth.cols != metadata_.depth_camera.width || depth.rows != metadata_.depth_camera.height) {
    THROW_INPUT_ERROR << depth_file.string() << ": depth image is " << depth.cols << "x"
                      << depth.rows << " but the depth camera is " << metadata_.depth_camera.width
                      << "x" << metadata_.depth_camera.height;
  }
  const cv::Mat color = ReadColorImage(color_file);
  if (color.cols != metadata_.color_camera.width || color.rows != metadata_.color_camera.height) {
    THROW_INPUT_ERROR << color_file.string() << ": colour image is " << color.cols << "x"
                      << color.rows << " but the colour camera is " << metadata_.color_camera.width
                      << "x" << metadata_.color_camera.height
                      << (metadata_.IsRegistered() ? " (this format has one calibration for "
                                                     "both, so colour and depth must match)"
                                                   : "");
  }
  std::string color_ext = ToLower(color_file.extension().string());
  if (color_ext == ".jpeg") color_ext = ".jpg";
  FrameEntry entry = NextEntry(static_cast<long long>(frames_.size()), timestamp_s, color_ext);
  std::error_code ec;
  fs::copy_file(color_file, staged_->path() / entry.color, ec);
  if (!ec) fs::copy_file(depth_file, staged_->path() / entry.depth, ec);
  if (ec) {
    THROW_INPUT_ERROR << staged_->final_path().string() << ": cannot copy frame files ("
                      << ec.message() << ")";
  }
  frames_.push_back(std::move(entry));
}

void RecordingWriter::DeclareFrames(const std::vector<double>& timestamps_s,
                                    const std::vector<long long>& indices) {
  THROW_CHECK(!declared_ && frames_.empty() && !finished_);
  THROW_CHECK(indices.empty() || indices.size() == timestamps_s.size());
  for (size_t i = 0; i < timestamps_s.size(); ++i) {
    CheckTimestamp(timestamps_s[i]);
    FrameEntry entry = NextEntry(indices.empty() ? static_cast<long long>(i) : indices[i],
                                 timestamps_s[i], options_.color_extension);
    if (!frames_.empty()) THROW_CHECK_GT(entry.index, frames_.back().index);
    THROW_CHECK_GE(entry.index, 0);
    frames_.push_back(std::move(entry));
  }
  written_.assign(frames_.size(), 0);
  declared_ = true;
}

void RecordingWriter::WriteFrame(size_t i, const cv::Mat& color, const cv::Mat& depth_m) {
  THROW_CHECK(declared_ && !finished_);
  THROW_CHECK_LT(i, frames_.size());
  THROW_CHECK(!written_[i]);
  CheckImages(color, depth_m);
  WriteImage(staged_->path() / frames_[i].color, color, /*overwrite=*/false);
  WriteDepthMetersPng16(staged_->path() / frames_[i].depth, depth_m, metadata_.depth_unit_m,
                        /*overwrite=*/false);
  written_[i] = 1;  // distinct i per thread: no two threads touch one element
}

void RecordingWriter::CheckSlotAndDepth(size_t i, const cv::Mat& depth_m) const {
  THROW_CHECK(declared_ && !finished_);
  THROW_CHECK_LT(i, frames_.size());
  THROW_CHECK(!written_[i]);
  THROW_CHECK_EQ(depth_m.type(), CV_32FC1);
  THROW_CHECK_EQ(depth_m.cols, metadata_.depth_camera.width);
  THROW_CHECK_EQ(depth_m.rows, metadata_.depth_camera.height);
}

void RecordingWriter::WriteFrameCopyingColor(size_t i, const fs::path& color_file,
                                             const cv::Mat& depth_m) {
  CheckSlotAndDepth(i, depth_m);
  std::string color_ext = ToLower(color_file.extension().string());
  if (color_ext == ".jpeg") color_ext = ".jpg";
  THROW_CHECK_EQ(color_ext, options_.color_extension);
  std::error_code ec;
  fs::copy_file(color_file, staged_->path() / frames_[i].color, ec);
  if (ec) {
    THROW_INPUT_ERROR << staged_->final_path().string() << ": cannot copy " << color_file.string()
                      << " (" << ec.message() << ")";
  }
  WriteDepthMetersPng16(staged_->path() / frames_[i].depth, depth_m, metadata_.depth_unit_m,
                        /*overwrite=*/false);
  written_[i] = 1;
}

void RecordingWriter::WriteFrameWithEncodedColor(size_t i, const std::vector<uint8_t>& color_bytes,
                                                 const cv::Mat& depth_m) {
  CheckSlotAndDepth(i, depth_m);
  WriteFileAtomic(staged_->path() / frames_[i].color,
                  std::string(color_bytes.begin(), color_bytes.end()), /*overwrite=*/false);
  WriteDepthMetersPng16(staged_->path() / frames_[i].depth, depth_m, metadata_.depth_unit_m,
                        /*overwrite=*/false);
  written_[i] = 1;
}

void RecordingWriter::Finish() {
  THROW_CHECK(!finished_);
  THROW_CHECK_MSG(!frames_.empty(), "a recording needs at least one frame");
  for (size_t i = 0; i < written_.size(); ++i) {
    THROW_CHECK_MSG(written_[i], "declared frame " << i << " was never written");
  }
  WriteJsonFile(staged_->path() / "recording.json", RecordingMetadataToJson(metadata_), false);
  WriteFileAtomic(staged_->path() / "frames.csv", FramesToCsv(frames_), false);
  staged_->Commit();
  finished_ = true;
}

std::string CopyableColorExtension(const Recording& recording) {
  if (!recording.HasFrameFiles()) return "";
  std::string color_extension;
  for (size_t i = 0; i < recording.NumFrames(); ++i) {
    std::string ext = ToLower(recording.ColorPath(i).extension().string());
    if (ext == ".jpeg") ext = ".jpg";
    if (i == 0) color_extension = ext;
    if (ext != color_extension) return "";
  }
  return color_extension == ".png" || color_extension == ".jpg" ? color_extension : "";
}

size_t WriteNativeRecording(const Recording& recording, const fs::path& out_folder,
                            const RecordingWriterOptions& options) {
  if (recording.NumFrames() == 0) {
    THROW_INPUT_ERROR << recording.root().string() << ": the recording has no frames";
  }
  ProgressBar progress("convert", recording.NumFrames(), "frames");
  if (!recording.HasFrameFiles()) {
    // A container file: decode in parallel (the source serialises its demuxer; decoding
    // and PNG encoding run on every core), write in any order. JPEG colour frames are
    // copied as they are (after a full decode checks them), so nothing is lost.
    const std::string encoded = recording.frame_source()->EncodedColorExtension();
    RecordingWriterOptions container_options = options;
    if (!encoded.empty()) container_options.color_extension = encoded;
    RecordingWriter writer(out_folder, recording.metadata(), container_options);
    std::vector<long long> indices;
    for (const FrameEntry& f : recording.frames()) indices.push_back(f.index);
    writer.DeclareFrames(recording.Timestamps(), indices);
    ParallelFor(0, recording.NumFrames(), [&](size_t i) {
      const RgbdFrame frame = recording.ReadFrame(i);
      if (encoded.empty()) {
        writer.WriteFrame(i, frame.color, frame.depth_m);
      } else {
        writer.WriteFrameWithEncodedColor(i, recording.frame_source()->ReadEncodedColor(i),
                                          frame.depth_m);
      }
      progress.Advance();
    });
    progress.Finish();
    writer.Finish();
    return writer.NumFrames();
  }
  RecordingWriter writer(out_folder, recording.metadata(), options);
  for (size_t i = 0; i < recording.NumFrames(); ++i) {
    writer.AddFrameFiles(recording.frames()[i].timestamp_s, recording.ColorPath(i),
                         recording.DepthPath(i));
    progress.Advance();
  }
  progress.Finish();
  writer.Finish();
  return writer.NumFrames();
}

}  // namespace pairdepth
