#include "pairdepth/io/k4a_reader.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cstdio>
#include <fstream>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <set>
#include <thread>

#include "pairdepth/geometry/testing.h"
#include "pairdepth/io/recording_stats.h"
#include "pairdepth/io/recording_writer.h"
#include "pairdepth/io/testing.h"
#include "pairdepth/io/video.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/testing.h"

namespace fs = std::filesystem;

namespace pairdepth {
namespace {

// A real Azure Kinect's normalised intrinsics (cx, cy, fx, fy, k1..k6, codx, cody, p2, p1)
// and what the Sensor SDK printed for them in NFOV_UNBINNED / 1080P (float precision).
const double kDepthParams[14] = {0.5122697949409485,
                                 0.49451231956481934,
                                 0.4921168386936188,
                                 0.4921667277812958,
                                 3.1305770874023438,
                                 2.324939012527466,
                                 0.1304156482219696,
                                 3.458651542663574,
                                 3.350114583969116,
                                 0.6629416346549988,
                                 0.0,
                                 0.0,
                                 -0.0000511557373101823,
                                 0.00008132171933539212};
const double kColorParams[14] = {0.4967627227306366,
                                 0.5108628273010254,
                                 0.470907062292099,
                                 0.6274453997612,
                                 0.7227460145950317,
                                 -2.8855903148651123,
                                 1.6327226161956787,
                                 0.6021990180015564,
                                 -2.7196261882781982,
                                 1.565053105354309,
                                 0.0,
                                 0.0,
                                 -0.0001431911950930953,
                                 0.0007828465895727277};

// The colour camera's Rt (points of the depth camera -> colour camera): a 6 degree tilt and a
// 32 mm baseline, as on the device.
Rigid3d ColorRt() {
  const Eigen::Quaterniond rotation(Eigen::AngleAxisd(-0.1047, Eigen::Vector3d::UnitX()) *
                                    Eigen::AngleAxisd(0.0021, Eigen::Vector3d::UnitY()) *
                                    Eigen::AngleAxisd(-0.0013, Eigen::Vector3d::UnitZ()));
  return Rigid3d(rotation, Eigen::Vector3d(-0.03205, -0.00194, 0.00401));
}

struct CalibrationSpec {
  Rigid3d depth_rt;  // identity on real devices
  Rigid3d color_rt = ColorRt();
  int color_sensor_width = 4096;
  int color_sensor_height = 3072;
  std::vector<double> color_params{std::begin(kColorParams), std::end(kColorParams)};
  std::string model = "CALIBRATION_LensDistortionModelBrownConrady";
  double depth_codx = 0.0;
  bool with_color = true;
};

std::string Numbers(const double* values, size_t n) {
  std::string out = "[";
  char buffer[40];
  for (size_t i = 0; i < n; ++i) {
    std::snprintf(buffer, sizeof(buffer), "%.17g", values[i]);
    out += (i ? ", " : "") + std::string(buffer);
  }
  return out + "]";
}

std::string CameraJson(const std::string& location, const std::string& purpose, int width,
                       int height, const double* params, const std::string& model,
                       const Rigid3d& rt) {
  const Eigen::Matrix<double, 3, 4> m = rt.ToMatrix3x4();
  double rotation[9], translation[3];
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) rotation[3 * r + c] = m(r, c);
    translation[r] = m(r, 3);
  }
  return "{\"Intrinsics\": {\"ModelParameterCount\": 14, \"ModelParameters\": " +
         Numbers(params, 14) + ", \"ModelType\": \"" + model + "\"}, \"Location\": \"" + location +
         "\", \"Purpose\": \"" + purpose + "\", \"MetricRadius\": 1.7399997711181641, " +
         "\"Rt\": {\"Rotation\": " + Numbers(rotation, 9) +
         ", \"Translation\": " + Numbers(translation, 3) +
         "}, \"SensorHeight\": " + std::to_string(height) +
         ", \"SensorWidth\": " + std::to_string(width) +
         ", \"Shutter\": \"CALIBRATION_ShutterTypeUndefined\", \"ThermalAdjustmentParams\": "
         "{\"Params\": [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]}}";
}

std::string CalibrationJson(const CalibrationSpec& spec = {}) {
  double depth[14];
  std::copy(std::begin(kDepthParams), std::end(kDepthParams), depth);
  depth[10] = spec.depth_codx;
  std::string cameras = CameraJson("CALIBRATION_CameraLocationD0", "CALIBRATION_CameraPurposeDepth",
                                   1024, 1024, depth, spec.model, spec.depth_rt);
  if (spec.with_color) {
    cameras +=
        ", " + CameraJson("CALIBRATION_CameraLocationPV0", "CALIBRATION_CameraPurposePhotoVideo",
                          spec.color_sensor_width, spec.color_sensor_height,
                          spec.color_params.data(), spec.model, spec.color_rt);
  }
  return "{\"CalibrationInformation\": {\"Cameras\": [" + cameras +
         "], \"InertialSensors\": [], \"Metadata\": {\"SerialId\": \"000123456789\", "
         "\"FactoryCalDate\": \"6/20/2019 12:00:00 AM GMT\", \"Version\": {\"Major\": 1, "
         "\"Minor\": 2}}}}";
}

