// Stray Scanner export folders (strayrobots/scanner docs/format.md): rgb.mp4 (HEVC or
// H.264 from the iPhone's camera), depth/NNNNNN.png (uint16 millimetres, 256x192 from the
// LiDAR; other sizes in the app's "low-res depth" mode, so the size is read from the
// images), confidence/NNNNNN.png (0, 1, 2), camera_matrix.csv (3x3 K of the colour video),
// odometry.csv ("timestamp, frame, x, y, z, qx, qy, qz, qw"; newer versions add fx, fy, cx,
// cy, ... per frame). One depth PNG per rgb frame: `frame` is the video frame number and
// the PNG's name.
//
// Confidence is not applied: the app's format document gives no threshold (the
// StrayVisualizer scripts let the user pick one), and pairdepth wants the raw LQ depth,
// holes and noise included. The poses are not needed and not read.

#include "pairdepth/io/stray_reader.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <mutex>

#include "pairdepth/io/image_io.h"
#include "pairdepth/io/video.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/strings.h"

namespace fs = std::filesystem;

namespace pairdepth {
namespace {

struct VideoIndex {
  int stream = -1;
  std::vector<int64_t> pts;            // display order (sorted)
  std::vector<int64_t> key_pts;        // pts of keyframes, sorted
  std::map<int64_t, int64_t> key_dts;  // keyframe pts -> its dts (the seek index's time)
};

std::string DepthName(long long frame) {
  char name[32];
  std::snprintf(name, sizeof(name), "%06lld.png", frame);
  return name;
}

PinholeCamera ParseCameraMatrix(const fs::path& path, int width, int height) {
  const std::string text = ReadTextFile(path, 1u << 20);
  std::vector<std::vector<double>> rows;
  size_t line_number = 0;
  for (std::string_view line : SplitLines(text)) {
    ++line_number;
    if (Trim(line).empty()) continue;
    std::vector<double> row;
    for (std::string_view field : Split(line, ',')) {
      row.push_back(
          ParseFiniteDouble(field, path.string() + " line " + std::to_string(line_number)));
    }
    if (row.size() != 3) {
      THROW_INPUT_ERROR << path.string() << " line " << line_number << ": expected 3 numbers, got "
                        << row.size();
    }
    rows.push_back(row);
  }
  if (rows.size() != 3) {
    THROW_INPUT_ERROR << path.string() << ": expected a 3x3 matrix, got " << rows.size() << " rows";
  }
  if (std::abs(rows[0][1]) > 1e-6 || rows[1][0] != 0.0 || rows[2][0] != 0.0 || rows[2][1] != 0.0 ||
      std::abs(rows[2][2] - 1.0) > 1e-9) {
    THROW_INPUT_ERROR << path.string() << ": not an intrinsic matrix [fx 0 cx; 0 fy cy; 0 0 1]";
  }
  PinholeCamera camera =
      PinholeCamera::FromIntrinsics(width, height, rows[0][0], rows[1][1], rows[0][2], rows[1][2]);
  if (const std::string problem = camera.Validate(); !problem.empty()) {
    THROW_INPUT_ERROR << path.string() << ": " << problem;
  }
  if (!(camera.cx > 0 && camera.cx < width && camera.cy > 0 && camera.cy < height)) {
    THROW_INPUT_ERROR << path.string() << ": principal point (" << camera.cx << ", " << camera.cy
                      << ") is outside the " << width << "x" << height
                      << " video (a matrix for another resolution?)";
  }
  return camera;
}

struct OdometryRow {
  double timestamp_s = 0.0;
  long long frame = 0;
  size_t line = 0;
  double fx = NAN, fy = NAN, cx = NAN, cy = NAN;
};

std::vector<OdometryRow> ParseOdometry(const fs::path& path) {
  const std::string text = ReadTextFile(path);
  const std::vector<std::string_view> lines = SplitLines(text);
  if (lines.empty() || Trim(lines[0]).empty()) THROW_INPUT_ERROR << path.string() << ": empty file";
  std::map<std::string, size_t> column;
  const std::vector<std::string_view> header = Split(lines[0], ',');
  for (size_t c = 0; c < header.size(); ++c) column[std::string(Trim(header[c]))] = c;
  if (!column.count("timestamp") || !column.count("frame")) {
    THROW_INPUT_ERROR << path.string() << " line 1: header " << QuoteForMessage(lines[0])
                      << " has no 'timestamp' and 'frame' columns";
  }
  const bool has_intrinsics =
      column.count("fx") && column.count("fy") && column.count("cx") && column.count("cy");
  std::vector<OdometryRow> rows;
  for (size_t i = 1; i < lines.size(); ++i) {
    if (Trim(lines[i]).empty()) continue;
    const std::string where = path.string() + " line " + std::to_string(i + 1);
    const std::vector<std::string_view> fields = Split(lines[i], ',');
    if (fields.size() != header.size()) {
      THROW_INPUT_ERROR << where << ": " << fields.size() << " fields, the header has "
                        << header.size();
    }
    OdometryRow row;
    row.line = i + 1;
    row.timestamp_s = ParseFiniteDouble(fields[column["timestamp"]], where + ", timestamp");
    row.frame = ParseInteger(fields[column["frame"]], where + ", frame");
    if (row.frame < 0 || row.frame > 99999999) {
      THROW_INPUT_ERROR << where << ": frame " << row.frame << " out of range";
    }
    if (has_intrinsics && !Trim(fields[column["fx"]]).empty()) {
      row.fx = ParseFiniteDouble(fields[column["fx"]], where + ", fx");
      row.fy = ParseFiniteDouble(fields[column["fy"]], where + ", fy");
      row.cx = ParseFiniteDouble(fields[column["cx"]], where + ", cx");
      row.cy = ParseFiniteDouble(fields[column["cy"]], where + ", cy");
    }
    if (!rows.empty()) {
      const OdometryRow& previous = rows.back();
      if (!(row.timestamp_s > previous.timestamp_s)) {
        THROW_INPUT_ERROR << where << ": timestamp " << FormatDouble(row.timestamp_s)
                          << " is not after " << FormatDouble(previous.timestamp_s) << " (line "
                          << previous.line << ")";
      }
      if (!(row.frame > previous.frame)) {
        THROW_INPUT_ERROR << where << ": frame " << row.frame << " is not after frame "
                          << previous.frame << " (line " << previous.line << ")";
      }
    }
    rows.push_back(row);
  }
  if (rows.empty()) THROW_INPUT_ERROR << path.string() << ": no frames (header only)";
  return rows;
}

class StrayFrameSource : public FrameSource {
 public:
  StrayFrameSource(fs::path folder, std::unique_ptr<MediaFile> video, VideoIndex index,
                   std::vector<long long> frame_numbers, int depth_width, int depth_height,
                   int color_width, int color_height, std::vector<std::string> description)
      : folder_(std::move(folder)),
        video_(std::move(video)),
        index_(std::move(index)),
        frame_numbers_(std::move(frame_numbers)),
        depth_width_(depth_width),
        depth_height_(depth_height),
        color_width_(color_width),
        color_height_(color_height),
        description_(std::move(description)) {}

