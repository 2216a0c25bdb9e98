// Bags written here with rosbag's own writer, in the layouts of librealsense's recorder and
// iai_kinect2, read back through ReadRosbagRecording.

#include "pairdepth/io/rosbag_reader.h"

#include <geometry_msgs/Transform.h>
#include <geometry_msgs/TransformStamped.h>
#include <gtest/gtest.h>
#include <rosbag/bag.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/CompressedImage.h>
#include <sensor_msgs/Image.h>
#include <std_msgs/Float32.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <thread>

#include "pairdepth/io/image_io.h"
#include "pairdepth/util/testing.h"

// librealsense's newer Image: the standard definition with a float32 depth_units appended
// after the data (ros_writer.cpp); written here the same way to test that path.
struct RealSenseImage {
  sensor_msgs::Image image;
  float depth_units = 0.0f;
};
namespace ros {
namespace message_traits {
template <>
struct MD5Sum<RealSenseImage> {
  static const char* value() { return MD5Sum<sensor_msgs::Image>::value(); }
  static const char* value(const RealSenseImage&) { return value(); }
};
template <>
struct DataType<RealSenseImage> {
  static const char* value() { return "sensor_msgs/Image"; }
  static const char* value(const RealSenseImage&) { return value(); }
};
template <>
struct Definition<RealSenseImage> {
  static const char* value() { return Definition<sensor_msgs::Image>::value(); }
  static const char* value(const RealSenseImage&) { return value(); }
};
}  // namespace message_traits
namespace serialization {
template <>
struct Serializer<RealSenseImage> {
  template <typename Stream>
  inline static void write(Stream& stream, const RealSenseImage& m) {
    serialize(stream, m.image);
    serialize(stream, m.depth_units);
  }
  inline static uint32_t serializedLength(const RealSenseImage& m) {
    return serializationLength(m.image) + 4;
  }
};
}  // namespace serialization
}  // namespace ros

// tf2_msgs/TFMessage (its headers are not packaged in Debian): an array of
// geometry_msgs/TransformStamped.
struct TfMessage {
  std::vector<geometry_msgs::TransformStamped> transforms;
};
namespace ros {
namespace message_traits {
template <>
struct MD5Sum<TfMessage> {
  static const char* value() { return "94810edda583a504dfda3829e70d7eec"; }
  static const char* value(const TfMessage&) { return value(); }
};
template <>
struct DataType<TfMessage> {
  static const char* value() { return "tf2_msgs/TFMessage"; }
  static const char* value(const TfMessage&) { return value(); }
};
template <>
struct Definition<TfMessage> {
  static const char* value() { return "geometry_msgs/TransformStamped[] transforms\n"; }
  static const char* value(const TfMessage&) { return value(); }
};
}  // namespace message_traits
namespace serialization {
template <>
struct Serializer<TfMessage> {
  template <typename Stream>
  inline static void write(Stream& stream, const TfMessage& m) {
    serialize(stream, m.transforms);
  }
  inline static uint32_t serializedLength(const TfMessage& m) {
    return serializationLength(m.transforms);
  }
};
}  // namespace serialization
}  // namespace ros

namespace pairdepth {
namespace {

namespace fs = std::filesystem;

constexpr double kT0 = 1700000000.25;

sensor_msgs::Image MakeImage(const cv::Mat& mat, const std::string& encoding, double t,
                             const std::string& frame_id, uint32_t padding = 0) {
  sensor_msgs::Image msg;
  msg.header.stamp = ros::Time(t);
  msg.header.frame_id = frame_id;
  msg.height = static_cast<uint32_t>(mat.rows);
  msg.width = static_cast<uint32_t>(mat.cols);
  msg.encoding = encoding;
  msg.is_bigendian = 0;
  const size_t row = static_cast<size_t>(mat.cols) * mat.elemSize();
  msg.step = static_cast<uint32_t>(row + padding);
  msg.data.assign(static_cast<size_t>(msg.step) * mat.rows, 0xAB);  // padding bytes: junk
  for (int y = 0; y < mat.rows; ++y) {
    std::memcpy(msg.data.data() + static_cast<size_t>(y) * msg.step, mat.ptr(y), row);
  }
  return msg;
}

sensor_msgs::CompressedImage MakeCompressed(const std::vector<uint8_t>& data,
                                            const std::string& format, double t,
                                            const std::string& frame_id) {
  sensor_msgs::CompressedImage msg;
  msg.header.stamp = ros::Time(t);
  msg.header.frame_id = frame_id;
  msg.format = format;
  msg.data = data;
  return msg;
}

std::vector<uint8_t> Encode(const std::string& ext, const cv::Mat& image,
                            const std::vector<int>& params = {}) {
  std::vector<uint8_t> out;
  EXPECT_TRUE(cv::imencode(ext, image, out, params));
  return out;
}

sensor_msgs::CameraInfo MakeInfo(const PinholeCamera& camera, const std::string& model,
                                 const std::vector<double>& d, bool k_only = false) {
  sensor_msgs::CameraInfo info;
  info.header.stamp = ros::TIME_MIN;
  info.width = static_cast<uint32_t>(camera.width);
  info.height = static_cast<uint32_t>(camera.height);
  info.distortion_model = model;
  info.D = d;
  info.K = {camera.fx, 0, camera.cx, 0, camera.fy, camera.cy, 0, 0, 1};
  if (!k_only) {
    info.R = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    info.P = {camera.fx, 0, camera.cx, 0, 0, camera.fy, camera.cy, 0, 0, 0, 1, 0};
  }
  return info;
}

PinholeCamera Camera(int w, int h, double fx, double fy, double cx, double cy,
                     std::vector<double> d = {}) {
  PinholeCamera camera = PinholeCamera::FromIntrinsics(w, h, fx, fy, cx, cy);
  for (size_t i = 0; i < d.size(); ++i) camera.distortion[i] = d[i];
  return camera;
}

cv::Mat RandomDepth(int w, int h, int seed, int max_value = 9000) {
  cv::Mat depth(h, w, CV_16UC1);
  cv::RNG rng(seed);
  rng.fill(depth, cv::RNG::UNIFORM, 0, max_value);
  for (int i = 0; i < 20; ++i) depth.at<uint16_t>(rng.uniform(0, h), rng.uniform(0, w)) = 0;
  return depth;
}

cv::Mat RandomColor(int w, int h, int seed) {
  cv::Mat color(h, w, CV_8UC3);
  cv::RNG(seed).fill(color, cv::RNG::UNIFORM, 0, 256);
  return color;
}

// Smooth colours, so that JPEG keeps them within a few levels.
cv::Mat SmoothColor(int w, int h, int seed) {
  cv::Mat color(h, w, CV_8UC3);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      color.at<cv::Vec3b>(y, x) =
          cv::Vec3b(static_cast<uchar>(x * 2 + seed), static_cast<uchar>(y * 3 + 2 * seed),
                    static_cast<uchar>(x + y + 10));
    }
  }
  return color;
}