// --- calibration.json -> cameras ---

TEST(K4aCalibration, NfovUnbinnedAnd1080pFollowTheSdkFormulas) {
  const K4aCalibration calibration =
      ParseK4aCalibration(CalibrationJson(), "NFOV_UNBINNED", "1080P", "calibration.json");
  const PinholeCamera& depth = calibration.depth.camera;
  EXPECT_EQ(depth.width, 640);
  EXPECT_EQ(depth.height, 576);
  // mode_specific_calibration.c: NFOV_UNBINNED = binned 1024x1024, crop (192, 180).
  EXPECT_NEAR(depth.fx, 0.4921168386936188 * 1024, 1e-12);
  EXPECT_NEAR(depth.fy, 0.4921667277812958 * 1024, 1e-12);
  EXPECT_NEAR(depth.cx, 0.5122697949409485 * 1024 - 192 - 0.5, 1e-12);
  EXPECT_NEAR(depth.cy, 0.49451231956481934 * 1024 - 180 - 0.5, 1e-12);
  // What the SDK printed for this device (k4a_calibration_camera_t, float).
  EXPECT_NEAR(depth.cx, 332.064270, 1e-4);
  EXPECT_NEAR(depth.cy, 325.880615, 1e-4);
  EXPECT_NEAR(depth.fx, 503.927643, 1e-4);
  EXPECT_NEAR(depth.fy, 503.978729, 1e-4);
  // Ours: k1 k2 p1 p2 k3 k4 k5 k6; the file has ... codx cody p2 p1.
  EXPECT_EQ(depth.distortion[0], kDepthParams[4]);
  EXPECT_EQ(depth.distortion[1], kDepthParams[5]);
  EXPECT_EQ(depth.distortion[2], kDepthParams[13]);
  EXPECT_EQ(depth.distortion[3], kDepthParams[12]);
  EXPECT_EQ(depth.distortion[4], kDepthParams[6]);
  EXPECT_EQ(depth.distortion[5], kDepthParams[7]);
  EXPECT_EQ(depth.distortion[6], kDepthParams[8]);
  EXPECT_EQ(depth.distortion[7], kDepthParams[9]);
  EXPECT_EQ(depth.distortion_model, DistortionModel::kBrownConrady);
  EXPECT_TRUE(depth.IsRational());

  const PinholeCamera& color = calibration.color.camera;
  EXPECT_EQ(color.width, 1920);
  EXPECT_EQ(color.height, 1080);
  // 1080P = binned 1920x1440, crop (0, 180).
  EXPECT_NEAR(color.fx, 0.470907062292099 * 1920, 1e-12);
  EXPECT_NEAR(color.fy, 0.6274453997612 * 1440, 1e-12);
  EXPECT_NEAR(color.cx, 0.4967627227306366 * 1920 - 0.5, 1e-12);
  EXPECT_NEAR(color.cy, 0.5108628273010254 * 1440 - 180 - 0.5, 1e-12);
  EXPECT_NEAR(color.cx, 953.284424, 1e-4);
  EXPECT_NEAR(color.cy, 555.142456, 1e-4);
  EXPECT_NEAR(color.fx, 904.141541, 1e-4);
  EXPECT_NEAR(color.fy, 903.521362, 1e-4);
  EXPECT_EQ(color.distortion[2], kColorParams[13]);  // p1
  EXPECT_EQ(color.distortion[3], kColorParams[12]);  // p2
}

TEST(K4aCalibration, OtherModesFollowTheSdkFormulas) {
  const std::string json = CalibrationJson();
  struct Case {
    std::string depth_mode, color_mode;
    int dw, dh, dbin, dox, doy, cw, ch, cbw, cbh, coy;
  };
  const Case cases[] = {
      {"NFOV_2X2BINNED", "720P", 320, 288, 512, 96, 90, 1280, 720, 1280, 960, 120},
      {"WFOV_2X2BINNED", "1440P", 512, 512, 512, 0, 0, 2560, 1440, 2560, 1920, 240},
      {"WFOV_UNBINNED", "1536P", 1024, 1024, 1024, 0, 0, 2048, 1536, 2048, 1536, 0},
      {"PASSIVE_IR", "2160P", 1024, 1024, 1024, 0, 0, 3840, 2160, 3840, 2880, 360},
      {"NFOV_UNBINNED", "3072P", 640, 576, 1024, 192, 180, 4096, 3072, 4096, 3072, 0},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.depth_mode + " / " + c.color_mode);
    const K4aCalibration calibration = ParseK4aCalibration(json, c.depth_mode, c.color_mode, "x");
    const PinholeCamera& d = calibration.depth.camera;
    EXPECT_EQ(d.width, c.dw);
    EXPECT_EQ(d.height, c.dh);
    EXPECT_NEAR(d.fx, kDepthParams[2] * c.dbin, 1e-12);
    EXPECT_NEAR(d.fy, kDepthParams[3] * c.dbin, 1e-12);
    EXPECT_NEAR(d.cx, kDepthParams[0] * c.dbin - c.dox - 0.5, 1e-12);
    EXPECT_NEAR(d.cy, kDepthParams[1] * c.dbin - c.doy - 0.5, 1e-12);
    const PinholeCamera& k = calibration.color.camera;
    EXPECT_EQ(k.width, c.cw);
    EXPECT_EQ(k.height, c.ch);
    EXPECT_NEAR(k.fx, kColorParams[2] * c.cbw, 1e-9);
    EXPECT_NEAR(k.fy, kColorParams[3] * c.cbh, 1e-9);
    EXPECT_NEAR(k.cx, kColorParams[0] * c.cbw - 0.5, 1e-9);
    EXPECT_NEAR(k.cy, kColorParams[1] * c.cbh - c.coy - 0.5, 1e-9);
  }
  // 720P by hand: fx = 0.470907062292099 * 1280, cy = 0.5108628273010254 * 960 - 120.5.
  const PinholeCamera c720 = ParseK4aCalibration(json, "NFOV_UNBINNED", "720P", "x").color.camera;
  EXPECT_NEAR(c720.fx, 602.7610397339, 1e-9);
  EXPECT_NEAR(c720.cy, 369.928314208984, 1e-9);
  EXPECT_NEAR(c720.cx, 635.356285095215, 1e-9);
}

