#pragma once
// Readers for recordings in other layouts, and format detection. Each returns the same
// Recording as the native reader; `pairdepth convert` then writes it natively.
//
// TUM RGB-D (https://cvg.cit.tum.de/data/datasets/rgbd-dataset/file_formats): a folder with
// rgb.txt and depth.txt ("timestamp path" lines, '#' comments), depth PNGs in units of
// 1/5000 m. Colour and depth are registered (one calibration for both). Each depth frame
// is paired with the colour frame nearest in time, one to one, within max_dt_s (as TUM's
// associate.py does); the frame's timestamp is the depth timestamp.
//
// Open3D folder (Open3D's RGBD test data, the Redwood/ReconstructionSystem layout): color/
// and depth/ image folders, a PinholeCameraIntrinsic JSON, optional rgbd.match
// ("depth/x.png color/x.jpg" lines). No timestamps: frame i is at i / fps.
//
// Container files of real devices (their own headers): k4a_reader.h (Azure Kinect /
// Orbbec Femto .mkv, FFmpeg), rosbag_reader.h (ROS 1 bags: RealSense .bag, iai_kinect2),
// stray_reader.h (Stray Scanner's iPhone export folder).

#include <filesystem>
#include <string>
#include <vector>

#include "pairdepth/geometry/camera.h"
#include "pairdepth/io/recording.h"

namespace pairdepth {

struct RecordingReaderOptions {
  // Layout: auto (detected), native, tum, open3d, k4a, rosbag or stray.
  std::string format = "auto";
  // Camera JSON overriding the format's calibration (TUM, Open3D): either our camera
  // object {"width","height","fx","fy","cx","cy","distortion"} or an Open3D
  // PinholeCameraIntrinsic {"width","height","intrinsic_matrix"}.
  std::string intrinsics;
  // TUM intrinsics preset when no --intrinsics: auto (from a "freiburgN" folder name, else
  // ros), fr1, fr2, fr3 or ros (the 525 px default of the ROS OpenNI driver).
  std::string tum_preset = "auto";
  // Depth PNG units per metre; 0 = the format's default (TUM 5000, Open3D 1000).
  double depth_scale = 0.0;
  // TUM: largest colour/depth time difference for a pair, seconds.
  double max_dt_s = 0.02;
  // Open3D folders have no timestamps: frame i is at i / fps seconds.
  double fps = 30.0;
  // Sensor name to record; empty = the format's default.
  std::string sensor;
  // ROS bags: the depth and colour topics; empty = found automatically when unambiguous
  // (the error lists the candidates otherwise).
  std::string depth_topic;
  std::string color_topic;

  // Throws InputError naming the first bad field.
  void Check() const;
};

enum class RecordingFormat { kNative, kTum, kOpen3d, kK4a, kRosbag, kStray };
std::string RecordingFormatName(RecordingFormat format);

// Detects the layout of `path`. A folder: recording.json -> native; rgb.txt and depth.txt
// -> TUM; color/ and depth/ folders -> Open3D; rgb.mp4 and depth/ -> Stray Scanner. A file:
// Matroska (EBML magic) -> k4a; a ROS bag ("#ROSBAG V2.0") -> rosbag. Throws InputError
// saying what was looked for when none fits.
RecordingFormat DetectRecordingFormat(const std::filesystem::path& path);

// Opens a recording of any supported layout (a folder or a container file).
Recording OpenRecording(const std::filesystem::path& folder,
                        const RecordingReaderOptions& options = {});

// --- TUM RGB-D ---

struct TumListEntry {
  double timestamp_s = 0.0;
  std::string path;  // relative to the folder
  size_t line = 0;
};

// Parses rgb.txt / depth.txt. Rejects a list with no entries, lines without exactly
// "timestamp path" (extra columns are an error), non-finite timestamps, and timestamps that
// do not increase (naming both lines).
std::vector<TumListEntry> ParseTumList(const std::string& text, const std::string& name);

// The published intrinsics of TUM's three Kinect v1 sensors, and ROS' default.
PinholeCamera TumPresetCamera(const std::string& preset);

// Pairs each depth entry with the nearest colour entry within max_dt_s, one to one
// (greedy by smallest time difference). Returns (depth index, colour index) pairs sorted
// by depth time.
std::vector<std::pair<size_t, size_t>> AssociateByTime(const std::vector<double>& depth_times,
                                                       const std::vector<double>& color_times,
                                                       double max_dt_s);

Recording ReadTumRecording(const std::filesystem::path& folder,
                           const RecordingReaderOptions& options);

// --- Open3D folder ---

// Parses an Open3D PinholeCameraIntrinsic JSON (intrinsic_matrix is column-major) or our
// own camera JSON object.
PinholeCamera ParseIntrinsicsJson(const std::string& text, const std::string& name);

Recording ReadOpen3dRecording(const std::filesystem::path& folder,
                              const RecordingReaderOptions& options);

}  // namespace pairdepth
