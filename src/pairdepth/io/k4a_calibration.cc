// Azure Kinect calibration.json -> our cameras for one depth and colour mode.
//
// Facts from the Azure Kinect Sensor SDK (microsoft/Azure-Kinect-Sensor-SDK):
//  - src/calibration/calibration.c: the cameras are CalibrationInformation.Cameras[] with
//    Location "CALIBRATION_CameraLocationD0" (depth) and "CALIBRATION_CameraLocationPV0"
//    (colour); each has Intrinsics {ModelType, ModelParameterCount, ModelParameters},
//    Rt {Rotation (9, row-major), Translation (3, metres: the SDK multiplies by 1000 to get
//    its millimetres)}, SensorWidth, SensorHeight, MetricRadius.
//  - k4a_calibration_intrinsic_parameters_t: ModelParameters are cx, cy, fx, fy, k1..k6,
//    codx, cody, p2, p1 (p2 before p1), normalised by the sensor size, with (0, 0) at the
//    top-left corner of the top-left pixel.
//  - src/transformation/mode_specific_calibration.c: for a mode with a binned calibration
//    resolution (bw, bh), a crop offset (ox, oy) and an output size, the pixel intrinsics are
//    fx = fx_n bw, fy = fy_n bh, cx = cx_n bw - ox - 0.5, cy = cy_n bh - oy - 0.5 (the 0.5
//    moves the origin to the centre of the top-left pixel, OpenCV's and our convention).
//    Depth (sensor 1024x1024 only): NFOV_2X2BINNED {512,512}/{96,90}/320x288,
//    NFOV_UNBINNED {1024,1024}/{192,180}/640x576, WFOV_2X2BINNED {512,512}/{0,0}/512x512,
//    WFOV_UNBINNED and PASSIVE_IR {1024,1024}/{0,0}/1024x1024. Colour from a 4:3 sensor
//    calibration: 720P {1280,960}/{0,120}, 1080P {1920,1440}/{0,180}, 1440P {2560,1920}/{0,240},
//    1536P {2048,1536}/{0,0}, 2160P {3840,2880}/{0,360}, 3072P {4096,3072}/{0,0}; a legacy
//    16:9 calibration is first re-normalised to 4:3 through {4096,2304}/{0,-384}/4096x3072.
//  - src/transformation/intrinsic_transformation.c: Brown-Conrady projection is OpenCV's
//    rational model (radial (1+k1 r²+k2 r⁴+k3 r⁶)/(1+k4 r²+k5 r⁴+k6 r⁶), tangential
//    2 p1 x y + p2 (r² + 2x²) and p1 (r² + 2y²) + 2 p2 x y); the centre of distortion
//    (codx, cody) is subtracted first and "set to 0 for Brown Conrady". The deprecated
//    Rational6KT model has a different tangential term. A point whose undistorted radius
//    exceeds MetricRadius (1.7 when the file has 0) is "invalid" in the SDK; our camera has
//    no such limit, and those rays fall outside the image in practice.
//  - src/transformation/extrinsic_transformation.c: each camera's Rt maps points of the
//    device's reference frame into that camera (world_to_camera); source_to_target =
//    world_to_target * inverse(world_to_source).

#include <Eigen/Core>
#include <cmath>
#include <sstream>

#include "pairdepth/io/k4a_reader.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/json.h"