TEST(K4aCalibration, Legacy16By9CalibrationIsRenormalisedLikeTheSdk) {
  // The same lens calibrated on the 4096x2304 (16:9) crop of the 4:3 sensor.
  CalibrationSpec legacy;
  legacy.color_sensor_width = 4096;
  legacy.color_sensor_height = 2304;
  legacy.color_params[1] = (kColorParams[1] * 3072 - 384) / 2304;
  legacy.color_params[3] = kColorParams[3] * 3072 / 2304;
  const PinholeCamera expected =
      ParseK4aCalibration(CalibrationJson(), "NFOV_UNBINNED", "1080P", "a").color.camera;
  const PinholeCamera got =
      ParseK4aCalibration(CalibrationJson(legacy), "NFOV_UNBINNED", "1080P", "b").color.camera;
  EXPECT_NEAR(got.fx, expected.fx, 1e-9);
  EXPECT_NEAR(got.fy, expected.fy, 1e-9);
  EXPECT_NEAR(got.cx, expected.cx, 1e-9);
  EXPECT_NEAR(got.cy, expected.cy, 1e-9);
}

TEST(K4aCalibration, ColorFromDepthIsTheColourRtComposedWithTheDepthRt) {
  const K4aCalibration plain = ParseK4aCalibration(CalibrationJson(), "NFOV_UNBINNED", "720P", "x");
  EXPECT_NEAR_RIGID(plain.color.camera_from_depth, ColorRt(), 1e-9, 1e-12);
  EXPECT_NEAR_RIGID(plain.depth.camera_from_depth, Rigid3d::Identity(), 0.0, 0.0);
  // The SDK: source_to_target = world_to_target * inverse(world_to_source).
  CalibrationSpec spec;
  spec.depth_rt =
      Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.2, Eigen::Vector3d(1, 2, 3).normalized())),
              Eigen::Vector3d(0.1, -0.05, 0.02));
  const K4aCalibration moved =
      ParseK4aCalibration(CalibrationJson(spec), "NFOV_UNBINNED", "720P", "x");
  EXPECT_NEAR_RIGID(moved.color.camera_from_depth, spec.color_rt * spec.depth_rt.Inverse(), 1e-9,
                    1e-12);
}

TEST(K4aCalibration, ProjectionMatchesOpenCvWithAllEightCoefficients) {
  const K4aCalibration calibration =
      ParseK4aCalibration(CalibrationJson(), "NFOV_UNBINNED", "1080P", "x");
  for (const PinholeCamera& camera : {calibration.depth.camera, calibration.color.camera}) {
    ASSERT_TRUE(camera.IsRational());
    const Eigen::Matrix3d k = camera.K();
    cv::Mat k_mat(3, 3, CV_64F);
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) k_mat.at<double>(r, c) = k(r, c);
    }
    std::vector<double> coefficients = camera.OpenCvDistortion();
    ASSERT_EQ(coefficients.size(), 8u);
    const cv::Mat dist(1, 8, CV_64F, coefficients.data());
    std::vector<cv::Point3d> object;
    std::vector<Eigen::Vector3d> points;
    for (double y = -0.6; y <= 0.6; y += 0.1) {
      for (double x = -0.8; x <= 0.8; x += 0.1) {
        points.emplace_back(x * 2.0, y * 2.0, 2.0);
        object.emplace_back(x * 2.0, y * 2.0, 2.0);
      }
    }
    std::vector<cv::Point2d> image;
    cv::projectPoints(object, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), k_mat, dist, image);
    for (size_t i = 0; i < points.size(); ++i) {
      Eigen::Vector2d pixel;
      ASSERT_TRUE(camera.Project(points[i], &pixel));
      ASSERT_NEAR(pixel.x(), image[i].x, 1e-9);
      ASSERT_NEAR(pixel.y(), image[i].y, 1e-9);
    }
  }
}