  cv::Mat ReadDepthMeters(size_t i) const override {
    THROW_CHECK_LT(i, frame_numbers_.size());
    const fs::path path = folder_ / "depth" / DepthName(frame_numbers_[i]);
    cv::Mat depth_m = pairdepth::ReadDepthMeters(path, 0.001);
    if (depth_m.cols != depth_width_ || depth_m.rows != depth_height_) {
      THROW_INPUT_ERROR << path.string() << ": depth image is " << depth_m.cols << "x"
                        << depth_m.rows << " but the first one is " << depth_width_ << "x"
                        << depth_height_;
    }
    return depth_m;
  }

  cv::Mat ReadColor(size_t i) const override {
    THROW_CHECK_LT(i, frame_numbers_.size());
    const int64_t target = frame_numbers_[i];
    std::lock_guard<std::mutex> lock(mutex_);
    if (auto it = cache_.find(target); it != cache_.end()) return it->second.clone();
    const std::string what = "frame " + std::to_string(target);
    // Decode forward from where the decoder is when the target is ahead and no keyframe
    // lies between (or just a few frames ahead); else seek back to the keyframe before it.
    const int64_t target_pts = index_.pts[static_cast<size_t>(target)];
    const auto key = std::upper_bound(index_.key_pts.begin(), index_.key_pts.end(), target_pts);
    if (key == index_.key_pts.begin()) {
      THROW_INPUT_ERROR << folder_.string() << "/rgb.mp4: video stream: no keyframe before "
                        << what;
    }
    const int64_t key_pts = *(key - 1);
    const bool forward = decoder_ != nullptr && last_decoded_ >= 0 && last_decoded_ < target &&
                         index_.pts[static_cast<size_t>(last_decoded_)] >= key_pts;
    if (!forward) SeekTo(key_pts);
    for (int attempt = 0; attempt < 2; ++attempt) {
      if (DecodeUntil(target, what)) return cache_.at(target).clone();
      // Open GOPs: frames shown before a keyframe may need the GOP before; start earlier.
      const auto earlier = std::lower_bound(index_.key_pts.begin(), index_.key_pts.end(), key_pts);
      SeekTo(earlier == index_.key_pts.begin() ? key_pts : *(earlier - 1));
    }
    THROW_INPUT_ERROR << folder_.string() << "/rgb.mp4: video stream: " << what
                      << " cannot be decoded";
  }

