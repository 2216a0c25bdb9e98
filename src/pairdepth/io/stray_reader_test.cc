#include "pairdepth/io/stray_reader.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>
#include <random>
#include <thread>

#include "pairdepth/io/image_io.h"
#include "pairdepth/io/readers.h"
#include "pairdepth/io/testing.h"
#include "pairdepth/io/video.h"
#include "pairdepth/util/testing.h"

namespace fs = std::filesystem;

namespace pairdepth {
namespace {

struct StraySpec {
  int frames = 14;
  int video_width = 320;
  int video_height = 240;
  int depth_width = 64;  // the LiDAR's 256x192, scaled down with the video
  int depth_height = 48;
  int gop = 5;
  std::string header = "timestamp, frame, x, y, z, qx, qy, qz, qw";
  bool per_frame_intrinsics = false;
};

struct StrayContent {
  std::vector<cv::Mat> color;     // per video frame
  std::vector<cv::Mat> depth_mm;  // per frame
  std::vector<double> timestamps;
};

cv::Mat Pattern(int width, int height, int k) {
  cv::Mat image(height, width, CV_8UC3);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      image.at<cv::Vec3b>(y, x) =
          cv::Vec3b(static_cast<uchar>((x * 255) / width), static_cast<uchar>((y * 255) / height),
                    static_cast<uchar>(15 * k + 10));
    }
  }
  cv::rectangle(image, cv::Rect((k * 19) % (width - 40), height / 2, 40, 40),
                cv::Scalar(255, 255, 255), cv::FILLED);
  return image;
}

StrayContent WriteStray(const fs::path& folder, const StraySpec& spec = {}) {
  StrayContent content;
  fs::create_directories(folder / "depth");
  fs::create_directories(folder / "confidence");
  {
    VideoFileWriter writer(folder / "rgb.mp4", "mpeg4", spec.video_width, spec.video_height, 30.0,
                           spec.gop);
    for (int k = 0; k < spec.frames; ++k) {
      content.color.push_back(Pattern(spec.video_width, spec.video_height, k));
      writer.Write(content.color.back());
    }
    writer.Finish();
  }
  const double fx = 0.85 * spec.video_width, cx = 0.5 * spec.video_width - 1.25,
               cy = 0.5 * spec.video_height + 0.75;
  WriteTestFile(folder / "camera_matrix.csv", std::to_string(fx) + ",0.0," + std::to_string(cx) +
                                                  "\n0.0," + std::to_string(fx) + "," +
                                                  std::to_string(cy) + "\n0.0,0.0,1.0\n");
  std::string odometry = spec.header + (spec.per_frame_intrinsics ? ", fx, fy, cx, cy" : "") + "\n";
  std::mt19937 rng(5);
  std::uniform_int_distribution<int> value(0, 8000);
  for (int k = 0; k < spec.frames; ++k) {
    const double t = 1234.5 + k / 60.0;
    char line[256];
    std::snprintf(line, sizeof(line), "%.9f, %06d, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0, 1.0", t, k);
    content.timestamps.push_back(std::stod(line));
    odometry += line;
    if (spec.per_frame_intrinsics) {
      std::snprintf(line, sizeof(line), ", %.3f, %.3f, %.3f, %.3f", fx * 1.02, fx * 1.02, cx, cy);
      odometry += line;
    }
    odometry += "\n";
    cv::Mat depth(spec.depth_height, spec.depth_width, CV_16UC1);
    for (int y = 0; y < depth.rows; ++y) {
      for (int x = 0; x < depth.cols; ++x)
        depth.at<uint16_t>(y, x) = static_cast<uint16_t>(value(rng));
    }
    char name[32];
    std::snprintf(name, sizeof(name), "%06d.png", k);
    WriteDepthPng16(folder / "depth" / name, depth, true);
    WriteDepthPng16(folder / "confidence" / name, cv::Mat(depth.size(), CV_16UC1, cv::Scalar(2)),
                    true);
    content.depth_mm.push_back(depth);
  }
  WriteTestFile(folder / "odometry.csv", odometry);
  return content;
}

TEST(StrayReader, ReadsFramesTimestampsAndTwoCameras) {
  ScopedTempDir dir;
  const fs::path folder = dir / "scan";
  const StrayContent content = WriteStray(folder);
  EXPECT_EQ(DetectRecordingFormat(folder), RecordingFormat::kStray);
  const Recording recording = ReadStrayRecording(folder, {});
  EXPECT_EQ(recording.source_format(), "stray");
  ASSERT_EQ(recording.NumFrames(), 14u);
  const RecordingMetadata& metadata = recording.metadata();
  EXPECT_EQ(metadata.color_camera.width, 320);
  EXPECT_EQ(metadata.color_camera.height, 240);
  EXPECT_NEAR(metadata.color_camera.fx, 0.85 * 320, 1e-5);
  EXPECT_NEAR(metadata.color_camera.cx, 158.75, 1e-5);
  EXPECT_NEAR(metadata.color_camera.cy, 120.75, 1e-5);
  EXPECT_EQ(metadata.depth_camera, metadata.color_camera.Rescaled(64, 48));
  EXPECT_EQ(metadata.color_from_depth.translation.norm(), 0.0);
  EXPECT_EQ(metadata.depth_unit_m, 0.001);
  for (size_t i = 0; i < recording.NumFrames(); ++i) {
    SCOPED_TRACE("frame " + std::to_string(i));
    const RgbdFrame frame = recording.ReadFrame(i);
    EXPECT_DOUBLE_EQ(frame.timestamp_s, content.timestamps[i]);
    ExpectDepthEqual(frame.depth_m, content.depth_mm[i]);
    EXPECT_LT(MeanAbsDifference(frame.color, content.color[i]), 3.0);
  }
  EXPECT_FALSE(recording.frame_source()->Describe().empty());
}

