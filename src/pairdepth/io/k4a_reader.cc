// Azure Kinect / Orbbec Femto .mkv recordings through FFmpeg's Matroska demuxer.
//
// Facts from the Azure Kinect Sensor SDK (src/record/internal/matroska_read.cpp and the
// "Recording file format" page):
//  - Tracks are found by the K4A_COLOR_TRACK / K4A_DEPTH_TRACK tags (targeting the track's
//    UID; FFmpeg puts a tag that targets a track into that stream's metadata) and, failing
//    that, by the track names COLOR and DEPTH. IR and IMU are ignored here.
//  - Video tracks are V_MS/VFW/FOURCC with a BITMAPINFOHEADER: 'b16g' (16-bit big-endian
//    depth in millimetres), colour 'MJPG', 'NV12', 'YUY2' or 'BGRA'.
//  - K4A_DEPTH_MODE names the depth mode and must match the depth track's size; the colour
//    resolution comes from the colour track's size.
//  - Device timestamp (µs) = block timestamp (ns) / 1000 + K4A_START_OFFSET_NS / 1000.
//  - K4A_DEPTH_DELAY_NS (depth minus colour) is added to the colour blocks' timestamps when
//    positive, and its negative to the depth blocks' when negative, for grouping blocks into
//    captures only (the images keep their own device timestamps). A capture starts at the
//    earliest next block; the next block of each other track joins it when it lies within
//    half a frame period (the tracks' DefaultDuration) of that start.
//  - The calibration is the attachment named by the K4A_CALIBRATION_FILE tag, else the one
//    named calibration.json.

#include "pairdepth/io/k4a_reader.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>
#include <unordered_map>

#include "pairdepth/io/image_io.h"
#include "pairdepth/io/video.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/strings.h"

namespace fs = std::filesystem;

