#include "pairdepth/warp/optical_flow.h"

#include <algorithm>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "pairdepth/util/check.h"

namespace pairdepth {

void FlowOptions::Check() const {
  if (preset < 0 || preset > 2) THROW_INPUT_ERROR << "flow.preset: need 0, 1 or 2, got " << preset;
  if (downscale < 1 || downscale > 8) {
    THROW_INPUT_ERROR << "flow.downscale: need 1..8, got " << downscale;
  }
}

namespace {

cv::Mat Grey(const cv::Mat& image, int downscale) {
  cv::Mat grey;
  if (image.channels() == 3) {
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  } else {
    grey = image;
  }
  if (downscale > 1) {
    cv::Mat small;
    cv::resize(grey, small, cv::Size(), 1.0 / downscale, 1.0 / downscale, cv::INTER_AREA);
    return small;
  }
  return grey;
}

}  // namespace

cv::Mat BackwardFlow(const cv::Mat& previous, const cv::Mat& current, const FlowOptions& options) {
  options.Check();
  if (previous.size() != current.size() || previous.type() != current.type()) {
    THROW_INPUT_ERROR << "optical flow: frames of " << previous.size() << " and " << current.size()
                      << " (types " << previous.type() << ", " << current.type() << ") differ";
  }
  if (current.depth() != CV_8U || (current.channels() != 1 && current.channels() != 3)) {
    THROW_INPUT_ERROR << "optical flow: need 8-bit grey or BGR frames, got type " << current.type();
  }
  // DIS needs a few pixels per pyramid level; very small frames skip the downscale.
  const int downscale =
      std::min(options.downscale, std::max(1, std::min(current.cols, current.rows) / 32));
  const cv::Mat a = Grey(current, downscale), b = Grey(previous, downscale);
  // DIS: I0(x) ~ I1(x + flow(x)), so from the current frame to the previous one.
  cv::Ptr<cv::DISOpticalFlow> dis = cv::DISOpticalFlow::create(options.preset);
  cv::Mat flow;
  dis->calc(a, b, flow);
  if (downscale > 1) {
    cv::Mat full;
    cv::resize(flow, full, current.size(), 0, 0, cv::INTER_LINEAR);
    flow = full * static_cast<double>(downscale);
  }
  THROW_CHECK_EQ(flow.type(), CV_32FC2);
  return flow;
}

cv::Mat WarpToCurrent(const cv::Mat& previous_image, const cv::Mat& flow, int interpolation) {
  THROW_CHECK_EQ(flow.type(), CV_32FC2);
  THROW_CHECK_MSG(flow.size() == previous_image.size(),
                  "flow " << flow.size() << " for an image of " << previous_image.size());
  cv::Mat map(flow.size(), CV_32FC2);
  for (int y = 0; y < flow.rows; ++y) {
    const cv::Vec2f* f = flow.ptr<cv::Vec2f>(y);
    cv::Vec2f* m = map.ptr<cv::Vec2f>(y);
    for (int x = 0; x < flow.cols; ++x) {
      m[x] = cv::Vec2f(static_cast<float>(x) + f[x][0], static_cast<float>(y) + f[x][1]);
    }
  }
  cv::Mat out;
  cv::remap(previous_image, out, map, cv::noArray(), interpolation, cv::BORDER_CONSTANT,
            cv::Scalar::all(0));
  return out;
}

}  // namespace pairdepth
