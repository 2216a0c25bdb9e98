#include "pairdepth/io/readers.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "pairdepth/io/image_io.h"
#include "pairdepth/io/k4a_reader.h"
#include "pairdepth/io/rosbag_reader.h"
#include "pairdepth/io/stray_reader.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/strings.h"

namespace fs = std::filesystem;

namespace pairdepth {

void RecordingReaderOptions::Check() const {
  if (format != "auto" && format != "native" && format != "tum" && format != "open3d" &&
      format != "k4a" && format != "rosbag" && format != "stray") {
    THROW_INPUT_ERROR << "--from: unknown format '" << format
                      << "' (use auto, native, tum, open3d, k4a, rosbag or stray)";
  }
  if (tum_preset != "auto" && tum_preset != "fr1" && tum_preset != "fr2" && tum_preset != "fr3" &&
      tum_preset != "ros") {
    THROW_INPUT_ERROR << "--tum-preset: unknown preset '" << tum_preset
                      << "' (use auto, fr1, fr2, fr3 or ros)";
  }
  if (!std::isfinite(depth_scale) || depth_scale < 0) {
    THROW_INPUT_ERROR << "--depth-scale: must be 0 (the format's default) or a positive number "
                         "of units per metre, got "
                      << depth_scale;
  }
  if (!std::isfinite(max_dt_s) || max_dt_s <= 0) {
    THROW_INPUT_ERROR << "--max-dt: must be a positive number of seconds, got " << max_dt_s;
  }
  if (!std::isfinite(fps) || fps <= 0) {
    THROW_INPUT_ERROR << "--fps: must be a positive frame rate, got " << fps;
  }
}

std::string RecordingFormatName(RecordingFormat format) {
  switch (format) {
    case RecordingFormat::kNative:
      return "native";
    case RecordingFormat::kTum:
      return "tum";
    case RecordingFormat::kOpen3d:
      return "open3d";
    case RecordingFormat::kK4a:
      return "k4a";
    case RecordingFormat::kRosbag:
      return "rosbag";
    case RecordingFormat::kStray:
      return "stray";
  }
  return "unknown";
}

namespace {

// The first bytes of a file ("" when it cannot be read).
std::string FileMagic(const fs::path& path, size_t n) {
  std::ifstream in(path, std::ios::binary);
  std::string out(n, '\0');
  in.read(out.data(), static_cast<std::streamsize>(n));
  out.resize(static_cast<size_t>(std::max<std::streamsize>(in.gcount(), 0)));
  return out;
}

}  // namespace

RecordingFormat DetectRecordingFormat(const fs::path& folder) {
  std::error_code ec;
  if (!fs::exists(folder, ec)) {
    THROW_INPUT_ERROR << folder.string() << ": no such file or folder";
  }
  if (!fs::is_directory(folder, ec)) {
    const std::string magic = FileMagic(folder, 13);
    if (magic.size() >= 4 && magic.compare(0, 4, "\x1A\x45\xDF\xA3") == 0) {
      return RecordingFormat::kK4a;
    }
    if (magic == "#ROSBAG V2.0\n") return RecordingFormat::kRosbag;
    THROW_INPUT_ERROR << folder.string()
                      << ": not a recording file (looked for a Matroska .mkv of Azure Kinect / "
                         "Orbbec [k4a] or a ROS 1 bag [rosbag]; other recordings are folders)";
  }
  if (fs::exists(folder / "recording.json", ec)) return RecordingFormat::kNative;
  if (fs::exists(folder / "rgb.txt", ec) && fs::exists(folder / "depth.txt", ec)) {
    return RecordingFormat::kTum;
  }
  if (fs::is_directory(folder / "color", ec) && fs::is_directory(folder / "depth", ec)) {
    return RecordingFormat::kOpen3d;
  }
  if (fs::exists(folder / "rgb.mp4", ec) && fs::is_directory(folder / "depth", ec)) {
    return RecordingFormat::kStray;
  }
  THROW_INPUT_ERROR << folder.string()
                    << ": not a recording (looked for recording.json [native], rgb.txt + "
                       "depth.txt [TUM], color/ + depth/ folders [Open3D], or rgb.mp4 + depth/ "
                       "[Stray Scanner])";
}

Recording OpenRecording(const fs::path& folder, const RecordingReaderOptions& options) {
  options.Check();
  RecordingFormat format;
  if (options.format == "auto") {
    format = DetectRecordingFormat(folder);
  } else if (options.format == "native") {
    format = RecordingFormat::kNative;
  } else if (options.format == "tum") {
    format = RecordingFormat::kTum;
  } else if (options.format == "open3d") {
    format = RecordingFormat::kOpen3d;
  } else if (options.format == "k4a") {
    format = RecordingFormat::kK4a;
  } else if (options.format == "rosbag") {
    format = RecordingFormat::kRosbag;
  } else {
    format = RecordingFormat::kStray;
  }
  switch (format) {
    case RecordingFormat::kNative:
      return ReadNativeRecording(folder);
    case RecordingFormat::kTum:
      return ReadTumRecording(folder, options);
    case RecordingFormat::kOpen3d:
      return ReadOpen3dRecording(folder, options);
    case RecordingFormat::kK4a:
      return ReadK4aRecording(folder, options);
    case RecordingFormat::kRosbag:
      return ReadRosbagRecording(folder, options);
    case RecordingFormat::kStray:
      return ReadStrayRecording(folder, options);
  }
  THROW_CHECK(false);
}

// ---------------------------------------------------------------- shared helpers
namespace {

// Reads only the size of an image (decodes it; the files here are small enough).
cv::Size ImageSize(const fs::path& path, bool depth) {
  const cv::Mat image = depth ? ReadDepthPng16(path) : ReadColorImage(path);
  return image.size();
}

// Builds a registered recording's metadata from one camera, checking the first frame's
// colour and depth have the camera's size.
RecordingMetadata RegisteredMetadata(const PinholeCamera& camera, double depth_unit_m,
                                     const std::string& sensor, const fs::path& first_color,
                                     const fs::path& first_depth,
                                     const std::string& camera_source) {
  const cv::Size depth_size = ImageSize(first_depth, true);
  const cv::Size color_size = ImageSize(first_color, false);
  if (depth_size != color_size) {
    THROW_INPUT_ERROR << first_color.string() << ": colour is " << color_size.width << "x"
                      << color_size.height << " but depth " << first_depth.string() << " is "
                      << depth_size.width << "x" << depth_size.height
                      << "; this format has one calibration for both (registered colour and "
                         "depth), so they must have one size";
  }
  if (depth_size.width != camera.width || depth_size.height != camera.height) {
    THROW_INPUT_ERROR << first_depth.string() << ": image is " << depth_size.width << "x"
                      << depth_size.height << " but the intrinsics (" << camera_source
                      << ") are for " << camera.width << "x" << camera.height
                      << "; pass --intrinsics with this resolution's calibration";
  }
  RecordingMetadata metadata;
  metadata.sensor = sensor;
  metadata.depth_camera = camera;
  metadata.color_camera = camera;
  metadata.color_from_depth = Rigid3d();
  metadata.depth_unit_m = depth_unit_m;
  return metadata;
}

void CheckFileExists(const fs::path& path, const std::string& where) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) {
    THROW_INPUT_ERROR << where << ": file " << path.string() << " does not exist";
  }
}

}  // namespace