TEST(K4aCalibration, RejectsWhatOurCameraCannotRepresent) {
  CalibrationSpec rational6kt;
  rational6kt.model = "CALIBRATION_LensDistortionModelRational6KT";
  std::string message = InputErrorMessage([&] {
    ParseK4aCalibration(CalibrationJson(rational6kt), "NFOV_UNBINNED", "720P", "cal.json");
  });
  EXPECT_TRUE(Contains(message, "cal.json")) << message;
  EXPECT_TRUE(Contains(message, "Rational6KT")) << message;

  CalibrationSpec codx;
  codx.depth_codx = 0.01;
  message = InputErrorMessage(
      [&] { ParseK4aCalibration(CalibrationJson(codx), "NFOV_UNBINNED", "720P", "cal.json"); });
  EXPECT_TRUE(Contains(message, "codx")) << message;

  CalibrationSpec no_color;
  no_color.with_color = false;
  message = InputErrorMessage(
      [&] { ParseK4aCalibration(CalibrationJson(no_color), "NFOV_UNBINNED", "720P", "cal.json"); });
  EXPECT_TRUE(Contains(message, "CALIBRATION_CameraLocationPV0")) << message;

  message = InputErrorMessage(
      [&] { ParseK4aCalibration(CalibrationJson(), "NFOV_HALFBINNED", "720P", "cal.json"); });
  EXPECT_TRUE(Contains(message, "NFOV_HALFBINNED")) << message;
  message = InputErrorMessage(
      [&] { ParseK4aCalibration(CalibrationJson(), "NFOV_UNBINNED", "480P", "cal.json"); });
  EXPECT_TRUE(Contains(message, "480P")) << message;
  message =
      InputErrorMessage([&] { ParseK4aCalibration("{\"x\": 1}", "NFOV_UNBINNED", "720P", "c"); });
  EXPECT_TRUE(Contains(message, "CalibrationInformation")) << message;
  message =
      InputErrorMessage([&] { ParseK4aCalibration("{not json", "NFOV_UNBINNED", "720P", "c"); });
  EXPECT_TRUE(Contains(message, "c")) << message;

  CalibrationSpec squashed;
  squashed.color_sensor_width = 4000;
  squashed.color_sensor_height = 2000;
  message = InputErrorMessage(
      [&] { ParseK4aCalibration(CalibrationJson(squashed), "NFOV_UNBINNED", "720P", "cal.json"); });
  EXPECT_TRUE(Contains(message, "4:3")) << message;
}

// --- .mkv files in k4arecorder's layout ---

struct MkvSpec {
  std::string depth_mode = "NFOV_2X2BINNED";
  int depth_width = 320;
  int depth_height = 288;
  uint32_t color_fourcc = Fourcc("MJPG");
  int color_width = 1280;
  int color_height = 720;
  int captures = 6;
  double fps = 30.0;
  int64_t first_block_ns = 100'000'000;
  int64_t start_offset_ns = 1'234'567'891;
  int64_t depth_delay_ns = 0;  // colour blocks are written this much before depth
  std::set<int> captures_without_color;
  bool with_depth_track = true;
  bool with_calibration = true;
  bool track_tags = true;  // K4A_COLOR_TRACK / K4A_DEPTH_TRACK
  std::string depth_name = "DEPTH";
  std::string color_name = "COLOR";
  bool with_ir_track = true;
  std::string serial = "000123456789";
  size_t depth_block_bytes = 0;  // 0: the right size
};

struct MkvContent {
  std::vector<cv::Mat> depth_mm;  // CV_16UC1 per capture
  std::vector<cv::Mat> color;     // CV_8UC3 BGR per capture (before JPEG)
  std::vector<int64_t> depth_block_ns;
};

cv::Mat ColorPattern(int width, int height, int k) {
  cv::Mat image(height, width, CV_8UC3);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      image.at<cv::Vec3b>(y, x) =
          cv::Vec3b(static_cast<uchar>((x * 255) / width), static_cast<uchar>((y * 255) / height),
                    static_cast<uchar>(40 * k + 20));
    }
  }
  // A bright block whose place tells the capture apart.
  cv::Mat block = image(cv::Rect((k * width / 8) % (width - 64), height / 3, 64, 64));
  block.setTo(cv::Scalar(255, 255, 255));
  return image;
}

