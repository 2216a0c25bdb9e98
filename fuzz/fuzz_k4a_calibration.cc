// libFuzzer target for ParseK4aCalibration (Azure Kinect / Orbbec Femto calibration.json).
//
// The first input byte picks the depth and colour modes; the rest is the JSON text.
// Properties: accepted cameras pass PinholeCamera::Validate() and have the mode's size; the
// depth camera's extrinsic is the identity and the colour camera's is a finite rigid
// transform with a unit quaternion; the optical axis projects to the principal point. Only
// InputError is caught; anything else is a finding.

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "pairdepth/io/k4a_reader.h"
#include "pairdepth/util/check.h"

namespace {

[[noreturn]] void Fail(const std::string& what) {
  std::fprintf(stderr, "fuzz_k4a_calibration: property failed: %s\n", what.c_str());
  std::abort();
}

const char* const kDepthModes[] = {"NFOV_2X2BINNED", "NFOV_UNBINNED", "WFOV_2X2BINNED",
                                   "WFOV_UNBINNED", "PASSIVE_IR"};
const int kDepthSizes[][2] = {{320, 288}, {640, 576}, {512, 512}, {1024, 1024}, {1024, 1024}};
const char* const kColorModes[] = {"720P", "1080P", "1440P", "1536P", "2160P", "3072P"};
const int kColorSizes[][2] = {{1280, 720},  {1920, 1080}, {2560, 1440},
                              {2048, 1536}, {3840, 2160}, {4096, 3072}};

void CheckCamera(const pairdepth::PinholeCamera& camera, const int size[2], const char* what) {
  const std::string problem = camera.Validate();
  if (!problem.empty()) Fail(std::string(what) + ": accepted an invalid camera: " + problem);
  if (camera.width != size[0] || camera.height != size[1]) Fail(std::string(what) + ": wrong size");
  Eigen::Vector2d pixel;
  if (!camera.Project(Eigen::Vector3d(0, 0, 1), &pixel)) Fail(std::string(what) + ": axis");
  if (std::abs(pixel.x() - camera.cx) > 1e-9 * (1 + std::abs(camera.cx)) ||
      std::abs(pixel.y() - camera.cy) > 1e-9 * (1 + std::abs(camera.cy))) {
    Fail(std::string(what) + ": the optical axis does not project to the principal point");
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const int depth_index = data[0] % 5;
  const int color_index = (data[0] / 5) % 6;
  const std::string text(reinterpret_cast<const char*>(data + 1), size - 1);
  pairdepth::K4aCalibration calibration;
  try {
    calibration = pairdepth::ParseK4aCalibration(text, kDepthModes[depth_index],
                                                 kColorModes[color_index], "calibration.json");
  } catch (const pairdepth::InputError&) {
    return 0;  // rejected: fine
  }
  CheckCamera(calibration.depth.camera, kDepthSizes[depth_index], "depth");
  CheckCamera(calibration.color.camera, kColorSizes[color_index], "colour");
  const pairdepth::Rigid3d& depth = calibration.depth.camera_from_depth;
  if (depth.translation.norm() != 0.0 || std::abs(depth.rotation.w()) != 1.0) {
    Fail("depth camera_from_depth is not the identity");
  }
  const pairdepth::Rigid3d& color = calibration.color.camera_from_depth;
  if (!color.translation.allFinite() || !color.rotation.coeffs().allFinite() ||
      std::abs(color.rotation.norm() - 1.0) > 1e-9) {
    Fail("colour camera_from_depth is not a finite rigid transform");
  }
  return 0;
}
