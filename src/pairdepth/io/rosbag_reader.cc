#include "pairdepth/io/rosbag_reader.h"

// ROS 1 bags through ROS's own rosbag_storage and message headers. Nothing here parses the
// bag format: rosbag::Bag/View find the messages, ros::serialization decodes them.
//
// Facts taken from the recorders' sources (see the report of issue 19):
//  - librealsense (src/media/ros/ros_file_format.h, ros_writer.cpp, ros_reader.cpp,
//    include/librealsense2/rsutil.h): streams "/device_0/sensor_S/<Stream>_<i>/image/data"
//    (Z16 depth as "mono16"), CameraInfo at ".../info/camera_info" with K[0,2,4,5] and
//    distortion_model = rs2_distortion_to_string ("Brown Conrady", "Inverse Brown Conrady",
//    "Modified Brown Conrady", "None", ...); per stream a geometry_msgs/Transform at
//    ".../tf/<group>" holding the extrinsic from the group's first ("pin") stream to this
//    stream (p_stream = R p_pin + t); options as std_msgs/Float32 at
//    "/device_0/sensor_S/option/<Option Name>/value" ("Depth Units"); newer writers put
//    "1" in header.frame_id and append a float32 depth_units after the image data.
//  - iai_kinect2 (kinect2_bridge.cpp, kinect2_definitions.h): /kinect2/{sd,qhd,hd}/
//    image_{color,mono,depth,ir}[_rect][/compressed], one camera_info per resolution (P = K,
//    so *_rect images are P without distortion), 16UC1 millimetres, bgr8 colour; depth
//    "compressed" as "16UC1; png compressed" / "16UC1; tiff compressed" (plain imencode);
//    sd images in kinect2_ir_optical_frame, qhd/hd in kinect2_rgb_optical_frame (qhd/hd depth
//    is registered to that resolution's colour); tf only on /tf when publish_tf is set.
//  - compressed_depth_image_transport (codec.cpp): format "<enc>; compressedDepth [png|rvl]",
//    data = ConfigHeader {int32 format; float depthParam[2]} + PNG; 16UC1 PNG holds the raw
//    values, 32FC1 holds inverse depth q: depth = depthParam[0] / (q - depthParam[1]), q = 0
//    missing.

#include <geometry_msgs/Transform.h>
#include <geometry_msgs/TransformStamped.h>
#include <ros/serialization.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/CompressedImage.h>
#include <sensor_msgs/Image.h>
#include <std_msgs/Float32.h>
#include <std_msgs/Header.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <iomanip>
#include <map>
#include <mutex>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <queue>
#include <regex>
#include <sstream>

#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/strings.h"

namespace fs = std::filesystem;