namespace pairdepth {
namespace {

constexpr uint32_t kB16g = Fourcc("b16g");
constexpr uint32_t kMjpg = Fourcc("MJPG");
constexpr uint32_t kNv12 = Fourcc("NV12");
constexpr uint32_t kYuy2 = Fourcc("YUY2");
constexpr uint32_t kBgra = Fourcc("BGRA");

const std::string* FindTag(const std::map<std::string, std::string>& tags, const std::string& key) {
  const auto it = tags.find(key);
  return it == tags.end() ? nullptr : &it->second;
}

// Reads a 1-8 byte EBML variable-length integer at `pos`; false if malformed or beyond `size`.
bool ReadVint(const std::string& bytes, size_t* pos, bool keep_marker, uint64_t* value,
              bool* unknown) {
  if (*pos >= bytes.size()) return false;
  const unsigned char first = static_cast<unsigned char>(bytes[*pos]);
  int length = 1;
  while (length <= 8 && !(first & (0x80 >> (length - 1)))) ++length;
  if (length > 8 || *pos + length > bytes.size()) return false;
  uint64_t v = keep_marker ? first : (first & (0xff >> length));
  bool all_ones = (first & (0xff >> length)) == (0xff >> length);
  for (int i = 1; i < length; ++i) {
    const unsigned char c = static_cast<unsigned char>(bytes[*pos + i]);
    v = (v << 8) | c;
    all_ones = all_ones && c == 0xff;
  }
  *pos += length;
  *value = v;
  if (unknown != nullptr) *unknown = all_ones;
  return true;
}

// A Matroska file declares its Segment's size (once the recorder closed it); a file shorter
// than that was cut off. Returns "" or the problem.
std::string CheckSegmentComplete(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::string head(4096, '\0');
  in.read(head.data(), static_cast<std::streamsize>(head.size()));
  head.resize(static_cast<size_t>(in.gcount()));
  size_t pos = 0;
  uint64_t id = 0, size = 0;
  bool unknown = false;
  if (!ReadVint(head, &pos, true, &id, nullptr) || id != 0x1A45DFA3 ||
      !ReadVint(head, &pos, false, &size, &unknown) || unknown) {
    return "not a Matroska file (no EBML header)";
  }
  pos += size;
  if (!ReadVint(head, &pos, true, &id, nullptr) || id != 0x18538067 ||
      !ReadVint(head, &pos, false, &size, &unknown)) {
    return "not a Matroska file (no Segment after the EBML header)";
  }
  if (unknown) return "";  // a live recording that was never closed: the demuxer decides
  std::error_code ec;
  const uint64_t file_size = fs::file_size(file, ec);
  if (ec) return "cannot read the file size";
  if (pos + size > file_size) {
    std::ostringstream out;
    out << "truncated: the Matroska segment declares " << size << " bytes but the file ends "
        << (pos + size - file_size) << " bytes early (a copy or recording that was cut off)";
    return out.str();
  }
  return "";
}

long long ParseIntegerTag(const std::map<std::string, std::string>& tags, const std::string& key,
                          const fs::path& file) {
  const std::string* value = FindTag(tags, key);
  if (value == nullptr) return 0;
  std::istringstream in(*value);
  long long number = 0;
  in >> number;
  if (in.fail() || !(in >> std::ws).eof()) {
    THROW_INPUT_ERROR << file.string() << ": tag " << key << " is not an integer: '" << *value
                      << "'";
  }
  return number;
}

// One video track of the recording.
struct Track {
  int stream = -1;
  std::string name;  // "DEPTH" / "COLOR"
  uint32_t fourcc = 0;
  int width = 0;
  int height = 0;
  double frame_rate = 0.0;
  std::vector<int64_t> pts;      // packets in file order
  std::vector<size_t> sequence;  // order of each packet among both tracks' packets
};

// Finds a track as the SDK does: the stream carrying the tag (a track-targeted tag) wins,
// else the track with that name.
int FindTrack(const MediaFile& media, const std::string& name, const std::string& tag) {
  int by_name = -1;
  for (const MediaStreamInfo& stream : media.streams()) {
    if (stream.type != MediaStreamType::kVideo) continue;
    if (FindTag(stream.metadata, tag) != nullptr) return stream.index;
    const std::string* title = FindTag(stream.metadata, "title");
    if (by_name < 0 && title != nullptr && *title == name) by_name = stream.index;
  }
  return by_name;
}

std::string ListTracks(const MediaFile& media) {
  std::string out;
  for (const MediaStreamInfo& stream : media.streams()) {
    if (stream.type == MediaStreamType::kAttachment) continue;
    const std::string* title = FindTag(stream.metadata, "title");
    if (!out.empty()) out += ", ";
    out += title != nullptr ? *title : ("#" + std::to_string(stream.index));
  }
  return out.empty() ? "none" : out;
}

std::string ColorModeForSize(int width, int height) {
  static const std::pair<std::pair<int, int>, const char*> kModes[] = {
      {{1280, 720}, "720P"},   {{1920, 1080}, "1080P"}, {{2560, 1440}, "1440P"},
      {{2048, 1536}, "1536P"}, {{3840, 2160}, "2160P"}, {{4096, 3072}, "3072P"}};
  for (const auto& [size, mode] : kModes) {
    if (size.first == width && size.second == height) return mode;
  }
  return "";
}

class K4aFrameSource : public FrameSource {
 public:
  struct Pair {
    size_t depth = 0;  // packet index in the depth track
    size_t color = 0;
  };

  K4aFrameSource(fs::path file, std::unique_ptr<MediaFile> media, Track depth, Track color,
                 std::vector<Pair> pairs, std::vector<std::string> description)
      : file_(std::move(file)),
        media_(std::move(media)),
        depth_(std::move(depth)),
        color_(std::move(color)),
        pairs_(std::move(pairs)),
        description_(std::move(description)) {
    for (size_t k = 0; k < depth_.pts.size(); ++k) {
      sequence_of_[Key(depth_.stream, depth_.pts[k])] = depth_.sequence[k];
    }
    for (size_t k = 0; k < color_.pts.size(); ++k) {
      sequence_of_[Key(color_.stream, color_.pts[k])] = color_.sequence[k];
    }
  }