bool SameMat(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) return false;
  for (int y = 0; y < a.rows; ++y) {
    if (std::memcmp(a.ptr(y), b.ptr(y), a.cols * a.elemSize()) != 0) return false;
  }
  return true;
}

cv::Mat Meters(const cv::Mat& units, double unit_m) {
  cv::Mat out;
  units.convertTo(out, CV_32F, unit_m);
  return out;
}

RecordingReaderOptions Options(const std::string& depth_topic = "",
                               const std::string& color_topic = "") {
  RecordingReaderOptions options;
  options.format = "rosbag";
  options.depth_topic = depth_topic;
  options.color_topic = color_topic;
  return options;
}

// ---- RealSense layout (librealsense's recorder) ----

const PinholeCamera kRsDepthCamera =
    Camera(64, 48, 61.5, 61.25, 31.75, 24.5, {0.0, 0.0, 0.0, 0.0, 0.0});
const PinholeCamera kRsColorCamera =
    Camera(80, 60, 70.25, 70.5, 40.25, 29.75, {0.11, -0.23, 0.0012, -0.0007, 0.05});
const std::vector<double> kRsColorD = {0.11, -0.23, 0.0012, -0.0007, 0.05};

Rigid3d RsColorFromDepth() {
  return Rigid3d(
      Eigen::Quaterniond(Eigen::AngleAxisd(0.01, Eigen::Vector3d(0.3, 1.0, 0.1).normalized())),
      Eigen::Vector3d(0.0148, 0.0002, -0.0004));
}

geometry_msgs::Transform ToTransform(const Rigid3d& t) {
  geometry_msgs::Transform out;
  out.translation.x = t.translation.x();
  out.translation.y = t.translation.y();
  out.translation.z = t.translation.z();
  out.rotation.x = t.rotation.x();
  out.rotation.y = t.rotation.y();
  out.rotation.z = t.rotation.z();
  out.rotation.w = t.rotation.w();
  return out;
}

struct RsBagContent {
  std::vector<cv::Mat> depth;  // uint16
  std::vector<cv::Mat> color;  // BGR
  std::vector<double> depth_t, color_t;
};

// `units_option` > 0: the "Depth Units" option topic; `units_per_message` > 0: the newer
// per-message depth_units. `depth_override` replaces the random depth (real data).
RsBagContent WriteRealSenseBag(const fs::path& path, int n, float units_option,
                               float units_per_message = 0.0f,
                               const cv::Mat& depth_override = cv::Mat()) {
  RsBagContent content;
  rosbag::Bag bag;
  bag.open(path.string(), rosbag::bagmode::Write);
  const std::string depth_prefix = "/device_0/sensor_0/Depth_0";
  const std::string color_prefix = "/device_0/sensor_1/Color_0";
  PinholeCamera depth_camera = kRsDepthCamera;
  if (!depth_override.empty()) {
    depth_camera = Camera(depth_override.cols, depth_override.rows, 460.0, 460.0,
                          depth_override.cols / 2.0, depth_override.rows / 2.0);
  }
  bag.write(depth_prefix + "/info/camera_info", ros::TIME_MIN,
            MakeInfo(depth_camera, "Brown Conrady", {0, 0, 0, 0, 0}, true));
  bag.write(color_prefix + "/info/camera_info", ros::TIME_MIN,
            MakeInfo(kRsColorCamera, "Brown Conrady", kRsColorD, true));
  // Extrinsics from the group's pin stream (depth): identity for depth itself.
  bag.write(depth_prefix + "/tf/0", ros::TIME_MIN, ToTransform(Rigid3d::Identity()));
  bag.write(color_prefix + "/tf/0", ros::TIME_MIN, ToTransform(RsColorFromDepth()));
  if (units_option > 0.0f) {
    std_msgs::Float32 units;
    units.data = units_option;
    bag.write("/device_0/sensor_0/option/Depth Units/value", ros::TIME_MIN, units);
  }
  for (int i = 0; i < n; ++i) {
    const double td = kT0 + i / 30.0;
    const double tc = td + 0.004;
    cv::Mat depth = depth_override.empty() ? RandomDepth(depth_camera.width, depth_camera.height, i)
                                           : depth_override;
    cv::Mat color = RandomColor(kRsColorCamera.width, kRsColorCamera.height, 100 + i);
    cv::Mat rgb;
    cv::cvtColor(color, rgb, cv::COLOR_BGR2RGB);
    // librealsense: Z16 as mono16, header.frame_id "1" (its file version marker).
    sensor_msgs::Image depth_msg = MakeImage(depth, "mono16", td, "1");
    if (units_per_message > 0.0f) {
      RealSenseImage rs{depth_msg, units_per_message};
      bag.write(depth_prefix + "/image/data", ros::Time(td), rs);
    } else {
      bag.write(depth_prefix + "/image/data", ros::Time(td), depth_msg);
    }
    bag.write(color_prefix + "/image/data", ros::Time(tc), MakeImage(rgb, "rgb8", tc, "1", 4));
    content.depth.push_back(depth);
    content.color.push_back(color);
    content.depth_t.push_back(ros::Time(td).toSec());
    content.color_t.push_back(ros::Time(tc).toSec());
  }
  bag.close();
  return content;
}