PinholeCamera ParseIntrinsicsJson(const std::string& text, const std::string& name) {
  const Json json = ParseJson(text, name);
  const JsonField root(name, &json);
  if (!json.is_object()) root.Fail("expected a JSON object");
  PinholeCamera camera;
  if (root.Has("intrinsic_matrix")) {
    // Open3D's PinholeCameraIntrinsic: a column-major 3x3 matrix.
    // The same size limit as ParseCameraJson, checked before narrowing to int (a width of
    // 2^32 + 1 would otherwise become 1).
    const long long width = root["width"].PositiveInteger();
    const long long height = root["height"].PositiveInteger();
    if (width > 100000 || height > 100000) root.Fail("image size is implausibly large");
    camera.width = static_cast<int>(width);
    camera.height = static_cast<int>(height);
    const std::vector<double> k = root["intrinsic_matrix"].FiniteDoubleArray(9);
    camera.fx = k[0];
    camera.fy = k[4];
    camera.cx = k[6];
    camera.cy = k[7];
    if (k[1] != 0 || k[2] != 0 || k[5] != 0 || k[3] != 0 || k[8] != 1) {
      root["intrinsic_matrix"].Fail(
          "expected a column-major pinhole matrix [fx,0,0, 0,fy,0, cx,cy,1]");
    }
  } else {
    camera = ParseCameraJson(root);
  }
  const std::string problem = camera.Validate();
  if (!problem.empty()) root.Fail(problem);
  return camera;
}