  cv::Mat ReadDepthMeters(size_t i) const override {
    THROW_CHECK_LT(i, pairs_.size());
    const size_t k = pairs_[i].depth;
    const std::string what = "frame " + std::to_string(i) + " (DEPTH#" + std::to_string(k) + ")";
    const MediaPacket packet = Fetch(depth_, k, what);
    const size_t expected = static_cast<size_t>(depth_.width) * depth_.height * 2;
    if (packet.data.size() != expected) {
      THROW_INPUT_ERROR << file_.string() << ": DEPTH track: " << what << ": " << packet.data.size()
                        << " bytes, expected " << expected << " (" << depth_.width << "x"
                        << depth_.height << " 16-bit)";
    }
    cv::Mat depth_m(depth_.height, depth_.width, CV_32FC1);
    const uint8_t* in = packet.data.data();
    float* out = depth_m.ptr<float>();
    const size_t n = static_cast<size_t>(depth_.width) * depth_.height;
    for (size_t p = 0; p < n; ++p) {
      const unsigned value = (static_cast<unsigned>(in[2 * p]) << 8) | in[2 * p + 1];
      out[p] = static_cast<float>(value * 0.001);
    }
    return depth_m;
  }

  cv::Mat ReadColor(size_t i) const override {
    THROW_CHECK_LT(i, pairs_.size());
    const size_t k = pairs_[i].color;
    const std::string what = "frame " + std::to_string(i) + " (COLOR#" + std::to_string(k) + ")";
    const MediaPacket packet = Fetch(color_, k, what);
    cv::Mat bgr;
    const std::string where = file_.string() + ": COLOR track: " + what;
    if (color_.fourcc == kNv12) {
      bgr = RawPictureToBgr("nv12", color_.width, color_.height, packet.data.data(),
                            packet.data.size(), where);
    } else if (color_.fourcc == kYuy2) {
      bgr = RawPictureToBgr("yuyv422", color_.width, color_.height, packet.data.data(),
                            packet.data.size(), where);
    } else if (color_.fourcc == kBgra) {
      bgr = RawPictureToBgr("bgra", color_.width, color_.height, packet.data.data(),
                            packet.data.size(), where);
    } else {
      // An MJPEG block is a JPEG file: decoded as the native reader decodes a .jpg
      // (libjpeg-turbo through OpenCV, the library the Sensor SDK's own conversion uses),
      // so the frame is the same read from the .mkv or after `convert`.
      bgr = DecodeColorImage(std::string(packet.data.begin(), packet.data.end()), ".jpg", where);
    }
    if (bgr.cols != color_.width || bgr.rows != color_.height) {
      THROW_INPUT_ERROR << where << ": decodes to " << bgr.cols << "x" << bgr.rows
                        << " but the track is " << color_.width << "x" << color_.height;
    }
    return bgr;
  }

  std::vector<std::string> Describe() const override { return description_; }

  // An MJPEG block is a complete JPEG file.
  std::string EncodedColorExtension() const override {
    return color_.fourcc == kMjpg ? ".jpg" : "";
  }
  std::vector<uint8_t> ReadEncodedColor(size_t i) const override {
    THROW_CHECK_LT(i, pairs_.size());
    THROW_CHECK_EQ(color_.fourcc, kMjpg);
    const size_t k = pairs_[i].color;
    return Fetch(color_, k, "frame " + std::to_string(i) + " (COLOR#" + std::to_string(k) + ")")
        .data;
  }

 private:
  static std::pair<int, int64_t> Key(int stream, int64_t pts) { return {stream, pts}; }
  struct KeyHash {
    size_t operator()(const std::pair<int, int64_t>& key) const {
      return std::hash<int64_t>()(key.second * 31 + key.first);
    }
  };