  std::vector<std::string> Describe() const override { return description_; }

 private:
  void SeekTo(int64_t key_pts) const {
    video_->SeekBackward(index_.stream, index_.key_dts.at(key_pts));
    if (decoder_ == nullptr) {
      decoder_ = std::make_unique<VideoDecoder>(*video_, index_.stream, "video stream");
    }
    decoder_->Flush();
    last_decoded_ = -1;
    at_end_ = false;
  }

  // Decodes until frame `target` is in the cache; false when a later frame came out first
  // or the video ended without it.
  bool DecodeUntil(int64_t target, const std::string& what) const {
    MediaPacket packet;
    std::vector<std::pair<int64_t, cv::Mat>> frames;
    while (true) {
      frames.clear();
      if (at_end_) return false;
      if (video_->ReadPacket(&packet)) {
        if (packet.stream != index_.stream) continue;
        decoder_->Decode(packet, what, &frames);
      } else {
        MediaPacket flush;
        decoder_->Decode(flush, what, &frames);
        at_end_ = true;
      }
      bool found = false, overshot = false;
      for (auto& [pts, image] : frames) {
        const auto at = std::lower_bound(index_.pts.begin(), index_.pts.end(), pts);
        if (at == index_.pts.end() || *at != pts) continue;  // not a frame seen at open
        const int64_t number = at - index_.pts.begin();
        if (image.cols != color_width_ || image.rows != color_height_) {
          THROW_INPUT_ERROR << folder_.string() << "/rgb.mp4: video stream: frame " << number
                            << " decodes to " << image.cols << "x" << image.rows
                            << " but the video is " << color_width_ << "x" << color_height_;
        }
        if (last_decoded_ < 0 && number > target) overshot = true;
        last_decoded_ = std::max(last_decoded_, number);
        cache_[number] = std::move(image);
        while (cache_.size() > 8) {  // drop the frame farthest from the one asked for
          auto farthest = cache_.begin();
          for (auto it = cache_.begin(); it != cache_.end(); ++it) {
            if (std::abs(it->first - target) > std::abs(farthest->first - target)) farthest = it;
          }
          cache_.erase(farthest);
        }
        found = found || number == target;
      }
      if (found && cache_.count(target)) return true;
      if (overshot || last_decoded_ > target) return false;
    }
  }