TEST(RosbagReader, RealSenseLayoutReadsFramesCalibrationAndExtrinsic) {
  ScopedTempDir dir;
  const fs::path path = dir / "d415.bag";
  const RsBagContent content = WriteRealSenseBag(path, 5, 0.0001f);
  const Recording recording = ReadRosbagRecording(path, Options());
  EXPECT_FALSE(recording.HasFrameFiles());
  EXPECT_EQ(recording.source_format(), "rosbag");
  ASSERT_EQ(recording.NumFrames(), 5u);
  const auto& metadata = recording.metadata();
  EXPECT_EQ(metadata.depth_camera, kRsDepthCamera);
  EXPECT_EQ(metadata.color_camera, kRsColorCamera);
  EXPECT_EQ(metadata.color_camera.distortion_model, DistortionModel::kBrownConrady);
  const Rigid3d expected = RsColorFromDepth();
  EXPECT_LT(metadata.color_from_depth.rotation.angularDistance(expected.rotation), 1e-12);
  EXPECT_LT((metadata.color_from_depth.translation - expected.translation).norm(), 1e-12);
  const double unit = static_cast<double>(0.0001f);
  EXPECT_DOUBLE_EQ(metadata.depth_unit_m, unit);
  EXPECT_EQ(metadata.sensor, "Intel RealSense");
  for (size_t i = 0; i < 5; ++i) {
    EXPECT_DOUBLE_EQ(recording.frames()[i].timestamp_s, content.depth_t[i]);
    const cv::Mat depth_m = recording.ReadDepthMeters(i);
    EXPECT_TRUE(SameMat(depth_m, Meters(content.depth[i], unit))) << i;
    EXPECT_TRUE(SameMat(DepthMetersToUnits(depth_m, unit), content.depth[i])) << i;
    EXPECT_TRUE(SameMat(recording.ReadColor(i), content.color[i])) << i;
  }
  EXPECT_TRUE(Contains(recording.frames()[0].depth, "/device_0/sensor_0/Depth_0/image/data@"));
  const auto lines = recording.frame_source()->Describe();
  std::string all;
  for (const auto& line : lines) all += line + "\n";
  EXPECT_TRUE(Contains(all, "librealsense")) << all;
  EXPECT_TRUE(Contains(all, "/device_0/sensor_1/Color_0/tf/0")) << all;
  EXPECT_TRUE(Contains(all, "Depth Units")) << all;
}

TEST(RosbagReader, RealSensePerMessageDepthUnitsWinOverTheOption) {
  ScopedTempDir dir;
  const fs::path path = dir / "d405.bag";
  const RsBagContent content = WriteRealSenseBag(path, 3, 0.001f, 0.0001f);
  const Recording recording = ReadRosbagRecording(path, Options());
  const double unit = static_cast<double>(0.0001f);
  EXPECT_DOUBLE_EQ(recording.metadata().depth_unit_m, unit);
  EXPECT_TRUE(SameMat(recording.ReadDepthMeters(1), Meters(content.depth[1], unit)));
}

TEST(RosbagReader, RealSenseWithoutUnitsIsMillimetresAndDepthScaleOverrides) {
  ScopedTempDir dir;
  const fs::path path = dir / "plain.bag";
  const RsBagContent content = WriteRealSenseBag(path, 2, 0.0f);
  const Recording mm = ReadRosbagRecording(path, Options());
  EXPECT_DOUBLE_EQ(mm.metadata().depth_unit_m, 0.001);
  EXPECT_TRUE(SameMat(mm.ReadDepthMeters(0), Meters(content.depth[0], 0.001)));
  RecordingReaderOptions options = Options();
  options.depth_scale = 5000.0;
  const Recording scaled = ReadRosbagRecording(path, options);
  EXPECT_TRUE(SameMat(scaled.ReadDepthMeters(0), Meters(content.depth[0], 1.0 / 5000.0)));
}

TEST(RosbagReader, ReadsFromSeveralThreadsAtOnce) {
  ScopedTempDir dir;
  const fs::path path = dir / "threads.bag";
  const RsBagContent content = WriteRealSenseBag(path, 8, 0.001f);
  const Recording recording = ReadRosbagRecording(path, Options());
  std::vector<int> failures(4, 0);
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      for (int round = 0; round < 3; ++round) {
        for (size_t i = 0; i < recording.NumFrames(); ++i) {
          const size_t k = (i + static_cast<size_t>(t)) % recording.NumFrames();
          if (!SameMat(recording.ReadDepthMeters(k), Meters(content.depth[k], 0.001f)) ||
              !SameMat(recording.ReadColor(k), content.color[k])) {
            ++failures[t];
          }
        }
      }
    });
  }
  for (auto& thread : threads) thread.join();
  for (int f : failures) EXPECT_EQ(f, 0);
}

TEST(RosbagReader, RealD415DepthRoundTripsByteForByte) {
  PAIRDEPTH_TEST_DATA_OR_SKIP(png, "realsense_d415/0_M11_depth_0.png");
  const cv::Mat depth = ReadDepthPng16(png);
  ScopedTempDir dir;
  const fs::path path = dir / "real.bag";
  WriteRealSenseBag(path, 2, 0.001f, 0.0f, depth);
  const Recording recording = ReadRosbagRecording(path, Options());
  EXPECT_TRUE(SameMat(DepthMetersToUnits(recording.ReadDepthMeters(0), 0.001), depth));
  EXPECT_TRUE(SameMat(recording.ReadDepthMeters(1), Meters(depth, 0.001)));
}

// ---- iai_kinect2 layout ----