  // The packet `k` of `track`: from the read-ahead cache, by reading on from the demuxer's
  // position when it is a little ahead, else by seeking back to its cluster.
  MediaPacket Fetch(const Track& track, size_t k, const std::string& what) const {
    const size_t target = track.sequence[k];
    std::lock_guard<std::mutex> lock(media_mutex_);
    if (auto it = cache_.find(target); it != cache_.end()) {
      MediaPacket packet = std::move(it->second);
      cache_.erase(it);
      return packet;
    }
    constexpr size_t kReadAhead = 64;
    if (!(next_sequence_known_ && next_sequence_ <= target &&
          target - next_sequence_ <= kReadAhead)) {
      media_->SeekBackward(track.stream, track.pts[k]);
      next_sequence_known_ = false;
      cache_.clear();
    }
    MediaPacket packet;
    size_t skipped = 0;
    while (media_->ReadPacket(&packet)) {
      const auto found = sequence_of_.find(Key(packet.stream, packet.pts));
      if (found == sequence_of_.end()) continue;  // not a block seen at open (other stream)
      const size_t sequence = found->second;
      next_sequence_ = sequence + 1;
      next_sequence_known_ = true;
      if (sequence == target) return packet;
      if (sequence > target || ++skipped > 4 * kReadAhead + 1000) break;
      // Packets just before the target are kept for the other track's reader.
      if (target - sequence <= kReadAhead) {
        cache_[sequence] = std::move(packet);
        while (cache_.size() > 16) cache_.erase(cache_.begin());
      }
    }
    THROW_INPUT_ERROR << file_.string() << ": " << track.name << " track: " << what
                      << ": the block found when the file was opened cannot be read back (was the "
                         "file changed?)";
  }

