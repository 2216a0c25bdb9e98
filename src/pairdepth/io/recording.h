#pragma once
// A recording: one sensor, one take. Metadata (the two cameras, color_from_depth, depth
// unit) plus a list of frames with timestamps; frames are read lazily, one at a time.
//
// The same Recording is produced by every reader (native, TUM RGB-D, Open3D folder, and the
// container files of real devices: Azure Kinect / Orbbec .mkv, ROS 1 bags, Stray Scanner);
// only the native format can be written. All depth returned here is float metres,
// 0 = missing.
//
// Folder formats keep each frame in its own files (FrameEntry's paths). Container formats
// keep them inside one file: their reader gives the Recording a FrameSource that decodes
// frame i on demand, and HasFrameFiles() is false (ColorPath/DepthPath must not be used;
// commands that copy frame files byte for byte re-encode the decoded frame instead).

#include <cstdint>
#include <filesystem>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "pairdepth/geometry/camera.h"
#include "pairdepth/geometry/rigid3d.h"
#include "pairdepth/util/json.h"

namespace pairdepth {

struct RecordingMetadata {
  std::string sensor;           // free text, e.g. "iPhone X TrueDepth", "Kinect v2"
  PinholeCamera depth_camera;   // the depth image's camera
  PinholeCamera color_camera;   // the colour image's camera
  Rigid3d color_from_depth;     // depth-camera points -> colour-camera points
  double depth_unit_m = 0.001;  // metres per unit of the uint16 depth PNGs

  // Whether colour and depth share one camera (registered: same intrinsics, identity
  // color_from_depth), as with TUM, Open3D and iPhone recordings.
  bool IsRegistered() const;
};

// One line of frames.csv. Paths are relative to the recording's folder.
struct FrameEntry {
  long long index = 0;
  double timestamp_s = 0.0;
  std::string color;
  std::string depth;
  size_t source_line = 0;  // line in the file it was read from (0: not from a file)
};

// Decodes the frames of a container file by index. Implementations must be safe to call
// from several threads at once (the aligner and the dataset builder read in parallel) and
// throw InputError naming the file, the track or topic, the frame and the problem.
class FrameSource {
 public:
  virtual ~FrameSource() = default;
  // Depth of frame i: CV_32FC1 metres (0 = missing) of the depth camera's size.
  virtual cv::Mat ReadDepthMeters(size_t i) const = 0;
  // Colour of frame i: CV_8UC3 BGR of the colour camera's size.
  virtual cv::Mat ReadColor(size_t i) const = 0;
  // Lines for `pairdepth info`: the tracks or topics used, the modes, where the
  // calibration came from (e.g. "calibration: calibration.json attachment, NFOV_UNBINNED").
  virtual std::vector<std::string> Describe() const { return {}; }
  // When every colour frame is stored as a complete image file of a type a native
  // recording keeps (".jpg": MJPEG tracks, JPEG-compressed topics), its extension, and
  // ReadEncodedColor returns frame i's bytes: `convert` then copies them byte for byte
  // instead of re-encoding (no loss, and 1080p PNG encoding is what limits its speed).
  // Empty (the default) when colour is raw pixels.
  virtual std::string EncodedColorExtension() const { return ""; }
  virtual std::vector<uint8_t> ReadEncodedColor(size_t i) const;
};

struct RgbdFrame {
  long long index = 0;
  double timestamp_s = 0.0;
  cv::Mat color;    // CV_8UC3 BGR, color_camera's size
  cv::Mat depth_m;  // CV_32FC1 metres, 0 = missing, depth_camera's size
};

class Recording {
 public:
  Recording() = default;
  // `root` is the folder the frames' relative paths start from; `source` describes where
  // the recording came from for messages ("native recording /data/take1").
  Recording(std::filesystem::path root, RecordingMetadata metadata, std::vector<FrameEntry> frames,
            std::string source_format);
  // A container recording: `root` is the file itself; frames are decoded by `source`.
  // FrameEntry's color/depth strings only label the frame in messages.
  Recording(std::filesystem::path root, RecordingMetadata metadata, std::vector<FrameEntry> frames,
            std::string source_format, std::shared_ptr<const FrameSource> source);