const PinholeCamera kQhdCamera = Camera(96, 54, 52.5, 52.75, 47.75, 27.25);
const std::vector<double> kQhdD = {0.08, -0.1, 0.001, 0.002, 0.03};
const PinholeCamera kSdCamera = Camera(64, 53, 36.5, 36.5, 32.25, 26.5);

struct KinectContent {
  std::vector<cv::Mat> depth, color;
  std::vector<double> t;
};

KinectContent WriteKinectBag(const fs::path& path, int n, bool compressed) {
  KinectContent content;
  rosbag::Bag bag;
  bag.open(path.string(), rosbag::bagmode::Write);
  const std::string rgb = "kinect2_rgb_optical_frame", ir = "kinect2_ir_optical_frame";
  for (int i = 0; i < n; ++i) {
    const double t = kT0 + i / 30.0;
    const ros::Time time(t);
    // qhd: depth registered to the qhd colour; camera_info with P = K (rect: no distortion).
    sensor_msgs::CameraInfo qhd = MakeInfo(kQhdCamera, "plumb_bob", kQhdD);
    qhd.header.stamp = time;
    qhd.header.frame_id = rgb;
    bag.write("/kinect2/qhd/camera_info", time, qhd);
    sensor_msgs::CameraInfo sd = MakeInfo(kSdCamera, "plumb_bob", {0.09, -0.27, 0, 0, 0.09});
    sd.header.stamp = time;
    sd.header.frame_id = ir;
    bag.write("/kinect2/sd/camera_info", time, sd);
    const cv::Mat depth = RandomDepth(kQhdCamera.width, kQhdCamera.height, 7 + i);
    const cv::Mat color = compressed ? SmoothColor(kQhdCamera.width, kQhdCamera.height, i)
                                     : RandomColor(kQhdCamera.width, kQhdCamera.height, 50 + i);
    if (compressed) {
      bag.write("/kinect2/qhd/image_depth_rect/compressed", time,
                MakeCompressed(Encode(".png", depth), "16UC1; png compressed", t, rgb));
      bag.write("/kinect2/qhd/image_color_rect/compressed", time,
                MakeCompressed(Encode(".jpg", color, {cv::IMWRITE_JPEG_QUALITY, 95}),
                               "bgr8; jpeg compressed bgr8", t, rgb));
    } else {
      bag.write("/kinect2/qhd/image_depth_rect", time, MakeImage(depth, "16UC1", t, rgb));
      bag.write("/kinect2/qhd/image_color_rect", time, MakeImage(color, "bgr8", t, rgb));
      bag.write(
          "/kinect2/hd/image_color", time,
          MakeImage(RandomColor(kQhdCamera.width * 2, kQhdCamera.height * 2, i), "bgr8", t, rgb));
      bag.write("/kinect2/sd/image_depth_rect", time,
                MakeImage(RandomDepth(kSdCamera.width, kSdCamera.height, i), "16UC1", t, ir));
      bag.write("/kinect2/sd/image_ir_rect", time,
                MakeImage(RandomDepth(kSdCamera.width, kSdCamera.height, i), "16UC1", t, ir));
      bag.write("/kinect2/qhd/image_mono_rect", time,
                MakeImage(cv::Mat(kQhdCamera.height, kQhdCamera.width, CV_8UC1, cv::Scalar(9)),
                          "8UC1", t, rgb));
    }
    content.depth.push_back(depth);
    content.color.push_back(color);
    content.t.push_back(time.toSec());
  }
  bag.close();
  return content;
}

TEST(RosbagReader, Kinect2SeveralDepthTopicsAreListed) {
  ScopedTempDir dir;
  const fs::path path = dir / "kinect2.bag";
  WriteKinectBag(path, 3, false);
  const std::string message = InputErrorMessage([&] { ReadRosbagRecording(path, Options()); });
  EXPECT_TRUE(Contains(message, path.string())) << message;
  EXPECT_TRUE(Contains(message, "/kinect2/qhd/image_depth_rect")) << message;
  EXPECT_TRUE(Contains(message, "/kinect2/sd/image_depth_rect")) << message;
  EXPECT_FALSE(Contains(message, "image_ir")) << message;
  EXPECT_TRUE(Contains(message, "--depth-topic")) << message;
}

TEST(RosbagReader, Kinect2QhdRegisteredPair) {
  ScopedTempDir dir;
  const fs::path path = dir / "kinect2.bag";
  const KinectContent content = WriteKinectBag(path, 4, false);
  const Recording recording = ReadRosbagRecording(path, Options("/kinect2/qhd/image_depth_rect"));
  ASSERT_EQ(recording.NumFrames(), 4u);
  const auto& metadata = recording.metadata();
  // Rectified topics: P, no distortion; both streams share it.
  EXPECT_EQ(metadata.depth_camera, kQhdCamera);
  EXPECT_EQ(metadata.color_camera, kQhdCamera);
  EXPECT_TRUE(metadata.IsRegistered());
  EXPECT_EQ(metadata.sensor, "Kinect v2 (iai_kinect2)");
  EXPECT_TRUE(Contains(recording.frames()[0].color, "/kinect2/qhd/image_color_rect@"));
  for (size_t i = 0; i < 4; ++i) {
    EXPECT_DOUBLE_EQ(recording.frames()[i].timestamp_s, content.t[i]);
    EXPECT_TRUE(SameMat(recording.ReadDepthMeters(i), Meters(content.depth[i], 0.001)));
    EXPECT_TRUE(SameMat(recording.ReadColor(i), content.color[i]));
  }
}

