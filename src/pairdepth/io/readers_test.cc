// Tests for readers.h: TUM RGB-D lists and folders, time association, Open3D folders,
// format detection, and conversion to the native format.

#include "pairdepth/io/readers.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "pairdepth/io/image_io.h"
#include "pairdepth/io/recording.h"
#include "pairdepth/io/recording_writer.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/testing.h"

namespace fs = std::filesystem;

namespace pairdepth {
namespace {

fs::path Open3dSample() { return SourceDir() / "data/samples/open3d_rgbd"; }

using Pairs = std::vector<std::pair<size_t, size_t>>;

// ---------------------------------------------------------------------------------------------
// ParseTumList

constexpr const char* kRgbTxt = "rgb.txt";

TEST(ParseTumListTest, ReadsCommentsBlankLinesAndExtraSpaces) {
  const std::string text =
      "# color images\n"                                           // 1
      "# file: 'rgbd_dataset_freiburg1_xyz.bag'\n"                 // 2
      "# timestamp filename\n"                                     // 3
      "1305031102.175304 rgb/1305031102.175304.png\n"              // 4
      "\n"                                                         // 5
      "   1305031102.211214 \t  rgb/1305031102.211214.png   \r\n"  // 6
      "1305031102.243211 rgb/1305031102.243211.png";               // 7
  const std::vector<TumListEntry> entries = ParseTumList(text, kRgbTxt);
  ASSERT_EQ(entries.size(), 3u);
  EXPECT_EQ(entries[0].timestamp_s, 1305031102.175304);
  EXPECT_EQ(entries[0].path, "rgb/1305031102.175304.png");
  EXPECT_EQ(entries[0].line, 4u);
  EXPECT_EQ(entries[1].timestamp_s, 1305031102.211214);
  EXPECT_EQ(entries[1].path, "rgb/1305031102.211214.png");
  EXPECT_EQ(entries[1].line, 6u);
  EXPECT_EQ(entries[2].timestamp_s, 1305031102.243211);
  EXPECT_EQ(entries[2].line, 7u);
}

std::string TumMessageForLine3(const std::string& third) {
  const std::string text = "# header\n1.0 rgb/1.png\n" + third + "\n";
  return InputErrorMessage([&] { ParseTumList(text, kRgbTxt); });
}

TEST(ParseTumListTest, ThreeFields) {
  const std::string message = TumMessageForLine3("2.0 rgb/2.png extra");
  EXPECT_TRUE(Contains(message, "rgb.txt line 3")) << message;
  EXPECT_TRUE(Contains(message, "3 fields")) << message;
  const std::string one = TumMessageForLine3("2.0");
  EXPECT_TRUE(Contains(one, "rgb.txt line 3")) << one;
  EXPECT_TRUE(Contains(one, "1 fields")) << one;
}

TEST(ParseTumListTest, NonMonotonicNamesBothLines) {
  const std::string message = TumMessageForLine3("0.5 rgb/0.png");
  EXPECT_TRUE(Contains(message, "rgb.txt line 3")) << message;
  EXPECT_TRUE(Contains(message, "line 2")) << message;
  EXPECT_TRUE(Contains(message, "increase")) << message;
}

TEST(ParseTumListTest, DuplicateTimestamp) {
  const std::string message = TumMessageForLine3("1.0 rgb/1b.png");
  EXPECT_TRUE(Contains(message, "rgb.txt line 3")) << message;
  EXPECT_TRUE(Contains(message, "duplicates line 2")) << message;
}

TEST(ParseTumListTest, EmptyList) {
  for (const std::string text : {"", "# color images\n# timestamp filename\n\n"}) {
    const std::string message = InputErrorMessage([&] { ParseTumList(text, kRgbTxt); });
    EXPECT_TRUE(Contains(message, kRgbTxt)) << message;
    EXPECT_TRUE(Contains(message, "no entries")) << message;
  }
}

TEST(ParseTumListTest, NanAndGarbageTimestamps) {
  for (const char* line : {"nan rgb/2.png", "inf rgb/2.png", "2.0x rgb/2.png"}) {
    const std::string message = TumMessageForLine3(line);
    EXPECT_TRUE(Contains(message, "rgb.txt line 3")) << message;
    EXPECT_TRUE(Contains(message, "timestamp")) << message;
  }
  EXPECT_TRUE(Contains(TumMessageForLine3("nan rgb/2.png"), "not a finite number"));
}

TEST(ParseTumListTest, PathLeavingTheFolder) {
  const std::string message = TumMessageForLine3("2.0 ../rgb/2.png");
  EXPECT_TRUE(Contains(message, "rgb.txt line 3")) << message;
  EXPECT_TRUE(Contains(message, "leaves")) << message;
}

// ---------------------------------------------------------------------------------------------
// TumPresetCamera

TEST(TumPresetCameraTest, PublishedValues) {
  const PinholeCamera fr1 = TumPresetCamera("fr1");
  EXPECT_EQ(fr1.width, 640);
  EXPECT_EQ(fr1.height, 480);
  EXPECT_DOUBLE_EQ(fr1.fx, 517.3);
  EXPECT_DOUBLE_EQ(fr1.fy, 516.5);
  EXPECT_DOUBLE_EQ(fr1.cx, 318.6);
  EXPECT_DOUBLE_EQ(fr1.cy, 255.3);
  EXPECT_DOUBLE_EQ(fr1.distortion[0], 0.2624);
  EXPECT_DOUBLE_EQ(fr1.distortion[4], 1.1633);

  const PinholeCamera fr2 = TumPresetCamera("fr2");
  EXPECT_DOUBLE_EQ(fr2.fx, 520.9);
  EXPECT_DOUBLE_EQ(fr2.fy, 521.0);
  EXPECT_DOUBLE_EQ(fr2.cx, 325.1);
  EXPECT_DOUBLE_EQ(fr2.cy, 249.7);
  EXPECT_DOUBLE_EQ(fr2.distortion[1], -0.7849);

  const PinholeCamera fr3 = TumPresetCamera("fr3");
  EXPECT_DOUBLE_EQ(fr3.fx, 535.4);
  EXPECT_DOUBLE_EQ(fr3.fy, 539.2);
  EXPECT_DOUBLE_EQ(fr3.cx, 320.1);
  EXPECT_DOUBLE_EQ(fr3.cy, 247.6);
  EXPECT_FALSE(fr3.HasDistortion());

  const PinholeCamera ros = TumPresetCamera("ros");
  EXPECT_EQ(ros, PinholeCamera::FromIntrinsics(640, 480, 525.0, 525.0, 319.5, 239.5));

  EXPECT_THROW(TumPresetCamera("fr4"), CheckError);
}

// ---------------------------------------------------------------------------------------------
// AssociateByTime

TEST(AssociateByTimeTest, KnownExampleWithTolerance) {
  const Pairs pairs = AssociateByTime({0.0, 0.033, 0.066}, {0.001, 0.040, 0.2}, 0.02);
  EXPECT_EQ(pairs, (Pairs{{0, 0}, {1, 1}}));
  // A looser tolerance pairs the third depth frame too, with the only colour left.
  EXPECT_EQ(AssociateByTime({0.0, 0.033, 0.066}, {0.001, 0.040, 0.2}, 0.2),
            (Pairs{{0, 0}, {1, 1}, {2, 2}}));
}

TEST(AssociateByTimeTest, OneToOneNearestWins) {
  // Both depth frames are within 0.02 s of the one colour frame; only the nearer gets it.
  EXPECT_EQ(AssociateByTime({1.000, 1.010}, {1.008}, 0.02), (Pairs{{1, 0}}));
  EXPECT_EQ(AssociateByTime({1.000, 1.010}, {1.004}, 0.02), (Pairs{{0, 0}}));
  // The loser takes its second choice when there is one.
  EXPECT_EQ(AssociateByTime({1.000, 1.010}, {0.995, 1.008}, 0.02), (Pairs{{0, 0}, {1, 1}}));
}

TEST(AssociateByTimeTest, EmptyAndOutOfRange) {
  EXPECT_TRUE(AssociateByTime({}, {1.0}, 0.02).empty());
  EXPECT_TRUE(AssociateByTime({1.0}, {}, 0.02).empty());
  EXPECT_TRUE(AssociateByTime({1.0, 2.0}, {1.5, 2.5}, 0.02).empty());
}

TEST(AssociateByTimeTest, OffsetStreamsPairInOrder) {
  std::vector<double> depth, color;
  for (int i = 0; i < 100; ++i) {
    depth.push_back(1000.0 + i / 30.0);
    color.push_back(1000.0 + i / 30.0 + 0.012);  // colour 12 ms late
  }
  const Pairs pairs = AssociateByTime(depth, color, 0.02);
  ASSERT_EQ(pairs.size(), 100u);
  for (size_t i = 0; i < pairs.size(); ++i) EXPECT_EQ(pairs[i], std::make_pair(i, i));
}

// ---------------------------------------------------------------------------------------------
// TUM folders

// Builds a 2-frame TUM folder from the shipped tum_sample at `folder`.
void BuildTumFolder(const fs::path& folder) {
  const fs::path sample = Open3dSample() / "tum_sample";
  fs::create_directories(folder / "rgb");
  fs::create_directories(folder / "depth");
  fs::copy_file(sample / "TUM_color.png", folder / "rgb/1.000000.png");
  fs::copy_file(sample / "TUM_color.png", folder / "rgb/2.000000.png");
  fs::copy_file(sample / "TUM_depth.png", folder / "depth/1.010000.png");
  fs::copy_file(sample / "TUM_depth.png", folder / "depth/2.005000.png");
  WriteTestFile(folder / "rgb.txt",
                "# color images\n# timestamp filename\n"
                "1.000000 rgb/1.000000.png\n2.000000 rgb/2.000000.png\n");
  WriteTestFile(folder / "depth.txt",
                "# depth maps\n# timestamp filename\n"
                "1.010000 depth/1.010000.png\n2.005000 depth/2.005000.png\n");
}

TEST(ReadTumRecordingTest, ReadsTheFolder) {
  ScopedTempDir dir;
  const fs::path folder = dir / "rgbd_dataset_freiburg3_x";
  BuildTumFolder(folder);
  const Recording rec = ReadTumRecording(folder, {});
  EXPECT_EQ(rec.source_format(), "tum");
  ASSERT_EQ(rec.NumFrames(), 2u);
  EXPECT_EQ(rec.Timestamps(), (std::vector<double>{1.01, 2.005}));  // the depth times
  EXPECT_EQ(rec.frames()[0].color, "rgb/1.000000.png");
  EXPECT_EQ(rec.frames()[0].depth, "depth/1.010000.png");
  EXPECT_EQ(rec.frames()[1].color, "rgb/2.000000.png");
  EXPECT_DOUBLE_EQ(rec.metadata().depth_unit_m, 1.0 / 5000.0);
  EXPECT_TRUE(rec.metadata().IsRegistered());
  // The folder name says freiburg3.
  EXPECT_EQ(rec.metadata().depth_camera, TumPresetCamera("fr3"));
  EXPECT_DOUBLE_EQ(rec.metadata().depth_camera.fy, 539.2);
  EXPECT_TRUE(Contains(rec.metadata().sensor, "fr3")) << rec.metadata().sensor;

  const RgbdFrame frame = rec.ReadFrame(0);
  const cv::Mat raw = ReadDepthPng16(Open3dSample() / "tum_sample/TUM_depth.png");
  ASSERT_EQ(frame.depth_m.size(), raw.size());
  ASSERT_EQ(frame.color.size(), cv::Size(640, 480));
  int checked = 0;
  double max_error = 0.0;
  for (int y = 0; y < raw.rows; ++y) {
    for (int x = 0; x < raw.cols; ++x) {
      const double expected = raw.at<uint16_t>(y, x) / 5000.0;
      max_error = std::max(max_error, std::abs(frame.depth_m.at<float>(y, x) - expected));
      if (raw.at<uint16_t>(y, x) == 0) {
        EXPECT_EQ(frame.depth_m.at<float>(y, x), 0.0f);
      }
      ++checked;
    }
  }
  EXPECT_EQ(checked, 640 * 480);
  EXPECT_LT(max_error, 1e-5);
  EXPECT_GT(cv::countNonZero(raw), 640 * 480 / 2);  // a real frame, mostly valid
}

TEST(ReadTumRecordingTest, PresetFromFolderNameOrOption) {
  ScopedTempDir dir;
  BuildTumFolder(dir / "rgbd_dataset_freiburg1_desk");
  BuildTumFolder(dir / "my_take");
  EXPECT_EQ(ReadTumRecording(dir / "rgbd_dataset_freiburg1_desk", {}).metadata().depth_camera,
            TumPresetCamera("fr1"));
  EXPECT_EQ(ReadTumRecording(dir / "my_take", {}).metadata().depth_camera, TumPresetCamera("ros"));
  RecordingReaderOptions options;
  options.tum_preset = "fr2";
  EXPECT_EQ(ReadTumRecording(dir / "rgbd_dataset_freiburg1_desk", options).metadata().depth_camera,
            TumPresetCamera("fr2"));
}

TEST(ReadTumRecordingTest, IntrinsicsFileAndDepthScaleOverride) {
  ScopedTempDir dir;
  BuildTumFolder(dir / "take");
  WriteTestFile(dir / "cam.json",
                R"({"width": 640, "height": 480, "fx": 600, "fy": 601, "cx": 320, "cy": 240})");
  RecordingReaderOptions options;
  options.intrinsics = (dir / "cam.json").string();
  options.depth_scale = 1000.0;
  const Recording rec = ReadTumRecording(dir / "take", options);
  EXPECT_EQ(rec.metadata().depth_camera,
            PinholeCamera::FromIntrinsics(640, 480, 600, 601, 320, 240));
  EXPECT_DOUBLE_EQ(rec.metadata().depth_unit_m, 0.001);
}

TEST(ReadTumRecordingTest, NoPairWithinMaxDt) {
  ScopedTempDir dir;
  BuildTumFolder(dir / "take");
  RecordingReaderOptions options;
  options.max_dt_s = 0.002;  // the pairs are 10 ms and 5 ms apart
  const std::string message = InputErrorMessage([&] { ReadTumRecording(dir / "take", options); });
  EXPECT_TRUE(Contains(message, (dir / "take").string())) << message;
  EXPECT_TRUE(Contains(message, "--max-dt")) << message;
  // 6 ms keeps only the second frame.
  options.max_dt_s = 0.006;
  const Recording rec = ReadTumRecording(dir / "take", options);
  ASSERT_EQ(rec.NumFrames(), 1u);
  EXPECT_EQ(rec.frames()[0].timestamp_s, 2.005);
}

TEST(ReadTumRecordingTest, ColourAndDepthOfDifferentSizes) {
  ScopedTempDir dir;
  const fs::path folder = dir / "take";
  BuildTumFolder(folder);
  WriteImage(folder / "rgb/1.000000.png", cv::Mat(240, 320, CV_8UC3, cv::Scalar(1, 2, 3)),
             /*overwrite=*/true);
  const std::string message = InputErrorMessage([&] { ReadTumRecording(folder, {}); });
  EXPECT_TRUE(Contains(message, (folder / "rgb/1.000000.png").string())) << message;
  EXPECT_TRUE(Contains(message, (folder / "depth/1.010000.png").string())) << message;
  EXPECT_TRUE(Contains(message, "320x240")) << message;
  EXPECT_TRUE(Contains(message, "640x480")) << message;
}

TEST(ReadTumRecordingTest, ListedFileMissing) {
  ScopedTempDir dir;
  const fs::path folder = dir / "take";
  BuildTumFolder(folder);
  fs::remove(folder / "depth/2.005000.png");
  const std::string message = InputErrorMessage([&] { ReadTumRecording(folder, {}); });
  EXPECT_TRUE(Contains(message, "depth.txt line 4")) << message;
  EXPECT_TRUE(Contains(message, "2.005000.png")) << message;
}

TEST(ReadTumRecordingTest, MissingDepthList) {
  ScopedTempDir dir;
  const fs::path folder = dir / "take";
  BuildTumFolder(folder);
  fs::remove(folder / "depth.txt");
  const std::string message = InputErrorMessage([&] { ReadTumRecording(folder, {}); });
  EXPECT_TRUE(Contains(message, (folder / "depth.txt").string())) << message;
}

// ---------------------------------------------------------------------------------------------
// Open3D folders

TEST(ReadOpen3dRecordingTest, ReadsTheSample) {
  const Recording rec = ReadOpen3dRecording(Open3dSample(), {});
  EXPECT_EQ(rec.source_format(), "open3d");
  ASSERT_EQ(rec.NumFrames(), 5u);
  const PinholeCamera& camera = rec.metadata().depth_camera;
  EXPECT_EQ(camera.width, 640);
  EXPECT_EQ(camera.height, 480);
  EXPECT_DOUBLE_EQ(camera.fx, 525.0);
  EXPECT_DOUBLE_EQ(camera.fy, 525.0);
  EXPECT_DOUBLE_EQ(camera.cx, 319.5);
  EXPECT_DOUBLE_EQ(camera.cy, 239.5);
  EXPECT_TRUE(rec.metadata().IsRegistered());
  EXPECT_DOUBLE_EQ(rec.metadata().depth_unit_m, 0.001);
  for (size_t i = 0; i < 5; ++i) {
    EXPECT_DOUBLE_EQ(rec.frames()[i].timestamp_s, i / 30.0) << i;
    EXPECT_EQ(rec.frames()[i].index, static_cast<long long>(i));
  }
  EXPECT_EQ(rec.frames()[3].depth, "depth/00003.png");
  EXPECT_EQ(rec.frames()[3].color, "color/00003.jpg");

  const RgbdFrame frame = rec.ReadFrame(0);
  ASSERT_EQ(frame.depth_m.size(), cv::Size(640, 480));
  ASSERT_EQ(frame.color.size(), cv::Size(640, 480));
  std::vector<float> valid;
  for (int y = 0; y < frame.depth_m.rows; ++y) {
    for (int x = 0; x < frame.depth_m.cols; ++x) {
      const float d = frame.depth_m.at<float>(y, x);
      ASSERT_TRUE(std::isfinite(d));
      if (d > 0) valid.push_back(d);
    }
  }
  EXPECT_GT(static_cast<double>(valid.size()) / frame.depth_m.total(), 0.5);
  std::nth_element(valid.begin(), valid.begin() + valid.size() / 2, valid.end());
  const float median = valid[valid.size() / 2];
  EXPECT_GT(median, 0.5f);
  EXPECT_LT(median, 4.0f);
}

TEST(ReadOpen3dRecordingTest, FpsOption) {
  RecordingReaderOptions options;
  options.fps = 10.0;
  const Recording rec = ReadOpen3dRecording(Open3dSample(), options);
  EXPECT_DOUBLE_EQ(rec.frames()[4].timestamp_s, 0.4);
}

// A writable copy of the Open3D sample.
fs::path CopySample(const ScopedTempDir& dir) {
  const fs::path copy = dir / "open3d";
  fs::copy(Open3dSample(), copy, fs::copy_options::recursive);
  return copy;
}

TEST(ReadOpen3dRecordingTest, WithoutMatchFilePairsByNameOrder) {
  ScopedTempDir dir;
  const fs::path folder = CopySample(dir);
  fs::remove(folder / "rgbd.match");
  const Recording rec = ReadOpen3dRecording(folder, {});
  ASSERT_EQ(rec.NumFrames(), 5u);
  for (size_t i = 0; i < 5; ++i) {
    EXPECT_EQ(rec.frames()[i].depth, "depth/0000" + std::to_string(i) + ".png");
    EXPECT_EQ(rec.frames()[i].color, "color/0000" + std::to_string(i) + ".jpg");
  }
}

TEST(ReadOpen3dRecordingTest, MatchFileOrderIsKept) {
  ScopedTempDir dir;
  const fs::path folder = CopySample(dir);
  WriteTestFile(
      folder / "rgbd.match",
      "# depth color\ndepth/00004.png color/00004.jpg\n\ndepth/00001.png color/00002.jpg\n");
  const Recording rec = ReadOpen3dRecording(folder, {});
  ASSERT_EQ(rec.NumFrames(), 2u);
  EXPECT_EQ(rec.frames()[0].depth, "depth/00004.png");
  EXPECT_EQ(rec.frames()[1].depth, "depth/00001.png");
  EXPECT_EQ(rec.frames()[1].color, "color/00002.jpg");
}

TEST(ReadOpen3dRecordingTest, BadMatchFile) {
  ScopedTempDir dir;
  const fs::path folder = CopySample(dir);
  WriteTestFile(folder / "rgbd.match",
                "depth/00000.png color/00000.jpg\ndepth/00009.png color/00000.jpg\n");
  const std::string message = InputErrorMessage([&] { ReadOpen3dRecording(folder, {}); });
  EXPECT_TRUE(Contains(message, "rgbd.match line 2")) << message;
  EXPECT_TRUE(Contains(message, "00009.png")) << message;
  WriteTestFile(folder / "rgbd.match", "depth/00000.png\n");
  const std::string one = InputErrorMessage([&] { ReadOpen3dRecording(folder, {}); });
  EXPECT_TRUE(Contains(one, "rgbd.match line 1")) << one;
}

TEST(ReadOpen3dRecordingTest, MismatchedCountsWithoutMatchFile) {
  ScopedTempDir dir;
  const fs::path folder = CopySample(dir);
  fs::remove(folder / "rgbd.match");
  fs::remove(folder / "color/00004.jpg");
  const std::string message = InputErrorMessage([&] { ReadOpen3dRecording(folder, {}); });
  EXPECT_TRUE(Contains(message, folder.string())) << message;
  EXPECT_TRUE(Contains(message, "4 images")) << message;
  EXPECT_TRUE(Contains(message, "5")) << message;
}

TEST(ReadOpen3dRecordingTest, IntrinsicMatrixWithEightNumbers) {
  ScopedTempDir dir;
  const fs::path folder = CopySample(dir);
  const fs::path json = folder / "camera_primesense.json";
  WriteTestFile(json, R"({"width": 640, "height": 480,
                         "intrinsic_matrix": [525.0, 0, 0, 0, 525.0, 0, 319.5, 239.5]})");
  const std::string message = InputErrorMessage([&] { ReadOpen3dRecording(folder, {}); });
  EXPECT_TRUE(Contains(message, json.string())) << message;
  EXPECT_TRUE(Contains(message, "intrinsic_matrix")) << message;
  EXPECT_TRUE(Contains(message, "9")) << message;
}

TEST(ReadOpen3dRecordingTest, RowMajorMatrixIsRejected) {
  // [fx,0,cx, 0,fy,cy, 0,0,1] is the row-major layout; Open3D writes column-major.
  const std::string message = InputErrorMessage([] {
    ParseIntrinsicsJson(
        R"({"width": 640, "height": 480, "intrinsic_matrix": [525, 0, 319.5, 0, 525, 239.5, 0, 0, 1]})",
        "cam.json");
  });
  EXPECT_TRUE(Contains(message, "cam.json")) << message;
  EXPECT_TRUE(Contains(message, "intrinsic_matrix")) << message;
}

TEST(ReadOpen3dRecordingTest, NoIntrinsics) {
  ScopedTempDir dir;
  const fs::path folder = CopySample(dir);
  fs::remove(folder / "camera_primesense.json");
  const std::string message = InputErrorMessage([&] { ReadOpen3dRecording(folder, {}); });
  EXPECT_TRUE(Contains(message, "--intrinsics")) << message;
}

// ---------------------------------------------------------------------------------------------
// DetectRecordingFormat / OpenRecording

TEST(DetectRecordingFormatTest, EachLayout) {
  ScopedTempDir dir;
  BuildTumFolder(dir / "tum");
  ASSERT_EQ(WriteNativeRecording(ReadOpen3dRecording(Open3dSample(), {}), dir / "native", {}), 5u);
  EXPECT_EQ(DetectRecordingFormat(Open3dSample()), RecordingFormat::kOpen3d);
  EXPECT_EQ(DetectRecordingFormat(dir / "tum"), RecordingFormat::kTum);
  EXPECT_EQ(DetectRecordingFormat(dir / "native"), RecordingFormat::kNative);
  EXPECT_EQ(RecordingFormatName(RecordingFormat::kNative), "native");
  EXPECT_EQ(RecordingFormatName(RecordingFormat::kTum), "tum");
  EXPECT_EQ(RecordingFormatName(RecordingFormat::kOpen3d), "open3d");

  EXPECT_EQ(OpenRecording(dir / "tum").source_format(), "tum");
  EXPECT_EQ(OpenRecording(dir / "native").source_format(), "native");
  EXPECT_EQ(OpenRecording(Open3dSample()).source_format(), "open3d");
}

TEST(DetectRecordingFormatTest, EmptyFolderSaysWhatWasLookedFor) {
  ScopedTempDir dir;
  fs::create_directory(dir / "empty");
  const std::string message = InputErrorMessage([&] { DetectRecordingFormat(dir / "empty"); });
  EXPECT_TRUE(Contains(message, (dir / "empty").string())) << message;
  EXPECT_TRUE(Contains(message, "recording.json")) << message;
  EXPECT_TRUE(Contains(message, "rgb.txt")) << message;
  EXPECT_TRUE(Contains(message, "depth.txt")) << message;
  EXPECT_TRUE(Contains(message, "color/")) << message;
  EXPECT_TRUE(Contains(message, "depth/")) << message;
  // Only rgb.txt is not TUM.
  WriteTestFile(dir / "empty" / "rgb.txt", "1.0 rgb/1.png\n");
  EXPECT_THROW(DetectRecordingFormat(dir / "empty"), InputError);
}

TEST(DetectRecordingFormatTest, MissingFolderOrAFile) {
  ScopedTempDir dir;
  const std::string missing = InputErrorMessage([&] { DetectRecordingFormat(dir / "nope"); });
  EXPECT_TRUE(Contains(missing, (dir / "nope").string())) << missing;
  WriteTestFile(dir / "file", "x");
  const std::string file = InputErrorMessage([&] { DetectRecordingFormat(dir / "file"); });
  EXPECT_TRUE(Contains(file, "not a recording file")) << file;
  EXPECT_TRUE(Contains(file, "Matroska")) << file;
  EXPECT_TRUE(Contains(file, "ROS 1 bag")) << file;
  // Container files are told apart by their first bytes, whatever their name.
  WriteTestFile(dir / "take.dat", std::string("\x1A\x45\xDF\xA3", 4) + "rest");
  EXPECT_EQ(DetectRecordingFormat(dir / "take.dat"), RecordingFormat::kK4a);
  WriteTestFile(dir / "take.bin", "#ROSBAG V2.0\nrest");
  EXPECT_EQ(DetectRecordingFormat(dir / "take.bin"), RecordingFormat::kRosbag);
  // A Stray Scanner export: rgb.mp4 beside depth/.
  WriteTestFile(dir / "stray" / "rgb.mp4", "x");
  fs::create_directories(dir / "stray" / "depth");
  EXPECT_EQ(DetectRecordingFormat(dir / "stray"), RecordingFormat::kStray);
}

TEST(OpenRecordingTest, ForcedTumFormatOnAnOpen3dFolder) {
  RecordingReaderOptions options;
  options.format = "tum";
  const std::string message = InputErrorMessage([&] { OpenRecording(Open3dSample(), options); });
  EXPECT_TRUE(Contains(message, "rgb.txt")) << message;
}

TEST(OpenRecordingTest, BadOptions) {
  const auto message_for = [](RecordingReaderOptions options) {
    return InputErrorMessage([&] { OpenRecording(Open3dSample(), options); });
  };
  RecordingReaderOptions options;
  options.format = "kitti";
  EXPECT_TRUE(Contains(message_for(options), "--from"));
  options = {};
  options.tum_preset = "fr9";
  EXPECT_TRUE(Contains(message_for(options), "--tum-preset"));
  options = {};
  options.max_dt_s = 0;
  EXPECT_TRUE(Contains(message_for(options), "--max-dt"));
  options = {};
  options.fps = -30;
  EXPECT_TRUE(Contains(message_for(options), "--fps"));
  options = {};
  options.depth_scale = -1;
  EXPECT_TRUE(Contains(message_for(options), "--depth-scale"));
}

// ---------------------------------------------------------------------------------------------
// Conversion to the native format

TEST(WriteNativeRecordingTest, Open3dSampleRoundTrip) {
  ScopedTempDir dir;
  const Recording source = ReadOpen3dRecording(Open3dSample(), {});
  EXPECT_EQ(WriteNativeRecording(source, dir / "native", {}), 5u);
  const Recording native = ReadNativeRecording(dir / "native");
  ASSERT_EQ(native.NumFrames(), source.NumFrames());
  EXPECT_EQ(native.metadata().sensor, source.metadata().sensor);
  EXPECT_EQ(native.metadata().depth_camera, source.metadata().depth_camera);
  EXPECT_EQ(native.metadata().color_camera, source.metadata().color_camera);
  EXPECT_EQ(native.metadata().depth_unit_m, source.metadata().depth_unit_m);
  EXPECT_TRUE(native.metadata().IsRegistered());
  EXPECT_EQ(native.Timestamps(), source.Timestamps());  // bit-exact
  for (size_t i = 0; i < source.NumFrames(); ++i) {
    const std::string depth_bytes = ReadFileBytes(native.DepthPath(i));
    ASSERT_FALSE(depth_bytes.empty());
    EXPECT_EQ(depth_bytes, ReadFileBytes(source.DepthPath(i))) << i;
    EXPECT_EQ(ReadFileBytes(native.ColorPath(i)), ReadFileBytes(source.ColorPath(i))) << i;
    EXPECT_EQ(native.ColorPath(i).extension(), ".jpg");
  }
  // The same frames decode to the same depth.
  const cv::Mat a = native.ReadDepthMeters(2);
  const cv::Mat b = source.ReadDepthMeters(2);
  EXPECT_EQ(cv::countNonZero(a != b), 0);
  // Converting again refuses to overwrite without force.
  EXPECT_THROW(WriteNativeRecording(source, dir / "native", {}), InputError);
}

TEST(WriteNativeRecordingTest, TumFolderRoundTrip) {
  ScopedTempDir dir;
  BuildTumFolder(dir / "rgbd_dataset_freiburg2_x");
  const Recording source = OpenRecording(dir / "rgbd_dataset_freiburg2_x");
  WriteNativeRecording(source, dir / "native", {});
  const Recording native = OpenRecording(dir / "native");
  EXPECT_EQ(native.source_format(), "native");
  EXPECT_EQ(native.Timestamps(), (std::vector<double>{1.01, 2.005}));
  EXPECT_EQ(native.metadata().depth_camera, TumPresetCamera("fr2"));
  EXPECT_DOUBLE_EQ(native.metadata().depth_unit_m, 1.0 / 5000.0);
  EXPECT_EQ(ReadFileBytes(native.DepthPath(1)), ReadFileBytes(source.DepthPath(1)));
}

}  // namespace
}  // namespace pairdepth