// ---------------------------------------------------------------- TUM

std::vector<TumListEntry> ParseTumList(const std::string& text, const std::string& name) {
  std::vector<TumListEntry> entries;
  const std::vector<std::string_view> lines = SplitLines(text);
  for (size_t i = 0; i < lines.size(); ++i) {
    const std::string_view line = Trim(lines[i]);
    if (line.empty() || line.front() == '#') continue;
    const std::string where = name + " line " + std::to_string(i + 1);
    const std::vector<std::string_view> fields = SplitWhitespace(line);
    if (fields.size() != 2) {
      THROW_INPUT_ERROR << where << ": expected 'timestamp path', found " << fields.size()
                        << " fields in " << QuoteForMessage(line);
    }
    TumListEntry entry;
    entry.timestamp_s = ParseFiniteDouble(fields[0], where + ", timestamp");
    entry.path = std::string(fields[1]);
    entry.line = i + 1;
    const std::string problem = CheckRelativePath(entry.path);
    if (!problem.empty()) THROW_INPUT_ERROR << where << ": " << problem;
    if (!entries.empty()) {
      CheckTimestampIncreases(entry.timestamp_s, entries.back().timestamp_s, entries.back().line,
                              where);
    }
    entries.push_back(std::move(entry));
  }
  if (entries.empty()) {
    THROW_INPUT_ERROR << name << ": the list has no entries";
  }
  return entries;
}

PinholeCamera TumPresetCamera(const std::string& preset) {
  // Published calibration of the TUM RGB-D benchmark's sensors (colour camera, which the
  // registered depth shares), https://cvg.cit.tum.de/data/datasets/rgbd-dataset/file_formats
  PinholeCamera camera = PinholeCamera::FromIntrinsics(640, 480, 525.0, 525.0, 319.5, 239.5);
  if (preset == "fr1") {
    camera = PinholeCamera::FromIntrinsics(640, 480, 517.3, 516.5, 318.6, 255.3);
    camera.distortion = {0.2624, -0.9531, -0.0054, 0.0026, 1.1633};
  } else if (preset == "fr2") {
    camera = PinholeCamera::FromIntrinsics(640, 480, 520.9, 521.0, 325.1, 249.7);
    camera.distortion = {0.2312, -0.7849, -0.0033, -0.0001, 0.9172};
  } else if (preset == "fr3") {
    camera = PinholeCamera::FromIntrinsics(640, 480, 535.4, 539.2, 320.1, 247.6);
  } else {
    THROW_CHECK_MSG(preset == "ros", "unknown TUM preset " << preset);
  }
  return camera;
}

std::vector<std::pair<size_t, size_t>> AssociateByTime(const std::vector<double>& depth_times,
                                                       const std::vector<double>& color_times,
                                                       double max_dt_s) {
  // Candidate pairs within the tolerance; both lists are sorted, so a two-pointer window
  // keeps this O(n * pairs per frame) instead of all n*m pairs.
  struct Candidate {
    double dt;
    size_t depth;
    size_t color;
  };
  std::vector<Candidate> candidates;
  size_t first_color = 0;
  for (size_t d = 0; d < depth_times.size(); ++d) {
    while (first_color < color_times.size() &&
           color_times[first_color] < depth_times[d] - max_dt_s) {
      ++first_color;
    }
    for (size_t c = first_color;
         c < color_times.size() && color_times[c] <= depth_times[d] + max_dt_s; ++c) {
      candidates.push_back({std::abs(color_times[c] - depth_times[d]), d, c});
    }
  }
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const Candidate& a, const Candidate& b) { return a.dt < b.dt; });
  std::vector<bool> depth_used(depth_times.size(), false);
  std::vector<bool> color_used(color_times.size(), false);
  std::vector<std::pair<size_t, size_t>> pairs;
  for (const auto& candidate : candidates) {
    if (depth_used[candidate.depth] || color_used[candidate.color]) continue;
    depth_used[candidate.depth] = true;
    color_used[candidate.color] = true;
    pairs.emplace_back(candidate.depth, candidate.color);
  }
  std::sort(pairs.begin(), pairs.end());
  return pairs;
}

