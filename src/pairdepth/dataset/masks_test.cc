#include "pairdepth/dataset/masks.h"

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "pairdepth/io/image_io.h"
#include "pairdepth/util/testing.h"

namespace fs = std::filesystem;

namespace pairdepth {
namespace {

TEST(DepthRangeMask, KeepsTheLargestRegionAndFillsItsHoles) {
  cv::Mat depth(60, 80, CV_32FC1, cv::Scalar(3.5f));  // background: out of range
  depth(cv::Rect(20, 10, 30, 40)).setTo(1.2f);        // the figure, 1200 px
  depth(cv::Rect(30, 20, 4, 4)).setTo(0.0f);          // a hole inside it
  depth(cv::Rect(35, 10, 2, 12)).setTo(0.0f);         // a slit from its top edge
  depth(cv::Rect(65, 5, 6, 6)).setTo(1.0f);           // a smaller blob in range
  DepthRangeMaskOptions options;
  options.min_m = 0.5;
  options.max_m = 2.0;
  const cv::Mat mask = DepthRangeMask(depth, options);
  ASSERT_EQ(mask.type(), CV_8UC1);
  EXPECT_EQ(mask.at<uint8_t>(21, 31), 255);  // the hole is filled
  EXPECT_EQ(mask.at<uint8_t>(16, 35), 255);  // the slit is closed
  EXPECT_EQ(mask.at<uint8_t>(8, 68), 0);     // the smaller blob is dropped
  EXPECT_EQ(mask.at<uint8_t>(5, 5), 0);      // background
  EXPECT_NEAR(cv::countNonZero(mask), 1200, 12);

  options.max_m = 0.9;  // nothing in range
  EXPECT_EQ(cv::countNonZero(DepthRangeMask(depth, options)), 0);
  options.max_m = 0.4;
  EXPECT_TRUE(Contains(InputErrorMessage([&] { options.Check(); }), "need 0 <= min < max"));
}

// Dark cloth: the LQ lost half the figure's pixels at random. The figure is still the
// region found (closed before the regions are counted), not a solid blob a quarter its size.
TEST(DepthRangeMask, AFigureWithHalfItsPixelsLostIsStillTheRegion) {
  cv::Mat depth(60, 80, CV_32FC1, cv::Scalar(3.5f));
  depth(cv::Rect(10, 10, 30, 40)).setTo(1.2f);  // the figure, 1200 px
  cv::RNG rng(7);
  for (int y = 10; y < 50; ++y) {
    for (int x = 10; x < 40; ++x) {
      if (rng.uniform(0.0, 1.0) < 0.5) depth.at<float>(y, x) = 0.0f;
    }
  }
  depth(cv::Rect(55, 20, 15, 20)).setTo(1.0f);  // a solid blob in range, 300 px
  const cv::Mat mask = DepthRangeMask(depth, DepthRangeMaskOptions{});
  EXPECT_EQ(mask.at<uint8_t>(30, 25), 255);  // the figure
  EXPECT_EQ(mask.at<uint8_t>(30, 60), 0);    // not the blob
  EXPECT_NEAR(cv::countNonZero(mask(cv::Rect(10, 10, 30, 40))), 1200, 60);
}

TEST(MaskFiles, FoundByTheDepthFileNameAndChecked) {
  ScopedTempDir dir;
  cv::Mat mask(6, 8, CV_8UC1, cv::Scalar(0));
  mask.at<uint8_t>(2, 3) = 200;
  WriteImage(dir.path() / "000007.png", mask, false);
  EXPECT_EQ(FindMaskFile(dir.path(), "rec/depth/000007.png"), dir.path() / "000007.png");
  EXPECT_TRUE(FindMaskFile(dir.path(), "rec/depth/000008.png").empty());
  const cv::Mat read = ReadMaskImage(dir.path() / "000007.png", {8, 6});
  EXPECT_EQ(read.at<uint8_t>(2, 3), 255);
  EXPECT_EQ(cv::countNonZero(read), 1);
  EXPECT_TRUE(Contains(InputErrorMessage([&] {
                         ReadMaskImage(dir.path() / "000007.png", {16, 12});
                       }),
                       "mask is 8x6, the LQ depth is 16x12"));
  WriteTestFile(dir.path() / "bad.png", "not a png");
  EXPECT_TRUE(Contains(InputErrorMessage([&] {
                         ReadMaskImage(dir.path() / "bad.png", {8, 6});
                       }),
                       "bad.png: cannot decode"));
  EXPECT_EQ(ParseMaskSource("range"), MaskSource::kRange);
  EXPECT_TRUE(Contains(InputErrorMessage([] { ParseMaskSource("person"); }),
                       "expected none, range or folder"));
}

}  // namespace
}  // namespace pairdepth