namespace pairdepth {

// ----------------------------------------------------------------------------------------
// Pure helpers
// ----------------------------------------------------------------------------------------

namespace {

// Name tokens split on '/', '_', '-' and ' ', lower case.
std::vector<std::string> NameTokens(const std::string& topic) {
  std::vector<std::string> tokens;
  std::string current;
  for (char c : ToLower(topic)) {
    if (c == '/' || c == '_' || c == '-' || c == ' ') {
      if (!current.empty()) tokens.push_back(current);
      current.clear();
    } else {
      current += c;
    }
  }
  if (!current.empty()) tokens.push_back(current);
  return tokens;
}

bool NameSaysDepth(const std::string& topic) {
  return ToLower(topic).find("depth") != std::string::npos;
}

bool NameSaysInfrared(const std::vector<std::string>& tokens) {
  for (const auto& token : tokens) {
    // "ir" (iai_kinect2), "Infrared_1" (librealsense), "infra1" (realsense-ros), "mono".
    if (token == "ir" || token == "mono" || token.rfind("infra", 0) == 0) return true;
  }
  return false;
}

bool IsDepthEncoding(const std::string& encoding) {
  return encoding == "16UC1" || encoding == "mono16" || encoding == "32FC1";
}

bool IsColorEncoding(const std::string& encoding) {
  return encoding == "rgb8" || encoding == "bgr8" || encoding == "rgba8" || encoding == "bgra8" ||
         encoding == "yuv422" || encoding == "yuv422_yuy2";
}

bool IsMonoEncoding(const std::string& encoding) {
  return encoding == "mono8" || encoding == "8UC1";
}

// Strips an image_transport suffix ("/compressed", "/compressedDepth", "/theora").
std::string StripTransport(const std::string& topic) {
  for (const char* suffix : {"/compressedDepth", "/compressed", "/theora"}) {
    const std::string s(suffix);
    if (topic.size() > s.size() && topic.compare(topic.size() - s.size(), s.size(), s) == 0) {
      return topic.substr(0, topic.size() - s.size());
    }
  }
  return topic;
}

std::string ParentNamespace(const std::string& topic) {
  const size_t slash = topic.find_last_of('/');
  return slash == std::string::npos ? std::string() : topic.substr(0, slash);
}

std::string LastComponent(const std::string& topic) {
  const size_t slash = topic.find_last_of('/');
  return slash == std::string::npos ? topic : topic.substr(slash + 1);
}

// Image sizes the readers take (CameraInfo's and an Image's): 1 to 65536 pixels a side.
bool UsableImageSize(size_t width, size_t height) {
  return width > 0 && height > 0 && width <= (1u << 16) && height <= (1u << 16);
}

std::string Join(const std::vector<std::string>& items, const std::string& separator) {
  std::string out;
  for (size_t i = 0; i < items.size(); ++i) {
    if (i > 0) out += separator;
    out += items[i];
  }
  return out;
}

}  // namespace

std::string ChooseTopic(const std::vector<std::string>& candidates, const std::string& requested,
                        const std::string& what, const std::string& flag, const std::string& file) {
  if (!requested.empty()) {
    if (std::find(candidates.begin(), candidates.end(), requested) != candidates.end()) {
      return requested;
    }
    THROW_INPUT_ERROR << file << ": " << requested << ": not a usable " << what << " topic ("
                      << (candidates.empty() ? std::string("the bag has none")
                                             : "candidates: " + Join(candidates, ", "))
                      << ")";
  }
  if (candidates.empty()) {
    THROW_INPUT_ERROR << file << ": no " << what << " topic found (looked for sensor_msgs/Image "
                      << "and sensor_msgs/CompressedImage topics with " << what
                      << " encodings); name one with " << flag;
  }
  if (candidates.size() > 1) {
    THROW_INPUT_ERROR << file << ": several " << what << " topics: " << Join(candidates, ", ")
                      << "; choose one with " << flag;
  }
  return candidates.front();
}

CompressedFormat ParseCompressedFormat(const std::string& format) {
  CompressedFormat out;
  const size_t semicolon = format.find(';');
  const std::string lower = ToLower(format);
  if (semicolon == std::string::npos) {
    // Old image_transport: the format is just the codec ("jpeg", "png").
    const std::string codec = ToLower(format);
    if (codec == "jpeg" || codec == "jpg") out.codec = "jpeg";
    if (codec == "png") out.codec = "png";
    if (codec == "tiff" || codec == "tif") out.codec = "tiff";
    return out;
  }
  std::string encoding = format.substr(0, semicolon);
  while (!encoding.empty() && std::isspace(static_cast<unsigned char>(encoding.back()))) {
    encoding.pop_back();
  }
  while (!encoding.empty() && std::isspace(static_cast<unsigned char>(encoding.front()))) {
    encoding.erase(encoding.begin());
  }
  out.encoding = encoding;
  const std::string rest = lower.substr(semicolon + 1);
  if (rest.find("compresseddepth") != std::string::npos) {
    out.compressed_depth = true;
    if (rest.find("compresseddepth rvl") != std::string::npos) {
      out.codec = "rvl";
    } else if (rest.find("compresseddepth png") != std::string::npos ||
               rest.find("compresseddepth ") == std::string::npos) {
      out.codec = "png";  // "compressedDepth" alone: the older png-only transport
    }
    return out;
  }
  if (rest.find("jpeg") != std::string::npos || rest.find("jpg") != std::string::npos) {
    out.codec = "jpeg";
  } else if (rest.find("png") != std::string::npos) {
    out.codec = "png";
  } else if (rest.find("tiff") != std::string::npos) {
    out.codec = "tiff";
  }
  out.rgb_order = rest.find("compressed rgb") != std::string::npos;
  return out;
}

RosImageKind ClassifyRosImageTopic(const std::string& topic, const std::string& datatype,
                                   const std::string& encoding_or_format) {
  const auto tokens = NameTokens(topic);
  const bool says_depth = NameSaysDepth(topic);
  const bool says_infrared = NameSaysInfrared(tokens);
  if (datatype == "sensor_msgs/Image") {
    const std::string& encoding = encoding_or_format;
    if (IsDepthEncoding(encoding)) {
      if (says_depth) return RosImageKind::kDepth;
      // A 16-bit or float image not named depth: depth unless it is an infrared image.
      if (encoding != "mono16" && !says_infrared) return RosImageKind::kDepth;
      return RosImageKind::kOther;
    }
    if (says_depth || says_infrared) return RosImageKind::kOther;
    if (IsColorEncoding(encoding) || IsMonoEncoding(encoding)) return RosImageKind::kColor;
    return RosImageKind::kOther;
  }
  if (datatype == "sensor_msgs/CompressedImage") {
    const CompressedFormat format = ParseCompressedFormat(encoding_or_format);
    if (format.compressed_depth) return RosImageKind::kDepth;
    const bool sixteen_bit =
        format.encoding == "16UC1" || format.encoding == "mono16" || format.encoding == "32FC1";
    if (sixteen_bit) {
      return says_depth || !says_infrared ? RosImageKind::kDepth : RosImageKind::kOther;
    }
    if (says_depth || says_infrared) return RosImageKind::kOther;
    if (format.codec == "jpeg" || format.codec == "png") return RosImageKind::kColor;
    return RosImageKind::kOther;
  }
  return RosImageKind::kOther;
}

bool ParseRealSenseImageTopic(const std::string& topic, std::string* stream_prefix,
                              std::string* stream, int* sensor) {
  static const std::regex pattern(R"(^(/device_\d+/sensor_(\d+)/([A-Za-z]+)_\d+)/image/data$)");
  std::smatch match;
  if (topic.size() > 512 || !std::regex_match(topic, match, pattern)) return false;
  if (stream_prefix != nullptr) *stream_prefix = match[1].str();
  if (stream != nullptr) *stream = match[3].str();
  if (sensor != nullptr) {
    const std::string digits = match[2].str();
    *sensor = digits.size() > 6 ? -1 : std::stoi(digits);
  }
  return true;
}

std::string CameraInfoTopicFor(const std::string& image_topic) {
  std::string prefix;
  if (ParseRealSenseImageTopic(image_topic, &prefix, nullptr, nullptr)) {
    return prefix + "/info/camera_info";
  }
  return ParentNamespace(StripTransport(image_topic)) + "/camera_info";
}

bool IsRectifiedImageTopic(const std::string& topic) {
  return ToLower(LastComponent(StripTransport(topic))).find("rect") != std::string::npos;
}

std::vector<std::string> PreferColorTopicsFor(const std::string& depth_topic,
                                              const std::vector<std::string>& color_candidates) {
  const std::string ns = ParentNamespace(StripTransport(depth_topic));
  std::vector<std::string> same_ns;
  for (const auto& topic : color_candidates) {
    if (ParentNamespace(StripTransport(topic)) == ns) same_ns.push_back(topic);
  }
  if (same_ns.empty()) return color_candidates;
  if (same_ns.size() == 1) return same_ns;
  std::vector<std::string> same_rect;
  const bool depth_rect = IsRectifiedImageTopic(depth_topic);
  const bool depth_compressed = StripTransport(depth_topic) != depth_topic;
  for (const auto& topic : same_ns) {
    if (IsRectifiedImageTopic(topic) == depth_rect) same_rect.push_back(topic);
  }
  if (same_rect.empty()) return same_ns;
  if (same_rect.size() == 1) return same_rect;
  // Raw with raw, compressed with compressed.
  std::vector<std::string> same_transport;
  for (const auto& topic : same_rect) {
    if ((StripTransport(topic) != topic) == depth_compressed) same_transport.push_back(topic);
  }
  return same_transport.empty() ? same_rect : same_transport;
}

namespace {

// Refuses what a PinholeCamera cannot represent about the image: an unusable size, binning
// and a region of interest smaller than the image.
void CheckCameraInfoImage(const CameraInfoFields& info, const std::string& where) {
  if (!UsableImageSize(info.width, info.height)) {
    THROW_INPUT_ERROR << where << ": image size " << info.width << "x" << info.height
                      << " is not usable";
  }
  if (info.binning_x > 1 || info.binning_y > 1) {
    THROW_INPUT_ERROR << where << ": binning " << info.binning_x << "x" << info.binning_y
                      << " is not supported (record without binning)";
  }
  const bool full_roi = (info.roi_width == 0 && info.roi_height == 0 && info.roi_x_offset == 0 &&
                         info.roi_y_offset == 0) ||
                        (info.roi_x_offset == 0 && info.roi_y_offset == 0 &&
                         info.roi_width == info.width && info.roi_height == info.height);
  if (!full_roi) {
    THROW_INPUT_ERROR << where << ": a region of interest (" << info.roi_width << "x"
                      << info.roi_height << " at " << info.roi_x_offset << "," << info.roi_y_offset
                      << ") is not supported";
  }
}

// fx, cx, fy, cy of a row-major matrix `m` with rows `stride` long (K: 3, P: 4), named
// `name` in errors; a zero matrix is refused with `zero_problem`.
template <typename Matrix>
void TakeIntrinsics(const Matrix& m, size_t stride, const char* zero_problem, const char* name,
                    const std::string& where, PinholeCamera* camera) {
  if (m[0] == 0.0 && m[stride + 1] == 0.0) THROW_INPUT_ERROR << where << ": " << zero_problem;
  if (m[1] != 0.0) THROW_INPUT_ERROR << where << ": " << name << " has a skew term, not supported";
  camera->fx = m[0];
  camera->cx = m[2];
  camera->fy = m[stride + 1];
  camera->cy = m[stride + 2];
}

bool AllZeroFrom(const std::vector<double>& d, size_t from) {
  for (size_t i = from; i < d.size(); ++i) {
    if (d[i] != 0.0) return false;
  }
  return true;
}

void CopyCoefficients(const std::vector<double>& d, size_t n, PinholeCamera* camera) {
  for (size_t i = 0; i < n && i < d.size(); ++i) camera->distortion[i] = d[i];
}

// The distortion of an unrectified camera, by CameraInfo's (or librealsense's) model name.
void TakeDistortion(const CameraInfoFields& info, const std::string& where, PinholeCamera* camera) {
  const std::string& model = info.distortion_model;
  const std::string lower = ToLower(model);
  const auto& d = info.d;
  if (lower == "plumb_bob" || lower == "brown conrady") {
    if (!d.empty() && d.size() < 4) {
      THROW_INPUT_ERROR << where << ": distortion model " << model << " with " << d.size()
                        << " coefficients (expected 5)";
    }
    if (d.size() > 5 && !AllZeroFrom(d, 5)) {
      THROW_INPUT_ERROR << where << ": distortion model " << model << " with " << d.size()
                        << " non-zero coefficients (expected 5)";
    }
    CopyCoefficients(d, 5, camera);
  } else if (lower == "rational_polynomial") {
    if (!d.empty() && d.size() < 8 && !(d.size() == 5)) {
      THROW_INPUT_ERROR << where << ": distortion model rational_polynomial with " << d.size()
                        << " coefficients (expected 8)";
    }
    if (d.size() > 8 && !AllZeroFrom(d, 8)) {
      THROW_INPUT_ERROR << where << ": rational_polynomial with " << d.size()
                        << " coefficients: the thin-prism/tilt terms beyond 8 are not supported";
    }
    CopyCoefficients(d, 8, camera);
  } else if (lower.empty() || lower == "none") {
    if (lower.empty() && !AllZeroFrom(d, 0)) {
      THROW_INPUT_ERROR << where << ": " << d.size()
                        << " distortion coefficients without a distortion model";
    }
    // RealSense "None": the coefficients are unused.
  } else if (lower == "inverse brown conrady" || lower == "modified brown conrady") {
    // librealsense (rsutil.h, since 2.45: PRs 8523, 8753) projects both with the
    // modified formula: x' = x f(r²), xd = x' + 2 p1 x' y' + p2 (r² + 2 x'²) with r² of
    // the undistorted point, and deprojects by inverting it. With p1 = p2 = 0 that is the
    // forward model exactly (kept as such, so OpenCV takes it).
    if (d.size() > 5 && !AllZeroFrom(d, 5)) {
      THROW_INPUT_ERROR << where << ": distortion model \"" << model << "\" with " << d.size()
                        << " non-zero coefficients (expected 5)";
    }
    CopyCoefficients(d, 5, camera);
    const double p1 = d.size() > 2 ? d[2] : 0.0;
    const double p2 = d.size() > 3 ? d[3] : 0.0;
    if (p1 != 0.0 || p2 != 0.0) camera->distortion_model = DistortionModel::kModifiedBrownConrady;
  } else {
    THROW_INPUT_ERROR << where << ": distortion model \"" << model
                      << "\" is not supported (plumb_bob, rational_polynomial and RealSense's "
                      << "Brown Conrady are)";
  }
}

}  // namespace

PinholeCamera CameraFromCameraInfo(const CameraInfoFields& info, bool rectified,
                                   const std::string& where) {
  CheckCameraInfoImage(info, where);
  PinholeCamera camera;
  camera.width = static_cast<int>(info.width);
  camera.height = static_cast<int>(info.height);
  if (rectified) {
    TakeIntrinsics(info.p, 4,
                   "the image is rectified but the projection matrix P is zero (uncalibrated "
                   "camera); pass --intrinsics",
                   "P", where, &camera);
  } else {
    TakeIntrinsics(info.k, 3,
                   "the camera matrix K is zero (uncalibrated camera); pass --intrinsics", "K",
                   where, &camera);
    TakeDistortion(info, where, &camera);
  }
  const std::string problem = camera.Validate();
  if (!problem.empty()) THROW_INPUT_ERROR << where << ": " << problem;
  return camera;
}

// ----------------------------------------------------------------------------------------
// The bag reader
// ----------------------------------------------------------------------------------------

namespace {

constexpr const char* kImageType = "sensor_msgs/Image";
constexpr const char* kCompressedType = "sensor_msgs/CompressedImage";
constexpr const char* kCameraInfoType = "sensor_msgs/CameraInfo";

// rosbag's Stream concept for MessageInstance::write: the raw serialized message.
struct ByteSink {
  std::vector<uint8_t> bytes;
  uint8_t* advance(uint32_t n) {
    const size_t old = bytes.size();
    bytes.resize(old + n);
    return bytes.data() + old;
  }
};

template <typename T>
void DeserializeInto(const std::vector<uint8_t>& bytes, T* message) {
  ros::serialization::IStream stream(const_cast<uint8_t*>(bytes.data()),
                                     static_cast<uint32_t>(bytes.size()));
  ros::serialization::deserialize(stream, *message);
}

std::string StampLabel(const std::string& topic, double stamp_s) {
  std::ostringstream out;
  out << topic << "@" << std::fixed << std::setprecision(6) << stamp_s;
  return out.str();
}

// The open bag. rosbag::Bag reads through shared buffers, so every read holds the mutex;
// decoding happens outside it.
class BagFile {
 public:
  explicit BagFile(const fs::path& path) : name_(path.string()) {
    bag_.open(path.string(), rosbag::bagmode::Read);
  }
  rosbag::Bag& bag() { return bag_; }
  const std::string& name() const { return name_; }