Recording ReadTumRecording(const fs::path& folder, const RecordingReaderOptions& options) {
  options.Check();
  const fs::path rgb_list = folder / "rgb.txt";
  const fs::path depth_list = folder / "depth.txt";
  const std::vector<TumListEntry> colors = ParseTumList(ReadTextFile(rgb_list), rgb_list.string());
  const std::vector<TumListEntry> depths =
      ParseTumList(ReadTextFile(depth_list), depth_list.string());
  std::vector<double> color_times, depth_times;
  for (const auto& e : colors) color_times.push_back(e.timestamp_s);
  for (const auto& e : depths) depth_times.push_back(e.timestamp_s);
  const auto pairs = AssociateByTime(depth_times, color_times, options.max_dt_s);
  if (pairs.empty()) {
    THROW_INPUT_ERROR << folder.string() << ": no depth frame of depth.txt has a colour frame of "
                      << "rgb.txt within " << options.max_dt_s * 1000.0
                      << " ms (raise --max-dt if the streams are further apart)";
  }
  if (pairs.size() < depths.size()) {
    spdlog::info(
        "{}: {} of {} depth frames have a colour frame within {} ms; the rest are "
        "skipped",
        folder.string(), pairs.size(), depths.size(), options.max_dt_s * 1000.0);
  }
  std::vector<FrameEntry> frames;
  for (const auto& [d, c] : pairs) {
    CheckFileExists(folder / depths[d].path,
                    depth_list.string() + " line " + std::to_string(depths[d].line));
    CheckFileExists(folder / colors[c].path,
                    rgb_list.string() + " line " + std::to_string(colors[c].line));
    FrameEntry entry;
    entry.index = static_cast<long long>(d);
    entry.timestamp_s = depths[d].timestamp_s;
    entry.color = colors[c].path;
    entry.depth = depths[d].path;
    entry.source_line = depths[d].line;
    frames.push_back(std::move(entry));
  }

  PinholeCamera camera;
  std::string camera_source;
  std::string preset = options.tum_preset;
  if (!options.intrinsics.empty()) {
    camera = ParseIntrinsicsJson(ReadTextFile(options.intrinsics), options.intrinsics);
    camera_source = options.intrinsics;
  } else {
    if (preset == "auto") {
      const std::string name = fs::absolute(folder).lexically_normal().string();
      preset = name.find("freiburg1") != std::string::npos   ? "fr1"
               : name.find("freiburg2") != std::string::npos ? "fr2"
               : name.find("freiburg3") != std::string::npos ? "fr3"
                                                             : "ros";
      spdlog::debug("{}: TUM intrinsics preset '{}'", folder.string(), preset);
    }
    camera = TumPresetCamera(preset);
    camera_source = "TUM preset " + preset;
  }
  const double depth_scale = options.depth_scale > 0 ? options.depth_scale : 5000.0;
  const std::string sensor = !options.sensor.empty()      ? options.sensor
                             : options.intrinsics.empty() ? "TUM RGB-D Kinect v1 (" + preset + ")"
                                                          : "TUM RGB-D";
  RecordingMetadata metadata =
      RegisteredMetadata(camera, 1.0 / depth_scale, sensor, folder / frames.front().color,
                         folder / frames.front().depth, camera_source);
  return Recording(folder, std::move(metadata), std::move(frames), "tum");
}