  const fs::path folder_;
  mutable std::mutex mutex_;  // guards the demuxer, the decoder and the cache
  std::unique_ptr<MediaFile> video_;
  mutable std::unique_ptr<VideoDecoder> decoder_;
  mutable std::map<int64_t, cv::Mat> cache_;  // video frame number -> BGR
  mutable int64_t last_decoded_ = -1;
  mutable bool at_end_ = false;
  const VideoIndex index_;
  const std::vector<long long> frame_numbers_;
  const int depth_width_, depth_height_, color_width_, color_height_;
  const std::vector<std::string> description_;
};

// ---- The reader's stages, in the order ReadStrayRecording runs them ----

// The files and folders an export must have.
void CheckStrayFolder(const fs::path& folder) {
  const std::string name = folder.string();
  if (!fs::is_directory(folder)) THROW_INPUT_ERROR << name << ": not a folder";
  for (const char* required : {"rgb.mp4", "camera_matrix.csv", "odometry.csv"}) {
    if (!fs::is_regular_file(folder / required)) {
      THROW_INPUT_ERROR << name << ": no " << required << " (not a Stray Scanner export?)";
    }
  }
  if (!fs::is_directory(folder / "depth")) {
    THROW_INPUT_ERROR << name << ": no depth/ folder (recorded without depth?)";
  }
}

// rgb.mp4, opened and indexed.
struct StrayVideo {
  std::unique_ptr<MediaFile> media;
  VideoIndex index;
  int width = 0;
  int height = 0;
  std::string codec_name;
};

// Reads every packet of the video stream once: the frames' pts in display order and the
// keyframes (with the dts the seek index uses). The video must start with a keyframe and
// show no two frames at one time.
void IndexVideo(MediaFile* media, const fs::path& video_path, VideoIndex* index) {
  media->SetStreamsToRead({index->stream});
  MediaPacket packet;
  while (media->ReadPacket(&packet)) {
    if (packet.stream != index->stream) continue;
    if (packet.pts == INT64_MIN) {
      THROW_INPUT_ERROR << video_path.string() << ": video stream: packet " << index->pts.size()
                        << " has no timestamp";
    }
    index->pts.push_back(packet.pts);
    if (packet.keyframe) {
      index->key_pts.push_back(packet.pts);
      index->key_dts[packet.pts] = packet.dts;
    }
  }
  std::sort(index->pts.begin(), index->pts.end());
  std::sort(index->key_pts.begin(), index->key_pts.end());
  if (index->pts.empty()) {
    THROW_INPUT_ERROR << video_path.string() << ": video stream has no frames";
  }
  if (std::adjacent_find(index->pts.begin(), index->pts.end()) != index->pts.end()) {
    THROW_INPUT_ERROR << video_path.string() << ": video stream: two frames at one timestamp";
  }
  if (index->key_pts.empty() || index->key_pts.front() != index->pts.front()) {
    THROW_INPUT_ERROR << video_path.string() << ": video stream does not start with a keyframe";
  }
}

// Opens the first video stream of rgb.mp4, indexes it and seeks back to its start, so the
// first read decodes from frame 0.
StrayVideo OpenStrayVideo(const fs::path& video_path) {
  StrayVideo video;
  video.media = std::make_unique<MediaFile>(video_path, /*probe_streams=*/true);
  for (const MediaStreamInfo& stream : video.media->streams()) {
    if (stream.type == MediaStreamType::kVideo) {
      video.index.stream = stream.index;
      break;
    }
  }
  if (video.index.stream < 0) THROW_INPUT_ERROR << video_path.string() << ": no video stream";
  const MediaStreamInfo& stream_info = video.media->streams()[video.index.stream];
  video.width = stream_info.width;
  video.height = stream_info.height;
  video.codec_name = stream_info.codec_name;
  if (video.width <= 0 || video.height <= 0) {
    THROW_INPUT_ERROR << video_path.string() << ": video stream has no size";
  }
  IndexVideo(video.media.get(), video_path, &video.index);
  video.media->SeekBackward(video.index.stream,
                            video.index.key_dts.at(video.index.key_pts.front()));
  return video;
}

// The frames odometry.csv lists, each with its depth PNG and its video frame.
struct StrayFrames {
  std::vector<FrameEntry> frames;
  std::vector<long long> numbers;      // video frame number (= depth PNG number) per frame
  double max_intrinsics_change = 0.0;  // largest relative difference of a row's intrinsics
                                       // from camera_matrix.csv
};

StrayFrames ListStrayFrames(const fs::path& folder, const std::vector<OdometryRow>& rows,
                            size_t num_video_frames, const PinholeCamera& color_camera) {
  StrayFrames out;
  for (const OdometryRow& row : rows) {
    const std::string depth_name = DepthName(row.frame);
    if (!fs::is_regular_file(folder / "depth" / depth_name)) {
      THROW_INPUT_ERROR << (folder / "odometry.csv").string() << " line " << row.line << ": frame "
                        << row.frame << " has no depth/" << depth_name;
    }
    if (static_cast<size_t>(row.frame) >= num_video_frames) {
      THROW_INPUT_ERROR << (folder / "odometry.csv").string() << " line " << row.line << ": frame "
                        << row.frame << " is beyond the " << num_video_frames
                        << " frames of rgb.mp4";
    }
    if (std::isfinite(row.fx)) {
      out.max_intrinsics_change =
          std::max({out.max_intrinsics_change, std::abs(row.fx / color_camera.fx - 1.0),
                    std::abs(row.fy / color_camera.fy - 1.0),
                    std::abs(row.cx - color_camera.cx) / color_camera.width,
                    std::abs(row.cy - color_camera.cy) / color_camera.height});
    }
    FrameEntry entry;
    entry.index = static_cast<long long>(out.frames.size());
    entry.timestamp_s = row.timestamp_s;
    entry.color = "rgb.mp4#" + std::to_string(row.frame);
    entry.depth = "depth/" + depth_name;
    entry.source_line = row.line;
    out.frames.push_back(entry);
    out.numbers.push_back(row.frame);
  }
  return out;
}

}  // namespace

// Check the folder, index the video, read the calibration and the frame list, then size
// the depth camera from the first depth PNG.
Recording ReadStrayRecording(const fs::path& folder, const RecordingReaderOptions& options) {
  const std::string name = folder.string();
  CheckStrayFolder(folder);
  StrayVideo video = OpenStrayVideo(folder / "rgb.mp4");
  const PinholeCamera color_camera =
      ParseCameraMatrix(folder / "camera_matrix.csv", video.width, video.height);
  const std::vector<OdometryRow> rows = ParseOdometry(folder / "odometry.csv");
  StrayFrames frames = ListStrayFrames(folder, rows, video.index.pts.size(), color_camera);
  if (frames.max_intrinsics_change > 0.005) {
    spdlog::warn(
        "{}: per-frame intrinsics in odometry.csv differ from camera_matrix.csv by up to "
        "{:.2f}%; using camera_matrix.csv (one camera per recording)",
        name, 100.0 * frames.max_intrinsics_change);
  }
  const cv::Mat first_depth = ReadDepthPng16(folder / "depth" / DepthName(frames.numbers.front()));

  RecordingMetadata metadata;
  metadata.sensor = options.sensor.empty() ? "iPhone LiDAR (Stray Scanner)" : options.sensor;
  metadata.color_camera = color_camera;
  metadata.depth_camera = color_camera.Rescaled(first_depth.cols, first_depth.rows);
  metadata.color_from_depth = Rigid3d::Identity();
  metadata.depth_unit_m = 0.001;

  std::vector<std::string> description = {
      "video: rgb.mp4 (" + video.codec_name + " " + std::to_string(video.width) + "x" +
          std::to_string(video.height) + ", " + std::to_string(video.index.pts.size()) +
          " frames, " + std::to_string(video.index.key_pts.size()) + " keyframes)",
      "depth: depth/NNNNNN.png (" + std::to_string(first_depth.cols) + "x" +
          std::to_string(first_depth.rows) + " mm); confidence/ not applied",
      "calibration: camera_matrix.csv (colour K; depth camera = K rescaled to the depth size)",
      "timestamps: odometry.csv"};
  auto source = std::make_shared<StrayFrameSource>(
      folder, std::move(video.media), std::move(video.index), std::move(frames.numbers),
      first_depth.cols, first_depth.rows, video.width, video.height, std::move(description));
  return Recording(folder, std::move(metadata), std::move(frames.frames), "stray",
                   std::move(source));
}

}  // namespace pairdepth