  std::vector<uint8_t> ReadRaw(const rosbag::MessageInstance& message) const {
    ByteSink sink;
    std::lock_guard<std::mutex> lock(mutex_);
    message.write(sink);
    return std::move(sink.bytes);
  }

 private:
  std::string name_;
  rosbag::Bag bag_;
  mutable std::mutex mutex_;
};

struct TopicInfo {
  std::string topic;
  std::string datatype;
  std::string md5;
  size_t count = 0;
  std::string first_encoding;  // Image encoding or CompressedImage format of the 1st message
};

// One image stream: its messages in header.stamp order and how to decode them.
struct Stream {
  std::string topic;
  std::string datatype;
  std::string encoding;  // Image encoding or CompressedImage format
  int width = 0;
  int height = 0;
  std::vector<rosbag::MessageInstance> messages;
  std::vector<double> stamps;
  std::vector<float> depth_units;  // RealSense per-message depth units (0: none)
  std::string frame_id;
};

[[noreturn]] void ThrowAt(const std::string& file, const std::string& topic,
                          const std::string& problem) {
  THROW_INPUT_ERROR << file << ": " << topic << ": " << problem;
}

// Decoded header of an Image or CompressedImage message, with RealSense's trailing
// depth_units when present.
struct ImageHeaderInfo {
  double stamp_s = 0.0;
  bool stamp_zero = false;
  std::string frame_id;
  int width = 0;
  int height = 0;
  std::string encoding;
  float depth_units = 0.0f;
};

float TrailingRealSenseDepthUnits(const std::vector<uint8_t>& bytes,
                                  const sensor_msgs::Image& image) {
  // librealsense writes header.frame_id = "1" and a float32 depth_units after the data.
  if (image.header.frame_id != "1") return 0.0f;
  const uint32_t length = ros::serialization::serializationLength(image);
  if (bytes.size() != static_cast<size_t>(length) + 4) return 0.0f;
  float units = 0.0f;
  std::memcpy(&units, bytes.data() + length, 4);  // ROS serialization is little-endian
  return std::isfinite(units) && units > 0.0f ? units : 0.0f;
}

ImageHeaderInfo DecodeHeaderInfo(const std::vector<uint8_t>& bytes, const std::string& datatype) {
  ImageHeaderInfo info;
  if (datatype == kImageType) {
    sensor_msgs::Image image;
    DeserializeInto(bytes, &image);
    info.stamp_s = image.header.stamp.toSec();
    info.stamp_zero = image.header.stamp.isZero();
    info.frame_id = image.header.frame_id;
    info.width = static_cast<int>(image.width);
    info.height = static_cast<int>(image.height);
    info.encoding = image.encoding;
    info.depth_units = TrailingRealSenseDepthUnits(bytes, image);
  } else {
    sensor_msgs::CompressedImage image;
    DeserializeInto(bytes, &image);
    info.stamp_s = image.header.stamp.toSec();
    info.stamp_zero = image.header.stamp.isZero();
    info.frame_id = image.header.frame_id;
    info.encoding = image.format;
  }
  return info;
}

// Copies an Image's rows (honouring step and endianness) into a Mat of `type`.
cv::Mat ImageRows(const sensor_msgs::Image& image, int type, size_t bytes_per_pixel,
                  const std::string& file, const std::string& topic) {
  const size_t width = image.width, height = image.height;
  if (!UsableImageSize(width, height)) {
    ThrowAt(
        file, topic,
        "image size " + std::to_string(width) + "x" + std::to_string(height) + " is not usable");
  }
  const size_t row_bytes = width * bytes_per_pixel;
  if (image.step < row_bytes) {
    ThrowAt(file, topic,
            "row step " + std::to_string(image.step) + " is shorter than a row (" +
                std::to_string(row_bytes) + " bytes)");
  }
  if (image.data.size() < static_cast<size_t>(image.step) * (height - 1) + row_bytes) {
    ThrowAt(file, topic,
            "image data of " + std::to_string(image.data.size()) + " bytes is too short for " +
                std::to_string(width) + "x" + std::to_string(height) + " with step " +
                std::to_string(image.step));
  }
  cv::Mat out(static_cast<int>(height), static_cast<int>(width), type);
  for (size_t y = 0; y < height; ++y) {
    std::memcpy(out.ptr(static_cast<int>(y)), image.data.data() + y * image.step, row_bytes);
  }
  const size_t element = CV_ELEM_SIZE1(type);
  if (image.is_bigendian && element > 1) {
    for (size_t y = 0; y < height; ++y) {
      uint8_t* row = out.ptr(static_cast<int>(y));
      for (size_t x = 0; x < row_bytes; x += element) std::reverse(row + x, row + x + element);
    }
  }
  return out;
}

cv::Mat Decode(const std::vector<uint8_t>& data, int flags) {
  if (data.empty()) return {};
  try {
    return cv::imdecode(
        cv::Mat(1, static_cast<int>(data.size()), CV_8UC1, const_cast<uint8_t*>(data.data())),
        flags);
  } catch (const cv::Exception&) {
    return {};
  }
}

// Float metres from 32FC1: non-finite and non-positive values are missing (0).
void CleanFloatDepth(cv::Mat* depth_m) {
  for (int y = 0; y < depth_m->rows; ++y) {
    float* row = depth_m->ptr<float>(y);
    for (int x = 0; x < depth_m->cols; ++x) {
      if (!std::isfinite(row[x]) || row[x] <= 0.0f) row[x] = 0.0f;
    }
  }
}

struct DepthDecodeParams {
  double unit_m = 0.001;  // metres per unit of 16-bit depth
};

// A sensor_msgs/Image of depth: 16-bit units times params.unit_m, or 32FC1 metres.
cv::Mat DecodeImageDepth(const std::vector<uint8_t>& bytes, const DepthDecodeParams& params,
                         const std::string& file, const std::string& label) {
  sensor_msgs::Image image;
  DeserializeInto(bytes, &image);
  cv::Mat depth_m;
  if (image.encoding == "16UC1" || image.encoding == "mono16") {
    const cv::Mat units = ImageRows(image, CV_16UC1, 2, file, label);
    units.convertTo(depth_m, CV_32F, params.unit_m);
  } else if (image.encoding == "32FC1") {
    depth_m = ImageRows(image, CV_32FC1, 4, file, label);
    CleanFloatDepth(&depth_m);
  } else {
    ThrowAt(file, label,
            "depth encoding \"" + image.encoding + "\" is not supported (16UC1, " +
                "mono16, 32FC1 are)");
  }
  return depth_m;
}

// compressed_depth_image_transport's data: a 12-byte ConfigHeader, then a 16-bit PNG of
// the raw units (16UC1) or of the quantised inverse depth (32FC1).
cv::Mat DecodeCompressedDepthTransport(const sensor_msgs::CompressedImage& image,
                                       const CompressedFormat& format, bool is_float,
                                       const DepthDecodeParams& params, const std::string& file,
                                       const std::string& label) {
  if (format.codec != "png") {
    ThrowAt(file, label,
            "compressedDepth codec \"" + format.codec + "\" (" + image.format +
                ") is not supported; only png is");
  }
  constexpr size_t kConfigHeaderBytes = 12;  // int32 format + float depthParam[2]
  if (image.data.size() <= kConfigHeaderBytes) {
    ThrowAt(file, label,
            "compressedDepth message of " + std::to_string(image.data.size()) +
                " bytes is shorter than its header");
  }
  float quant_a = 0.0f, quant_b = 0.0f;
  std::memcpy(&quant_a, image.data.data() + 4, 4);
  std::memcpy(&quant_b, image.data.data() + 8, 4);
  const std::vector<uint8_t> png(image.data.begin() + kConfigHeaderBytes, image.data.end());
  const cv::Mat decoded = Decode(png, cv::IMREAD_UNCHANGED);
  if (decoded.empty() || decoded.type() != CV_16UC1) {
    ThrowAt(file, label, "compressedDepth PNG does not decode to a 16-bit image");
  }
  cv::Mat depth_m;
  if (!is_float) {
    decoded.convertTo(depth_m, CV_32F, params.unit_m);
    return depth_m;
  }
  depth_m.create(decoded.size(), CV_32FC1);
  for (int y = 0; y < decoded.rows; ++y) {
    const uint16_t* in = decoded.ptr<uint16_t>(y);
    float* out = depth_m.ptr<float>(y);
    for (int x = 0; x < decoded.cols; ++x) {
      out[x] = in[x] == 0 ? 0.0f : quant_a / (static_cast<float>(in[x]) - quant_b);
    }
  }
  CleanFloatDepth(&depth_m);
  return depth_m;
}

// A sensor_msgs/CompressedImage of depth: compressed_depth_image_transport's, or a plain
// 16-bit PNG/TIFF (iai_kinect2's "16UC1; png compressed").
cv::Mat DecodeCompressedDepth(const std::vector<uint8_t>& bytes, const DepthDecodeParams& params,
                              const std::string& file, const std::string& label) {
  sensor_msgs::CompressedImage image;
  DeserializeInto(bytes, &image);
  const CompressedFormat format = ParseCompressedFormat(image.format);
  const bool is_float = format.encoding == "32FC1";
  if (!is_float && format.encoding != "16UC1" && format.encoding != "mono16") {
    ThrowAt(file, label, "compressed depth format \"" + image.format + "\" is not supported");
  }
  if (format.compressed_depth) {
    return DecodeCompressedDepthTransport(image, format, is_float, params, file, label);
  }
  if (is_float) ThrowAt(file, label, "compressed 32FC1 depth without compressedDepth header");
  const cv::Mat decoded = Decode(image.data, cv::IMREAD_UNCHANGED);
  if (decoded.empty() || decoded.type() != CV_16UC1) {
    ThrowAt(file, label,
            "compressed depth (" + image.format + ") does not decode to a 16-bit image");
  }
  cv::Mat depth_m;
  decoded.convertTo(depth_m, CV_32F, params.unit_m);
  return depth_m;
}

// A decoded image must have its stream's size; `camera` ("depth", "colour") names it.
void CheckStreamSize(const cv::Mat& image, const Stream& stream, const std::string& camera,
                     const std::string& file, const std::string& label) {
  if (image.cols != stream.width || image.rows != stream.height) {
    ThrowAt(file, label,
            "image is " + std::to_string(image.cols) + "x" + std::to_string(image.rows) + ", the " +
                camera + " camera is " + std::to_string(stream.width) + "x" +
                std::to_string(stream.height));
  }
}

cv::Mat DecodeDepth(const std::vector<uint8_t>& bytes, const Stream& stream,
                    const DepthDecodeParams& params, const std::string& file,
                    const std::string& label) {
  const cv::Mat depth_m = stream.datatype == kImageType
                              ? DecodeImageDepth(bytes, params, file, label)
                              : DecodeCompressedDepth(bytes, params, file, label);
  CheckStreamSize(depth_m, stream, "depth", file, label);
  return depth_m;
}

cv::Mat DecodeColor(const std::vector<uint8_t>& bytes, const Stream& stream,
                    const std::string& file, const std::string& label) {
  cv::Mat bgr;
  if (stream.datatype == kImageType) {
    sensor_msgs::Image image;
    DeserializeInto(bytes, &image);
    const std::string& e = image.encoding;
    if (e == "bgr8") {
      bgr = ImageRows(image, CV_8UC3, 3, file, label);
    } else if (e == "rgb8") {
      cv::cvtColor(ImageRows(image, CV_8UC3, 3, file, label), bgr, cv::COLOR_RGB2BGR);
    } else if (e == "rgba8") {
      cv::cvtColor(ImageRows(image, CV_8UC4, 4, file, label), bgr, cv::COLOR_RGBA2BGR);
    } else if (e == "bgra8") {
      cv::cvtColor(ImageRows(image, CV_8UC4, 4, file, label), bgr, cv::COLOR_BGRA2BGR);
    } else if (e == "mono8" || e == "8UC1") {
      cv::cvtColor(ImageRows(image, CV_8UC1, 1, file, label), bgr, cv::COLOR_GRAY2BGR);
    } else if (e == "yuv422" || e == "yuv422_yuy2") {
      if (image.width % 2 != 0) ThrowAt(file, label, e + " needs an even width");
      // ROS "yuv422" is UYVY (librealsense records UYVY as yuv422); "yuv422_yuy2" is YUYV.
      cv::cvtColor(ImageRows(image, CV_8UC2, 2, file, label), bgr,
                   e == "yuv422" ? cv::COLOR_YUV2BGR_UYVY : cv::COLOR_YUV2BGR_YUY2);
    } else {
      ThrowAt(file, label,
              "colour encoding \"" + e + "\" is not supported (rgb8, bgr8, rgba8, " +
                  "bgra8, mono8, yuv422, yuv422_yuy2 are)");
    }
  } else {
    sensor_msgs::CompressedImage image;
    DeserializeInto(bytes, &image);
    const CompressedFormat format = ParseCompressedFormat(image.format);
    if (format.compressed_depth || (format.codec != "jpeg" && format.codec != "png")) {
      ThrowAt(file, label, "compressed colour format \"" + image.format + "\" is not supported");
    }
    bgr = Decode(image.data, cv::IMREAD_COLOR);
    if (bgr.empty())
      ThrowAt(file, label, "compressed image (" + image.format + ") does not decode");
    if (format.rgb_order) cv::cvtColor(bgr, bgr, cv::COLOR_RGB2BGR);
  }
  CheckStreamSize(bgr, stream, "colour", file, label);
  return bgr;
}

class RosbagFrameSource : public FrameSource {
 public:
  RosbagFrameSource(std::shared_ptr<BagFile> bag, Stream depth, Stream color,
                    std::vector<std::pair<size_t, size_t>> pairs, DepthDecodeParams params,
                    std::vector<std::string> description)
      : bag_(std::move(bag)),
        depth_(std::move(depth)),
        color_(std::move(color)),
        pairs_(std::move(pairs)),
        params_(params),
        description_(std::move(description)) {}