TEST(RosbagReader, Kinect2UnregisteredPairWithoutTfIsRefused) {
  ScopedTempDir dir;
  const fs::path path = dir / "kinect2.bag";
  WriteKinectBag(path, 2, false);
  // sd depth has no colour in its namespace: the colour choice is ambiguous.
  const std::string ambiguous = InputErrorMessage(
      [&] { ReadRosbagRecording(path, Options("/kinect2/sd/image_depth_rect")); });
  EXPECT_TRUE(Contains(ambiguous, "--color-topic")) << ambiguous;
  const std::string message = InputErrorMessage([&] {
    ReadRosbagRecording(path,
                        Options("/kinect2/sd/image_depth_rect", "/kinect2/qhd/image_color_rect"));
  });
  EXPECT_TRUE(Contains(message, "different cameras")) << message;
  EXPECT_TRUE(Contains(message, "/kinect2/qhd/image_depth_rect")) << message;
}

TEST(RosbagReader, Kinect2UnregisteredPairUsesTf) {
  ScopedTempDir dir;
  const fs::path path = dir / "kinect2tf.bag";
  WriteKinectBag(path, 2, false);
  const Rigid3d rgb_from_ir = RsColorFromDepth();
  {
    rosbag::Bag bag;
    bag.open(path.string(), rosbag::bagmode::Append);
    for (int i = 0; i < 3; ++i) {
      TfMessage message;
      geometry_msgs::TransformStamped link;
      link.header.stamp = ros::Time(kT0 + i);
      link.header.frame_id = "kinect2_link";
      link.child_frame_id = "kinect2_rgb_optical_frame";
      link.transform = ToTransform(Rigid3d::Identity());
      geometry_msgs::TransformStamped ir = link;
      ir.header.frame_id = "kinect2_rgb_optical_frame";
      ir.child_frame_id = "kinect2_ir_optical_frame";
      ir.transform = ToTransform(rgb_from_ir);
      message.transforms = {link, ir};
      bag.write("/tf", ros::Time(kT0 + i), message);
    }
    bag.close();
  }
  const Recording recording = ReadRosbagRecording(
      path, Options("/kinect2/sd/image_depth_rect", "/kinect2/qhd/image_color_rect"));
  const Rigid3d& color_from_depth = recording.metadata().color_from_depth;
  EXPECT_LT(color_from_depth.rotation.angularDistance(rgb_from_ir.rotation), 1e-12);
  EXPECT_LT((color_from_depth.translation - rgb_from_ir.translation).norm(), 1e-12);
  EXPECT_EQ(recording.metadata().depth_camera, kSdCamera);
  EXPECT_EQ(recording.metadata().color_camera, kQhdCamera);
}

TEST(RosbagReader, Kinect2CompressedTopics) {
  ScopedTempDir dir;
  const fs::path path = dir / "kinect2c.bag";
  const KinectContent content = WriteKinectBag(path, 3, true);
  const Recording recording = ReadRosbagRecording(path, Options());
  ASSERT_EQ(recording.NumFrames(), 3u);
  EXPECT_EQ(recording.metadata().depth_camera, kQhdCamera);
  for (size_t i = 0; i < 3; ++i) {
    EXPECT_TRUE(SameMat(recording.ReadDepthMeters(i), Meters(content.depth[i], 0.001)));
    const cv::Mat color = recording.ReadColor(i);
    // Exactly what the JPEG decodes to, and within JPEG's tolerance of what was encoded.
    const cv::Mat decoded = cv::imdecode(
        Encode(".jpg", content.color[i], {cv::IMWRITE_JPEG_QUALITY, 95}), cv::IMREAD_COLOR);
    EXPECT_TRUE(SameMat(color, decoded));
    cv::Mat diff;
    cv::absdiff(color, content.color[i], diff);
    double max_diff = 0.0;
    cv::minMaxLoc(diff.reshape(1), nullptr, &max_diff);
    EXPECT_LT(cv::mean(diff)[0], 1.5);
    EXPECT_LE(max_diff, 12.0);
  }
}

// ---- Generic ROS topics ----

const PinholeCamera kColorRational =
    Camera(40, 30, 35.5, 35.25, 19.75, 15.25, {0.2, -0.1, 0.001, -0.002, 0.01, 0.15, -0.05, 0.02});
const std::vector<double> kRationalD = {0.2, -0.1, 0.001, -0.002, 0.01, 0.15, -0.05, 0.02};

TEST(RosbagReader, FloatDepthRationalColourSameFrame) {
  ScopedTempDir dir;
  const fs::path path = dir / "generic.bag";
  cv::Mat depth(30, 40, CV_32FC1);
  cv::RNG(3).fill(depth, cv::RNG::UNIFORM, 0.3, 4.0);
  depth.at<float>(1, 2) = std::numeric_limits<float>::quiet_NaN();
  depth.at<float>(3, 4) = std::numeric_limits<float>::infinity();
  depth.at<float>(5, 6) = -1.0f;
  const cv::Mat mono(30, 40, CV_8UC1, cv::Scalar(77));
  {
    rosbag::Bag bag;
    bag.open(path.string(), rosbag::bagmode::Write);
    for (int i = 0; i < 3; ++i) {
      const double t = kT0 + i * 0.1;
      bag.write("/camera/depth/camera_info", ros::Time(t),
                MakeInfo(kColorRational, "plumb_bob", {0, 0, 0, 0, 0}));
      bag.write("/camera/color/camera_info", ros::Time(t),
                MakeInfo(kColorRational, "rational_polynomial", kRationalD));
      bag.write("/camera/depth/image_raw", ros::Time(t), MakeImage(depth, "32FC1", t, "cam"));
      bag.write("/camera/color/image_raw", ros::Time(t), MakeImage(mono, "mono8", t + 0.01, "cam"));
    }
    bag.close();
  }
  const Recording recording = ReadRosbagRecording(path, Options());
  ASSERT_EQ(recording.NumFrames(), 3u);
  EXPECT_EQ(recording.metadata().color_camera, kColorRational);
  EXPECT_TRUE(recording.metadata().color_camera.IsRational());
  const cv::Mat read = recording.ReadDepthMeters(0);
  EXPECT_EQ(read.at<float>(1, 2), 0.0f);
  EXPECT_EQ(read.at<float>(3, 4), 0.0f);
  EXPECT_EQ(read.at<float>(5, 6), 0.0f);
  EXPECT_EQ(read.at<float>(10, 10), depth.at<float>(10, 10));
  const cv::Mat color = recording.ReadColor(0);
  EXPECT_EQ(color.at<cv::Vec3b>(2, 2), cv::Vec3b(77, 77, 77));
  EXPECT_TRUE(Contains(recording.frame_source()->Describe()[5], "identity"))
      << recording.frame_source()->Describe()[5];
}