std::vector<uint8_t> ColorBytes(const cv::Mat& bgr, uint32_t fourcc) {
  if (fourcc == Fourcc("MJPG")) {
    std::vector<uint8_t> jpeg;
    cv::imencode(".jpg", bgr, jpeg, {cv::IMWRITE_JPEG_QUALITY, 95});
    return jpeg;
  }
  if (fourcc == Fourcc("BGRA")) {
    cv::Mat bgra;
    cv::cvtColor(bgr, bgra, cv::COLOR_BGR2BGRA);
    return std::vector<uint8_t>(bgra.data, bgra.data + bgra.total() * 4);
  }
  if (fourcc == Fourcc("NV12")) {
    // Limited-range BT.601 Y plane then interleaved UV at half resolution.
    std::vector<uint8_t> out(static_cast<size_t>(bgr.cols) * bgr.rows * 3 / 2);
    for (int y = 0; y < bgr.rows; ++y) {
      for (int x = 0; x < bgr.cols; ++x) {
        const cv::Vec3b p = bgr.at<cv::Vec3b>(y, x);
        out[static_cast<size_t>(y) * bgr.cols + x] =
            static_cast<uint8_t>(16 + (65.481 * p[2] + 128.553 * p[1] + 24.966 * p[0]) / 255.0);
      }
    }
    uint8_t* uv = out.data() + static_cast<size_t>(bgr.cols) * bgr.rows;
    for (int y = 0; y < bgr.rows / 2; ++y) {
      for (int x = 0; x < bgr.cols / 2; ++x) {
        const cv::Vec3b p = bgr.at<cv::Vec3b>(2 * y, 2 * x);
        uv[static_cast<size_t>(y) * bgr.cols + 2 * x] =
            static_cast<uint8_t>(128 + (-37.797 * p[2] - 74.203 * p[1] + 112.0 * p[0]) / 255.0);
        uv[static_cast<size_t>(y) * bgr.cols + 2 * x + 1] =
            static_cast<uint8_t>(128 + (112.0 * p[2] - 93.786 * p[1] - 18.214 * p[0]) / 255.0);
      }
    }
    return out;
  }
  // Anything else: some bytes (the reader must refuse the format before decoding).
  return std::vector<uint8_t>(1000, 7);
}

MkvContent WriteMkv(const fs::path& path, const MkvSpec& spec,
                    const std::string& calibration = CalibrationJson()) {
  MkvContent content;
  MatroskaWriter writer(path);
  const int color_bits = spec.color_fourcc == Fourcc("BGRA") ? 32 : 24;
  std::map<std::string, std::string> color_tags, depth_tags;
  if (spec.track_tags) {
    // k4arecorder tags a track with its UID; FFmpeg's muxer gives the tag that target.
    color_tags["K4A_COLOR_TRACK"] = "1";
    depth_tags["K4A_DEPTH_TRACK"] = "2";
  }
  const int color_track = writer.AddVideoTrack(spec.color_name, spec.color_fourcc, spec.color_width,
                                               spec.color_height, color_bits, spec.fps, color_tags);
  int depth_track = -1, ir_track = -1;
  if (spec.with_depth_track) {
    depth_track = writer.AddVideoTrack(spec.depth_name, Fourcc("b16g"), spec.depth_width,
                                       spec.depth_height, 16, spec.fps, depth_tags);
  }
  if (spec.with_ir_track) {
    ir_track = writer.AddVideoTrack("IR", Fourcc("b16g"), spec.depth_width, spec.depth_height, 16,
                                    spec.fps, {{"K4A_IR_TRACK", "3"}});
  }
  if (spec.with_calibration) {
    writer.AddAttachment("calibration.json", "application/octet-stream", calibration,
                         {{"K4A_CALIBRATION_FILE", "calibration.json"}});
  }
  writer.SetTag("K4A_DEPTH_MODE", spec.depth_mode);
  writer.SetTag("K4A_COLOR_MODE", "MJPG_720P");
  writer.SetTag("K4A_START_OFFSET_NS", std::to_string(spec.start_offset_ns));
  writer.SetTag("K4A_DEPTH_DELAY_NS", std::to_string(spec.depth_delay_ns));
  writer.SetTag("K4A_DEVICE_SERIAL_NUMBER", spec.serial);
  std::mt19937 rng(11);
  std::uniform_int_distribution<int> value(0, 65535);
  for (int k = 0; k < spec.captures; ++k) {
    // Whole milliseconds: FFmpeg's muxer stores milliseconds.
    const int64_t depth_ns =
        spec.first_block_ns + (k * 1000 / static_cast<int>(spec.fps)) * 1'000'000;
    cv::Mat depth(spec.depth_height, spec.depth_width, CV_16UC1);
    for (int y = 0; y < depth.rows; ++y) {
      for (int x = 0; x < depth.cols; ++x) {
        depth.at<uint16_t>(y, x) = static_cast<uint16_t>(value(rng));
      }
    }
    std::vector<uint8_t> big_endian(depth.total() * 2);
    for (size_t p = 0; p < depth.total(); ++p) {
      const uint16_t v = depth.ptr<uint16_t>()[p];
      big_endian[2 * p] = static_cast<uint8_t>(v >> 8);
      big_endian[2 * p + 1] = static_cast<uint8_t>(v & 0xff);
    }
    if (spec.depth_block_bytes != 0) big_endian.resize(spec.depth_block_bytes);
    const cv::Mat color = ColorPattern(spec.color_width, spec.color_height, k);
    if (!spec.captures_without_color.count(k)) {
      const std::vector<uint8_t> bytes = ColorBytes(color, spec.color_fourcc);
      writer.WritePacket(color_track, depth_ns - spec.depth_delay_ns, bytes.data(), bytes.size());
    }
    if (depth_track >= 0)
      writer.WritePacket(depth_track, depth_ns, big_endian.data(), big_endian.size());
    if (ir_track >= 0) writer.WritePacket(ir_track, depth_ns, big_endian.data(), big_endian.size());
    content.depth_mm.push_back(depth);
    content.color.push_back(color);
    content.depth_block_ns.push_back(depth_ns);
  }
  writer.Finish();
  return content;
}