  const std::filesystem::path& root() const { return root_; }
  const RecordingMetadata& metadata() const { return metadata_; }
  const std::vector<FrameEntry>& frames() const { return frames_; }
  const std::string& source_format() const { return source_format_; }
  size_t NumFrames() const { return frames_.size(); }
  std::vector<double> Timestamps() const;
  double DurationS() const;

  // Whether each frame is a pair of files (folder formats) rather than decoded from a
  // container file (FrameSource).
  bool HasFrameFiles() const { return source_ == nullptr; }
  // The container's decoder (null for folder formats).
  const FrameSource* frame_source() const { return source_.get(); }

  // The depth frame's file name, for finding files beside it (masks named like the
  // depth): the depth file's name, or "NNNNNN.png" (the frame's slot, as `convert` names
  // it) for a container recording.
  std::filesystem::path DepthFileName(size_t i) const;

  // Absolute paths of a frame's files. CheckError for a container recording.
  std::filesystem::path ColorPath(size_t i) const;
  std::filesystem::path DepthPath(size_t i) const;

  // Reads and validates frame i: files complete, depth 16-bit, sizes equal to the
  // cameras in the metadata. Throws InputError naming the file otherwise.
  RgbdFrame ReadFrame(size_t i) const;
  cv::Mat ReadDepthMeters(size_t i) const;
  cv::Mat ReadColor(size_t i) const;
  // The colour image as 8-bit grey reduced by 1, 2, 4 or 8 (see ReadGrayImage); checks
  // that its size is the colour camera's, reduced. Use color_camera().Rescaled(cols, rows)
  // for its camera.
  cv::Mat ReadGray(size_t i, int reduction = 1) const;

 private:
  std::filesystem::path root_;
  RecordingMetadata metadata_;
  std::vector<FrameEntry> frames_;
  std::string source_format_;
  std::shared_ptr<const FrameSource> source_;
};

// --- The native format (docs/formats.md): recording.json + frames.csv + color/ + depth/. ---

inline constexpr const char* kRecordingFormatName = "pairdepth-recording";
inline constexpr int kRecordingFormatVersion = 1;

// Parses recording.json text; `name` is used in messages. Validates every field: cameras
// with positive size and focal length, finite values, a non-zero quaternion (normalised),
// a positive depth unit. Throws InputError "<name>: <field>: <problem>".
RecordingMetadata ParseRecordingJson(const std::string& text, const std::string& name);
Json RecordingMetadataToJson(const RecordingMetadata& metadata);

// Camera <-> JSON object {"width","height","fx","fy","cx","cy","distortion":[5 or 8]}
// (+ "distortion_model": "inverse_brown_conrady" for the inverse model; written only then,
// and 8 coefficients only when k4..k6 are used, so older files read and write unchanged).
PinholeCamera ParseCameraJson(const JsonField& field);
Json CameraToJson(const PinholeCamera& camera);
// Rigid3d <-> {"rotation_xyzw": [4], "translation_m": [3]}.
Rigid3d ParseRigid3dJson(const JsonField& field);
Json Rigid3dToJson(const Rigid3d& transform);

// Parses frames.csv text: header "index,timestamp_s,color,depth", then one frame a line.
// Rejects: an empty file or header only, a wrong header, a wrong field count, non-integer
// or repeated/decreasing indices, non-finite timestamps, timestamps that do not increase
// (naming both lines), empty or absolute paths or paths leaving the folder.
// Blank lines and lines starting with '#' are skipped. Throws InputError "<name> line N: ...".
std::vector<FrameEntry> ParseFramesCsv(const std::string& text, const std::string& name);

// The rule of frames.csv and TUM's lists: a timestamp must be after the previous line's.
// Throws InputError "<where>: timestamp T duplicates line L" or "<where>: timestamp T is
// not after P on line L (timestamps must increase)".
void CheckTimestampIncreases(double timestamp_s, double previous_s, size_t previous_line,
                             const std::string& where);
std::string FramesToCsv(const std::vector<FrameEntry>& frames);

// Opens a native recording folder, checking that every listed file exists (frames are
// decoded later, on demand).
Recording ReadNativeRecording(const std::filesystem::path& folder);

// Checks that relative path `relative` stays inside its folder (no "..", not absolute).
// Returns "" or the problem.
std::string CheckRelativePath(const std::string& relative);

}  // namespace pairdepth
