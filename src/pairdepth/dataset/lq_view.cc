// LQ colour into the LQ depth camera's view (shared by the dataset builder and infer/).

#include "pairdepth/dataset/lq_view.h"

#include <opencv2/imgproc.hpp>

namespace pairdepth {

namespace {

bool IsIdentity(const Rigid3d& t) {
  return RotationDifferenceDeg(t, Rigid3d()) < 1e-9 && t.translation.norm() < 1e-12;
}

}  // namespace

LqColorMode LqColorModeFor(const RecordingMetadata& lq) {
  if (lq.IsRegistered()) return LqColorMode::kAsIs;
  if (IsIdentity(lq.color_from_depth) &&
      lq.color_camera.Rescaled(lq.depth_camera.width, lq.depth_camera.height) == lq.depth_camera) {
    return LqColorMode::kResize;
  }
  return LqColorMode::kWarp;
}

LqColorRegistration::LqColorRegistration(const RecordingMetadata& lq)
    : lq_(lq), mode_(LqColorModeFor(lq)), depth_to_color_(lq.depth_camera, lq.color_camera) {}

cv::Mat LqColorRegistration::InDepthView(const cv::Mat& color, const cv::Mat& depth_m) const {
  switch (mode_) {
    case LqColorMode::kAsIs:
      return color;
    case LqColorMode::kResize: {
      cv::Mat resized;
      cv::resize(color, resized, cv::Size(lq_.depth_camera.width, lq_.depth_camera.height), 0, 0,
                 cv::INTER_AREA);
      return resized;
    }
    case LqColorMode::kWarp:
      break;
  }
  return depth_to_color_.SampleColor(depth_m, color, lq_.color_from_depth);
}

cv::Mat LqColorInDepthView(const RecordingMetadata& lq, const cv::Mat& color,
                           const cv::Mat& depth_m) {
  return LqColorRegistration(lq).InDepthView(color, depth_m);
}

}  // namespace pairdepth