// ---------------------------------------------------------------- Open3D folder
namespace {

std::vector<std::string> ListImages(const fs::path& folder, const std::string& sub) {
  std::vector<std::string> names;
  for (const auto& item : fs::directory_iterator(folder / sub)) {
    if (!item.is_regular_file()) continue;
    const std::string ext = ToLower(item.path().extension().string());
    if (ext == ".png" || ext == ".jpg" || ext == ".jpeg") {
      names.push_back(sub + "/" + item.path().filename().string());
    }
  }
  std::sort(names.begin(), names.end());
  return names;
}

fs::path FindOpen3dIntrinsics(const fs::path& folder) {
  for (const char* name : {"camera_intrinsic.json", "intrinsic.json", "intrinsics.json"}) {
    if (fs::exists(folder / name)) return folder / name;
  }
  std::vector<fs::path> candidates;
  for (const auto& item : fs::directory_iterator(folder)) {
    if (item.is_regular_file() && ToLower(item.path().extension().string()) == ".json") {
      const std::string text = ReadTextFile(item.path(), 1u << 20);
      if (text.find("intrinsic_matrix") != std::string::npos) candidates.push_back(item.path());
    }
  }
  if (candidates.size() == 1) return candidates.front();
  if (candidates.empty()) {
    THROW_INPUT_ERROR << folder.string()
                      << ": no camera intrinsics found (looked for a JSON file with "
                         "\"intrinsic_matrix\"); pass --intrinsics FILE";
  }
  THROW_INPUT_ERROR << folder.string() << ": several intrinsics files (" << candidates[0].string()
                    << ", " << candidates[1].string() << "); choose one with --intrinsics";
}

}  // namespace

Recording ReadOpen3dRecording(const fs::path& folder, const RecordingReaderOptions& options) {
  options.Check();
  std::error_code ec;
  if (!fs::is_directory(folder / "color", ec) || !fs::is_directory(folder / "depth", ec)) {
    THROW_INPUT_ERROR << folder.string() << ": an Open3D folder needs color/ and depth/ folders";
  }
  std::vector<std::pair<std::string, std::string>> pairs;  // (depth, color)
  const fs::path match_path = folder / "rgbd.match";
  if (fs::exists(match_path, ec)) {
    const std::string text = ReadTextFile(match_path);
    const std::vector<std::string_view> lines = SplitLines(text);
    for (size_t i = 0; i < lines.size(); ++i) {
      const std::string_view line = Trim(lines[i]);
      if (line.empty() || line.front() == '#') continue;
      const std::string where = match_path.string() + " line " + std::to_string(i + 1);
      const std::vector<std::string_view> fields = SplitWhitespace(line);
      if (fields.size() != 2) {
        THROW_INPUT_ERROR << where << ": expected 'depth_path color_path', found "
                          << QuoteForMessage(line);
      }
      for (const auto& field : fields) {
        const std::string problem = CheckRelativePath(std::string(field));
        if (!problem.empty()) THROW_INPUT_ERROR << where << ": " << problem;
        CheckFileExists(folder / std::string(field), where);
      }
      pairs.emplace_back(std::string(fields[0]), std::string(fields[1]));
    }
    if (pairs.empty()) THROW_INPUT_ERROR << match_path.string() << ": no frames listed";
  } else {
    const std::vector<std::string> colors = ListImages(folder, "color");
    const std::vector<std::string> depths = ListImages(folder, "depth");
    if (depths.empty()) THROW_INPUT_ERROR << (folder / "depth").string() << ": no images";
    if (colors.size() != depths.size()) {
      THROW_INPUT_ERROR << folder.string() << ": color/ has " << colors.size()
                        << " images but depth/ has " << depths.size()
                        << "; without rgbd.match they are paired in name order and must be "
                           "as many";
    }
    for (size_t i = 0; i < depths.size(); ++i) pairs.emplace_back(depths[i], colors[i]);
  }
  const fs::path intrinsics_path =
      options.intrinsics.empty() ? FindOpen3dIntrinsics(folder) : fs::path(options.intrinsics);
  const PinholeCamera camera =
      ParseIntrinsicsJson(ReadTextFile(intrinsics_path), intrinsics_path.string());
  std::vector<FrameEntry> frames;
  for (size_t i = 0; i < pairs.size(); ++i) {
    FrameEntry entry;
    entry.index = static_cast<long long>(i);
    entry.timestamp_s = static_cast<double>(i) / options.fps;
    entry.depth = pairs[i].first;
    entry.color = pairs[i].second;
    frames.push_back(std::move(entry));
  }
  const double depth_scale = options.depth_scale > 0 ? options.depth_scale : 1000.0;
  RecordingMetadata metadata = RegisteredMetadata(
      camera, 1.0 / depth_scale, options.sensor.empty() ? "Open3D RGB-D folder" : options.sensor,
      folder / frames.front().color, folder / frames.front().depth, intrinsics_path.string());
  return Recording(folder, std::move(metadata), std::move(frames), "open3d");
}

}  // namespace pairdepth