// compressed_depth_image_transport's layout: 12-byte ConfigHeader, then the PNG.
std::vector<uint8_t> CompressedDepthData(const cv::Mat& png_content, float a, float b) {
  std::vector<uint8_t> data(12, 0);
  const int32_t format = 0;  // INV_DEPTH
  std::memcpy(data.data(), &format, 4);
  std::memcpy(data.data() + 4, &a, 4);
  std::memcpy(data.data() + 8, &b, 4);
  const auto png = Encode(".png", png_content);
  data.insert(data.end(), png.begin(), png.end());
  return data;
}

TEST(RosbagReader, CompressedDepthTransport16And32Bit) {
  const cv::Mat units = RandomDepth(32, 24, 5);
  cv::Mat inverse(24, 32, CV_16UC1);
  cv::RNG(8).fill(inverse, cv::RNG::UNIFORM, 1000, 60000);
  inverse.at<uint16_t>(0, 0) = 0;
  const float a = 123.25f, b = 0.75f;
  const cv::Mat color = RandomColor(32, 24, 9);
  cv::Mat uyvy(24, 32, CV_8UC2);
  cv::RNG(10).fill(uyvy, cv::RNG::UNIFORM, 0, 256);
  cv::Mat bgra;
  cv::cvtColor(color, bgra, cv::COLOR_BGR2BGRA);
  const PinholeCamera camera = Camera(32, 24, 30, 30, 15.5, 11.5);
  for (const bool is_float : {false, true}) {
    ScopedTempDir dir;
    const fs::path path = dir / "cd.bag";
    {
      rosbag::Bag bag;
      bag.open(path.string(), rosbag::bagmode::Write);
      for (int i = 0; i < 2; ++i) {
        const double t = kT0 + i * 0.1;
        bag.write("/cam/depth_registered/camera_info", ros::Time(t),
                  MakeInfo(camera, "plumb_bob", {}));
        bag.write("/cam/rgb/camera_info", ros::Time(t), MakeInfo(camera, "plumb_bob", {}));
        bag.write(
            "/cam/depth_registered/image_raw/compressedDepth", ros::Time(t),
            MakeCompressed(
                is_float ? CompressedDepthData(inverse, a, b) : CompressedDepthData(units, 0, 0),
                is_float ? "32FC1; compressedDepth png" : "16UC1; compressedDepth png", t,
                "depth_frame"));
        bag.write("/cam/rgb/image_raw", ros::Time(t),
                  is_float ? MakeImage(bgra, "bgra8", t, "rgb_frame")
                           : MakeImage(uyvy, "yuv422", t, "rgb_frame"));
      }
      bag.close();
    }
    const Recording recording = ReadRosbagRecording(path, Options());
    ASSERT_EQ(recording.NumFrames(), 2u);
    EXPECT_TRUE(recording.metadata().IsRegistered());  // depth_registered
    const cv::Mat depth_m = recording.ReadDepthMeters(1);
    if (is_float) {
      EXPECT_EQ(depth_m.at<float>(0, 0), 0.0f);
      for (int y = 0; y < 24; y += 5) {
        for (int x = 1; x < 32; x += 7) {
          EXPECT_EQ(depth_m.at<float>(y, x),
                    a / (static_cast<float>(inverse.at<uint16_t>(y, x)) - b));
        }
      }
      EXPECT_TRUE(SameMat(recording.ReadColor(0), color));
    } else {
      EXPECT_TRUE(SameMat(depth_m, Meters(units, 0.001)));
      cv::Mat expected;
      cv::cvtColor(uyvy, expected, cv::COLOR_YUV2BGR_UYVY);
      EXPECT_TRUE(SameMat(recording.ReadColor(0), expected));
    }
  }
}

// ---- Bad input ----

void WriteGenericBag(const fs::path& path, bool with_info, const std::string& color_encoding,
                     int bad_size_at = -1, bool with_depth = true) {
  rosbag::Bag bag;
  bag.open(path.string(), rosbag::bagmode::Write);
  const PinholeCamera camera = Camera(20, 10, 20, 20, 9.5, 4.5);
  for (int i = 0; i < 4; ++i) {
    const double t = kT0 + i * 0.1;
    if (with_info) {
      bag.write("/cam/depth/camera_info", ros::Time(t), MakeInfo(camera, "plumb_bob", {}));
      bag.write("/cam/color/camera_info", ros::Time(t), MakeInfo(camera, "plumb_bob", {}));
    }
    const int w = i == bad_size_at ? 22 : 20;
    if (with_depth) {
      bag.write("/cam/depth/image_raw", ros::Time(t),
                MakeImage(RandomDepth(w, 10, i), "16UC1", t, "cam"));
    }
    const cv::Mat color = color_encoding == "bayer_rggb8" ? cv::Mat(10, 20, CV_8UC1, cv::Scalar(1))
                                                          : RandomColor(20, 10, i);
    bag.write("/cam/color/image_raw", ros::Time(t), MakeImage(color, color_encoding, t, "cam"));
  }
  bag.close();
}

TEST(RosbagReader, TopicChoiceErrors) {
  ScopedTempDir dir;
  const fs::path path = dir / "g.bag";
  WriteGenericBag(path, true, "bgr8");
  EXPECT_EQ(ReadRosbagRecording(path, Options("/cam/depth/image_raw")).NumFrames(), 4u);
  const std::string unknown =
      InputErrorMessage([&] { ReadRosbagRecording(path, Options("/nope/depth")); });
  EXPECT_TRUE(Contains(unknown, "/nope/depth")) << unknown;
  EXPECT_TRUE(Contains(unknown, "/cam/depth/image_raw")) << unknown;
}