TEST(K4aReader, RoundTripOfAnNfovUnbinnedRecording) {
  ScopedTempDir dir;
  const fs::path file = dir / "take.mkv";
  MkvSpec spec;
  spec.depth_mode = "NFOV_UNBINNED";
  spec.depth_width = 640;
  spec.depth_height = 576;
  spec.captures = 4;
  const MkvContent content = WriteMkv(file, spec);
  const Recording recording = ReadK4aRecording(file, {});
  EXPECT_EQ(recording.source_format(), "k4a");
  EXPECT_FALSE(recording.HasFrameFiles());
  ASSERT_EQ(recording.NumFrames(), 4u);

  const K4aCalibration expected =
      ParseK4aCalibration(CalibrationJson(), "NFOV_UNBINNED", "720P", "x");
  const RecordingMetadata& metadata = recording.metadata();
  EXPECT_EQ(metadata.depth_camera, expected.depth.camera);
  EXPECT_EQ(metadata.color_camera, expected.color.camera);
  EXPECT_NEAR(metadata.depth_camera.fx, 0.4921168386936188 * 1024, 1e-12);
  EXPECT_NEAR(metadata.depth_camera.cx, 0.5122697949409485 * 1024 - 192.5, 1e-12);
  EXPECT_NEAR_RIGID(metadata.color_from_depth, ColorRt(), 1e-9, 1e-12);
  EXPECT_EQ(metadata.depth_unit_m, 0.001);
  EXPECT_EQ(metadata.sensor, "Azure Kinect 000123456789");

  for (size_t i = 0; i < recording.NumFrames(); ++i) {
    SCOPED_TRACE("frame " + std::to_string(i));
    const RgbdFrame frame = recording.ReadFrame(i);
    ExpectDepthEqual(frame.depth_m, content.depth_mm[i]);
    EXPECT_LT(MeanAbsDifference(frame.color, content.color[i]), 2.0);
    // Device time = block time (µs) + K4A_START_OFFSET_NS / 1000, each in whole µs.
    const int64_t device_us = content.depth_block_ns[i] / 1000 + spec.start_offset_ns / 1000;
    EXPECT_DOUBLE_EQ(frame.timestamp_s, device_us * 1e-6);
  }
  const std::vector<std::string> lines = recording.frame_source()->Describe();
  ASSERT_GE(lines.size(), 3u);
  EXPECT_TRUE(Contains(lines[0], "DEPTH (b16g 640x576)")) << lines[0];
  EXPECT_TRUE(Contains(lines[2], "calibration.json attachment, NFOV_UNBINNED")) << lines[2];
}

TEST(K4aReader, ConvertAndInfoReadTheFileLikeAFolder) {
  // What `pairdepth convert take.mkv out` and `pairdepth info take.mkv` do: the format is
  // found from the file's bytes (any name), the frames are written as a native recording
  // with the MJPEG frames copied byte for byte, and info lists the tracks.
  ScopedTempDir dir;
  const fs::path file = dir / "take_without_extension";
  MkvSpec spec;
  spec.captures = 3;
  const MkvContent content = WriteMkv(file, spec);
  EXPECT_EQ(DetectRecordingFormat(file), RecordingFormat::kK4a);
  const Recording recording = OpenRecording(file);
  EXPECT_EQ(recording.frame_source()->EncodedColorExtension(), ".jpg");
  EXPECT_EQ(WriteNativeRecording(recording, dir / "native", {}), 3u);
  const Recording native = OpenRecording(dir / "native");
  ASSERT_EQ(native.NumFrames(), 3u);
  EXPECT_EQ(native.metadata().depth_camera, recording.metadata().depth_camera);
  EXPECT_EQ(native.metadata().color_camera, recording.metadata().color_camera);
  for (size_t i = 0; i < 3; ++i) {
    SCOPED_TRACE("frame " + std::to_string(i));
    EXPECT_DOUBLE_EQ(native.frames()[i].timestamp_s, recording.frames()[i].timestamp_s);
    ExpectDepthEqual(native.ReadDepthMeters(i), content.depth_mm[i]);
    // The JPEG in the native folder is the MJPEG block itself.
    EXPECT_EQ(native.ColorPath(i).extension(), ".jpg");
    const std::string copied = ReadTextFile(native.ColorPath(i));
    const std::vector<uint8_t> block = recording.frame_source()->ReadEncodedColor(i);
    EXPECT_EQ(copied, std::string(block.begin(), block.end()));
    EXPECT_EQ(MeanAbsDifference(native.ReadColor(i), recording.ReadColor(i)), 0.0);
  }
  const std::string info = RecordingInfoToText(recording, ComputeRecordingStats(recording, {}));
  EXPECT_TRUE(Contains(info, "(k4a)")) << info;
  EXPECT_TRUE(Contains(info, "DEPTH (b16g")) << info;
}

