#pragma once
// ROS 1 bags (RealSense .bag from realsense-viewer / rs-record, Kinect v2 through
// iai_kinect2, any driver publishing sensor_msgs), read with ROS's own rosbag_storage and
// sensor_msgs; no hand-written bag parser.
//
// Depth: sensor_msgs/Image 16UC1 (millimetres, or the RealSense depth units option) or
// 32FC1 (metres), or sensor_msgs/CompressedImage "compressedDepth" (PNG). Colour:
// sensor_msgs/Image rgb8, bgr8, rgba8, bgra8, mono8, yuv422, or CompressedImage JPEG/PNG.
// Intrinsics from the topics' CameraInfo (plumb_bob, rational_polynomial) or RealSense's
// info/camera_info; timestamps from header.stamp.

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "pairdepth/io/readers.h"
#include "pairdepth/io/recording.h"

namespace pairdepth {

// Chooses a topic among candidates: `requested` if given (must be a candidate), else the
// single candidate. Throws InputError listing the candidates ("<file>: several depth
// topics: /a, /b; choose one with --depth-topic") or saying none was found.
std::string ChooseTopic(const std::vector<std::string>& candidates, const std::string& requested,
                        const std::string& what, const std::string& flag, const std::string& file);

// Opens a ROS 1 bag as a recording. Depth is the timeline: each depth message is paired
// with the colour message nearest in header.stamp within options.max_dt_s (one to one, as
// for TUM); depth messages without a colour partner are skipped. Topics: options.depth_topic
// / color_topic, else found automatically (see ClassifyRosImageTopic); a colour topic in the
// depth topic's namespace is preferred. Intrinsics from each topic's CameraInfo
// (CameraInfoTopicFor, CameraFromCameraInfo); options.intrinsics replaces the CameraInfo of
// every stream whose image size equals the given camera's. color_from_depth: identity when
// the pair is registered (a "depth_registered"/"aligned_depth_to_color" depth topic, or the
// same header.frame_id), else the RealSense stream extrinsics (.../tf/<group>) or a chain of
// /tf_static (or constant /tf) transforms between the two frames; otherwise InputError.
// Depth units: options.depth_scale, else RealSense's per-message depth_units or its "Depth
// Units" option, else millimetres for 16-bit depth. Every problem is an InputError
// "<file>: <topic>: <problem>"; a corrupt or truncated bag is one too.
Recording ReadRosbagRecording(const std::filesystem::path& file,
                              const RecordingReaderOptions& options);

// --- Pure helpers (no ROS types; unit-tested and fuzzed) ---

enum class RosImageKind { kOther, kDepth, kColor };

// What an image topic carries, from its name, message type ("sensor_msgs/Image" or
// "sensor_msgs/CompressedImage"; anything else is kOther) and its first message's encoding
// (Image) or format (CompressedImage). Depth: 16UC1 / mono16 / 32FC1 images, compressedDepth
// or "16UC1; png compressed"-style images, whose name says "depth" (or, for 16UC1/32FC1,
// at least not ir/infrared/mono). Colour: rgb8, bgr8, rgba8, bgra8, yuv422, yuv422_yuy2,
// mono8 / 8UC1 (not on ir/infrared/mono topics) images and JPEG/PNG compressed images, on
// topics whose name does not say depth/ir/infrared.
RosImageKind ClassifyRosImageTopic(const std::string& topic, const std::string& datatype,
                                   const std::string& encoding_or_format);

// A librealsense stream topic "/device_D/sensor_S/<Stream>_<i>/image/data": fills the stream
// prefix ("/device_0/sensor_0/Depth_0"), the stream name ("Depth") and the sensor index.
bool ParseRealSenseImageTopic(const std::string& topic, std::string* stream_prefix,
                              std::string* stream, int* sensor);

// The CameraInfo topic describing an image topic: RealSense ".../image/data" ->
// ".../info/camera_info"; ROS "/ns/image_x" (and its "/compressed", "/compressedDepth"
// transports) -> "/ns/camera_info".
std::string CameraInfoTopicFor(const std::string& image_topic);

// Whether a topic carries rectified images (ROS image_rect*, iai_kinect2 *_rect): their
// camera is CameraInfo's P with no distortion.
bool IsRectifiedImageTopic(const std::string& topic);

// Among colour candidates, those in the depth topic's namespace (and, if still several,
// those as rectified as the depth topic); the input when none is.
std::vector<std::string> PreferColorTopicsFor(const std::string& depth_topic,
                                              const std::vector<std::string>& color_candidates);

// The fields of a sensor_msgs/CameraInfo that make a camera.
struct CameraInfoFields {
  uint32_t width = 0;
  uint32_t height = 0;
  std::string distortion_model;
  std::vector<double> d;
  std::array<double, 9> k{};
  std::array<double, 12> p{};
  uint32_t binning_x = 0;
  uint32_t binning_y = 0;
  uint32_t roi_x_offset = 0;
  uint32_t roi_y_offset = 0;
  uint32_t roi_width = 0;
  uint32_t roi_height = 0;
};

// CameraInfo -> camera. `rectified`: the image is rectified, so the camera is P (fx = P[0],
// cx = P[2], fy = P[5], cy = P[6]) without distortion. Distortion models: "plumb_bob"
// (5 coefficients, or none), "rational_polynomial" (8; OpenCV's order), "" / "none" with no
// coefficients; RealSense's names "Brown Conrady" (forward, 5), "None", and "Inverse Brown
// Conrady" / "Modified Brown Conrady": librealsense projects both with the modified formula
// (x' = x·f(r²), then tangential terms evaluated at x' with the undistorted r²), read as
// kModifiedBrownConrady (or kBrownConrady, the same function, when p1 = p2 = 0). Refused:
// other models (equidistant, Kannala Brandt4, Ftheta), skew, a zero K (uncalibrated),
// binning other than 1 and a region of interest smaller than the image. Throws InputError
// "<where>: <problem>".
PinholeCamera CameraFromCameraInfo(const CameraInfoFields& info, bool rectified,
                                   const std::string& where);

// A sensor_msgs/CompressedImage format string, e.g. "16UC1; compressedDepth png",
// "bgr8; jpeg compressed bgr8", "16UC1; png compressed" (iai_kinect2), "jpeg".
struct CompressedFormat {
  std::string encoding;           // the raw image's encoding before ';' ("" for "jpeg")
  bool compressed_depth = false;  // compressed_depth_image_transport: 12-byte header + data
  std::string codec;              // "png", "jpeg", "tiff", "rvl" or "" (unknown)
  bool rgb_order = false;         // the encoded image holds RGB, not BGR ("compressed rgb8")
};
CompressedFormat ParseCompressedFormat(const std::string& format);

}  // namespace pairdepth
