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
#include <set>
#include <sstream>

#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"

namespace fs = std::filesystem;

namespace pairdepth {

// ----------------------------------------------------------------------------------------
// Pure helpers
// ----------------------------------------------------------------------------------------

namespace {

std::string Lower(std::string text) {
  for (char& c : text) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return text;
}

// Name tokens split on '/', '_', '-' and ' ', lower case.
std::vector<std::string> NameTokens(const std::string& topic) {
  std::vector<std::string> tokens;
  std::string current;
  for (char c : Lower(topic)) {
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
  return Lower(topic).find("depth") != std::string::npos;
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
  const std::string lower = Lower(format);
  if (semicolon == std::string::npos) {
    // Old image_transport: the format is just the codec ("jpeg", "png").
    const std::string codec = Lower(format);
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
  return Lower(LastComponent(StripTransport(topic))).find("rect") != std::string::npos;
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

PinholeCamera CameraFromCameraInfo(const CameraInfoFields& info, bool rectified,
                                   const std::string& where) {
  if (info.width == 0 || info.height == 0 || info.width > 1u << 16 || info.height > 1u << 16) {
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
  PinholeCamera camera;
  camera.width = static_cast<int>(info.width);
  camera.height = static_cast<int>(info.height);
  // fx, cx, fy, cy of a row-major matrix with rows `stride` long (K: 3, P: 4).
  const auto take_intrinsics = [&](const auto& m, size_t stride, const char* zero_problem,
                                   const char* name) {
    if (m[0] == 0.0 && m[stride + 1] == 0.0) THROW_INPUT_ERROR << where << ": " << zero_problem;
    if (m[1] != 0.0) THROW_INPUT_ERROR << where << ": " << name << " has a skew term, not supported";
    camera.fx = m[0];
    camera.cx = m[2];
    camera.fy = m[stride + 1];
    camera.cy = m[stride + 2];
  };
  if (rectified) {
    take_intrinsics(info.p, 4,
                    "the image is rectified but the projection matrix P is zero (uncalibrated "
                    "camera); pass --intrinsics",
                    "P");
  } else {
    take_intrinsics(info.k, 3,
                    "the camera matrix K is zero (uncalibrated camera); pass --intrinsics", "K");
    const std::string& model = info.distortion_model;
    const std::string lower = Lower(model);
    const auto& d = info.d;
    auto all_zero = [&](size_t from) {
      for (size_t i = from; i < d.size(); ++i) {
        if (d[i] != 0.0) return false;
      }
      return true;
    };
    auto copy = [&](size_t n) {
      for (size_t i = 0; i < n && i < d.size(); ++i) camera.distortion[i] = d[i];
    };
    if (lower == "plumb_bob" || lower == "brown conrady") {
      if (!d.empty() && d.size() < 4) {
        THROW_INPUT_ERROR << where << ": distortion model " << model << " with " << d.size()
                          << " coefficients (expected 5)";
      }
      if (d.size() > 5 && !all_zero(5)) {
        THROW_INPUT_ERROR << where << ": distortion model " << model << " with " << d.size()
                          << " non-zero coefficients (expected 5)";
      }
      copy(5);
    } else if (lower == "rational_polynomial") {
      if (!d.empty() && d.size() < 8 && !(d.size() == 5)) {
        THROW_INPUT_ERROR << where << ": distortion model rational_polynomial with " << d.size()
                          << " coefficients (expected 8)";
      }
      if (d.size() > 8 && !all_zero(8)) {
        THROW_INPUT_ERROR << where << ": rational_polynomial with " << d.size()
                          << " coefficients: the thin-prism/tilt terms beyond 8 are not supported";
      }
      copy(8);
    } else if (lower.empty() || lower == "none") {
      if (lower.empty() && !all_zero(0)) {
        THROW_INPUT_ERROR << where << ": " << d.size()
                          << " distortion coefficients without a distortion model";
      }
      // RealSense "None": the coefficients are unused.
    } else if (lower == "inverse brown conrady" || lower == "modified brown conrady") {
      // librealsense (rsutil.h, since 2.45: PRs 8523, 8753) projects both with the
      // modified formula: x' = x f(r²), xd = x' + 2 p1 x' y' + p2 (r² + 2 x'²) with r² of
      // the undistorted point, and deprojects by inverting it. With p1 = p2 = 0 that is the
      // forward model exactly (kept as such, so OpenCV takes it).
      if (d.size() > 5 && !all_zero(5)) {
        THROW_INPUT_ERROR << where << ": distortion model \"" << model << "\" with " << d.size()
                          << " non-zero coefficients (expected 5)";
      }
      copy(5);
      const double p1 = d.size() > 2 ? d[2] : 0.0;
      const double p2 = d.size() > 3 ? d[3] : 0.0;
      if (p1 != 0.0 || p2 != 0.0) camera.distortion_model = DistortionModel::kModifiedBrownConrady;
    } else {
      THROW_INPUT_ERROR << where << ": distortion model \"" << model
                        << "\" is not supported (plumb_bob, rational_polynomial and RealSense's "
                        << "Brown Conrady are)";
    }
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
  if (width == 0 || height == 0 || width > (1u << 16) || height > (1u << 16)) {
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

cv::Mat DecodeDepth(const std::vector<uint8_t>& bytes, const Stream& stream,
                    const DepthDecodeParams& params, const std::string& file,
                    const std::string& label) {
  cv::Mat depth_m;
  if (stream.datatype == kImageType) {
    sensor_msgs::Image image;
    DeserializeInto(bytes, &image);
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
  } else {
    sensor_msgs::CompressedImage image;
    DeserializeInto(bytes, &image);
    const CompressedFormat format = ParseCompressedFormat(image.format);
    const bool is_float = format.encoding == "32FC1";
    if (!is_float && format.encoding != "16UC1" && format.encoding != "mono16") {
      ThrowAt(file, label, "compressed depth format \"" + image.format + "\" is not supported");
    }
    if (format.compressed_depth) {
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
      if (is_float) {
        depth_m.create(decoded.size(), CV_32FC1);
        for (int y = 0; y < decoded.rows; ++y) {
          const uint16_t* in = decoded.ptr<uint16_t>(y);
          float* out = depth_m.ptr<float>(y);
          for (int x = 0; x < decoded.cols; ++x) {
            out[x] = in[x] == 0 ? 0.0f : quant_a / (static_cast<float>(in[x]) - quant_b);
          }
        }
        CleanFloatDepth(&depth_m);
      } else {
        decoded.convertTo(depth_m, CV_32F, params.unit_m);
      }
    } else {
      if (is_float) ThrowAt(file, label, "compressed 32FC1 depth without compressedDepth header");
      const cv::Mat decoded = Decode(image.data, cv::IMREAD_UNCHANGED);
      if (decoded.empty() || decoded.type() != CV_16UC1) {
        ThrowAt(file, label,
                "compressed depth (" + image.format + ") does not decode to a 16-bit image");
      }
      decoded.convertTo(depth_m, CV_32F, params.unit_m);
    }
  }
  if (depth_m.cols != stream.width || depth_m.rows != stream.height) {
    ThrowAt(file, label,
            "image is " + std::to_string(depth_m.cols) + "x" + std::to_string(depth_m.rows) +
                ", the depth camera is " + std::to_string(stream.width) + "x" +
                std::to_string(stream.height));
  }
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
  if (bgr.cols != stream.width || bgr.rows != stream.height) {
    ThrowAt(file, label,
            "image is " + std::to_string(bgr.cols) + "x" + std::to_string(bgr.rows) +
                ", the colour camera is " + std::to_string(stream.width) + "x" +
                std::to_string(stream.height));
  }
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

// A chain of /tf_static (and constant /tf) transforms from `from_frame` to `to_frame`:
// returns to_from_from. TF's TransformStamped maps child-frame points into the parent frame
// (parent_from_child).
bool ReadTfChain(BagFile& bag, const std::map<std::string, TopicInfo>& topics,
                 const std::string& from_frame, const std::string& to_frame, Rigid3d* to_from_from,
                 std::string* source) {
  struct Edge {
    geometry_msgs::Transform transform;
    bool constant = true;
  };
  std::map<std::pair<std::string, std::string>, Edge> edges;  // (parent, child)
  std::vector<std::string> used;
  for (const char* tf_topic : {"/tf_static", "/tf"}) {
    const auto it = topics.find(tf_topic);
    if (it == topics.end() ||
        (it->second.datatype != "tf2_msgs/TFMessage" && it->second.datatype != "tf/tfMessage")) {
      continue;
    }
    used.push_back(tf_topic);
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
  auto strip = [](std::string frame) {
    if (!frame.empty() && frame.front() == '/') frame.erase(frame.begin());
    return frame;
  };
  // Breadth-first search over frames; T holds node_from_from.
  std::map<std::string, std::vector<std::pair<std::string, Rigid3d>>> graph;
  std::set<std::string> moving;
  for (const auto& [key, edge] : edges) {
    const std::string parent = strip(key.first), child = strip(key.second);
    if (!edge.constant) {
      moving.insert(parent + " -> " + child);
      continue;
    }
    Rigid3d parent_from_child;
    try {
      parent_from_child = FromTransform(edge.transform);
    } catch (const InputError& error) {
      ThrowAt(bag.name(), "/tf", parent + " -> " + child + ": " + error.what());
    }
    graph[child].push_back({parent, parent_from_child});
    graph[parent].push_back({child, parent_from_child.Inverse()});
  }
  const std::string start = strip(from_frame), goal = strip(to_frame);
  std::map<std::string, Rigid3d> reached{{start, Rigid3d::Identity()}};
  std::queue<std::string> queue;
  queue.push(start);
  while (!queue.empty()) {
    const std::string node = queue.front();
    queue.pop();
    if (node == goal) {
      *to_from_from = reached[node];
      *source = Join(used, " and ");
      return true;
    }
    for (const auto& [next, next_from_node] : graph[node]) {
      if (reached.count(next)) continue;
      reached[next] = next_from_node * reached[node];
      queue.push(next);
    }
  }
  return false;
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

Recording ReadBag(const fs::path& file, const RecordingReaderOptions& options) {
  const std::string name = file.string();
  auto bag = std::make_shared<BagFile>(file);
  const auto topics = ListTopics(*bag);

  // Candidates.
  std::vector<std::string> depth_candidates, color_candidates;
  std::map<std::string, std::string> encodings;
  for (const auto& [topic, info] : topics) {
    if (info.count == 0) continue;
    if (info.datatype != kImageType && info.datatype != kCompressedType) continue;
    CheckMd5(name, info);
    const std::string encoding = FirstEncoding(*bag, info);
    encodings[topic] = encoding;
    const RosImageKind kind = ClassifyRosImageTopic(topic, info.datatype, encoding);
    if (kind == RosImageKind::kDepth) depth_candidates.push_back(topic);
    if (kind == RosImageKind::kColor) color_candidates.push_back(topic);
  }
  // An explicitly named topic need only be an image topic; its encoding is checked on
  // decoding (so an unsupported encoding is reported as such, not as "not a candidate").
  auto allow_explicit = [&](const std::string& requested, std::vector<std::string>* candidates) {
    if (requested.empty() || encodings.count(requested) == 0) return;
    if (std::find(candidates->begin(), candidates->end(), requested) == candidates->end()) {
      candidates->push_back(requested);
    }
  };
  allow_explicit(options.depth_topic, &depth_candidates);
  allow_explicit(options.color_topic, &color_candidates);
  const std::string depth_topic =
      ChooseTopic(depth_candidates, options.depth_topic, "depth", "--depth-topic", name);
  std::vector<std::string> color_choices = color_candidates;
  if (options.color_topic.empty())
    color_choices = PreferColorTopicsFor(depth_topic, color_candidates);
  const std::string color_topic =
      ChooseTopic(color_choices, options.color_topic, "colour", "--color-topic", name);
  if (color_topic == depth_topic) {
    ThrowAt(name, depth_topic, "cannot be both the depth and the colour topic");
  }

  // One clock for both streams: header.stamp, or the bag's receive times when a stream
  // leaves its stamps zero.
  bool depth_zero = false, color_zero = false;
  Stream depth = ReadStream(*bag, topics.at(depth_topic), false, &depth_zero);
  Stream color = ReadStream(*bag, topics.at(color_topic), false, &color_zero);
  const bool receive_time = depth_zero || color_zero;
  if (receive_time) {
    depth = ReadStream(*bag, topics.at(depth_topic), true, &depth_zero);
    color = ReadStream(*bag, topics.at(color_topic), true, &color_zero);
  }

  // Sizes of compressed streams come from their first decoded image.
  for (Stream* stream : {&depth, &color}) {
    if (stream->datatype != kCompressedType || stream->messages.empty()) continue;
    const auto bytes = bag->ReadRaw(stream->messages.front());
    sensor_msgs::CompressedImage image;
    DeserializeInto(bytes, &image);
    const CompressedFormat format = ParseCompressedFormat(image.format);
    std::vector<uint8_t> data(image.data.begin(), image.data.end());
    if (format.compressed_depth && data.size() > 12) data.erase(data.begin(), data.begin() + 12);
    const cv::Mat decoded = Decode(data, cv::IMREAD_UNCHANGED);
    if (decoded.empty()) {
      ThrowAt(name, StampLabel(stream->topic, stream->stamps.front()),
              "compressed image (" + image.format + ") does not decode");
    }
    stream->width = decoded.cols;
    stream->height = decoded.rows;
  }

  // Layout.
  std::string depth_prefix, color_prefix, depth_stream_name, color_stream_name;
  int depth_sensor = 0, color_sensor = 0;
  const bool realsense =
      ParseRealSenseImageTopic(depth_topic, &depth_prefix, &depth_stream_name, &depth_sensor) &&
      ParseRealSenseImageTopic(color_topic, &color_prefix, &color_stream_name, &color_sensor);
  const bool kinect2 = depth_topic.rfind("/kinect2/", 0) == 0;

  // Cameras.
  PinholeCamera override_camera;
  const bool has_override = !options.intrinsics.empty();
  if (has_override) {
    override_camera = ParseIntrinsicsJson(ReadTextFile(options.intrinsics), options.intrinsics);
  }
  std::vector<std::string> lines;
  auto camera_for = [&](const Stream& stream, const std::string& what, std::string* source) {
    if (has_override && override_camera.width == stream.width &&
        override_camera.height == stream.height) {
      *source = options.intrinsics;
      return override_camera;
    }
    const std::string info_topic = CameraInfoTopicFor(stream.topic);
    CameraInfoFields fields;
    if (!ReadCameraInfo(*bag, topics, info_topic, &fields)) {
      ThrowAt(
          name, stream.topic,
          "no CameraInfo for the " + what + " images (looked for " + info_topic + ")" +
              (has_override ? "; --intrinsics is " + std::to_string(override_camera.width) + "x" +
                                  std::to_string(override_camera.height) + ", the images are " +
                                  std::to_string(stream.width) + "x" + std::to_string(stream.height)
                            : std::string("; pass --intrinsics")));
    }
    PinholeCamera camera =
        CameraFromCameraInfo(fields, IsRectifiedImageTopic(stream.topic), name + ": " + info_topic);
    if (camera.width != stream.width || camera.height != stream.height) {
      ThrowAt(name, stream.topic,
              "images are " + std::to_string(stream.width) + "x" + std::to_string(stream.height) +
                  " but " + info_topic + " describes " + std::to_string(camera.width) + "x" +
                  std::to_string(camera.height));
    }
    *source =
        info_topic + " (" +
        (fields.distortion_model.empty() ? std::string("no model") : fields.distortion_model) +
        (IsRectifiedImageTopic(stream.topic) ? ", rectified: P" : "") + ")";
    return camera;
  };
  RecordingMetadata metadata;
  std::string depth_calibration, color_calibration;
  metadata.depth_camera = camera_for(depth, "depth", &depth_calibration);
  metadata.color_camera = camera_for(color, "colour", &color_calibration);

  // color_from_depth.
  std::string extrinsic_source;
  const std::string depth_name_lower = Lower(depth_topic);
  if (realsense) {
    Rigid3d depth_from_pin, color_from_pin;
    std::string depth_group, color_group, depth_tf, color_tf;
    const bool has_depth = ReadRealSenseExtrinsic(*bag, topics, depth_prefix, &depth_from_pin,
                                                  &depth_group, &depth_tf);
    const bool has_color = ReadRealSenseExtrinsic(*bag, topics, color_prefix, &color_from_pin,
                                                  &color_group, &color_tf);
    if (!has_depth || !has_color) {
      ThrowAt(name, has_depth ? color_topic : depth_topic,
              "no stream extrinsic (" + (has_depth ? color_prefix : depth_prefix) +
                  "/tf/<group>) in this RealSense bag: the depth-to-colour transform is unknown");
    }
    if (depth_group != color_group) {
      ThrowAt(name, color_tf,
              "depth and colour extrinsics belong to different groups (" + depth_tf + ", " +
                  color_tf + "): no transform between them");
    }
    metadata.color_from_depth = color_from_pin * depth_from_pin.Inverse();
    extrinsic_source = color_tf + " and " + depth_tf + " (librealsense stream extrinsics)";
  } else if (depth_name_lower.find("depth_registered") != std::string::npos ||
             depth_name_lower.find("aligned_depth_to_color") != std::string::npos) {
    metadata.color_from_depth = Rigid3d::Identity();
    extrinsic_source = "identity (depth registered to colour: " + depth_topic + ")";
  } else if (!depth.frame_id.empty() && depth.frame_id == color.frame_id) {
    metadata.color_from_depth = Rigid3d::Identity();
    extrinsic_source = "identity (both in frame " + depth.frame_id + ")";
  } else {
    Rigid3d color_from_depth;
    std::string tf_source;
    if (!depth.frame_id.empty() && !color.frame_id.empty() &&
        ReadTfChain(*bag, topics, depth.frame_id, color.frame_id, &color_from_depth, &tf_source)) {
      metadata.color_from_depth = color_from_depth;
      extrinsic_source = tf_source + " (" + depth.frame_id + " -> " + color.frame_id + ")";
    } else {
      std::string hint = "; use a registered pair";
      if (kinect2) {
        hint +=
            " (e.g. --depth-topic /kinect2/qhd/image_depth_rect --color-topic "
            "/kinect2/qhd/image_color_rect), or record with kinect2_bridge's publish_tf";
      } else {
        hint += " (a depth_registered / aligned_depth_to_color topic with its colour topic)";
      }
      ThrowAt(name, depth_topic,
              "depth (frame '" + depth.frame_id + "') and colour " + color_topic + " (frame '" +
                  color.frame_id + "') are different cameras and the bag holds no transform " +
                  "between them (/tf_static, /tf)" + hint);
    }
  }

  // Depth units.
  DepthDecodeParams params;
  std::string units_source = "millimetres (the ROS convention for 16UC1 depth)";
  const bool float_depth =
      depth.encoding == "32FC1" || (depth.datatype == kCompressedType &&
                                    ParseCompressedFormat(depth.encoding).encoding == "32FC1");
  if (float_depth) units_source = "metres (32FC1)";
  if (options.depth_scale > 0.0) {
    params.unit_m = 1.0 / options.depth_scale;
    units_source = "--depth-scale " + std::to_string(options.depth_scale) + " units per metre";
  } else if (realsense && !float_depth) {
    float per_message = 0.0f;
    for (size_t i = 0; i < depth.depth_units.size(); ++i) {
      const float units = depth.depth_units[i];
      if (units <= 0.0f) continue;
      if (per_message > 0.0f && units != per_message) {
        ThrowAt(name, StampLabel(depth_topic, depth.stamps[i]),
                "depth units change during the recording (" + std::to_string(per_message) + " -> " +
                    std::to_string(units) + " m)");
      }
      per_message = units;
    }
    std::string option_topic;
    if (per_message > 0.0f) {
      params.unit_m = per_message;
      units_source = "the depth messages' depth_units (librealsense)";
    } else if (const double option =
                   ReadRealSenseDepthUnitsOption(*bag, topics, depth_sensor, &option_topic);
               option > 0.0) {
      params.unit_m = option;
      units_source = option_topic;
    } else {
      units_source = "millimetres (no Depth Units option in the bag)";
    }
  }
  metadata.depth_unit_m = params.unit_m;
  if (float_depth && options.depth_scale <= 0.0) metadata.depth_unit_m = 0.001;

  // Sensor name.
  if (!options.sensor.empty()) {
    metadata.sensor = options.sensor;
  } else if (realsense) {
    const std::string device = ReadRealSenseDeviceName(*bag, topics);
    metadata.sensor = device.empty() ? "Intel RealSense" : device;
  } else if (kinect2) {
    metadata.sensor = "Kinect v2 (iai_kinect2)";
  } else {
    metadata.sensor = "ROS bag";
  }

  // Frames: depth is the timeline.
  const auto pairs = AssociateByTime(depth.stamps, color.stamps, options.max_dt_s);
  if (pairs.empty()) {
    THROW_INPUT_ERROR << name << ": no message of " << depth_topic << " has a message of "
                      << color_topic << " within " << options.max_dt_s * 1000.0
                      << " ms (raise --max-dt if the streams are further apart)";
  }
  std::vector<FrameEntry> frames;
  frames.reserve(pairs.size());
  for (size_t i = 0; i < pairs.size(); ++i) {
    FrameEntry entry;
    entry.index = static_cast<long long>(i);
    entry.timestamp_s = depth.stamps[pairs[i].first];
    entry.depth = StampLabel(depth_topic, depth.stamps[pairs[i].first]);
    entry.color = StampLabel(color_topic, color.stamps[pairs[i].second]);
    frames.push_back(std::move(entry));
  }

  auto stream_line = [](const char* what, const Stream& stream) {
    return std::string(what) + ": " + stream.topic + " (" + stream.datatype + ", " +
           stream.encoding + ", " + std::to_string(stream.width) + "x" +
           std::to_string(stream.height) + ", " + std::to_string(stream.messages.size()) +
           " messages)";
  };
  lines.push_back(std::string("layout: ") + (realsense ? "librealsense rosbag"
                                             : kinect2 ? "iai_kinect2"
                                                       : "ROS topics"));
  lines.push_back(stream_line("depth", depth));
  lines.push_back(stream_line("colour", color));
  lines.push_back("calibration: depth " + depth_calibration + ": " +
                  DescribeCamera(metadata.depth_camera));
  lines.push_back("calibration: colour " + color_calibration + ": " +
                  DescribeCamera(metadata.color_camera));
  lines.push_back("color_from_depth: " + extrinsic_source);
  lines.push_back("depth units: " + std::to_string(params.unit_m) + " m (" + units_source + ")");
  lines.push_back(std::string("timestamps: ") +
                  (receive_time ? "bag receive times (header.stamp is zero)" : "header.stamp") +
                  "; " + std::to_string(pairs.size()) + " of " +
                  std::to_string(depth.messages.size()) + " depth messages paired within " +
                  std::to_string(options.max_dt_s * 1000.0) + " ms");

  auto source = std::make_shared<RosbagFrameSource>(bag, std::move(depth), std::move(color), pairs,
                                                    params, lines);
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
