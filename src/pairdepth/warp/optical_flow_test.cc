#include "pairdepth/warp/optical_flow.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "pairdepth/util/check.h"

namespace pairdepth {
namespace {

// A smooth random texture (blurred noise), 8-bit BGR.
cv::Mat Texture(int width, int height, uint64_t seed) {
  cv::RNG rng(seed);
  cv::Mat noise(height, width, CV_32FC3);
  rng.fill(noise, cv::RNG::UNIFORM, 0.0, 255.0);
  cv::GaussianBlur(noise, noise, cv::Size(0, 0), 2.0);
  cv::Mat out;
  cv::normalize(noise, noise, 0, 255, cv::NORM_MINMAX);
  noise.convertTo(out, CV_8UC3);
  return out;
}

// current(x, y) = previous(x - sx, y - sy): the content moved by (sx, sy).
cv::Mat Shifted(const cv::Mat& previous, double sx, double sy) {
  const cv::Mat m = (cv::Mat_<double>(2, 3) << 1, 0, sx, 0, 1, sy);
  cv::Mat out;
  cv::warpAffine(previous, out, m, previous.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
  return out;
}

TEST(OpticalFlow, BackwardFlowPointsIntoThePreviousFrame) {
  const cv::Mat previous = Texture(320, 240, 1);
  const cv::Mat current = Shifted(previous, 4.5, -3.0);
  for (int downscale : {1, 2}) {
    FlowOptions o;
    o.downscale = downscale;
    const cv::Mat flow = BackwardFlow(previous, current, o);
    ASSERT_EQ(flow.type(), CV_32FC2);
    ASSERT_EQ(flow.size(), current.size());
    const cv::Rect inner(32, 32, current.cols - 64, current.rows - 64);
    const cv::Scalar mean = cv::mean(flow(inner));
    EXPECT_NEAR(mean[0], -4.5, 0.15) << "downscale " << downscale;
    EXPECT_NEAR(mean[1], 3.0, 0.15) << "downscale " << downscale;
    // Per pixel, too: 95 % of the interior within half a pixel.
    std::vector<cv::Mat> xy;
    cv::split(flow(inner), xy);
    const cv::Mat close = (cv::abs(xy[0] + 4.5) < 0.5) & (cv::abs(xy[1] - 3.0) < 0.5);
    EXPECT_GT(cv::countNonZero(close), 0.95 * inner.area()) << "downscale " << downscale;
  }
}

TEST(OpticalFlow, WarpToCurrentLinesThePreviousFrameUpWithTheCurrent) {
  const cv::Mat previous = Texture(320, 240, 2);
  const cv::Mat current = Shifted(previous, -6.0, 2.0);
  const cv::Mat flow = BackwardFlow(previous, current);
  const cv::Rect inner(32, 32, current.cols - 64, current.rows - 64);
  cv::Mat warped = WarpToCurrent(previous, flow, cv::INTER_LINEAR);
  cv::Mat diff_warped, diff_raw;
  cv::absdiff(warped(inner), current(inner), diff_warped);
  cv::absdiff(previous(inner), current(inner), diff_raw);
  const double warped_error = cv::mean(diff_warped)[0], raw_error = cv::mean(diff_raw)[0];
  EXPECT_LT(warped_error, 0.1 * raw_error) << warped_error << " vs " << raw_error;
  EXPECT_LT(warped_error, 4.0) << raw_error;

  // Nearest keeps the values of a float depth map (no blends of two depths); what falls
  // outside the previous image is 0.
  cv::Mat depth(previous.size(), CV_32FC1, cv::Scalar(2.0f));
  depth(cv::Rect(0, 0, 160, 240)).setTo(1.0f);
  cv::Mat zero_flow(previous.size(), CV_32FC2, cv::Scalar(0.3f, 0.0f));
  zero_flow.at<cv::Vec2f>(10, 10) = cv::Vec2f(-50.0f, 0.0f);  // lands left of the image
  const cv::Mat d = WarpToCurrent(depth, zero_flow);
  ASSERT_EQ(d.type(), CV_32FC1);
  EXPECT_EQ(d.at<float>(10, 10), 0.0f);
  EXPECT_EQ(d.at<float>(100, 159), 1.0f);
  EXPECT_EQ(d.at<float>(100, 160), 2.0f);
  EXPECT_EQ(cv::countNonZero((d != 1.0f) & (d != 2.0f) & (d != 0.0f)), 0);
}

TEST(OpticalFlow, BadInputIsAnInputError) {
  const cv::Mat a = Texture(64, 48, 3), b = Texture(80, 48, 3);
  EXPECT_THROW(BackwardFlow(a, b), InputError);
  cv::Mat grey;
  cv::cvtColor(a, grey, cv::COLOR_BGR2GRAY);
  EXPECT_THROW(BackwardFlow(a, grey), InputError);
  cv::Mat f;
  a.convertTo(f, CV_32FC3);
  EXPECT_THROW(BackwardFlow(f, f), InputError);
  FlowOptions o;
  o.preset = 5;
  EXPECT_THROW(BackwardFlow(a, a, o), InputError);
  // Identical frames: no motion.
  const cv::Mat flow = BackwardFlow(a, a);
  EXPECT_LT(cv::norm(flow, cv::NORM_INF), 0.05);
}

}  // namespace
}  // namespace pairdepth