  const fs::path file_;
  mutable std::mutex media_mutex_;  // guards media_, cache_ and the read position
  std::unique_ptr<MediaFile> media_;
  mutable std::map<size_t, MediaPacket> cache_;
  mutable size_t next_sequence_ = 0;
  mutable bool next_sequence_known_ = false;
  const Track depth_;
  const Track color_;
  const std::vector<Pair> pairs_;
  const std::vector<std::string> description_;
  std::unordered_map<std::pair<int, int64_t>, size_t, KeyHash> sequence_of_;
};

Track MakeTrack(const MediaFile& media, int stream, const std::string& name) {
  const MediaStreamInfo& info = media.streams()[stream];
  Track track;
  track.stream = stream;
  track.name = name;
  track.fourcc = info.codec_tag;
  track.width = info.width;
  track.height = info.height;
  track.frame_rate = info.frame_rate;
  return track;
}

// ---- The reader's stages, in the order ReadK4aRecording runs them ----

// Opens a complete Matroska file with FFmpeg (a cut-off copy is refused before the demuxer
// sees it).
std::unique_ptr<MediaFile> OpenMatroska(const fs::path& file) {
  const std::string name = file.string();
  if (!fs::is_regular_file(file)) THROW_INPUT_ERROR << name << ": no such file";
  if (const std::string problem = CheckSegmentComplete(file); !problem.empty()) {
    THROW_INPUT_ERROR << name << ": " << problem;
  }
  auto media = std::make_unique<MediaFile>(file);
  if (media->format_name().find("matroska") == std::string::npos) {
    THROW_INPUT_ERROR << name << ": not a Matroska file (FFmpeg reads it as "
                      << media->format_name() << ")";
  }
  return media;
}

struct K4aTracks {
  Track depth;
  Track color;
};

// The DEPTH and COLOR tracks, checked to hold formats this reader decodes ('b16g' depth;
// MJPG, NV12, YUY2 or BGRA colour, an MJPEG track without a FourCC taken as MJPG).
K4aTracks FindK4aTracks(const MediaFile& media, const std::string& name) {
  const int depth_stream = FindTrack(media, "DEPTH", "K4A_DEPTH_TRACK");
  if (depth_stream < 0) {
    THROW_INPUT_ERROR << name << ": no DEPTH track (tracks: " << ListTracks(media)
                      << "; recorded with the depth camera off?)";
  }
  const int color_stream = FindTrack(media, "COLOR", "K4A_COLOR_TRACK");
  if (color_stream < 0) {
    THROW_INPUT_ERROR << name << ": no COLOR track (tracks: " << ListTracks(media)
                      << "); pairdepth needs colour and depth";
  }
  K4aTracks tracks{MakeTrack(media, depth_stream, "DEPTH"),
                   MakeTrack(media, color_stream, "COLOR")};
  Track& depth = tracks.depth;
  Track& color = tracks.color;
  if (depth.fourcc != kB16g) {
    THROW_INPUT_ERROR << name << ": DEPTH track: unsupported format "
                      << (depth.fourcc != 0 ? "'" + FourccToString(depth.fourcc) + "'"
                                            : media.streams()[depth_stream].codec_name)
                      << " (expected 'b16g', 16-bit big-endian millimetres)";
  }
  const std::string& color_codec = media.streams()[color_stream].codec_name;
  const bool mjpeg = color.fourcc == kMjpg || (color.fourcc == 0 && color_codec == "mjpeg");
  if (!mjpeg && color.fourcc != kNv12 && color.fourcc != kYuy2 && color.fourcc != kBgra) {
    THROW_INPUT_ERROR << name << ": COLOR track: unsupported pixel format "
                      << (color.fourcc != 0 ? "'" + FourccToString(color.fourcc) + "'"
                                            : color_codec)
                      << " (Azure Kinect recordings hold MJPG, NV12, YUY2 or BGRA)";
  }
  if (mjpeg) color.fourcc = kMjpg;
  return tracks;
}

struct K4aModes {
  std::string depth;  // K4A_DEPTH_MODE, e.g. "NFOV_UNBINNED"
  std::string color;  // from the colour track's size, e.g. "1080P"
};

// The depth mode (K4A_DEPTH_MODE, which must have the depth track's size) and the colour
// mode of the colour track's size.
K4aModes ReadK4aModes(const std::map<std::string, std::string>& tags, const K4aTracks& tracks,
                      const std::string& name) {
  const Track& depth = tracks.depth;
  const Track& color = tracks.color;
  const std::string* depth_mode_tag = FindTag(tags, "K4A_DEPTH_MODE");
  if (depth_mode_tag == nullptr) {
    THROW_INPUT_ERROR << name << ": tag K4A_DEPTH_MODE is missing (not a k4arecorder file?)";
  }
  K4aModes modes;
  modes.depth = *depth_mode_tag;
  int mode_width = 0, mode_height = 0;
  if (!K4aDepthModeSize(modes.depth, &mode_width, &mode_height)) {
    THROW_INPUT_ERROR << name << ": tag K4A_DEPTH_MODE: unknown depth mode '" << modes.depth << "'";
  }
  if (depth.width != mode_width || depth.height != mode_height) {
    THROW_INPUT_ERROR << name << ": DEPTH track: frames are " << depth.width << "x" << depth.height
                      << " but depth mode " << modes.depth << " has " << mode_width << "x"
                      << mode_height;
  }
  modes.color = ColorModeForSize(color.width, color.height);
  if (modes.color.empty()) {
    THROW_INPUT_ERROR << name << ": COLOR track: " << color.width << "x" << color.height
                      << " is not a colour resolution of the device (720P ... 3072P), so the "
                         "calibration cannot be converted to it";
  }
  return modes;
}

struct CalibrationAttachment {
  std::string file_name = "calibration.json";
  const MediaStreamInfo* stream = nullptr;  // null when the file has none
};

// The attachment carrying the K4A_CALIBRATION_FILE tag, else the one of the file name that
// tag (on the file) names, else calibration.json.
CalibrationAttachment FindCalibrationAttachment(const MediaFile& media) {
  CalibrationAttachment out;
  for (const MediaStreamInfo& stream : media.streams()) {
    if (stream.type == MediaStreamType::kAttachment &&
        FindTag(stream.metadata, "K4A_CALIBRATION_FILE") != nullptr) {
      out.stream = &stream;
    }
  }
  if (out.stream != nullptr) {
    if (const std::string* filename = FindTag(out.stream->metadata, "filename")) {
      out.file_name = *filename;
    }
    return out;
  }
  if (const std::string* tagged = FindTag(media.metadata(), "K4A_CALIBRATION_FILE")) {
    out.file_name = *tagged;
  }
  for (const MediaStreamInfo& stream : media.streams()) {
    const std::string* filename = FindTag(stream.metadata, "filename");
    if (stream.type == MediaStreamType::kAttachment && filename != nullptr &&
        *filename == out.file_name) {
      out.stream = &stream;
    }
  }
  return out;
}

// The factory calibration for the recording's modes.
K4aCalibration ReadK4aCalibrationAttachment(const CalibrationAttachment& attachment,
                                            const K4aModes& modes, const std::string& name) {
  if (attachment.stream == nullptr || attachment.stream->attachment_data.empty()) {
    THROW_INPUT_ERROR << name << ": no " << attachment.file_name
                      << " attachment (the factory calibration k4arecorder stores); cannot "
                         "know the cameras";
  }
  return ParseK4aCalibration(attachment.stream->attachment_data, modes.depth, modes.color,
                             name + ": " + attachment.file_name);
}

// The tags that put blocks on the device clock and into captures.
struct K4aClock {
  long long start_offset_ns = 0;  // K4A_START_OFFSET_NS: device time of block time 0
  long long depth_delay_ns = 0;   // K4A_DEPTH_DELAY_NS: depth minus colour capture time
};

K4aClock ReadK4aClock(const std::map<std::string, std::string>& tags, const fs::path& file) {
  K4aClock clock;
  clock.start_offset_ns = ParseIntegerTag(tags, "K4A_START_OFFSET_NS", file);
  clock.depth_delay_ns = ParseIntegerTag(tags, "K4A_DEPTH_DELAY_NS", file);
  if (clock.start_offset_ns < 0) {
    THROW_INPUT_ERROR << file.string()
                      << ": tag K4A_START_OFFSET_NS is negative: " << clock.start_offset_ns;
  }
  return clock;
}

// Reads every block of the two tracks once, keeping its timestamp and its place in the
// file (the data is read again on demand). Blocks must have increasing timestamps, be
// non-empty and, for depth, hold one 16-bit frame.
void IndexBlocks(MediaFile* media, const std::string& name, Track* depth, Track* color) {
  media->SetStreamsToRead({depth->stream, color->stream});
  MediaPacket packet;
  size_t sequence = 0;
  const size_t depth_bytes = static_cast<size_t>(depth->width) * depth->height * 2;
  while (media->ReadPacket(&packet)) {
    Track* track = packet.stream == depth->stream   ? depth
                   : packet.stream == color->stream ? color
                                                    : nullptr;
    if (track == nullptr) continue;
    if (packet.pts == INT64_MIN) {
      THROW_INPUT_ERROR << name << ": " << track->name << " track: block " << track->pts.size()
                        << " has no timestamp";
    }
    if (!track->pts.empty() && packet.pts <= track->pts.back()) {
      THROW_INPUT_ERROR << name << ": " << track->name << " track: block " << track->pts.size()
                        << " at " << packet.pts << " does not follow the previous one at "
                        << track->pts.back();
    }
    if (track == depth && packet.data.size() != depth_bytes) {
      THROW_INPUT_ERROR << name << ": DEPTH track: block " << depth->pts.size() << ": "
                        << packet.data.size() << " bytes, expected " << depth_bytes << " ("
                        << depth->width << "x" << depth->height << " 16-bit)";
    }
    if (packet.data.empty()) {
      THROW_INPUT_ERROR << name << ": " << track->name << " track: block " << track->pts.size()
                        << " is empty";
    }
    track->pts.push_back(packet.pts);
    track->sequence.push_back(sequence++);
  }
  if (depth->pts.empty()) THROW_INPUT_ERROR << name << ": DEPTH track has no frames";
}

// The tracks' frame rate (DefaultDuration), else the median depth block interval, else 30.
double CaptureFrameRate(const Track& depth, const Track& color, const MediaStreamInfo& depth_info) {
  double frame_rate = color.frame_rate > 0 ? color.frame_rate : depth.frame_rate;
  if (!(frame_rate > 0) && depth.pts.size() >= 2) {
    std::vector<int64_t> steps;
    for (size_t k = 1; k < depth.pts.size(); ++k) {
      steps.push_back(depth_info.PtsToNs(depth.pts[k]) - depth_info.PtsToNs(depth.pts[k - 1]));
    }
    std::nth_element(steps.begin(), steps.begin() + steps.size() / 2, steps.end());
    frame_rate = 1e9 / static_cast<double>(steps[steps.size() / 2]);
  }
  if (!(frame_rate > 0)) frame_rate = 30.0;
  return frame_rate;
}

// Blocks grouped into captures; only captures with both a depth and a colour block are
// frames.
struct K4aCaptures {
  std::vector<K4aFrameSource::Pair> pairs;
  std::vector<FrameEntry> frames;
  size_t depth_only = 0;  // captures skipped
  size_t color_only = 0;
};

// Groups blocks into captures as the SDK's get_capture does reading forward: a capture
// starts at the earliest next block (on the delay-shifted clock), and the next block of
// the other track joins it within half a frame period. A frame's timestamp is the depth
// block's device time in whole microseconds.
K4aCaptures GroupCaptures(const MediaFile& media, const Track& depth, const Track& color,
                          const K4aClock& clock, double frame_rate) {
  const MediaStreamInfo& depth_info = media.streams()[depth.stream];
  const MediaStreamInfo& color_info = media.streams()[color.stream];
  const int64_t period_ns = static_cast<int64_t>(1e9 / frame_rate + 0.5);
  const int64_t color_delay = clock.depth_delay_ns > 0 ? clock.depth_delay_ns : 0;
  const int64_t depth_delay = clock.depth_delay_ns < 0 ? -clock.depth_delay_ns : 0;
  K4aCaptures captures;
  for (size_t d = 0, c = 0; d < depth.pts.size() || c < color.pts.size();) {
    const int64_t depth_sync =
        d < depth.pts.size() ? depth_info.PtsToNs(depth.pts[d]) + depth_delay : INT64_MAX;
    const int64_t color_sync =
        c < color.pts.size() ? color_info.PtsToNs(color.pts[c]) + color_delay : INT64_MAX;
    const int64_t start = std::min(depth_sync, color_sync);
    const bool take_depth = depth_sync != INT64_MAX && depth_sync - start < period_ns / 2;
    const bool take_color = color_sync != INT64_MAX && color_sync - start < period_ns / 2;
    if (take_depth && take_color) {
      const int64_t block_ns = depth_info.PtsToNs(depth.pts[d]);
      // The SDK's device timestamp, in whole microseconds.
      const int64_t device_us = block_ns / 1000 + clock.start_offset_ns / 1000;
      FrameEntry entry;
      entry.index = static_cast<long long>(captures.frames.size());
      entry.timestamp_s = static_cast<double>(device_us) * 1e-6;
      entry.color = "COLOR#" + std::to_string(c);
      entry.depth = "DEPTH#" + std::to_string(d);
      captures.frames.push_back(entry);
      captures.pairs.push_back({d, c});
    } else if (take_depth) {
      ++captures.depth_only;
    } else {
      ++captures.color_only;
    }
    if (take_depth) ++d;
    if (take_color) ++c;
  }
  return captures;
}

// Warns about incomplete captures; throws when no capture holds both frames.
void CheckCaptures(const K4aCaptures& captures, const K4aTracks& tracks, const std::string& name) {
  if (captures.depth_only + captures.color_only > 0) {
    spdlog::warn("{}: skipped {} capture(s) with depth only and {} with colour only", name,
                 captures.depth_only, captures.color_only);
  }
  if (captures.frames.empty()) {
    THROW_INPUT_ERROR << name << ": no capture holds both a colour and a depth frame ("
                      << tracks.depth.pts.size() << " depth, " << tracks.color.pts.size()
                      << " colour blocks)";
  }
}

// options.sensor, else "Azure Kinect" or "Orbbec Femto" (any tag naming Orbbec or Femto)
// with the device serial number.
std::string K4aSensorName(const std::map<std::string, std::string>& tags,
                          const RecordingReaderOptions& options) {
  if (!options.sensor.empty()) return options.sensor;
  bool orbbec = false;
  for (const auto& [key, value] : tags) {
    const std::string text = ToLower(key + " " + value);
    orbbec = orbbec || text.find("orbbec") != std::string::npos ||
             text.find("femto") != std::string::npos;
  }
  const std::string* serial = FindTag(tags, "K4A_DEVICE_SERIAL_NUMBER");
  std::string sensor = orbbec ? "Orbbec Femto" : "Azure Kinect";
  if (serial != nullptr && !serial->empty()) sensor += " " + *serial;
  return sensor;
}

// What ReadK4aRecording found, one line per stage (FrameSource::Describe, shown by `info`).
std::vector<std::string> DescribeK4a(const K4aTracks& tracks, const K4aModes& modes,
                                     const std::string& calibration_name, double frame_rate,
                                     const K4aClock& clock, const K4aCaptures& captures) {
  const Track& depth = tracks.depth;
  const Track& color = tracks.color;
  std::vector<std::string> description;
  description.push_back(
      "tracks: DEPTH (" + FourccToString(depth.fourcc) + " " + std::to_string(depth.width) + "x" +
      std::to_string(depth.height) + "), COLOR (" + FourccToString(color.fourcc) + " " +
      std::to_string(color.width) + "x" + std::to_string(color.height) + "); IR and IMU ignored");
  std::ostringstream line;
  line << "modes: depth " << modes.depth << ", colour " << modes.color << ", " << frame_rate
       << " fps";
  description.push_back(line.str());
  description.push_back("calibration: " + calibration_name + " attachment, " + modes.depth + " / " +
                        modes.color + " (Brown-Conrady, 8 coefficients)");
  description.push_back("timestamps: device time = block time + K4A_START_OFFSET_NS (" +
                        std::to_string(clock.start_offset_ns) + " ns); K4A_DEPTH_DELAY_NS " +
                        std::to_string(clock.depth_delay_ns) + " ns used to pair captures");
  description.push_back("captures: " + std::to_string(captures.frames.size()) +
                        " with colour and depth, " + std::to_string(captures.depth_only) +
                        " depth-only and " + std::to_string(captures.color_only) +
                        " colour-only skipped");
  return description;
}

}  // namespace

Recording ReadK4aRecording(const fs::path& file, const RecordingReaderOptions& options) {
  const std::string name = file.string();
  std::unique_ptr<MediaFile> media = OpenMatroska(file);
  const std::map<std::string, std::string>& tags = media->metadata();
  K4aTracks tracks = FindK4aTracks(*media, name);
  const K4aModes modes = ReadK4aModes(tags, tracks, name);
  const CalibrationAttachment attachment = FindCalibrationAttachment(*media);
  const K4aCalibration calibration = ReadK4aCalibrationAttachment(attachment, modes, name);
  const K4aClock clock = ReadK4aClock(tags, file);

  IndexBlocks(media.get(), name, &tracks.depth, &tracks.color);
  const double frame_rate =
      CaptureFrameRate(tracks.depth, tracks.color, media->streams()[tracks.depth.stream]);
  K4aCaptures captures = GroupCaptures(*media, tracks.depth, tracks.color, clock, frame_rate);
  CheckCaptures(captures, tracks, name);

  RecordingMetadata metadata;
  metadata.depth_camera = calibration.depth.camera;
  metadata.color_camera = calibration.color.camera;
  metadata.color_from_depth = calibration.color.camera_from_depth;
  metadata.depth_unit_m = 0.001;
  metadata.sensor = K4aSensorName(tags, options);
  std::vector<std::string> description =
      DescribeK4a(tracks, modes, attachment.file_name, frame_rate, clock, captures);
  auto source = std::make_shared<K4aFrameSource>(file, std::move(media), std::move(tracks.depth),
                                                 std::move(tracks.color), std::move(captures.pairs),
                                                 std::move(description));
  return Recording(file, std::move(metadata), std::move(captures.frames), "k4a", std::move(source));
}

}  // namespace pairdepth
