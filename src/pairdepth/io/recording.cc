#include "pairdepth/io/recording.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iomanip>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "pairdepth/io/image_io.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/strings.h"

namespace fs = std::filesystem;

namespace pairdepth {

std::vector<uint8_t> FrameSource::ReadEncodedColor(size_t) const {
  THROW_CHECK_MSG(false, "this container's colour frames are raw pixels, not image files");
}

bool RecordingMetadata::IsRegistered() const {
  return depth_camera == color_camera &&
         RotationDifferenceDeg(color_from_depth, Rigid3d()) < 1e-9 &&
         color_from_depth.translation.norm() < 1e-12;
}

Recording::Recording(fs::path root, RecordingMetadata metadata, std::vector<FrameEntry> frames,
                     std::string source_format)
    : root_(std::move(root)),
      metadata_(std::move(metadata)),
      frames_(std::move(frames)),
      source_format_(std::move(source_format)) {}

Recording::Recording(fs::path root, RecordingMetadata metadata, std::vector<FrameEntry> frames,
                     std::string source_format, std::shared_ptr<const FrameSource> source)
    : root_(std::move(root)),
      metadata_(std::move(metadata)),
      frames_(std::move(frames)),
      source_format_(std::move(source_format)),
      source_(std::move(source)) {
  THROW_CHECK_MSG(source_ != nullptr, "a container recording needs its frame source");
}

std::vector<double> Recording::Timestamps() const {
  std::vector<double> out;
  out.reserve(frames_.size());
  for (const auto& frame : frames_) out.push_back(frame.timestamp_s);
  return out;
}

double Recording::DurationS() const {
  return frames_.size() < 2 ? 0.0 : frames_.back().timestamp_s - frames_.front().timestamp_s;
}

fs::path Recording::ColorPath(size_t i) const {
  THROW_CHECK_LT(i, frames_.size());
  THROW_CHECK_MSG(HasFrameFiles(), root_.string() << " is a container file: frames have no files");
  return root_ / frames_[i].color;
}

fs::path Recording::DepthFileName(size_t i) const {
  THROW_CHECK_LT(i, frames_.size());
  if (HasFrameFiles()) return DepthPath(i).filename();
  char name[32];
  std::snprintf(name, sizeof name, "%06zu.png", i);
  return name;
}

fs::path Recording::DepthPath(size_t i) const {
  THROW_CHECK_LT(i, frames_.size());
  THROW_CHECK_MSG(HasFrameFiles(), root_.string() << " is a container file: frames have no files");
  return root_ / frames_[i].depth;
}

// A decoded container frame of the wrong size or type is the reader's bug, or a file
// whose frames change size mid-stream: say which.
static void CheckDecoded(const cv::Mat& image, int type, const PinholeCamera& camera,
                         const fs::path& file, const FrameEntry& entry, const char* what) {
  if (image.type() != type || image.cols != camera.width || image.rows != camera.height) {
    THROW_INPUT_ERROR << file.string() << ": " << what << " frame " << entry.index << " ("
                      << (what[0] == 'd' ? entry.depth : entry.color) << ") decodes to "
                      << image.cols << "x" << image.rows << " but the recording's " << what
                      << " camera is " << camera.width << "x" << camera.height;
  }
}

cv::Mat Recording::ReadDepthMeters(size_t i) const {
  if (source_) {
    THROW_CHECK_LT(i, frames_.size());
    cv::Mat depth_m = source_->ReadDepthMeters(i);
    CheckDecoded(depth_m, CV_32FC1, metadata_.depth_camera, root_, frames_[i], "depth");
    return depth_m;
  }
  const fs::path path = DepthPath(i);
  cv::Mat depth_m = pairdepth::ReadDepthMeters(path, metadata_.depth_unit_m);
  const PinholeCamera& camera = metadata_.depth_camera;
  if (depth_m.cols != camera.width || depth_m.rows != camera.height) {
    THROW_INPUT_ERROR << path.string() << ": depth image is " << depth_m.cols << "x" << depth_m.rows
                      << " but the recording's depth camera is " << camera.width << "x"
                      << camera.height;
  }
  return depth_m;
}

cv::Mat Recording::ReadGray(size_t i, int reduction) const {
  if (source_) {
    THROW_CHECK_MSG(reduction == 1 || reduction == 2 || reduction == 4 || reduction == 8,
                    "reduction must be 1, 2, 4 or 8");
    cv::Mat gray;
    cv::cvtColor(ReadColor(i), gray, cv::COLOR_BGR2GRAY);
    if (reduction == 1) return gray;
    const PinholeCamera& camera = metadata_.color_camera;
    cv::Mat reduced;
    cv::resize(gray, reduced,
               cv::Size((camera.width + reduction - 1) / reduction,
                        (camera.height + reduction - 1) / reduction),
               0, 0, cv::INTER_AREA);
    return reduced;
  }
  const fs::path path = ColorPath(i);
  cv::Mat gray = ReadGrayImage(path, reduction);
  const PinholeCamera& camera = metadata_.color_camera;
  const int expected_w = (camera.width + reduction - 1) / reduction;
  const int expected_h = (camera.height + reduction - 1) / reduction;
  if (std::abs(gray.cols - expected_w) > 1 || std::abs(gray.rows - expected_h) > 1) {
    THROW_INPUT_ERROR << path.string() << ": colour image is about " << gray.cols * reduction << "x"
                      << gray.rows * reduction << " but the recording's colour camera is "
                      << camera.width << "x" << camera.height;
  }
  return gray;
}

cv::Mat Recording::ReadColor(size_t i) const {
  if (source_) {
    THROW_CHECK_LT(i, frames_.size());
    cv::Mat color = source_->ReadColor(i);
    CheckDecoded(color, CV_8UC3, metadata_.color_camera, root_, frames_[i], "colour");
    return color;
  }
  const fs::path path = ColorPath(i);
  cv::Mat color = ReadColorImage(path);
  const PinholeCamera& camera = metadata_.color_camera;
  if (color.cols != camera.width || color.rows != camera.height) {
    THROW_INPUT_ERROR << path.string() << ": colour image is " << color.cols << "x" << color.rows
                      << " but the recording's colour camera is " << camera.width << "x"
                      << camera.height
                      << (metadata_.IsRegistered()
                              ? " (colour and depth are declared registered, so they must "
                                "have one size)"
                              : "");
  }
  return color;
}

RgbdFrame Recording::ReadFrame(size_t i) const {
  RgbdFrame frame;
  frame.index = frames_.at(i).index;
  frame.timestamp_s = frames_[i].timestamp_s;
  frame.depth_m = ReadDepthMeters(i);
  frame.color = ReadColor(i);
  return frame;
}

// ---------------------------------------------------------------- recording.json

PinholeCamera ParseCameraJson(const JsonField& field) {
  PinholeCamera camera;
  const long long width = field["width"].PositiveInteger();
  const long long height = field["height"].PositiveInteger();
  if (width > 100000 || height > 100000) field.Fail("image size is implausibly large");
  camera.width = static_cast<int>(width);
  camera.height = static_cast<int>(height);
  camera.fx = field["fx"].PositiveDouble();
  camera.fy = field["fy"].PositiveDouble();
  camera.cx = field["cx"].FiniteDouble();
  camera.cy = field["cy"].FiniteDouble();
  if (field.Has("distortion")) {
    const JsonField d_field = field["distortion"];
    const size_t n = d_field.value().is_array() ? d_field.value().size() : 0;
    if (d_field.value().is_array() && n != 5 && n != 8) {
      d_field.Fail("must hold 5 numbers (k1 k2 p1 p2 k3) or 8 (k1 k2 p1 p2 k3 k4 k5 k6), got " +
                   std::to_string(n));
    }
    const std::vector<double> d = d_field.FiniteDoubleArray(n == 8 ? 8 : 5);
    std::copy(d.begin(), d.end(), camera.distortion.begin());
  }
  if (field.Has("distortion_model")) {
    const std::string name = field["distortion_model"].String();
    if (!ParseDistortionModel(name, &camera.distortion_model)) {
      field["distortion_model"].Fail(
          "must be \"brown_conrady\" or \"inverse_brown_conrady\", got \"" + name + "\"");
    }
  }
  return camera;
}

Json CameraToJson(const PinholeCamera& camera) {
  const size_t n = camera.IsRational() ? 8 : 5;
  Json out{{"width", camera.width},
           {"height", camera.height},
           {"fx", camera.fx},
           {"fy", camera.fy},
           {"cx", camera.cx},
           {"cy", camera.cy},
           {"distortion",
            std::vector<double>(camera.distortion.begin(), camera.distortion.begin() + n)}};
  if (camera.distortion_model != DistortionModel::kBrownConrady) {
    out["distortion_model"] = DistortionModelName(camera.distortion_model);
  }
  return out;
}

Rigid3d ParseRigid3dJson(const JsonField& field) {
  const std::vector<double> q = field["rotation_xyzw"].FiniteDoubleArray(4);
  const std::vector<double> t = field["translation_m"].FiniteDoubleArray(3);
  const double norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  if (std::abs(norm - 1.0) > 1e-3) {
    std::ostringstream message;
    message << "rotation_xyzw must be a unit quaternion, its norm is " << norm;
    field.Fail(message.str());
  }
  return Rigid3d::FromXyzw({q[0], q[1], q[2], q[3]}, {t[0], t[1], t[2]});
}

Json Rigid3dToJson(const Rigid3d& transform) {
  return Json{{"rotation_xyzw", transform.RotationXyzw()},
              {"translation_m", transform.TranslationArray()}};
}

RecordingMetadata ParseRecordingJson(const std::string& text, const std::string& name) {
  const Json json = ParseJson(text, name);
  const JsonField root(name, &json);
  if (!json.is_object()) root.Fail("expected a JSON object");
  const std::string format = root["format"].String();
  if (format != kRecordingFormatName) {
    root["format"].Fail("expected \"" + std::string(kRecordingFormatName) + "\", got \"" + format +
                        "\"");
  }
  const long long version = root["version"].Integer();
  if (version != kRecordingFormatVersion) {
    root["version"].Fail("version " + std::to_string(version) +
                         " is not supported (this pairdepth reads version " +
                         std::to_string(kRecordingFormatVersion) + ")");
  }
  RecordingMetadata metadata;
  metadata.sensor = root.Has("sensor") ? root["sensor"].String() : std::string();
  metadata.depth_camera = ParseCameraJson(root["depth_camera"]);
  metadata.color_camera = ParseCameraJson(root["color_camera"]);
  metadata.color_from_depth = ParseRigid3dJson(root["color_from_depth"]);
  metadata.depth_unit_m = root["depth_unit_m"].PositiveDouble();
  if (metadata.depth_unit_m > 1.0) {
    root["depth_unit_m"].Fail("a depth unit above 1 m is surely a mistake (got " +
                              json["depth_unit_m"].dump() + "; millimetres are 0.001)");
  }
  return metadata;
}

Json RecordingMetadataToJson(const RecordingMetadata& metadata) {
  return Json{{"format", kRecordingFormatName},
              {"version", kRecordingFormatVersion},
              {"sensor", metadata.sensor},
              {"depth_camera", CameraToJson(metadata.depth_camera)},
              {"color_camera", CameraToJson(metadata.color_camera)},
              {"color_from_depth", Rigid3dToJson(metadata.color_from_depth)},
              {"depth_unit_m", metadata.depth_unit_m}};
}

// ---------------------------------------------------------------- frames.csv

std::string CheckRelativePath(const std::string& relative) {
  if (relative.empty()) return "path is empty";
  const fs::path path(relative);
  if (path.is_absolute()) return "path '" + relative + "' must be relative to the folder";
  for (const auto& part : path) {
    if (part == "..") return "path '" + relative + "' leaves the recording's folder";
  }
  if (relative.find('\0') != std::string::npos) return "path contains a NUL byte";
  return "";
}

void CheckTimestampIncreases(double timestamp_s, double previous_s, size_t previous_line,
                             const std::string& where) {
  if (timestamp_s == previous_s) {
    THROW_INPUT_ERROR << where << ": timestamp " << FormatDouble(timestamp_s) << " duplicates line "
                      << previous_line;
  }
  if (timestamp_s < previous_s) {
    THROW_INPUT_ERROR << where << ": timestamp " << FormatDouble(timestamp_s) << " is not after "
                      << FormatDouble(previous_s) << " on line " << previous_line
                      << " (timestamps must increase)";
  }
}

std::vector<FrameEntry> ParseFramesCsv(const std::string& text, const std::string& name) {
  static const char* kHeader = "index,timestamp_s,color,depth";
  const std::vector<std::string_view> lines = SplitLines(text);
  std::vector<FrameEntry> frames;
  bool header_seen = false;
  size_t previous_line = 0;
  for (size_t i = 0; i < lines.size(); ++i) {
    const size_t line_number = i + 1;
    const std::string_view line = Trim(lines[i]);
    if (line.empty() || line.front() == '#') continue;
    const std::string where = name + " line " + std::to_string(line_number);
    if (!header_seen) {
      std::string header;
      for (char c : line) {
        if (c != ' ') header += c;
      }
      if (header != kHeader) {
        THROW_INPUT_ERROR << where << ": expected the header '" << kHeader << "', found "
                          << QuoteForMessage(line);
      }
      header_seen = true;
      continue;
    }
    const std::vector<std::string_view> fields = Split(line, ',');
    if (fields.size() != 4) {
      THROW_INPUT_ERROR << where << ": expected 4 comma-separated fields (" << kHeader
                        << "), found " << fields.size();
    }
    FrameEntry entry;
    entry.index = ParseInteger(fields[0], where + ", index");
    if (entry.index < 0) {
      THROW_INPUT_ERROR << where << ": index " << entry.index << " is negative";
    }
    entry.timestamp_s = ParseFiniteDouble(fields[1], where + ", timestamp_s");
    entry.color = std::string(Trim(fields[2]));
    entry.depth = std::string(Trim(fields[3]));
    for (const auto& [column, path] :
         {std::pair<const char*, const std::string&>{"color", entry.color},
          {"depth", entry.depth}}) {
      const std::string problem = CheckRelativePath(path);
      if (!problem.empty()) {
        THROW_INPUT_ERROR << where << ", " << column << ": " << problem;
      }
    }
    if (!frames.empty()) {
      const FrameEntry& previous = frames.back();
      if (entry.index <= previous.index) {
        THROW_INPUT_ERROR << where << ": index " << entry.index << " is not after index "
                          << previous.index << " on line " << previous_line;
      }
      CheckTimestampIncreases(entry.timestamp_s, previous.timestamp_s, previous_line, where);
    }
    entry.source_line = line_number;
    frames.push_back(std::move(entry));
    previous_line = line_number;
  }
  if (!header_seen) {
    THROW_INPUT_ERROR << name << ": file is empty (expected the header '" << kHeader
                      << "' and one line per frame)";
  }
  if (frames.empty()) {
    THROW_INPUT_ERROR << name << ": the recording has no frames";
  }
  return frames;
}

std::string FramesToCsv(const std::vector<FrameEntry>& frames) {
  std::ostringstream out;
  out << "index,timestamp_s,color,depth\n";
  for (const auto& frame : frames) {
    out << frame.index << "," << FormatDouble(frame.timestamp_s) << "," << frame.color << ","
        << frame.depth << "\n";
  }
  return out.str();
}

// ---------------------------------------------------------------- native folder

Recording ReadNativeRecording(const fs::path& folder) {
  std::error_code ec;
  if (!fs::is_directory(folder, ec)) {
    THROW_INPUT_ERROR << folder.string() << ": not a folder";
  }
  const fs::path json_path = folder / "recording.json";
  const fs::path csv_path = folder / "frames.csv";
  RecordingMetadata metadata = ParseRecordingJson(ReadTextFile(json_path), json_path.string());
  std::vector<FrameEntry> frames = ParseFramesCsv(ReadTextFile(csv_path), csv_path.string());
  for (size_t i = 0; i < frames.size(); ++i) {
    for (const std::string* relative : {&frames[i].color, &frames[i].depth}) {
      if (!fs::is_regular_file(folder / *relative, ec)) {
        THROW_INPUT_ERROR << csv_path.string() << " line " << frames[i].source_line << ": file "
                          << (folder / *relative).string() << " does not exist";
      }
    }
  }
  return Recording(folder, std::move(metadata), std::move(frames), "native");
}

}  // namespace pairdepth