TEST(RosbagReader, MissingCameraInfoNeedsIntrinsics) {
  ScopedTempDir dir;
  const fs::path path = dir / "g.bag";
  WriteGenericBag(path, false, "bgr8");
  const std::string message = InputErrorMessage([&] { ReadRosbagRecording(path, Options()); });
  EXPECT_TRUE(Contains(message, "no CameraInfo")) << message;
  EXPECT_TRUE(Contains(message, "/cam/depth/camera_info")) << message;
  EXPECT_TRUE(Contains(message, "--intrinsics")) << message;
  const PinholeCamera camera = Camera(20, 10, 21, 22, 9.5, 4.5);
  WriteTestFile(dir / "camera.json", CameraToJson(camera).dump());
  RecordingReaderOptions options = Options();
  options.intrinsics = (dir / "camera.json").string();
  const Recording recording = ReadRosbagRecording(path, options);
  EXPECT_EQ(recording.metadata().depth_camera, camera);
  EXPECT_EQ(recording.metadata().color_camera, camera);
}

TEST(RosbagReader, BadInputIsOneInputError) {
  ScopedTempDir dir;
  // No depth topic.
  const fs::path no_depth = dir / "nodepth.bag";
  WriteGenericBag(no_depth, true, "bgr8", -1, false);
  EXPECT_TRUE(Contains(InputErrorMessage([&] { ReadRosbagRecording(no_depth, Options()); }),
                       "no depth topic"));
  // Unsupported colour encoding, named explicitly.
  const fs::path bayer = dir / "bayer.bag";
  WriteGenericBag(bayer, true, "bayer_rggb8");
  const std::string encoding = InputErrorMessage(
      [&] { ReadRosbagRecording(bayer, Options("", "/cam/color/image_raw")).ReadColor(0); });
  EXPECT_TRUE(Contains(encoding, "bayer_rggb8")) << encoding;
  EXPECT_TRUE(Contains(encoding, "/cam/color/image_raw")) << encoding;
  // Size change mid-stream.
  const fs::path resize = dir / "resize.bag";
  WriteGenericBag(resize, true, "bgr8", 2);
  const std::string size = InputErrorMessage([&] { ReadRosbagRecording(resize, Options()); });
  EXPECT_TRUE(Contains(size, "/cam/depth/image_raw@")) << size;
  EXPECT_TRUE(Contains(size, "22x10")) << size;
  // Truncated and corrupt files.
  const fs::path good = dir / "good.bag";
  WriteRealSenseBag(good, 4, 0.001f);
  const std::string bytes = ReadFileBytes(good);
  for (const size_t keep : {bytes.size() / 2, bytes.size() - 100, size_t{13}}) {
    const fs::path cut = dir / ("cut" + std::to_string(keep) + ".bag");
    WriteTestFile(cut, bytes.substr(0, keep));
    const std::string message = InputErrorMessage([&] {
      const Recording recording = ReadRosbagRecording(cut, Options());
      for (size_t i = 0; i < recording.NumFrames(); ++i) recording.ReadDepthMeters(i);
    });
    EXPECT_TRUE(Contains(message, cut.string())) << message;
  }
  const fs::path junk = dir / "junk.bag";
  WriteTestFile(junk, "#ROSBAG V2.0\n" + std::string(300, '\x7f'));
  EXPECT_TRUE(
      Contains(InputErrorMessage([&] { ReadRosbagRecording(junk, Options()); }), junk.string()));
  std::string flipped = bytes;
  for (size_t i = bytes.size() / 3; i < bytes.size() / 3 + 64; ++i) flipped[i] = '\xff';
  const fs::path corrupt = dir / "corrupt.bag";
  WriteTestFile(corrupt, flipped);
  try {
    const Recording recording = ReadRosbagRecording(corrupt, Options());
    for (size_t i = 0; i < recording.NumFrames(); ++i) {
      recording.ReadDepthMeters(i);
      recording.ReadColor(i);
    }
  } catch (const InputError& error) {
    EXPECT_TRUE(Contains(error.what(), corrupt.string())) << error.what();
  }
}

// ---- Pure helpers ----

TEST(RosbagHelpers, ChooseTopic) {
  EXPECT_EQ(ChooseTopic({"/a"}, "", "depth", "--depth-topic", "f.bag"), "/a");
  EXPECT_EQ(ChooseTopic({"/a", "/b"}, "/b", "depth", "--depth-topic", "f.bag"), "/b");
  const std::string several = InputErrorMessage([] {
    ChooseTopic({"/a", "/b"}, "", "depth", "--depth-topic", "f.bag");
  });
  EXPECT_TRUE(Contains(several, "f.bag: several depth topics: /a, /b")) << several;
  EXPECT_TRUE(
      Contains(InputErrorMessage([] { ChooseTopic({}, "", "depth", "--depth-topic", "f"); }),
               "no depth topic"));
  EXPECT_TRUE(Contains(
      InputErrorMessage([] { ChooseTopic({"/a"}, "/c", "colour", "--color-topic", "f"); }), "/c"));
}

