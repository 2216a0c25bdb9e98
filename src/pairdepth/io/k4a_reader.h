#pragma once
// Azure Kinect and Orbbec Femto Bolt/Mega recordings (.mkv, written by k4arecorder or
// Orbbec's recorder), read with FFmpeg's libraries; no vendor SDK.
//
// The layout (Azure Kinect Sensor SDK, "Recording file format"): Matroska tracks named
// COLOR, DEPTH, IR and IMU, found through the K4A_COLOR_TRACK / K4A_DEPTH_TRACK tags (track
// UIDs) rather than by position; depth as 16-bit 'b16g' frames (big-endian millimetres);
// colour as MJPEG, NV12, YUY2 or BGRA; the factory calibration as the attachment named by
// K4A_CALIBRATION_FILE (calibration.json); modes in K4A_COLOR_MODE / K4A_DEPTH_MODE; the
// depth/colour delay in K4A_DEPTH_DELAY_NS; block timestamps relative to
// K4A_START_OFFSET_NS. IR and IMU tracks are ignored.

#include <filesystem>
#include <string>

#include "pairdepth/geometry/camera.h"
#include "pairdepth/geometry/rigid3d.h"
#include "pairdepth/io/readers.h"
#include "pairdepth/io/recording.h"

namespace pairdepth {

// One camera of an Azure Kinect calibration.json for a given mode: the intrinsics
// converted to that mode's resolution exactly as the Sensor SDK does (crop/binning of the
// full sensor, normalised parameters to pixels, its pixel-centre convention to ours) and
// the camera's extrinsic in the device's frame (depth camera = reference).
struct K4aCameraCalibration {
  PinholeCamera camera;
  Rigid3d camera_from_depth;  // points in the depth camera -> points in this camera
};

struct K4aCalibration {
  K4aCameraCalibration depth;
  K4aCameraCalibration color;
  std::string depth_mode;  // e.g. "NFOV_UNBINNED"
  std::string color_mode;  // e.g. "1080P"
};

// Parses calibration.json text (the CalibrationInformation object the device stores) for
// the given modes. `name` is used in messages. Throws InputError naming the field and the
// problem (missing camera, unknown mode, a model other than Brown-Conrady, bad numbers).
K4aCalibration ParseK4aCalibration(const std::string& text, const std::string& depth_mode,
                                   const std::string& color_mode, const std::string& name);

// The depth image size of a K4A_DEPTH_MODE ("NFOV_UNBINNED" -> 640x576); false for an
// unknown mode.
bool K4aDepthModeSize(const std::string& mode, int* width, int* height);

// Opens an .mkv recording. Depth frames are paired with colour frames of the same capture
// (one block group per capture in k4arecorder's files); the frame timestamp is the depth
// frame's device timestamp in seconds. Throws InputError naming the file and, where it
// applies, the track and the problem.
Recording ReadK4aRecording(const std::filesystem::path& file,
                           const RecordingReaderOptions& options);

}  // namespace pairdepth
