#include "pairdepth/io/visualize.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "pairdepth/util/check.h"

namespace pairdepth {
namespace {

TEST(ColorizeDepth, MissingIsBlackAndRangeEndsDiffer) {
  cv::Mat depth(2, 3, CV_32FC1, cv::Scalar(0.0f));
  depth.at<float>(0, 1) = 1.0f;
  depth.at<float>(0, 2) = 4.0f;
  depth.at<float>(1, 0) = 9.0f;  // beyond the range: saturates like max
  const cv::Mat colored = ColorizeDepth(depth, 1.0, 4.0);
  ASSERT_EQ(colored.type(), CV_8UC3);
  EXPECT_EQ(colored.at<cv::Vec3b>(0, 0), cv::Vec3b(0, 0, 0));
  EXPECT_NE(colored.at<cv::Vec3b>(0, 1), colored.at<cv::Vec3b>(0, 2));
  EXPECT_EQ(colored.at<cv::Vec3b>(1, 0), colored.at<cv::Vec3b>(0, 2));
  EXPECT_NE(colored.at<cv::Vec3b>(0, 1), cv::Vec3b(0, 0, 0));
}

TEST(ColorizeError, InvalidIsGreySaturatesAndAddsABar) {
  cv::Mat error(40, 80, CV_32FC1, cv::Scalar(0.0f));
  error.at<float>(0, 1) = 0.05f;   // at the maximum
  error.at<float>(0, 2) = 0.5f;    // beyond: saturates
  error.at<float>(0, 3) = 0.025f;  // half way
  cv::Mat valid(40, 80, CV_8UC1, cv::Scalar(255));
  valid.at<uint8_t>(1, 0) = 0;
  const cv::Mat map = ColorizeError(error, valid, 0.05, 1000.0, "mm");
  ASSERT_EQ(map.type(), CV_8UC3);
  EXPECT_EQ(map.rows, 40);
  EXPECT_GT(map.cols, 80);  // the colour bar
  EXPECT_EQ(map.at<cv::Vec3b>(1, 0), cv::Vec3b(128, 128, 128));
  EXPECT_EQ(map.at<cv::Vec3b>(0, 1), map.at<cv::Vec3b>(0, 2));
  EXPECT_NE(map.at<cv::Vec3b>(0, 1), map.at<cv::Vec3b>(0, 3));
  EXPECT_NE(map.at<cv::Vec3b>(0, 0), map.at<cv::Vec3b>(0, 3));
  // Inferno is dark at 0 and bright at the maximum.
  const cv::Vec3b low = map.at<cv::Vec3b>(0, 0), high = map.at<cv::Vec3b>(0, 1);
  EXPECT_LT(low[0] + low[1] + low[2], high[0] + high[1] + high[2]);
}

TEST(MakeContactSheet, LaysOutRowsAtTileHeight) {
  std::vector<Tile> tiles;
  tiles.push_back({cv::Mat(100, 200, CV_8UC3, cv::Scalar(255, 0, 0)), "a"});
  tiles.push_back({cv::Mat(50, 50, CV_8UC1, cv::Scalar(128)), "b"});
  tiles.push_back({cv::Mat(60, 120, CV_8UC3, cv::Scalar(0, 255, 0)), "c"});
  const cv::Mat sheet = MakeContactSheet(tiles, 2, 80);
  const int caption = 18;
  // Row 1: 160 + 80 wide; row 2: 160 wide, padded.
  EXPECT_EQ(sheet.cols, 240);
  EXPECT_EQ(sheet.rows, 2 * (80 + caption));
  // The first tile's pixels are blue below its caption.
  EXPECT_EQ(sheet.at<cv::Vec3b>(caption + 40, 80), cv::Vec3b(255, 0, 0));
  EXPECT_EQ(sheet.at<cv::Vec3b>(caption + 40, 200), cv::Vec3b(128, 128, 128));
  EXPECT_EQ(sheet.at<cv::Vec3b>(80 + 2 * caption + 40, 80), cv::Vec3b(0, 255, 0));
}

TEST(PlotLines, DrawsTheSeriesInsideTheAxesAndTheMarker) {
  PlotSeries series;
  for (int k = -60; k <= 60; ++k) {
    series.x.push_back(k);
    series.y.push_back(std::abs(k - 20) * 0.1 + 1.0);
  }
  series.y[5] = std::nan("");  // skipped, not drawn as garbage
  series.color = cv::Scalar(255, 0, 0);
  PlotOptions options;
  options.title = "loss";
  options.markers_x = {20.0};
  options.marker_label = "best";
  const cv::Mat image = PlotLines({series}, options);
  ASSERT_EQ(image.type(), CV_8UC3);
  EXPECT_EQ(image.cols, options.width);
  EXPECT_EQ(image.rows, options.height);
  // The curve's colour appears, in the lower part of the plot near x = 20 (its minimum).
  int blue = 0, blue_low_centre = 0;
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x) {
      const cv::Vec3b p = image.at<cv::Vec3b>(y, x);
      if (p[0] > 200 && p[1] < 80 && p[2] < 80) {
        ++blue;
        // Plot area spans x in [80, width - 20]: x = 20 of [-60, 60] sits at 2/3.
        const int u = 80 + (options.width - 100) * 2 / 3;
        if (std::abs(x - u) < 10 && y > image.rows / 2) ++blue_low_centre;
      }
    }
  }
  EXPECT_GT(blue, 500);
  EXPECT_GT(blue_low_centre, 5);
  PlotSeries bad;
  bad.x = {1, 2};
  bad.y = {1};
  EXPECT_THROW(PlotLines({bad}, options), CheckError);
}

}  // namespace
}  // namespace pairdepth

namespace pairdepth {
namespace {

// A tall bar has large labels: the panel grows so that "44 mm" is not cut off; a short one
// keeps the width asked for.
TEST(ColorBarTest, PanelFitsItsLabels) {
  const cv::Mat tall = ColorBar(1170, 24, cv::COLORMAP_INFERNO, "44 mm", "0 mm", 56);
  int baseline = 0;
  const int text =
      cv::getTextSize("44 mm", cv::FONT_HERSHEY_SIMPLEX, 1170 / 900.0, 1, &baseline).width;
  EXPECT_GE(tall.cols, 24 + 8 + text);
  const cv::Mat short_bar = ColorBar(200, 16, cv::COLORMAP_TURBO, "2.5 m", "0.8 m", 48);
  EXPECT_EQ(short_bar.cols, 16 + 48 + 6);
  EXPECT_EQ(short_bar.rows, 200);
}

}  // namespace
}  // namespace pairdepth