  cv::Mat ReadDepthMeters(size_t i) const override {
    THROW_CHECK_LT(i, pairs_.size());
    const size_t m = pairs_[i].first;
    const std::string label = StampLabel(depth_.topic, depth_.stamps[m]);
    return Guard(label, [&] {
      const auto bytes = bag_->ReadRaw(depth_.messages[m]);
      return DecodeDepth(bytes, depth_, params_, bag_->name(), label);
    });
  }

  cv::Mat ReadColor(size_t i) const override {
    THROW_CHECK_LT(i, pairs_.size());
    const size_t m = pairs_[i].second;
    const std::string label = StampLabel(color_.topic, color_.stamps[m]);
    return Guard(label, [&] {
      const auto bytes = bag_->ReadRaw(color_.messages[m]);
      return DecodeColor(bytes, color_, bag_->name(), label);
    });
  }

  std::vector<std::string> Describe() const override { return description_; }

 private:
  // Turns rosbag's and ROS serialization's exceptions into InputError naming the message.
  template <typename Fn>
  cv::Mat Guard(const std::string& label, Fn&& fn) const {
    try {
      return fn();
    } catch (const InputError&) {
      throw;
    } catch (const CheckError&) {
      throw;
    } catch (const std::exception& error) {
      ThrowAt(bag_->name(), label, std::string("cannot read the message: ") + error.what());
    }
  }