TEST(K4aReader, DepthDelayPairsColourWithItsCaptureAndIncompleteCapturesAreSkipped) {
  ScopedTempDir dir;
  const fs::path file = dir / "delay.mkv";
  MkvSpec spec;
  spec.captures = 7;
  // Colour exposed 20 ms before depth: without the delay, colour k would pair with depth k-1.
  spec.depth_delay_ns = 20'000'000;
  spec.captures_without_color = {3};
  const MkvContent content = WriteMkv(file, spec);
  const Recording recording = ReadK4aRecording(file, {});
  ASSERT_EQ(recording.NumFrames(), 6u);
  const std::vector<int> captures = {0, 1, 2, 4, 5, 6};
  for (size_t i = 0; i < captures.size(); ++i) {
    SCOPED_TRACE("frame " + std::to_string(i));
    const int k = captures[i];
    ExpectDepthEqual(recording.ReadDepthMeters(i), content.depth_mm[k]);
    EXPECT_LT(MeanAbsDifference(recording.ReadColor(i), content.color[k]), 2.0);
    const int64_t device_us = content.depth_block_ns[k] / 1000 + spec.start_offset_ns / 1000;
    EXPECT_DOUBLE_EQ(recording.frames()[i].timestamp_s, device_us * 1e-6);
    EXPECT_EQ(recording.frames()[i].depth, "DEPTH#" + std::to_string(k));
  }
  const std::vector<std::string> lines = recording.frame_source()->Describe();
  EXPECT_TRUE(Contains(lines.back(), "1 depth-only")) << lines.back();
}

TEST(K4aReader, RandomAndParallelAccessGiveTheSameFrames) {
  ScopedTempDir dir;
  const fs::path file = dir / "random.mkv";
  MkvSpec spec;
  spec.captures = 12;
  const MkvContent content = WriteMkv(file, spec);
  const Recording recording = ReadK4aRecording(file, {});
  ASSERT_EQ(recording.NumFrames(), 12u);
  for (size_t i : {11u, 0u, 7u, 3u, 3u, 10u, 1u}) {
    ExpectDepthEqual(recording.ReadDepthMeters(i), content.depth_mm[i]);
  }
  std::vector<std::thread> threads;
  std::vector<int> failures(4, 0);
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      for (int round = 0; round < 3; ++round) {
        for (size_t i = static_cast<size_t>(t); i < recording.NumFrames(); i += 2) {
          const cv::Mat depth = recording.ReadDepthMeters(i);
          const cv::Mat color = recording.ReadColor(i);
          cv::Mat units;
          depth.convertTo(units, CV_16U, 1000.0);
          if (cv::norm(units, content.depth_mm[i], cv::NORM_INF) != 0) ++failures[t];
          if (MeanAbsDifference(color, content.color[i]) > 2.0) ++failures[t];
        }
      }
    });
  }
  for (std::thread& thread : threads) thread.join();
  for (int t = 0; t < 4; ++t) EXPECT_EQ(failures[t], 0) << "thread " << t;
}

TEST(K4aReader, TracksAreFoundByTagBeforeName) {
  ScopedTempDir dir;
  const fs::path file = dir / "tags.mkv";
  MkvSpec spec;
  spec.captures = 2;
  spec.depth_name = "depth camera";  // renamed, but tagged K4A_DEPTH_TRACK
  spec.color_name = "rgb";
  spec.with_ir_track = false;
  WriteMkv(file, spec);
  EXPECT_EQ(ReadK4aRecording(file, {}).NumFrames(), 2u);

  // Without tags the names decide.
  const fs::path named = dir / "names.mkv";
  MkvSpec by_name;
  by_name.captures = 2;
  by_name.track_tags = false;
  WriteMkv(named, by_name);
  EXPECT_EQ(ReadK4aRecording(named, {}).NumFrames(), 2u);
}

TEST(K4aReader, RawColourFormats) {
  ScopedTempDir dir;
  for (const char* format : {"BGRA", "NV12"}) {
    SCOPED_TRACE(format);
    const fs::path file = dir / (std::string(format) + ".mkv");
    MkvSpec spec;
    spec.captures = 2;
    spec.color_fourcc = Fourcc(format[0] == 'B' ? "BGRA" : "NV12");
    const MkvContent content = WriteMkv(file, spec);
    const Recording recording = ReadK4aRecording(file, {});
    ASSERT_EQ(recording.NumFrames(), 2u);
    const cv::Mat color = recording.ReadColor(1);
    if (format[0] == 'B') {
      EXPECT_EQ(cv::norm(color, content.color[1], cv::NORM_INF), 0.0);
    } else {
      EXPECT_LT(MeanAbsDifference(color, content.color[1]), 4.0);
    }
  }
}

// --- bad input: one message naming the file, the track and the problem ---

TEST(K4aReader, TruncatedFileIsRejected) {
  ScopedTempDir dir;
  const fs::path file = dir / "full.mkv";
  MkvSpec spec;
  spec.captures = 6;
  WriteMkv(file, spec);
  const std::string bytes = ReadFileBytes(file);
  const fs::path cut = dir / "cut.mkv";
  WriteTestFile(cut, bytes.substr(0, bytes.size() * 6 / 10));
  const std::string message = InputErrorMessage([&] { ReadK4aRecording(cut, {}); });
  EXPECT_TRUE(Contains(message, cut.string())) << message;
  EXPECT_TRUE(Contains(message, "truncated")) << message;

  const fs::path header_only = dir / "header.mkv";
  WriteTestFile(header_only, bytes.substr(0, 200));
  EXPECT_TRUE(Contains(InputErrorMessage([&] { ReadK4aRecording(header_only, {}); }),
                       header_only.string()));
  const fs::path garbage = dir / "garbage.mkv";
  WriteTestFile(garbage, std::string(5000, 'x'));
  EXPECT_TRUE(Contains(InputErrorMessage([&] { ReadK4aRecording(garbage, {}); }), "Matroska"));
}