TEST(StrayReader, RandomAccessSeeksToThePreviousKeyframe) {
  ScopedTempDir dir;
  const fs::path folder = dir / "scan";
  const StrayContent content = WriteStray(folder);
  const Recording recording = ReadStrayRecording(folder, {});
  // Backwards, across keyframes (every 5th), repeated and mid-GOP.
  for (size_t i : {13u, 12u, 2u, 9u, 9u, 0u, 6u, 4u, 11u, 5u}) {
    SCOPED_TRACE("frame " + std::to_string(i));
    const cv::Mat color = recording.ReadColor(i);
    EXPECT_LT(MeanAbsDifference(color, content.color[i]), 3.0);
    // Any other frame differs clearly: the right one was decoded.
    for (size_t j = 0; j < content.color.size(); ++j) {
      if (j != i) {
        EXPECT_GT(MeanAbsDifference(color, content.color[j]), 3.0) << "vs " << j;
      }
    }
  }
  std::vector<std::thread> threads;
  std::vector<int> failures(3, 0);
  for (int t = 0; t < 3; ++t) {
    threads.emplace_back([&, t] {
      for (size_t i = static_cast<size_t>(t); i < recording.NumFrames(); i += 3) {
        if (MeanAbsDifference(recording.ReadColor(i), content.color[i]) > 3.0) ++failures[t];
      }
    });
  }
  for (std::thread& thread : threads) thread.join();
  for (int t = 0; t < 3; ++t) EXPECT_EQ(failures[t], 0);
}

TEST(StrayReader, NewerOdometryWithPerFrameIntrinsicsReads) {
  ScopedTempDir dir;
  const fs::path folder = dir / "scan";
  StraySpec spec;
  spec.frames = 3;
  spec.per_frame_intrinsics = true;
  WriteStray(folder, spec);
  EXPECT_EQ(ReadStrayRecording(folder, {}).NumFrames(), 3u);
}

TEST(StrayReader, BadInputNamesTheFileAndTheProblem) {
  ScopedTempDir dir;
  const fs::path folder = dir / "scan";
  StraySpec spec;
  spec.frames = 4;
  WriteStray(folder, spec);
  const std::string odometry = ReadFileBytes(folder / "odometry.csv");

  // Timestamps that go back.
  std::string swapped = spec.header + "\n1.5, 000000, 0,0,0,0,0,0,1\n1.2, 000001, 0,0,0,0,0,0,1\n";
  WriteTestFile(folder / "odometry.csv", swapped);
  std::string message = InputErrorMessage([&] { ReadStrayRecording(folder, {}); });
  EXPECT_TRUE(Contains(message, "odometry.csv line 3: timestamp 1.2 is not after 1.5")) << message;

  // A wrong header.
  WriteTestFile(folder / "odometry.csv", "time, index\n1.0, 0\n");
  message = InputErrorMessage([&] { ReadStrayRecording(folder, {}); });
  EXPECT_TRUE(Contains(message, "odometry.csv line 1")) << message;

  // A frame beyond the video, a frame without its depth PNG.
  WriteTestFile(folder / "odometry.csv",
                spec.header + "\n1.0, 000000, 0,0,0,0,0,0,1\n2.0, 000009, 0,0,0,0,0,0,1\n");
  message = InputErrorMessage([&] { ReadStrayRecording(folder, {}); });
  EXPECT_TRUE(Contains(message, "odometry.csv line 3: frame 9 has no depth/000009.png")) << message;
  fs::copy_file(folder / "depth" / "000000.png", folder / "depth" / "000009.png");
  message = InputErrorMessage([&] { ReadStrayRecording(folder, {}); });
  EXPECT_TRUE(Contains(message, "beyond the 4 frames of rgb.mp4")) << message;
  WriteTestFile(folder / "odometry.csv", odometry);

  // A camera matrix that is not one.
  const std::string matrix = ReadFileBytes(folder / "camera_matrix.csv");
  WriteTestFile(folder / "camera_matrix.csv", "1,2\n3,4\n");
  message = InputErrorMessage([&] { ReadStrayRecording(folder, {}); });
  EXPECT_TRUE(Contains(message, "camera_matrix.csv line 1: expected 3 numbers")) << message;
  WriteTestFile(folder / "camera_matrix.csv", "2000,0,1500\n0,2000,1000\n0,0,1\n");
  message = InputErrorMessage([&] { ReadStrayRecording(folder, {}); });
  EXPECT_TRUE(Contains(message, "outside the 320x240 video")) << message;
  WriteTestFile(folder / "camera_matrix.csv", matrix);

  // A truncated video.
  const std::string video = ReadFileBytes(folder / "rgb.mp4");
  WriteTestFile(folder / "rgb.mp4", video.substr(0, video.size() / 3));
  message = InputErrorMessage([&] { ReadStrayRecording(folder, {}); });
  EXPECT_TRUE(Contains(message, (folder / "rgb.mp4").string())) << message;

  // No video at all.
  fs::remove(folder / "rgb.mp4");
  message = InputErrorMessage([&] { ReadStrayRecording(folder, {}); });
  EXPECT_TRUE(Contains(message, "no rgb.mp4")) << message;
}

TEST(StrayReader, RealScanIfPresent) {
  PAIRDEPTH_TEST_DATA_OR_SKIP(folder, "stray_scanner");
  const Recording recording = ReadStrayRecording(folder, {});
  ASSERT_GT(recording.NumFrames(), 0u);
  const RgbdFrame frame = recording.ReadFrame(0);
  EXPECT_EQ(frame.depth_m.cols, recording.metadata().depth_camera.width);
}

}  // namespace
}  // namespace pairdepth