  std::shared_ptr<BagFile> bag_;
  Stream depth_;
  Stream color_;
  std::vector<std::pair<size_t, size_t>> pairs_;
  DepthDecodeParams params_;
  std::vector<std::string> description_;
};

// ---- Reading the index ----

std::map<std::string, TopicInfo> ListTopics(BagFile& bag) {
  std::map<std::string, TopicInfo> topics;
  rosbag::View view(bag.bag());
  for (const rosbag::ConnectionInfo* connection : view.getConnections()) {
    auto& info = topics[connection->topic];
    if (info.topic.empty()) {
      info.topic = connection->topic;
      info.datatype = connection->datatype;
      info.md5 = connection->md5sum;
    } else if (info.datatype != connection->datatype || info.md5 != connection->md5sum) {
      ThrowAt(bag.name(), connection->topic,
              "carries two message types (" + info.datatype + ", " + connection->datatype + ")");
    }
  }
  for (auto& [name, info] : topics) {
    rosbag::View topic_view(bag.bag(), rosbag::TopicQuery(name));
    info.count = topic_view.size();
  }
  return topics;
}

void CheckMd5(const std::string& file, const TopicInfo& info) {
  std::string expected;
  if (info.datatype == kImageType) {
    expected = ros::message_traits::MD5Sum<sensor_msgs::Image>::value();
  } else if (info.datatype == kCompressedType) {
    expected = ros::message_traits::MD5Sum<sensor_msgs::CompressedImage>::value();
  } else if (info.datatype == kCameraInfoType) {
    expected = ros::message_traits::MD5Sum<sensor_msgs::CameraInfo>::value();
  } else {
    return;
  }
  if (info.md5 != expected && info.md5 != "*") {
    ThrowAt(file, info.topic,
            info.datatype + " with another message definition (md5 " + info.md5 +
                ", this build reads " + expected + ")");
  }
}

std::vector<rosbag::MessageInstance> TopicMessages(BagFile& bag, const std::string& topic) {
  std::vector<rosbag::MessageInstance> messages;
  rosbag::View view(bag.bag(), rosbag::TopicQuery(topic));
  for (const rosbag::MessageInstance& message : view) messages.push_back(message);
  return messages;
}

std::string FirstEncoding(BagFile& bag, const TopicInfo& info) {
  rosbag::View view(bag.bag(), rosbag::TopicQuery(info.topic));
  for (const rosbag::MessageInstance& message : view) {
    return DecodeHeaderInfo(bag.ReadRaw(message), info.datatype).encoding;
  }
  return "";
}

// Reads every message's header: stamps (header.stamp; the bag's receive time when the
// stamp is zero), size, RealSense depth units; sorts by stamp.
Stream ReadStream(BagFile& bag, const TopicInfo& info, bool use_receive_time,
                  bool* any_zero_stamp) {
  Stream stream;
  stream.topic = info.topic;
  stream.datatype = info.datatype;
  std::vector<rosbag::MessageInstance> messages = TopicMessages(bag, info.topic);
  struct Entry {
    double stamp;
    size_t index;
    float units;
  };
  std::vector<Entry> entries;
  bool any_zero = false;
  std::vector<double> receive_times;
  for (size_t i = 0; i < messages.size(); ++i) {
    const ImageHeaderInfo header = DecodeHeaderInfo(bag.ReadRaw(messages[i]), info.datatype);
    if (i == 0) {
      stream.encoding = header.encoding;
      stream.width = header.width;
      stream.height = header.height;
      stream.frame_id = header.frame_id;
    } else if (info.datatype == kImageType &&
               (header.width != stream.width || header.height != stream.height)) {
      ThrowAt(bag.name(), StampLabel(info.topic, header.stamp_s),
              "image is " + std::to_string(header.width) + "x" + std::to_string(header.height) +
                  ", the first was " + std::to_string(stream.width) + "x" +
                  std::to_string(stream.height));
    } else if (header.encoding != stream.encoding) {
      ThrowAt(bag.name(), StampLabel(info.topic, header.stamp_s),
              "encoding changes from \"" + stream.encoding + "\" to \"" + header.encoding + "\"");
    }
    any_zero = any_zero || header.stamp_zero;
    entries.push_back({header.stamp_s, i, header.depth_units});
    receive_times.push_back(messages[i].getTime().toSec());
  }
  *any_zero_stamp = any_zero;
  if (use_receive_time) {
    for (auto& entry : entries) entry.stamp = receive_times[entry.index];
  }
  std::stable_sort(entries.begin(), entries.end(),
                   [](const Entry& a, const Entry& b) { return a.stamp < b.stamp; });
  for (const auto& entry : entries) {
    if (!stream.stamps.empty() && entry.stamp <= stream.stamps.back()) continue;  // repeated
    stream.messages.push_back(messages[entry.index]);
    stream.stamps.push_back(entry.stamp);
    stream.depth_units.push_back(entry.units);
  }
  return stream;
}

// The first CameraInfo of a topic, checked to stay the same over the recording.
bool ReadCameraInfo(BagFile& bag, const std::map<std::string, TopicInfo>& topics,
                    const std::string& topic, CameraInfoFields* fields) {
  const auto it = topics.find(topic);
  if (it == topics.end() || it->second.count == 0) return false;
  if (it->second.datatype != kCameraInfoType) {
    ThrowAt(bag.name(), topic, "is " + it->second.datatype + ", expected " + kCameraInfoType);
  }
  CheckMd5(bag.name(), it->second);
  bool first = true;
  sensor_msgs::CameraInfo reference;
  for (const auto& message : TopicMessages(bag, topic)) {
    sensor_msgs::CameraInfo info;
    DeserializeInto(bag.ReadRaw(message), &info);
    if (first) {
      reference = info;
      first = false;
      continue;
    }
    if (info.width != reference.width || info.height != reference.height ||
        info.distortion_model != reference.distortion_model || info.D != reference.D ||
        info.K != reference.K || info.P != reference.P || info.binning_x != reference.binning_x ||
        info.binning_y != reference.binning_y || info.roi.width != reference.roi.width ||
        info.roi.height != reference.roi.height || info.roi.x_offset != reference.roi.x_offset ||
        info.roi.y_offset != reference.roi.y_offset) {
      ThrowAt(bag.name(), topic,
              "the calibration changes during the recording (at " +
                  StampLabel(topic, info.header.stamp.toSec()) + "); not supported");
    }
  }
  fields->width = reference.width;
  fields->height = reference.height;
  fields->distortion_model = reference.distortion_model;
  fields->d.assign(reference.D.begin(), reference.D.end());
  std::copy(reference.K.begin(), reference.K.end(), fields->k.begin());
  std::copy(reference.P.begin(), reference.P.end(), fields->p.begin());
  fields->binning_x = reference.binning_x;
  fields->binning_y = reference.binning_y;
  fields->roi_x_offset = reference.roi.x_offset;
  fields->roi_y_offset = reference.roi.y_offset;
  fields->roi_width = reference.roi.width;
  fields->roi_height = reference.roi.height;
  return true;
}

Rigid3d FromTransform(const geometry_msgs::Transform& transform) {
  Eigen::Quaterniond rotation(transform.rotation.w, transform.rotation.x, transform.rotation.y,
                              transform.rotation.z);
  const double norm = rotation.norm();
  if (!std::isfinite(norm) || norm < 1e-6) {
    THROW_INPUT_ERROR << "a transform with a zero or non-finite rotation quaternion";
  }
  rotation.normalize();
  const Eigen::Vector3d translation(transform.translation.x, transform.translation.y,
                                    transform.translation.z);
  if (!translation.allFinite()) THROW_INPUT_ERROR << "a transform with a non-finite translation";
  return Rigid3d(rotation, translation);
}

bool SameTransform(const geometry_msgs::Transform& a, const geometry_msgs::Transform& b) {
  return a.translation.x == b.translation.x && a.translation.y == b.translation.y &&
         a.translation.z == b.translation.z && a.rotation.x == b.rotation.x &&
         a.rotation.y == b.rotation.y && a.rotation.z == b.rotation.z &&
         a.rotation.w == b.rotation.w;
}

// RealSense: the stream's extrinsic from its group's pin stream (".../tf/<group>").
bool ReadRealSenseExtrinsic(BagFile& bag, const std::map<std::string, TopicInfo>& topics,
                            const std::string& stream_prefix, Rigid3d* stream_from_pin,
                            std::string* group, std::string* topic_out) {
  const std::string prefix = stream_prefix + "/tf/";
  for (const auto& [name, info] : topics) {
    if (name.compare(0, prefix.size(), prefix) != 0 || info.count == 0) continue;
    if (info.datatype != "geometry_msgs/Transform" ||
        info.md5 != ros::message_traits::MD5Sum<geometry_msgs::Transform>::value()) {
      ThrowAt(bag.name(), name, "is " + info.datatype + ", expected geometry_msgs/Transform");
    }
    const auto messages = TopicMessages(bag, name);
    geometry_msgs::Transform transform;
    DeserializeInto(bag.ReadRaw(messages.front()), &transform);
    try {
      *stream_from_pin = FromTransform(transform);
    } catch (const InputError& error) {
      ThrowAt(bag.name(), name, error.what());
    }
    *group = name.substr(prefix.size());
    *topic_out = name;
    return true;
  }
  return false;
}

// One TF edge over the recording: its first transform, and whether it stayed the same.
struct TfEdge {
  geometry_msgs::Transform transform;
  bool constant = true;
};
using TfEdges = std::map<std::pair<std::string, std::string>, TfEdge>;  // (parent, child)

// Every transform on /tf_static and /tf (tf2_msgs/TFMessage or tf/tfMessage); `used`
// receives the topics read.
TfEdges ReadTfEdges(BagFile& bag, const std::map<std::string, TopicInfo>& topics,
                    std::vector<std::string>* used) {
  TfEdges edges;
  for (const char* tf_topic : {"/tf_static", "/tf"}) {
    const auto it = topics.find(tf_topic);
    if (it == topics.end() ||
        (it->second.datatype != "tf2_msgs/TFMessage" && it->second.datatype != "tf/tfMessage")) {
      continue;
    }
    used->push_back(tf_topic);
    for (const auto& message : TopicMessages(bag, tf_topic)) {
      // tf2_msgs/TFMessage is "geometry_msgs/TransformStamped[] transforms": its
      // serialization is that of the array (tf2_msgs' headers are not packaged in Debian).
      std::vector<geometry_msgs::TransformStamped> transforms;
      DeserializeInto(bag.ReadRaw(message), &transforms);
      for (const auto& stamped : transforms) {
        auto key = std::make_pair(stamped.header.frame_id, stamped.child_frame_id);
        auto found = edges.find(key);
        if (found == edges.end()) {
          edges[key] = {stamped.transform, true};
        } else if (!SameTransform(found->second.transform, stamped.transform)) {
          found->second.constant = false;
        }
      }
    }
  }
  return edges;
}

std::string StripLeadingSlash(std::string frame) {
  if (!frame.empty() && frame.front() == '/') frame.erase(frame.begin());
  return frame;
}

// Frames and the constant edges between them, both ways: node -> (next, next_from_node).
using TfGraph = std::map<std::string, std::vector<std::pair<std::string, Rigid3d>>>;

// The graph of the constant edges (a moving edge is no calibration); frame names lose a
// leading '/'.
TfGraph BuildTfGraph(const std::string& file, const TfEdges& edges) {
  TfGraph graph;
  for (const auto& [key, edge] : edges) {
    if (!edge.constant) continue;
    const std::string parent = StripLeadingSlash(key.first);
    const std::string child = StripLeadingSlash(key.second);
    Rigid3d parent_from_child;
    try {
      parent_from_child = FromTransform(edge.transform);
    } catch (const InputError& error) {
      ThrowAt(file, "/tf", parent + " -> " + child + ": " + error.what());
    }
    graph[child].push_back({parent, parent_from_child});
    graph[parent].push_back({child, parent_from_child.Inverse()});
  }
  return graph;
}

// Breadth-first search from `start` to `goal`: goal_from_start; false when unconnected.
bool FindTfPath(const TfGraph& graph, const std::string& start, const std::string& goal,
                Rigid3d* goal_from_start) {
  std::map<std::string, Rigid3d> reached{{start, Rigid3d::Identity()}};  // node_from_start
  std::queue<std::string> queue;
  queue.push(start);
  while (!queue.empty()) {
    const std::string node = queue.front();
    queue.pop();
    if (node == goal) {
      *goal_from_start = reached[node];
      return true;
    }
    const auto neighbours = graph.find(node);
    if (neighbours == graph.end()) continue;
    for (const auto& [next, next_from_node] : neighbours->second) {
      if (reached.count(next)) continue;
      reached[next] = next_from_node * reached[node];
      queue.push(next);
    }
  }
  return false;
}

// A chain of /tf_static (and constant /tf) transforms from `from_frame` to `to_frame`:
// returns to_from_from. TF's TransformStamped maps child-frame points into the parent frame
// (parent_from_child).
bool ReadTfChain(BagFile& bag, const std::map<std::string, TopicInfo>& topics,
                 const std::string& from_frame, const std::string& to_frame, Rigid3d* to_from_from,
                 std::string* source) {
  std::vector<std::string> used;
  const TfGraph graph = BuildTfGraph(bag.name(), ReadTfEdges(bag, topics, &used));
  if (!FindTfPath(graph, StripLeadingSlash(from_frame), StripLeadingSlash(to_frame),
                  to_from_from)) {
    return false;
  }
  *source = Join(used, " and ");
  return true;
}

// RealSense "Depth Units" option (std_msgs/Float32 .../option/Depth Units/value), 0 if none.
double ReadRealSenseDepthUnitsOption(BagFile& bag, const std::map<std::string, TopicInfo>& topics,
                                     int sensor, std::string* topic_out) {
  for (const char* name : {"Depth Units", "Depth_Units"}) {
    const std::string topic =
        "/device_0/sensor_" + std::to_string(sensor) + "/option/" + name + "/value";
    const auto it = topics.find(topic);
    if (it == topics.end() || it->second.count == 0) continue;
    if (it->second.datatype != "std_msgs/Float32") {
      ThrowAt(bag.name(), topic, "is " + it->second.datatype + ", expected std_msgs/Float32");
    }
    std_msgs::Float32 value;
    DeserializeInto(bag.ReadRaw(TopicMessages(bag, topic).front()), &value);
    if (!std::isfinite(value.data) || value.data <= 0.0f || value.data > 1.0f) {
      ThrowAt(bag.name(), topic, "depth units " + std::to_string(value.data) + " m are not usable");
    }
    *topic_out = topic;
    return value.data;
  }
  return 0.0;
}

// diagnostic_msgs/KeyValue (two strings) of librealsense's device info, e.g. "Name".
std::string ReadRealSenseDeviceName(BagFile& bag, const std::map<std::string, TopicInfo>& topics) {
  const auto it = topics.find("/device_0/info");
  if (it == topics.end() || it->second.datatype != "diagnostic_msgs/KeyValue") return "";
  for (const auto& message : TopicMessages(bag, "/device_0/info")) {
    const auto bytes = bag.ReadRaw(message);
    ros::serialization::IStream stream(const_cast<uint8_t*>(bytes.data()),
                                       static_cast<uint32_t>(bytes.size()));
    std::string key, value;
    ros::serialization::deserialize(stream, key);
    ros::serialization::deserialize(stream, value);
    if (key == "Name") return value;
  }
  return "";
}

std::string DescribeCamera(const PinholeCamera& camera) {
  std::ostringstream out;
  out << camera.width << "x" << camera.height << " fx " << camera.fx << " fy " << camera.fy
      << " cx " << camera.cx << " cy " << camera.cy;
  if (camera.HasDistortion()) {
    out << (camera.IsRational() ? ", rational distortion" : ", Brown-Conrady distortion");
  }
  return out.str();
}

// ---- The reader's stages, in the order ReadBag runs them ----

// The image topics that can be the depth and the colour stream.
struct ImageTopicCandidates {
  std::vector<std::string> depth;
  std::vector<std::string> color;
  std::map<std::string, std::string> encodings;  // every image topic with messages -> its first
                                                 // message's encoding (or format)
};

// An explicitly named topic need only be an image topic; its encoding is checked on
// decoding (so an unsupported encoding is reported as such, not as "not a candidate").
void AllowExplicitTopic(const std::string& requested,
                        const std::map<std::string, std::string>& encodings,
                        std::vector<std::string>* candidates) {
  if (requested.empty() || encodings.count(requested) == 0) return;
  if (std::find(candidates->begin(), candidates->end(), requested) == candidates->end()) {
    candidates->push_back(requested);
  }
}

// Classifies every Image / CompressedImage topic by its name and first message
// (ClassifyRosImageTopic), checking its message definition, and admits the topics the
// options name.
ImageTopicCandidates FindImageTopics(BagFile& bag, const std::map<std::string, TopicInfo>& topics,
                                     const RecordingReaderOptions& options) {
  ImageTopicCandidates candidates;
  for (const auto& [topic, info] : topics) {
    if (info.count == 0) continue;
    if (info.datatype != kImageType && info.datatype != kCompressedType) continue;
    CheckMd5(bag.name(), info);
    const std::string encoding = FirstEncoding(bag, info);
    candidates.encodings[topic] = encoding;
    const RosImageKind kind = ClassifyRosImageTopic(topic, info.datatype, encoding);
    if (kind == RosImageKind::kDepth) candidates.depth.push_back(topic);
    if (kind == RosImageKind::kColor) candidates.color.push_back(topic);
  }
  AllowExplicitTopic(options.depth_topic, candidates.encodings, &candidates.depth);
  AllowExplicitTopic(options.color_topic, candidates.encodings, &candidates.color);
  return candidates;
}

struct TopicChoice {
  std::string depth;
  std::string color;
};

// The depth topic, then the colour topic (preferring the depth topic's namespace when the
// options name none); throws when either is ambiguous or they are one topic.
TopicChoice ChooseImageTopics(const ImageTopicCandidates& candidates,
                              const RecordingReaderOptions& options, const std::string& file) {
  TopicChoice choice;
  choice.depth = ChooseTopic(candidates.depth, options.depth_topic, "depth", "--depth-topic", file);
  std::vector<std::string> color_choices = candidates.color;
  if (options.color_topic.empty()) {
    color_choices = PreferColorTopicsFor(choice.depth, candidates.color);
  }
  choice.color = ChooseTopic(color_choices, options.color_topic, "colour", "--color-topic", file);
  if (choice.color == choice.depth) {
    ThrowAt(file, choice.depth, "cannot be both the depth and the colour topic");
  }
  return choice;
}

// The two streams on one clock.
struct StreamPair {
  Stream depth;
  Stream color;
  bool receive_time = false;  // the bag's receive times (a stream leaves header.stamp zero)
};

// Reads both streams' headers on one clock: header.stamp, or the bag's receive times when
// either stream leaves its stamps zero.
StreamPair ReadStreamPair(BagFile& bag, const TopicInfo& depth_info, const TopicInfo& color_info) {
  StreamPair streams;
  bool depth_zero = false, color_zero = false;
  streams.depth = ReadStream(bag, depth_info, false, &depth_zero);
  streams.color = ReadStream(bag, color_info, false, &color_zero);
  streams.receive_time = depth_zero || color_zero;
  if (streams.receive_time) {
    streams.depth = ReadStream(bag, depth_info, true, &depth_zero);
    streams.color = ReadStream(bag, color_info, true, &color_zero);
  }
  return streams;
}

// A CompressedImage carries no size: a compressed stream's size is that of its first
// decoded image. Other streams are left as they are.
void SizeCompressedStream(BagFile& bag, Stream* stream) {
  if (stream->datatype != kCompressedType || stream->messages.empty()) return;
  const auto bytes = bag.ReadRaw(stream->messages.front());
  sensor_msgs::CompressedImage image;
  DeserializeInto(bytes, &image);
  const CompressedFormat format = ParseCompressedFormat(image.format);
  std::vector<uint8_t> data(image.data.begin(), image.data.end());
  if (format.compressed_depth && data.size() > 12) data.erase(data.begin(), data.begin() + 12);
  const cv::Mat decoded = Decode(data, cv::IMREAD_UNCHANGED);
  if (decoded.empty()) {
    ThrowAt(bag.name(), StampLabel(stream->topic, stream->stamps.front()),
            "compressed image (" + image.format + ") does not decode");
  }
  stream->width = decoded.cols;
  stream->height = decoded.rows;
}

// Which recorder wrote the bag, from the chosen topics' names.
struct BagLayout {
  bool realsense = false;                  // both topics are librealsense streams
  bool kinect2 = false;                    // the depth topic is iai_kinect2's
  std::string depth_prefix, color_prefix;  // librealsense stream prefixes
  int depth_sensor = 0;                    // librealsense sensor index of the depth stream
};

BagLayout DetectLayout(const TopicChoice& topics) {
  BagLayout layout;
  std::string depth_stream_name, color_stream_name;
  int color_sensor = 0;
  layout.realsense = ParseRealSenseImageTopic(topics.depth, &layout.depth_prefix,
                                              &depth_stream_name, &layout.depth_sensor) &&
                     ParseRealSenseImageTopic(topics.color, &layout.color_prefix,
                                              &color_stream_name, &color_sensor);
  layout.kinect2 = topics.depth.rfind("/kinect2/", 0) == 0;
  return layout;
}

std::string LayoutName(const BagLayout& layout) {
  return layout.realsense ? "librealsense rosbag" : layout.kinect2 ? "iai_kinect2" : "ROS topics";
}

// options.intrinsics, read once for both streams.
struct CameraOverride {
  bool given = false;
  std::string path;
  PinholeCamera camera;
};

CameraOverride ReadCameraOverride(const RecordingReaderOptions& options) {
  CameraOverride override_camera;
  override_camera.given = !options.intrinsics.empty();
  override_camera.path = options.intrinsics;
  if (override_camera.given) {
    override_camera.camera =
        ParseIntrinsicsJson(ReadTextFile(options.intrinsics), options.intrinsics);
  }
  return override_camera;
}

// A stream's camera and where it came from (for `info`).
struct StreamCamera {
  PinholeCamera camera;
  std::string source;
};

// The override when it has the stream's image size, else the stream's CameraInfo, which
// must describe images of that size. `what` ("depth", "colour") names the stream in errors.
StreamCamera CameraForStream(BagFile& bag, const std::map<std::string, TopicInfo>& topics,
                             const Stream& stream, const std::string& what,
                             const CameraOverride& override_camera) {
  const PinholeCamera& given = override_camera.camera;
  if (override_camera.given && given.width == stream.width && given.height == stream.height) {
    return {given, override_camera.path};
  }
  const std::string info_topic = CameraInfoTopicFor(stream.topic);
  CameraInfoFields fields;
  if (!ReadCameraInfo(bag, topics, info_topic, &fields)) {
    ThrowAt(bag.name(), stream.topic,
            "no CameraInfo for the " + what + " images (looked for " + info_topic + ")" +
                (override_camera.given
                     ? "; --intrinsics is " + std::to_string(given.width) + "x" +
                           std::to_string(given.height) + ", the images are " +
                           std::to_string(stream.width) + "x" + std::to_string(stream.height)
                     : std::string("; pass --intrinsics")));
  }
  const bool rectified = IsRectifiedImageTopic(stream.topic);
  StreamCamera out;
  out.camera = CameraFromCameraInfo(fields, rectified, bag.name() + ": " + info_topic);
  if (out.camera.width != stream.width || out.camera.height != stream.height) {
    ThrowAt(bag.name(), stream.topic,
            "images are " + std::to_string(stream.width) + "x" + std::to_string(stream.height) +
                " but " + info_topic + " describes " + std::to_string(out.camera.width) + "x" +
                std::to_string(out.camera.height));
  }
  out.source =
      info_topic + " (" +
      (fields.distortion_model.empty() ? std::string("no model") : fields.distortion_model) +
      (rectified ? ", rectified: P" : "") + ")";
  return out;
}

// color_from_depth and where it came from (for `info`).
struct Extrinsic {
  Rigid3d color_from_depth;
  std::string source;
};

// librealsense: both streams' extrinsics from their group's pin stream, which must be one
// group.
Extrinsic RealSenseColorFromDepth(BagFile& bag, const std::map<std::string, TopicInfo>& topics,
                                  const BagLayout& layout, const TopicChoice& choice) {
  Rigid3d depth_from_pin, color_from_pin;
  std::string depth_group, color_group, depth_tf, color_tf;
  const bool has_depth = ReadRealSenseExtrinsic(bag, topics, layout.depth_prefix, &depth_from_pin,
                                                &depth_group, &depth_tf);
  const bool has_color = ReadRealSenseExtrinsic(bag, topics, layout.color_prefix, &color_from_pin,
                                                &color_group, &color_tf);
  if (!has_depth || !has_color) {
    ThrowAt(bag.name(), has_depth ? choice.color : choice.depth,
            "no stream extrinsic (" + (has_depth ? layout.color_prefix : layout.depth_prefix) +
                "/tf/<group>) in this RealSense bag: the depth-to-colour transform is unknown");
  }
  if (depth_group != color_group) {
    ThrowAt(bag.name(), color_tf,
            "depth and colour extrinsics belong to different groups (" + depth_tf + ", " +
                color_tf + "): no transform between them");
  }
  return {color_from_pin * depth_from_pin.Inverse(),
          color_tf + " and " + depth_tf + " (librealsense stream extrinsics)"};
}

[[noreturn]] void ThrowNoTransform(const std::string& file, const BagLayout& layout,
                                   const Stream& depth, const Stream& color) {
  std::string hint = "; use a registered pair";
  if (layout.kinect2) {
    hint +=
        " (e.g. --depth-topic /kinect2/qhd/image_depth_rect --color-topic "
        "/kinect2/qhd/image_color_rect), or record with kinect2_bridge's publish_tf";
  } else {
    hint += " (a depth_registered / aligned_depth_to_color topic with its colour topic)";
  }
  ThrowAt(file, depth.topic,
          "depth (frame '" + depth.frame_id + "') and colour " + color.topic + " (frame '" +
              color.frame_id + "') are different cameras and the bag holds no transform " +
              "between them (/tf_static, /tf)" + hint);
}

// color_from_depth: RealSense's stream extrinsics; identity for a registered depth topic or
// one frame_id for both; else a /tf_static (or constant /tf) chain between the two frames.
Extrinsic ReadColorFromDepth(BagFile& bag, const std::map<std::string, TopicInfo>& topics,
                             const BagLayout& layout, const TopicChoice& choice,
                             const Stream& depth, const Stream& color) {
  const std::string depth_name_lower = ToLower(choice.depth);
  if (layout.realsense) return RealSenseColorFromDepth(bag, topics, layout, choice);
  if (depth_name_lower.find("depth_registered") != std::string::npos ||
      depth_name_lower.find("aligned_depth_to_color") != std::string::npos) {
    return {Rigid3d::Identity(), "identity (depth registered to colour: " + choice.depth + ")"};
  }
  if (!depth.frame_id.empty() && depth.frame_id == color.frame_id) {
    return {Rigid3d::Identity(), "identity (both in frame " + depth.frame_id + ")"};
  }
  Rigid3d color_from_depth;
  std::string tf_source;
  if (!depth.frame_id.empty() && !color.frame_id.empty() &&
      ReadTfChain(bag, topics, depth.frame_id, color.frame_id, &color_from_depth, &tf_source)) {
    return {color_from_depth, tf_source + " (" + depth.frame_id + " -> " + color.frame_id + ")"};
  }
  ThrowNoTransform(bag.name(), layout, depth, color);
}

// How 16-bit depth becomes metres, and where that came from (for `info`).
struct DepthUnits {
  DepthDecodeParams params;
  std::string source = "millimetres (the ROS convention for 16UC1 depth)";
  double recorded_unit_m = 0.001;  // RecordingMetadata::depth_unit_m
};

// librealsense's per-message depth_units (0 when no message has any); they must not change.
float RealSenseMessageDepthUnits(const std::string& file, const Stream& depth) {
  float per_message = 0.0f;
  for (size_t i = 0; i < depth.depth_units.size(); ++i) {
    const float units = depth.depth_units[i];
    if (units <= 0.0f) continue;
    if (per_message > 0.0f && units != per_message) {
      ThrowAt(file, StampLabel(depth.topic, depth.stamps[i]),
              "depth units change during the recording (" + std::to_string(per_message) + " -> " +
                  std::to_string(units) + " m)");
    }
    per_message = units;
  }
  return per_message;
}

// Depth units: options.depth_scale, else (RealSense, 16-bit) the messages' depth_units or
// the "Depth Units" option, else millimetres; 32FC1 depth is metres already.
DepthUnits ChooseDepthUnits(BagFile& bag, const std::map<std::string, TopicInfo>& topics,
                            const BagLayout& layout, const Stream& depth,
                            const RecordingReaderOptions& options) {
  DepthUnits units;
  const bool float_depth =
      depth.encoding == "32FC1" || (depth.datatype == kCompressedType &&
                                    ParseCompressedFormat(depth.encoding).encoding == "32FC1");
  if (float_depth) units.source = "metres (32FC1)";
  if (options.depth_scale > 0.0) {
    units.params.unit_m = 1.0 / options.depth_scale;
    units.source = "--depth-scale " + std::to_string(options.depth_scale) + " units per metre";
  } else if (layout.realsense && !float_depth) {
    const float per_message = RealSenseMessageDepthUnits(bag.name(), depth);
    std::string option_topic;
    if (per_message > 0.0f) {
      units.params.unit_m = per_message;
      units.source = "the depth messages' depth_units (librealsense)";
    } else if (const double option =
                   ReadRealSenseDepthUnitsOption(bag, topics, layout.depth_sensor, &option_topic);
               option > 0.0) {
      units.params.unit_m = option;
      units.source = option_topic;
    } else {
      units.source = "millimetres (no Depth Units option in the bag)";
    }
  }
  units.recorded_unit_m = units.params.unit_m;
  if (float_depth && options.depth_scale <= 0.0) units.recorded_unit_m = 0.001;
  return units;
}

std::string BagSensorName(BagFile& bag, const std::map<std::string, TopicInfo>& topics,
                          const BagLayout& layout, const RecordingReaderOptions& options) {
  if (!options.sensor.empty()) return options.sensor;
  if (layout.realsense) {
    const std::string device = ReadRealSenseDeviceName(bag, topics);
    return device.empty() ? "Intel RealSense" : device;
  }
  if (layout.kinect2) return "Kinect v2 (iai_kinect2)";
  return "ROS bag";
}

// Depth is the timeline: each depth message with the colour message nearest in stamp
// within max_dt_s (AssociateByTime); throws when none has a partner.
std::vector<std::pair<size_t, size_t>> PairByStamp(const std::string& file,
                                                   const StreamPair& streams, double max_dt_s) {
  auto pairs = AssociateByTime(streams.depth.stamps, streams.color.stamps, max_dt_s);
  if (pairs.empty()) {
    THROW_INPUT_ERROR << file << ": no message of " << streams.depth.topic << " has a message of "
                      << streams.color.topic << " within " << max_dt_s * 1000.0
                      << " ms (raise --max-dt if the streams are further apart)";
  }
  return pairs;
}

std::vector<FrameEntry> FrameEntries(const StreamPair& streams,
                                     const std::vector<std::pair<size_t, size_t>>& pairs) {
  std::vector<FrameEntry> frames;
  frames.reserve(pairs.size());
  for (size_t i = 0; i < pairs.size(); ++i) {
    FrameEntry entry;
    entry.index = static_cast<long long>(i);
    entry.timestamp_s = streams.depth.stamps[pairs[i].first];
    entry.depth = StampLabel(streams.depth.topic, streams.depth.stamps[pairs[i].first]);
    entry.color = StampLabel(streams.color.topic, streams.color.stamps[pairs[i].second]);
    frames.push_back(std::move(entry));
  }
  return frames;
}

std::string StreamLine(const char* what, const Stream& stream) {
  return std::string(what) + ": " + stream.topic + " (" + stream.datatype + ", " + stream.encoding +
         ", " + std::to_string(stream.width) + "x" + std::to_string(stream.height) + ", " +
         std::to_string(stream.messages.size()) + " messages)";
}

// What ReadBag found, one line per stage (FrameSource::Describe, shown by `info`).
std::vector<std::string> DescribeBag(const BagLayout& layout, const StreamPair& streams,
                                     const StreamCamera& depth_camera,
                                     const StreamCamera& color_camera, const Extrinsic& extrinsic,
                                     const DepthUnits& units, size_t num_pairs, double max_dt_s) {
  std::vector<std::string> lines;
  lines.push_back("layout: " + LayoutName(layout));
  lines.push_back(StreamLine("depth", streams.depth));
  lines.push_back(StreamLine("colour", streams.color));
  lines.push_back("calibration: depth " + depth_camera.source + ": " +
                  DescribeCamera(depth_camera.camera));
  lines.push_back("calibration: colour " + color_camera.source + ": " +
                  DescribeCamera(color_camera.camera));
  lines.push_back("color_from_depth: " + extrinsic.source);
  lines.push_back("depth units: " + std::to_string(units.params.unit_m) + " m (" + units.source +
                  ")");
  lines.push_back(
      std::string("timestamps: ") +
      (streams.receive_time ? "bag receive times (header.stamp is zero)" : "header.stamp") + "; " +
      std::to_string(num_pairs) + " of " + std::to_string(streams.depth.messages.size()) +
      " depth messages paired within " + std::to_string(max_dt_s * 1000.0) + " ms");
  return lines;
}

// The bag as a recording: index the topics, choose the streams, read their headers on one
// clock, then the cameras, color_from_depth, depth units and sensor name, and pair the
// frames. Every stage throws InputError "<file>: <topic>: <problem>".
Recording ReadBag(const fs::path& file, const RecordingReaderOptions& options) {
  auto bag = std::make_shared<BagFile>(file);
  const auto topics = ListTopics(*bag);
  const TopicChoice choice =
      ChooseImageTopics(FindImageTopics(*bag, topics, options), options, bag->name());
  StreamPair streams = ReadStreamPair(*bag, topics.at(choice.depth), topics.at(choice.color));
  SizeCompressedStream(*bag, &streams.depth);
  SizeCompressedStream(*bag, &streams.color);
  const BagLayout layout = DetectLayout(choice);

  const CameraOverride override_camera = ReadCameraOverride(options);
  const StreamCamera depth_camera =
      CameraForStream(*bag, topics, streams.depth, "depth", override_camera);
  const StreamCamera color_camera =
      CameraForStream(*bag, topics, streams.color, "colour", override_camera);
  const Extrinsic extrinsic =
      ReadColorFromDepth(*bag, topics, layout, choice, streams.depth, streams.color);
  const DepthUnits units = ChooseDepthUnits(*bag, topics, layout, streams.depth, options);
  RecordingMetadata metadata;
  metadata.depth_camera = depth_camera.camera;
  metadata.color_camera = color_camera.camera;
  metadata.color_from_depth = extrinsic.color_from_depth;
  metadata.depth_unit_m = units.recorded_unit_m;
  metadata.sensor = BagSensorName(*bag, topics, layout, options);

  const auto pairs = PairByStamp(bag->name(), streams, options.max_dt_s);
  std::vector<FrameEntry> frames = FrameEntries(streams, pairs);
  std::vector<std::string> description =
      DescribeBag(layout, streams, depth_camera, color_camera, extrinsic, units, pairs.size(),
                  options.max_dt_s);
  auto source =
      std::make_shared<RosbagFrameSource>(bag, std::move(streams.depth), std::move(streams.color),
                                          pairs, units.params, std::move(description));
  return Recording(file, std::move(metadata), std::move(frames), "rosbag", std::move(source));
}

}  // namespace

Recording ReadRosbagRecording(const fs::path& file, const RecordingReaderOptions& options) {
  if (!fs::exists(file)) THROW_INPUT_ERROR << file.string() << ": no such file";
  try {
    return ReadBag(file, options);
  } catch (const InputError&) {
    throw;
  } catch (const CheckError&) {
    throw;
  } catch (const rosbag::BagUnindexedException& error) {
    THROW_INPUT_ERROR << file.string() << ": the bag has no index (a recording cut off before "
                      << "it was closed?): " << error.what() << "; `rosbag reindex` repairs it";
  } catch (const std::exception& error) {
    // rosbag::BagException and ros::serialization's StreamOverrunException derive from
    // ros::Exception (a std::runtime_error); a truncated or corrupt file ends here.
    THROW_INPUT_ERROR << file.string()
                      << ": not a readable ROS bag (truncated or corrupt?): " << error.what();
  }
}

}  // namespace pairdepth