TEST(RosbagHelpers, ClassifyAndCameraInfoTopics) {
  const std::string image = "sensor_msgs/Image", compressed = "sensor_msgs/CompressedImage";
  EXPECT_EQ(ClassifyRosImageTopic("/device_0/sensor_0/Depth_0/image/data", image, "mono16"),
            RosImageKind::kDepth);
  EXPECT_EQ(ClassifyRosImageTopic("/device_0/sensor_0/Infrared_1/image/data", image, "8UC1"),
            RosImageKind::kOther);
  EXPECT_EQ(ClassifyRosImageTopic("/device_0/sensor_1/Color_0/image/data", image, "rgb8"),
            RosImageKind::kColor);
  EXPECT_EQ(ClassifyRosImageTopic("/kinect2/sd/image_ir_rect", image, "16UC1"),
            RosImageKind::kOther);
  EXPECT_EQ(ClassifyRosImageTopic("/kinect2/qhd/image_mono", image, "8UC1"), RosImageKind::kOther);
  EXPECT_EQ(ClassifyRosImageTopic("/kinect2/qhd/image_depth_rect/compressed", compressed,
                                  "16UC1; png compressed"),
            RosImageKind::kDepth);
  EXPECT_EQ(
      ClassifyRosImageTopic("/cam/image_raw/compressed", compressed, "bgr8; jpeg compressed bgr8"),
      RosImageKind::kColor);
  EXPECT_EQ(ClassifyRosImageTopic("/cam/points", "sensor_msgs/PointCloud2", ""),
            RosImageKind::kOther);
  EXPECT_EQ(CameraInfoTopicFor("/device_0/sensor_0/Depth_0/image/data"),
            "/device_0/sensor_0/Depth_0/info/camera_info");
  EXPECT_EQ(CameraInfoTopicFor("/kinect2/qhd/image_depth_rect/compressed"),
            "/kinect2/qhd/camera_info");
  EXPECT_EQ(CameraInfoTopicFor("/camera/depth/image_raw/compressedDepth"),
            "/camera/depth/camera_info");
  EXPECT_TRUE(IsRectifiedImageTopic("/kinect2/qhd/image_color_rect/compressed"));
  EXPECT_FALSE(IsRectifiedImageTopic("/kinect2/hd/image_color"));
  const auto preferred = PreferColorTopicsFor(
      "/kinect2/qhd/image_depth_rect",
      {"/kinect2/hd/image_color", "/kinect2/qhd/image_color", "/kinect2/qhd/image_color_rect"});
  ASSERT_EQ(preferred.size(), 1u);
  EXPECT_EQ(preferred[0], "/kinect2/qhd/image_color_rect");
  const CompressedFormat cd = ParseCompressedFormat("32FC1; compressedDepth png");
  EXPECT_TRUE(cd.compressed_depth);
  EXPECT_EQ(cd.encoding, "32FC1");
  EXPECT_EQ(cd.codec, "png");
  EXPECT_EQ(ParseCompressedFormat("16UC1; compressedDepth rvl").codec, "rvl");
  EXPECT_EQ(ParseCompressedFormat("jpeg").codec, "jpeg");
}

CameraInfoFields Fields(const std::string& model, const std::vector<double>& d) {
  CameraInfoFields fields;
  fields.width = 64;
  fields.height = 48;
  fields.distortion_model = model;
  fields.d = d;
  fields.k = {60, 0, 31.5, 0, 61, 23.5, 0, 0, 1};
  fields.p = {55, 0, 30.5, 0, 0, 56, 22.5, 0, 0, 0, 1, 0};
  return fields;
}

TEST(RosbagHelpers, CameraFromCameraInfoModels) {
  const PinholeCamera plumb =
      CameraFromCameraInfo(Fields("plumb_bob", {0.1, 0.2, 0.01, 0.02, 0.3}), false, "w");
  EXPECT_EQ(plumb, Camera(64, 48, 60, 61, 31.5, 23.5, {0.1, 0.2, 0.01, 0.02, 0.3}));
  const PinholeCamera rect =
      CameraFromCameraInfo(Fields("plumb_bob", {0.1, 0.2, 0.01, 0.02, 0.3}), true, "w");
  EXPECT_EQ(rect, Camera(64, 48, 55, 56, 30.5, 22.5));
  const PinholeCamera rational =
      CameraFromCameraInfo(Fields("rational_polynomial", kRationalD), false, "w");
  EXPECT_TRUE(rational.IsRational());
  for (int i = 0; i < 8; ++i) EXPECT_EQ(rational.distortion[i], kRationalD[i]);
  // RealSense's inverse/modified Brown-Conrady: librealsense's modified projection, which
  // without tangential terms is the forward model.
  const PinholeCamera radial =
      CameraFromCameraInfo(Fields("Inverse Brown Conrady", {0.1, -0.2, 0, 0, 0.05}), false, "w");
  EXPECT_EQ(radial, Camera(64, 48, 60, 61, 31.5, 23.5, {0.1, -0.2, 0, 0, 0.05}));
  EXPECT_EQ(radial.distortion_model, DistortionModel::kBrownConrady);
  for (const char* name : {"Modified Brown Conrady", "Inverse Brown Conrady"}) {
    const PinholeCamera modified =
        CameraFromCameraInfo(Fields(name, {0.1, -0.2, 0.001, 0.002, 0.05}), false, "w");
    EXPECT_EQ(modified.distortion_model, DistortionModel::kModifiedBrownConrady) << name;
    EXPECT_EQ(modified.distortion[2], 0.001);
    EXPECT_EQ(modified.distortion[3], 0.002);
  }
  EXPECT_TRUE(Contains(InputErrorMessage([] {
                         CameraFromCameraInfo(Fields("equidistant", {0.1, 0, 0, 0}), false, "w");
                       }),
                       "equidistant"));
  CameraInfoFields binned = Fields("plumb_bob", {});
  binned.binning_x = 2;
  EXPECT_TRUE(
      Contains(InputErrorMessage([&] { CameraFromCameraInfo(binned, false, "w"); }), "binning"));
  CameraInfoFields roi = Fields("plumb_bob", {});
  roi.roi_width = 32;
  roi.roi_height = 24;
  EXPECT_TRUE(Contains(InputErrorMessage([&] { CameraFromCameraInfo(roi, false, "w"); }),
                       "region of interest"));
  CameraInfoFields zero = Fields("plumb_bob", {});
  zero.k = {};
  EXPECT_TRUE(
      Contains(InputErrorMessage([&] { CameraFromCameraInfo(zero, false, "w"); }), "uncalibrated"));
}

}  // namespace
}  // namespace pairdepth