namespace pairdepth {
namespace {

struct ModeInfo {
  int binned_width = 0;
  int binned_height = 0;
  int crop_x = 0;
  int crop_y = 0;
  int width = 0;
  int height = 0;
};

bool DepthModeInfo(const std::string& mode, ModeInfo* info) {
  if (mode == "NFOV_2X2BINNED" || mode == "NFOV_BINNED") {
    *info = {512, 512, 96, 90, 320, 288};
  } else if (mode == "NFOV_UNBINNED") {
    *info = {1024, 1024, 192, 180, 640, 576};
  } else if (mode == "WFOV_2X2BINNED" || mode == "WFOV_BINNED") {
    *info = {512, 512, 0, 0, 512, 512};
  } else if (mode == "WFOV_UNBINNED" || mode == "PASSIVE_IR") {
    *info = {1024, 1024, 0, 0, 1024, 1024};
  } else {
    return false;
  }
  return true;
}

bool ColorModeInfo(const std::string& mode, ModeInfo* info) {
  if (mode == "720P") {
    *info = {1280, 960, 0, 120, 1280, 720};
  } else if (mode == "1080P") {
    *info = {1920, 1440, 0, 180, 1920, 1080};
  } else if (mode == "1440P") {
    *info = {2560, 1920, 0, 240, 2560, 1440};
  } else if (mode == "1536P") {
    *info = {2048, 1536, 0, 0, 2048, 1536};
  } else if (mode == "2160P") {
    *info = {3840, 2880, 0, 360, 3840, 2160};
  } else if (mode == "3072P") {
    *info = {4096, 3072, 0, 0, 4096, 3072};
  } else {
    return false;
  }
  return true;
}

// The normalised parameters of one camera, as in the file.
struct RawCamera {
  int sensor_width = 0;
  int sensor_height = 0;
  double cx = 0, cy = 0, fx = 0, fy = 0;  // normalised, 0-cornered
  double k[6] = {0, 0, 0, 0, 0, 0};
  double p1 = 0, p2 = 0;
  Rigid3d camera_from_world;
};

RawCamera ParseCamera(const JsonField& cameras, const std::string& location,
                      const std::string& what) {
  const size_t n = cameras.ArraySize();
  for (size_t i = 0; i < n; ++i) {
    const JsonField camera = cameras[i];
    if (!camera.Has("Location") || !camera["Location"].value().is_string() ||
        camera["Location"].String() != location) {
      continue;
    }
    RawCamera raw;
    const JsonField intrinsics = camera["Intrinsics"];
    const std::string model = intrinsics["ModelType"].String();
    if (model != "CALIBRATION_LensDistortionModelBrownConrady") {
      intrinsics["ModelType"].Fail(
          "lens model " + model +
          " is not supported (only CALIBRATION_LensDistortionModelBrownConrady, the model of "
          "retail Azure Kinect and Femto devices; Rational6KT was used by early internal "
          "devices only and has a different tangential term)");
    }
    const long long count = intrinsics["ModelParameterCount"].Integer();
    if (count < 14) {
      intrinsics["ModelParameterCount"].Fail("expected at least 14 parameters, got " +
                                             std::to_string(count));
    }
    const std::vector<double> v = intrinsics["ModelParameters"].FiniteDoubleArray(0);
    if (v.size() < 14) {
      intrinsics["ModelParameters"].Fail(
          "expected at least 14 numbers (cx, cy, fx, fy, k1..k6, "
          "codx, cody, p2, p1), got " +
          std::to_string(v.size()));
    }
    raw.cx = v[0];
    raw.cy = v[1];
    raw.fx = v[2];
    raw.fy = v[3];
    for (int j = 0; j < 6; ++j) raw.k[j] = v[4 + j];
    const double codx = v[10], cody = v[11];
    raw.p2 = v[12];
    raw.p1 = v[13];
    if (codx != 0.0 || cody != 0.0) {
      std::ostringstream message;
      message << "centre of distortion (codx, cody) = (" << codx << ", " << cody
              << ") is not zero; the Brown-Conrady model of the SDK has it at 0 and OpenCV's "
                 "model cannot represent it";
      intrinsics["ModelParameters"].Fail(message.str());
    }
    if (!(raw.fx > 0.0) || !(raw.fy > 0.0)) {
      intrinsics["ModelParameters"].Fail("focal lengths fx, fy must be positive");
    }
    raw.sensor_width = static_cast<int>(camera["SensorWidth"].PositiveInteger());
    raw.sensor_height = static_cast<int>(camera["SensorHeight"].PositiveInteger());
    if (raw.sensor_width > 100000 || raw.sensor_height > 100000) {
      camera["SensorWidth"].Fail("sensor size out of range");
    }
    camera["MetricRadius"].FiniteDouble();  // required by the SDK; not representable here
    const JsonField rt = camera["Rt"];
    const std::vector<double> r = rt["Rotation"].FiniteDoubleArray(9);
    const std::vector<double> t = rt["Translation"].FiniteDoubleArray(3);
    Eigen::Matrix<double, 3, 4> matrix;
    for (int row = 0; row < 3; ++row) {
      for (int col = 0; col < 3; ++col) matrix(row, col) = r[3 * row + col];
      matrix(row, 3) = t[row];
    }
    const Eigen::Matrix3d rotation = matrix.leftCols<3>();
    const double orthogonality =
        (rotation.transpose() * rotation - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
    if (!(orthogonality < 1e-3) || !(rotation.determinant() > 0.0)) {
      rt["Rotation"].Fail("not a rotation matrix (R^T R differs from I by " +
                          std::to_string(orthogonality) + ")");
    }
    if (!(matrix.col(3).cwiseAbs().maxCoeff() < 10.0)) {
      rt["Translation"].Fail("translation of more than 10 m (the file stores metres)");
    }
    raw.camera_from_world = Rigid3d::FromMatrix3x4(matrix);
    return raw;
  }
  cameras.Fail("no " + what + " camera (Location \"" + location + "\")");
}

// transformation_get_mode_specific_camera_calibration with pixelized output.
PinholeCamera ToModeCamera(const RawCamera& raw, const ModeInfo& mode) {
  PinholeCamera camera;
  camera.width = mode.width;
  camera.height = mode.height;
  camera.fx = raw.fx * mode.binned_width;
  camera.fy = raw.fy * mode.binned_height;
  camera.cx = raw.cx * mode.binned_width - mode.crop_x - 0.5;
  camera.cy = raw.cy * mode.binned_height - mode.crop_y - 0.5;
  // Ours: k1, k2, p1, p2, k3, k4, k5, k6.
  camera.distortion = {raw.k[0], raw.k[1], raw.p1, raw.p2, raw.k[2], raw.k[3], raw.k[4], raw.k[5]};
  camera.distortion_model = DistortionModel::kBrownConrady;
  return camera;
}

}  // namespace

bool K4aDepthModeSize(const std::string& mode, int* width, int* height) {
  ModeInfo info;
  if (!DepthModeInfo(mode, &info)) return false;
  *width = info.width;
  *height = info.height;
  return true;
}

K4aCalibration ParseK4aCalibration(const std::string& text, const std::string& depth_mode,
                                   const std::string& color_mode, const std::string& name) {
  ModeInfo depth_info, color_info;
  if (!DepthModeInfo(depth_mode, &depth_info)) {
    THROW_INPUT_ERROR << name << ": unknown depth mode '" << depth_mode
                      << "' (NFOV_2X2BINNED, NFOV_UNBINNED, WFOV_2X2BINNED, WFOV_UNBINNED or "
                         "PASSIVE_IR)";
  }
  if (!ColorModeInfo(color_mode, &color_info)) {
    THROW_INPUT_ERROR << name << ": unknown colour mode '" << color_mode
                      << "' (720P, 1080P, 1440P, 1536P, 2160P or 3072P)";
  }
  const Json root = ParseJson(text, name);
  const JsonField top(name, &root);
  const JsonField cameras = top["CalibrationInformation"]["Cameras"];
  const RawCamera depth = ParseCamera(cameras, "CALIBRATION_CameraLocationD0", "depth");
  RawCamera color = ParseCamera(cameras, "CALIBRATION_CameraLocationPV0", "colour");

  if (depth.sensor_width != 1024 || depth.sensor_height != 1024) {
    THROW_INPUT_ERROR << name << ": depth camera: sensor is " << depth.sensor_width << "x"
                      << depth.sensor_height
                      << "; the SDK's depth modes are defined for the 1024x1024 sensor only";
  }
  // Integer arithmetic as the SDK tests the aspect ratio.
  if (color.sensor_width * 9 / 16 == color.sensor_height) {
    // Legacy 16:9 calibration: re-normalise to the 4:3 sensor (still 0-cornered).
    const ModeInfo legacy{4096, 2304, 0, -384, 4096, 3072};
    color.cx = (color.cx * legacy.binned_width - legacy.crop_x) / legacy.width;
    color.cy = (color.cy * legacy.binned_height - legacy.crop_y) / legacy.height;
    color.fx = color.fx * legacy.binned_width / legacy.width;
    color.fy = color.fy * legacy.binned_height / legacy.height;
  } else if (color.sensor_width * 3 / 4 != color.sensor_height) {
    THROW_INPUT_ERROR << name << ": colour camera: sensor " << color.sensor_width << "x"
                      << color.sensor_height << " is neither 4:3 nor 16:9";
  }

  K4aCalibration calibration;
  calibration.depth_mode = depth_mode;
  calibration.color_mode = color_mode;
  calibration.depth.camera = ToModeCamera(depth, depth_info);
  calibration.color.camera = ToModeCamera(color, color_info);
  calibration.depth.camera_from_depth = Rigid3d::Identity();
  calibration.color.camera_from_depth = color.camera_from_world * depth.camera_from_world.Inverse();
  for (const auto* camera : {&calibration.depth.camera, &calibration.color.camera}) {
    const std::string problem = camera->Validate();
    if (!problem.empty()) {
      THROW_INPUT_ERROR << name << ": "
                        << (camera == &calibration.depth.camera ? "depth" : "colour")
                        << " camera in mode "
                        << (camera == &calibration.depth.camera ? depth_mode : color_mode) << ": "
                        << problem;
    }
  }
  return calibration;
}

}  // namespace pairdepth