TEST(K4aReader, MissingDepthTrackIsRejected) {
  ScopedTempDir dir;
  const fs::path file = dir / "color_only.mkv";
  MkvSpec spec;
  spec.with_depth_track = false;
  spec.with_ir_track = false;
  WriteMkv(file, spec);
  const std::string message = InputErrorMessage([&] { ReadK4aRecording(file, {}); });
  EXPECT_TRUE(Contains(message, file.string())) << message;
  EXPECT_TRUE(Contains(message, "no DEPTH track")) << message;
  EXPECT_TRUE(Contains(message, "COLOR")) << message;  // lists the tracks there are
}

TEST(K4aReader, MissingCalibrationAttachmentIsRejected) {
  ScopedTempDir dir;
  const fs::path file = dir / "uncalibrated.mkv";
  MkvSpec spec;
  spec.with_calibration = false;
  WriteMkv(file, spec);
  const std::string message = InputErrorMessage([&] { ReadK4aRecording(file, {}); });
  EXPECT_TRUE(Contains(message, file.string())) << message;
  EXPECT_TRUE(Contains(message, "no calibration.json attachment")) << message;

  // A broken calibration names the attachment and the field.
  const fs::path broken = dir / "broken.mkv";
  CalibrationSpec no_color;
  no_color.with_color = false;
  WriteMkv(broken, MkvSpec{}, CalibrationJson(no_color));
  const std::string broken_message = InputErrorMessage([&] { ReadK4aRecording(broken, {}); });
  EXPECT_TRUE(Contains(broken_message, broken.string() + ": calibration.json")) << broken_message;
}

TEST(K4aReader, UnsupportedPixelFormatIsRejected) {
  ScopedTempDir dir;
  const fs::path file = dir / "h264.mkv";
  MkvSpec spec;
  spec.color_fourcc = Fourcc("H264");
  WriteMkv(file, spec);
  const std::string message = InputErrorMessage([&] { ReadK4aRecording(file, {}); });
  EXPECT_TRUE(Contains(message, file.string() + ": COLOR track: unsupported pixel format 'H264'"))
      << message;
}

TEST(K4aReader, FramesOfTheWrongSizeAreRejected) {
  ScopedTempDir dir;
  const fs::path mode = dir / "mode.mkv";
  MkvSpec wrong_mode;
  wrong_mode.depth_mode = "WFOV_UNBINNED";  // 1024x1024, but the track is 320x288
  WriteMkv(mode, wrong_mode);
  std::string message = InputErrorMessage([&] { ReadK4aRecording(mode, {}); });
  EXPECT_TRUE(Contains(message, mode.string() + ": DEPTH track: frames are 320x288")) << message;

  const fs::path short_blocks = dir / "short.mkv";
  MkvSpec short_spec;
  short_spec.depth_block_bytes = 1000;
  WriteMkv(short_blocks, short_spec);
  message = InputErrorMessage([&] { ReadK4aRecording(short_blocks, {}); });
  EXPECT_TRUE(Contains(message, short_blocks.string() + ": DEPTH track: block 0: 1000 bytes"))
      << message;

  const fs::path odd_color = dir / "odd.mkv";
  MkvSpec odd;
  odd.color_width = 1000;
  odd.color_height = 700;
  WriteMkv(odd_color, odd);
  message = InputErrorMessage([&] { ReadK4aRecording(odd_color, {}); });
  EXPECT_TRUE(Contains(message, "COLOR track: 1000x700")) << message;
}

TEST(K4aReader, CorruptColourFrameIsAnInputError) {
  ScopedTempDir dir;
  const fs::path file = dir / "corrupt.mkv";
  MkvSpec spec;
  spec.captures = 2;
  spec.color_fourcc = Fourcc("MJPG");
  WriteMkv(file, spec);
  // Overwrite the middle of the file (inside the first JPEG) with zeros.
  std::string bytes = ReadFileBytes(file);
  const size_t jpeg = bytes.find("\xff\xd8\xff");
  ASSERT_NE(jpeg, std::string::npos);
  for (size_t i = jpeg; i < jpeg + 600 && i < bytes.size(); ++i) bytes[i] = 0;
  WriteTestFile(file, bytes);
  const Recording recording = ReadK4aRecording(file, {});
  const std::string message = InputErrorMessage([&] { recording.ReadColor(0); });
  EXPECT_TRUE(Contains(message, file.string() + ": COLOR track")) << message;
}

TEST(K4aReader, RealRecordingIfPresent) {
  PAIRDEPTH_TEST_DATA_OR_SKIP(file, "azure_kinect/sample.mkv");
  const Recording recording = ReadK4aRecording(file, {});
  ASSERT_GT(recording.NumFrames(), 0u);
  const RgbdFrame frame = recording.ReadFrame(0);
  EXPECT_EQ(frame.depth_m.cols, recording.metadata().depth_camera.width);
}

}  // namespace
}  // namespace pairdepth
