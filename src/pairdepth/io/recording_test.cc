// Tests for recording.h and recording_writer.h: recording.json, frames.csv, the writer's
// staged output folder and the native reader's errors.

#include "pairdepth/io/recording.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "pairdepth/io/image_io.h"
#include "pairdepth/io/recording_writer.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/testing.h"

namespace fs = std::filesystem;

namespace pairdepth {
namespace {

std::string ReplaceOnce(std::string text, const std::string& from, const std::string& to) {
  const size_t pos = text.find(from);
  EXPECT_NE(pos, std::string::npos) << "fixture text lacks " << from;
  if (pos != std::string::npos) text.replace(pos, from.size(), to);
  return text;
}

// ---------------------------------------------------------------------------------------------
// recording.json

// Line numbers matter to the NaN test: "fx" of the depth camera is on line 8.
const char* kGoodJson = R"({
  "format": "pairdepth-recording",
  "version": 1,
  "sensor": "Kinect v2",
  "depth_camera": {
    "width": 512,
    "height": 424,
    "fx": 365.5,
    "fy": 366.25,
    "cx": 255.75,
    "cy": 211.5,
    "distortion": [0.1, -0.2, 0.001, -0.002, 0.05]
  },
  "color_camera": {
    "width": 1920,
    "height": 1080,
    "fx": 1060.0,
    "fy": 1061.5,
    "cx": 959.5,
    "cy": 539.5
  },
  "color_from_depth": {
    "rotation_xyzw": [0.0, 0.0, 0.6003, 0.8004],
    "translation_m": [0.052, -0.001, 0.0025]
  },
  "depth_unit_m": 0.001
})";

constexpr const char* kName = "/data/take1/recording.json";

TEST(ParseRecordingJsonTest, ReadsEveryField) {
  const RecordingMetadata m = ParseRecordingJson(kGoodJson, kName);
  EXPECT_EQ(m.sensor, "Kinect v2");
  EXPECT_EQ(m.depth_camera.width, 512);
  EXPECT_EQ(m.depth_camera.height, 424);
  EXPECT_DOUBLE_EQ(m.depth_camera.fx, 365.5);
  EXPECT_DOUBLE_EQ(m.depth_camera.fy, 366.25);
  EXPECT_DOUBLE_EQ(m.depth_camera.cx, 255.75);
  EXPECT_DOUBLE_EQ(m.depth_camera.cy, 211.5);
  EXPECT_DOUBLE_EQ(m.depth_camera.distortion[0], 0.1);
  EXPECT_DOUBLE_EQ(m.depth_camera.distortion[1], -0.2);
  EXPECT_DOUBLE_EQ(m.depth_camera.distortion[2], 0.001);
  EXPECT_DOUBLE_EQ(m.depth_camera.distortion[3], -0.002);
  EXPECT_DOUBLE_EQ(m.depth_camera.distortion[4], 0.05);
  EXPECT_EQ(m.color_camera.width, 1920);
  EXPECT_EQ(m.color_camera.height, 1080);
  EXPECT_DOUBLE_EQ(m.color_camera.fx, 1060.0);
  EXPECT_DOUBLE_EQ(m.color_camera.fy, 1061.5);
  EXPECT_DOUBLE_EQ(m.color_camera.cx, 959.5);
  EXPECT_DOUBLE_EQ(m.color_camera.cy, 539.5);
  // No "distortion" for the colour camera: all zeros.
  for (double d : m.color_camera.distortion) EXPECT_EQ(d, 0.0);
  EXPECT_FALSE(m.color_camera.HasDistortion());
  // The quaternion had norm 1.0005; it is normalised to (0, 0, 0.6, 0.8).
  const auto q = m.color_from_depth.RotationXyzw();
  const double norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  EXPECT_NEAR(norm, 1.0, 1e-12);
  EXPECT_NEAR(std::abs(q[2]), 0.6, 1e-9);
  EXPECT_NEAR(std::abs(q[3]), 0.8, 1e-9);
  EXPECT_NEAR(q[0], 0.0, 1e-12);
  EXPECT_NEAR(q[1], 0.0, 1e-12);
  const auto t = m.color_from_depth.TranslationArray();
  EXPECT_DOUBLE_EQ(t[0], 0.052);
  EXPECT_DOUBLE_EQ(t[1], -0.001);
  EXPECT_DOUBLE_EQ(t[2], 0.0025);
  EXPECT_DOUBLE_EQ(m.depth_unit_m, 0.001);
  EXPECT_FALSE(m.IsRegistered());
}

TEST(ParseRecordingJsonTest, SensorIsOptional) {
  const std::string text = ReplaceOnce(kGoodJson, R"("sensor": "Kinect v2",)", "");
  EXPECT_EQ(ParseRecordingJson(text, kName).sensor, "");
}

TEST(ParseRecordingJsonTest, RegisteredWhenCamerasEqualAndIdentity) {
  RecordingMetadata m;
  m.depth_camera = PinholeCamera::FromIntrinsics(640, 480, 525, 525, 319.5, 239.5);
  m.color_camera = m.depth_camera;
  const RecordingMetadata parsed =
      ParseRecordingJson(RecordingMetadataToJson(m).dump(2), "registered.json");
  EXPECT_TRUE(parsed.IsRegistered());
}

TEST(ParseRecordingJsonTest, LiteralNanIsInvalidJsonWithLine) {
  const std::string text = ReplaceOnce(kGoodJson, "\"fx\": 365.5", "\"fx\": NaN");
  const std::string message = InputErrorMessage([&] { ParseRecordingJson(text, kName); });
  EXPECT_TRUE(Contains(message, kName)) << message;
  EXPECT_TRUE(Contains(message, "invalid JSON")) << message;
  EXPECT_TRUE(Contains(message, "line 8")) << message;
}

TEST(ParseRecordingJsonTest, NegativeFocalLengthNamesTheField) {
  const std::string text = ReplaceOnce(kGoodJson, "\"fx\": 365.5", "\"fx\": -5");
  const std::string message = InputErrorMessage([&] { ParseRecordingJson(text, kName); });
  EXPECT_TRUE(Contains(message, kName)) << message;
  EXPECT_TRUE(Contains(message, "depth_camera.fx")) << message;
  EXPECT_TRUE(Contains(message, "-5")) << message;
}

TEST(ParseRecordingJsonTest, ZeroImageWidthNamesTheField) {
  const std::string text = ReplaceOnce(kGoodJson, "\"width\": 1920", "\"width\": 0");
  const std::string message = InputErrorMessage([&] { ParseRecordingJson(text, kName); });
  EXPECT_TRUE(Contains(message, kName)) << message;
  EXPECT_TRUE(Contains(message, "color_camera.width")) << message;
}

TEST(ParseRecordingJsonTest, MissingColorCamera) {
  Json json = Json::parse(kGoodJson);
  json.erase("color_camera");
  const std::string message = InputErrorMessage([&] { ParseRecordingJson(json.dump(), kName); });
  EXPECT_TRUE(Contains(message, kName)) << message;
  EXPECT_TRUE(Contains(message, "color_camera")) << message;
  EXPECT_TRUE(Contains(message, "missing")) << message;
}

TEST(ParseRecordingJsonTest, ZeroDepthUnit) {
  const std::string text = ReplaceOnce(kGoodJson, "\"depth_unit_m\": 0.001", "\"depth_unit_m\": 0");
  const std::string message = InputErrorMessage([&] { ParseRecordingJson(text, kName); });
  EXPECT_TRUE(Contains(message, kName)) << message;
  EXPECT_TRUE(Contains(message, "depth_unit_m")) << message;
}

TEST(ParseRecordingJsonTest, HugeDepthUnit) {
  const std::string text =
      ReplaceOnce(kGoodJson, "\"depth_unit_m\": 0.001", "\"depth_unit_m\": 1000");
  const std::string message = InputErrorMessage([&] { ParseRecordingJson(text, kName); });
  EXPECT_TRUE(Contains(message, "depth_unit_m")) << message;
  EXPECT_TRUE(Contains(message, "1000")) << message;
}

TEST(ParseRecordingJsonTest, StringWhereANumberBelongs) {
  const std::string text = ReplaceOnce(kGoodJson, "\"cx\": 959.5", "\"cx\": \"959.5\"");
  const std::string message = InputErrorMessage([&] { ParseRecordingJson(text, kName); });
  EXPECT_TRUE(Contains(message, kName)) << message;
  EXPECT_TRUE(Contains(message, "color_camera.cx")) << message;
  EXPECT_TRUE(Contains(message, "expected a number")) << message;
}

TEST(ParseRecordingJsonTest, WrongDistortionLength) {
  const std::string text =
      ReplaceOnce(kGoodJson, "[0.1, -0.2, 0.001, -0.002, 0.05]", "[0.1, -0.2]");
  const std::string message = InputErrorMessage([&] { ParseRecordingJson(text, kName); });
  EXPECT_TRUE(Contains(message, "depth_camera.distortion")) << message;
  EXPECT_TRUE(Contains(message, "5")) << message;
}

TEST(ParseRecordingJsonTest, WrongFormat) {
  const std::string text = ReplaceOnce(kGoodJson, "\"pairdepth-recording\"", "\"something-else\"");
  const std::string message = InputErrorMessage([&] { ParseRecordingJson(text, kName); });
  EXPECT_TRUE(Contains(message, kName)) << message;
  EXPECT_TRUE(Contains(message, "format")) << message;
  EXPECT_TRUE(Contains(message, "something-else")) << message;
}

TEST(ParseRecordingJsonTest, UnsupportedVersion) {
  const std::string text = ReplaceOnce(kGoodJson, "\"version\": 1", "\"version\": 2");
  const std::string message = InputErrorMessage([&] { ParseRecordingJson(text, kName); });
  EXPECT_TRUE(Contains(message, kName)) << message;
  EXPECT_TRUE(Contains(message, "version")) << message;
  EXPECT_TRUE(Contains(message, "2")) << message;
}

TEST(ParseRecordingJsonTest, NonUnitQuaternion) {
  const std::string text =
      ReplaceOnce(kGoodJson, "[0.0, 0.0, 0.6003, 0.8004]", "[0.0, 0.0, 0.0, 2.0]");
  const std::string message = InputErrorMessage([&] { ParseRecordingJson(text, kName); });
  EXPECT_TRUE(Contains(message, kName)) << message;
  EXPECT_TRUE(Contains(message, "color_from_depth")) << message;
  EXPECT_TRUE(Contains(message, "rotation_xyzw")) << message;
  EXPECT_TRUE(Contains(message, "unit quaternion")) << message;
}

TEST(ParseRecordingJsonTest, ZeroQuaternionIsAnInputError) {
  const std::string text =
      ReplaceOnce(kGoodJson, "[0.0, 0.0, 0.6003, 0.8004]", "[0.0, 0.0, 0.0, 0.0]");
  const std::string message = InputErrorMessage([&] { ParseRecordingJson(text, kName); });
  EXPECT_TRUE(Contains(message, "rotation_xyzw")) << message;
}

TEST(ParseRecordingJsonTest, EmptyText) {
  for (const std::string text : {"", "  \n\t\n"}) {
    const std::string message = InputErrorMessage([&] { ParseRecordingJson(text, kName); });
    EXPECT_TRUE(Contains(message, kName)) << message;
    EXPECT_TRUE(Contains(message, "empty")) << message;
  }
}

TEST(ParseRecordingJsonTest, NotAnObject) {
  const std::string message = InputErrorMessage([&] { ParseRecordingJson("[1, 2, 3]", kName); });
  EXPECT_TRUE(Contains(message, kName)) << message;
  EXPECT_TRUE(Contains(message, "object")) << message;
}

TEST(ParseRecordingJsonTest, EightCoefficientsAndTheInverseModel) {
  // Azure Kinect's rational model (8) and a RealSense stream's inverse Brown–Conrady.
  std::string text = ReplaceOnce(kGoodJson, "[0.1, -0.2, 0.001, -0.002, 0.05]",
                                 "[0.52, -2.7, 0.0007, -0.0002, 1.63, 0.4, -2.53, 1.56]");
  text = ReplaceOnce(text, R"("cy": 539.5)",
                     R"("cy": 539.5, "distortion": [0.12, -0.21, 0.0009, -0.0004, 0.08],
                        "distortion_model": "inverse_brown_conrady")");
  const RecordingMetadata m = ParseRecordingJson(text, kName);
  EXPECT_TRUE(m.depth_camera.IsRational());
  EXPECT_EQ(m.depth_camera.distortion[7], 1.56);
  EXPECT_EQ(m.depth_camera.distortion_model, DistortionModel::kBrownConrady);
  EXPECT_EQ(m.color_camera.distortion_model, DistortionModel::kInverseBrownConrady);
  EXPECT_FALSE(m.color_camera.IsRational());
  // Written back: 8 numbers where used, the model only where it is not the forward one.
  const Json json = RecordingMetadataToJson(m);
  EXPECT_EQ(json["depth_camera"]["distortion"].size(), 8u);
  EXPECT_FALSE(json["depth_camera"].contains("distortion_model"));
  EXPECT_EQ(json["color_camera"]["distortion"].size(), 5u);
  EXPECT_EQ(json["color_camera"]["distortion_model"], "inverse_brown_conrady");
  const RecordingMetadata back = ParseRecordingJson(json.dump(2), "written.json");
  EXPECT_EQ(back.depth_camera, m.depth_camera);
  EXPECT_EQ(back.color_camera, m.color_camera);
}

TEST(ParseRecordingJsonTest, UnknownDistortionModelNamesTheField) {
  const std::string text = ReplaceOnce(kGoodJson, R"("cy": 539.5)",
                                       R"("cy": 539.5, "distortion_model": "kannala_brandt")");
  const std::string message = InputErrorMessage([&] { ParseRecordingJson(text, kName); });
  EXPECT_TRUE(Contains(message, "color_camera.distortion_model")) << message;
  EXPECT_TRUE(Contains(message, "kannala_brandt")) << message;
}

TEST(RecordingMetadataToJsonTest, FiveCoefficientFilesWriteBackUnchanged) {
  // Files from before the 8-coefficient model: 5 numbers in, 5 out, no model field.
  const Json json = RecordingMetadataToJson(ParseRecordingJson(kGoodJson, kName));
  EXPECT_EQ(json["depth_camera"]["distortion"].size(), 5u);
  EXPECT_FALSE(json["depth_camera"].contains("distortion_model"));
}

TEST(RecordingMetadataToJsonTest, RoundTrip) {
  const RecordingMetadata m = ParseRecordingJson(kGoodJson, kName);
  const Json json = RecordingMetadataToJson(m);
  EXPECT_EQ(json["format"], "pairdepth-recording");
  EXPECT_EQ(json["version"], 1);
  const RecordingMetadata back = ParseRecordingJson(json.dump(2), "written.json");
  EXPECT_EQ(back.sensor, m.sensor);
  EXPECT_EQ(back.depth_camera, m.depth_camera);
  EXPECT_EQ(back.color_camera, m.color_camera);
  EXPECT_EQ(back.depth_camera.distortion, m.depth_camera.distortion);
  EXPECT_EQ(back.depth_unit_m, m.depth_unit_m);
  EXPECT_LT(RotationDifferenceDeg(back.color_from_depth, m.color_from_depth), 1e-9);
  EXPECT_EQ(back.color_from_depth.TranslationArray(), m.color_from_depth.TranslationArray());
  // Written a second time, the JSON is identical (stable serialisation).
  EXPECT_EQ(RecordingMetadataToJson(back).dump(), json.dump());
}

// ---------------------------------------------------------------------------------------------
// frames.csv

constexpr const char* kCsv = "frames.csv";

TEST(ParseFramesCsvTest, ReadsFramesWithCommentsBlankLinesAndCrlf) {
  const std::string text =
      "# written by a test\r\n"                                             // 1
      "index,timestamp_s,color,depth\r\n"                                   // 2
      "\r\n"                                                                // 3
      "0,1305031102.175304,color/000000.png,depth/000000.png\r\n"           // 4
      "# a comment between frames\r\n"                                      // 5
      "  2 , 1305031102.211214 , color/000002.jpg , depth/000002.png \r\n"  // 6
      "\n"                                                                  // 7
      "5,1305031103,c.png,sub/dir/d.png";                                   // 8, no final newline
  const std::vector<FrameEntry> frames = ParseFramesCsv(text, kCsv);
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_EQ(frames[0].index, 0);
  EXPECT_EQ(frames[0].timestamp_s, 1305031102.175304);
  EXPECT_EQ(frames[0].color, "color/000000.png");
  EXPECT_EQ(frames[0].depth, "depth/000000.png");
  EXPECT_EQ(frames[0].source_line, 4u);
  EXPECT_EQ(frames[1].index, 2);
  EXPECT_EQ(frames[1].timestamp_s, 1305031102.211214);
  EXPECT_EQ(frames[1].color, "color/000002.jpg");
  EXPECT_EQ(frames[1].depth, "depth/000002.png");
  EXPECT_EQ(frames[1].source_line, 6u);
  EXPECT_EQ(frames[2].index, 5);
  EXPECT_EQ(frames[2].timestamp_s, 1305031103.0);
  EXPECT_EQ(frames[2].color, "c.png");
  EXPECT_EQ(frames[2].depth, "sub/dir/d.png");
  EXPECT_EQ(frames[2].source_line, 8u);
}

TEST(ParseFramesCsvTest, EmptyFile) {
  for (const std::string text : {"", "\n\n", "# only a comment\n"}) {
    const std::string message = InputErrorMessage([&] { ParseFramesCsv(text, kCsv); });
    EXPECT_TRUE(Contains(message, kCsv)) << message;
    EXPECT_TRUE(Contains(message, "empty")) << message;
  }
}

TEST(ParseFramesCsvTest, HeaderOnly) {
  const std::string message =
      InputErrorMessage([&] { ParseFramesCsv("index,timestamp_s,color,depth\n", kCsv); });
  EXPECT_TRUE(Contains(message, kCsv)) << message;
  EXPECT_TRUE(Contains(message, "no frames")) << message;
}

TEST(ParseFramesCsvTest, WrongHeader) {
  const std::string message = InputErrorMessage(
      [&] { ParseFramesCsv("timestamp,color,depth\n0,1.0,c.png,d.png\n", kCsv); });
  EXPECT_TRUE(Contains(message, "frames.csv line 1")) << message;
  EXPECT_TRUE(Contains(message, "header")) << message;
  // A frame line without the header is reported as a wrong header.
  EXPECT_THROW(ParseFramesCsv("0,1.0,c.png,d.png\n", kCsv), InputError);
}

// The parser's message for one bad frame line after a good one.
std::string MessageForLine3(const std::string& third_line) {
  const std::string text =
      "index,timestamp_s,color,depth\n0,1.0,c/0.png,d/0.png\n" + third_line + "\n";
  return InputErrorMessage([&] { ParseFramesCsv(text, kCsv); });
}

TEST(ParseFramesCsvTest, WrongFieldCount) {
  const std::string message = MessageForLine3("1,2.0,c/1.png");
  EXPECT_TRUE(Contains(message, "frames.csv line 3")) << message;
  EXPECT_TRUE(Contains(message, "expected 4")) << message;
  EXPECT_TRUE(Contains(message, "found 3")) << message;
  const std::string five = MessageForLine3("1,2.0,c/1.png,d/1.png,extra");
  EXPECT_TRUE(Contains(five, "found 5")) << five;
}

TEST(ParseFramesCsvTest, NonIntegerIndex) {
  for (const char* line :
       {"1.5,2.0,c/1.png,d/1.png", "x,2.0,c/1.png,d/1.png", ",2.0,c/1.png,d/1.png"}) {
    const std::string message = MessageForLine3(line);
    EXPECT_TRUE(Contains(message, "frames.csv line 3")) << message;
    EXPECT_TRUE(Contains(message, "index")) << message;
  }
}

TEST(ParseFramesCsvTest, NegativeIndex) {
  const std::string text = "index,timestamp_s,color,depth\n-1,1.0,c/0.png,d/0.png\n";
  const std::string message = InputErrorMessage([&] { ParseFramesCsv(text, kCsv); });
  EXPECT_TRUE(Contains(message, "line 2")) << message;
  EXPECT_TRUE(Contains(message, "negative")) << message;
}

TEST(ParseFramesCsvTest, TimestampNotANumber) {
  const std::string message = MessageForLine3("1,abc,c/1.png,d/1.png");
  EXPECT_TRUE(Contains(message, "frames.csv line 3")) << message;
  EXPECT_TRUE(Contains(message, "timestamp_s")) << message;
  EXPECT_TRUE(Contains(message, "'abc'")) << message;
}

TEST(ParseFramesCsvTest, TimestampNanOrInf) {
  for (const char* line :
       {"1,nan,c/1.png,d/1.png", "1,inf,c/1.png,d/1.png", "1,-inf,c/1.png,d/1.png"}) {
    const std::string message = MessageForLine3(line);
    EXPECT_TRUE(Contains(message, "frames.csv line 3")) << message;
    EXPECT_TRUE(Contains(message, "timestamp_s")) << message;
    EXPECT_TRUE(Contains(message, "not a finite number")) << message;
  }
}

TEST(ParseFramesCsvTest, DecreasingTimestampNamesBothLines) {
  const std::string text =
      "index,timestamp_s,color,depth\n"
      "0,1.0,c/0.png,d/0.png\n"
      "1,2.0,c/1.png,d/1.png\n"
      "2,1.5,c/2.png,d/2.png\n";
  const std::string message = InputErrorMessage([&] { ParseFramesCsv(text, kCsv); });
  EXPECT_TRUE(Contains(message, "frames.csv line 4")) << message;
  EXPECT_TRUE(Contains(message, "line 3")) << message;
  EXPECT_TRUE(Contains(message, "1.5")) << message;
}

TEST(ParseFramesCsvTest, DecreasingTimestampAcrossCommentsNamesTheRealPreviousLine) {
  const std::string text =
      "index,timestamp_s,color,depth\n"  // 1
      "0,1.0,c/0.png,d/0.png\n"          // 2
      "# comment\n"                      // 3
      "\n"                               // 4
      "1,0.5,c/1.png,d/1.png\n";         // 5
  const std::string message = InputErrorMessage([&] { ParseFramesCsv(text, kCsv); });
  EXPECT_TRUE(Contains(message, "frames.csv line 5")) << message;
  EXPECT_TRUE(Contains(message, "on line 2")) << message;
}

TEST(ParseFramesCsvTest, DuplicateTimestamp) {
  const std::string message = MessageForLine3("1,1.0,c/1.png,d/1.png");
  EXPECT_TRUE(Contains(message, "frames.csv line 3")) << message;
  EXPECT_TRUE(Contains(message, "duplicates line 2")) << message;
}

// The one timestamp rule of frames.csv and TUM's lists (CheckTimestampIncreases), word
// for word.
TEST(CheckTimestampIncreasesTest, NamesThePlaceBothTimesAndThePreviousLine) {
  EXPECT_NO_THROW(CheckTimestampIncreases(1.5, 1.25, 2, "list line 3"));
  EXPECT_EQ(InputErrorMessage([] { CheckTimestampIncreases(0.2, 0.2, 7, "list line 9"); }),
            "list line 9: timestamp 0.2 duplicates line 7");
  EXPECT_EQ(InputErrorMessage([] { CheckTimestampIncreases(0.5, 1.0, 2, "list line 5"); }),
            "list line 5: timestamp 0.5 is not after 1 on line 2 (timestamps must increase)");
}

TEST(ParseFramesCsvTest, DecreasingOrRepeatedIndex) {
  const std::string text =
      "index,timestamp_s,color,depth\n"
      "4,1.0,c/0.png,d/0.png\n"
      "3,2.0,c/1.png,d/1.png\n";
  const std::string message = InputErrorMessage([&] { ParseFramesCsv(text, kCsv); });
  EXPECT_TRUE(Contains(message, "frames.csv line 3")) << message;
  EXPECT_TRUE(Contains(message, "index 3")) << message;
  EXPECT_TRUE(Contains(message, "line 2")) << message;
  const std::string repeated = MessageForLine3("0,2.0,c/1.png,d/1.png");
  EXPECT_TRUE(Contains(repeated, "index 0")) << repeated;
}

TEST(ParseFramesCsvTest, AbsolutePath) {
  const std::string message = MessageForLine3("1,2.0,/etc/passwd.png,d/1.png");
  EXPECT_TRUE(Contains(message, "frames.csv line 3")) << message;
  EXPECT_TRUE(Contains(message, "color")) << message;
  EXPECT_TRUE(Contains(message, "relative")) << message;
}

TEST(ParseFramesCsvTest, PathLeavingTheFolder) {
  const std::string message = MessageForLine3("1,2.0,c/1.png,depth/../../other/1.png");
  EXPECT_TRUE(Contains(message, "frames.csv line 3")) << message;
  EXPECT_TRUE(Contains(message, "depth")) << message;
  EXPECT_TRUE(Contains(message, "leaves")) << message;
}

TEST(ParseFramesCsvTest, EmptyPath) {
  const std::string message = MessageForLine3("1,2.0,,d/1.png");
  EXPECT_TRUE(Contains(message, "frames.csv line 3")) << message;
  EXPECT_TRUE(Contains(message, "empty")) << message;
}

TEST(CheckRelativePathTest, Cases) {
  EXPECT_EQ(CheckRelativePath("color/000001.png"), "");
  EXPECT_EQ(CheckRelativePath("a..b/c.png"), "");  // ".." inside a name is fine
  EXPECT_NE(CheckRelativePath(""), "");
  EXPECT_NE(CheckRelativePath("/abs/x.png"), "");
  EXPECT_NE(CheckRelativePath(".."), "");
  EXPECT_NE(CheckRelativePath("a/../../b.png"), "");
}

TEST(FramesToCsvTest, RoundTripIsBitExact) {
  std::vector<FrameEntry> frames(4);
  // Increasing; the third is one ulp after the second.
  const double timestamps[] = {0.1 + 0.2, 1305031102.175304,
                               std::nextafter(1305031102.175304, 2.0e9), 2.0e9 + 1.0 / 3.0};
  for (size_t i = 0; i < frames.size(); ++i) {
    frames[i].index = static_cast<long long>(10 * i);
    frames[i].timestamp_s = timestamps[i];
    frames[i].color = "color/" + std::to_string(i) + ".png";
    frames[i].depth = "depth/" + std::to_string(i) + ".png";
  }
  const std::string csv = FramesToCsv(frames);
  EXPECT_EQ(csv.rfind("index,timestamp_s,color,depth\n", 0), 0u) << csv;
  const std::vector<FrameEntry> back = ParseFramesCsv(csv, kCsv);
  ASSERT_EQ(back.size(), frames.size());
  for (size_t i = 0; i < frames.size(); ++i) {
    EXPECT_EQ(back[i].index, frames[i].index);
    EXPECT_EQ(back[i].timestamp_s, frames[i].timestamp_s) << i;  // bit-exact
    EXPECT_EQ(back[i].color, frames[i].color);
    EXPECT_EQ(back[i].depth, frames[i].depth);
    EXPECT_EQ(back[i].source_line, i + 2);
  }
  EXPECT_NE(back[0].timestamp_s, 0.3);  // 0.1 + 0.2 kept, not rounded to 0.3
}

// ---------------------------------------------------------------------------------------------
// RecordingWriter + ReadNativeRecording

RecordingMetadata SmallMetadata() {
  RecordingMetadata m;
  m.sensor = "test sensor";
  m.depth_camera = PinholeCamera::FromIntrinsics(8, 6, 10.0, 10.0, 3.5, 2.5);
  m.color_camera = PinholeCamera::FromIntrinsics(10, 7, 12.0, 12.0, 4.5, 3.0);
  m.color_from_depth = Rigid3d::FromXyzw({0, 0, 0, 1}, {0.025, 0, 0});
  m.depth_unit_m = 0.001;
  return m;
}

cv::Mat TestColor(int width, int height, int frame) {
  cv::Mat color(height, width, CV_8UC3);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      color.at<cv::Vec3b>(y, x) =
          cv::Vec3b(static_cast<uchar>(20 * x + frame), static_cast<uchar>(30 * y),
                    static_cast<uchar>(7 * frame));
    }
  }
  return color;
}

cv::Mat TestDepth(int width, int height, int frame) {
  cv::Mat depth(height, width, CV_32FC1);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      // Values between units, to exercise the rounding; one zero per frame.
      depth.at<float>(y, x) = 0.5f + 0.1234567f * x + 0.0101f * y + 0.01f * frame;
    }
  }
  depth.at<float>(frame % height, 0) = 0.0f;
  return depth;
}

const double kTimes[] = {100.0, 100.0 + 1.0 / 30.0, 100.1};

// Writes a 3-frame recording to `folder`.
void WriteSmallRecording(const fs::path& folder, RecordingWriterOptions options = {}) {
  const RecordingMetadata m = SmallMetadata();
  RecordingWriter writer(folder, m, options);
  for (int i = 0; i < 3; ++i) {
    writer.AddFrame(kTimes[i], TestColor(10, 7, i), TestDepth(8, 6, i));
  }
  EXPECT_EQ(writer.NumFrames(), 3u);
  writer.Finish();
}

double MaxAbsDiff(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat diff;
  cv::absdiff(a, b, diff);
  double max_value = 0;
  cv::minMaxLoc(diff.reshape(1), nullptr, &max_value);
  return max_value;
}

std::vector<std::string> NamesIn(const fs::path& folder) {
  std::vector<std::string> names;
  for (const auto& entry : fs::directory_iterator(folder)) {
    names.push_back(entry.path().filename().string());
  }
  std::sort(names.begin(), names.end());
  return names;
}

TEST(RecordingWriterTest, WriteThenReadBack) {
  ScopedTempDir dir;
  const fs::path folder = dir / "take";
  WriteSmallRecording(folder);
  EXPECT_EQ(NamesIn(dir.path()), std::vector<std::string>{"take"});  // no staging left
  EXPECT_TRUE(fs::is_regular_file(folder / "recording.json"));
  EXPECT_TRUE(fs::is_regular_file(folder / "frames.csv"));

  const Recording rec = ReadNativeRecording(folder);
  EXPECT_EQ(rec.source_format(), "native");
  ASSERT_EQ(rec.NumFrames(), 3u);
  const RecordingMetadata m = SmallMetadata();
  EXPECT_EQ(rec.metadata().sensor, m.sensor);
  EXPECT_EQ(rec.metadata().depth_camera, m.depth_camera);
  EXPECT_EQ(rec.metadata().color_camera, m.color_camera);
  EXPECT_EQ(rec.metadata().depth_unit_m, m.depth_unit_m);
  EXPECT_EQ(rec.metadata().color_from_depth.TranslationArray(),
            m.color_from_depth.TranslationArray());
  EXPECT_NEAR(rec.DurationS(), 0.1, 1e-12);
  const std::vector<double> times = rec.Timestamps();
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(times[i], kTimes[i]) << i;  // bit-exact
    const RgbdFrame frame = rec.ReadFrame(i);
    EXPECT_EQ(frame.index, i);
    EXPECT_EQ(frame.timestamp_s, kTimes[i]);
    ASSERT_EQ(frame.color.type(), CV_8UC3);
    ASSERT_EQ(frame.depth_m.type(), CV_32FC1);
    ASSERT_EQ(frame.color.size(), cv::Size(10, 7));
    ASSERT_EQ(frame.depth_m.size(), cv::Size(8, 6));
    EXPECT_EQ(MaxAbsDiff(frame.color, TestColor(10, 7, i)), 0.0) << i;
    EXPECT_LE(MaxAbsDiff(frame.depth_m, TestDepth(8, 6, i)), 0.0005 + 1e-6) << i;
    EXPECT_EQ(frame.depth_m.at<float>(i % 6, 0), 0.0f);
  }
  EXPECT_EQ(rec.ColorPath(1), folder / "color/000001.png");
  EXPECT_EQ(rec.DepthPath(2), folder / "depth/000002.png");
}

TEST(RecordingWriterTest, JpegColour) {
  ScopedTempDir dir;
  RecordingWriterOptions options;
  options.color_extension = ".jpg";
  WriteSmallRecording(dir / "take", options);
  const Recording rec = ReadNativeRecording(dir / "take");
  EXPECT_EQ(rec.frames()[0].color, "color/000000.jpg");
  EXPECT_EQ(rec.ReadColor(0).size(), cv::Size(10, 7));
}

TEST(RecordingWriterTest, WriteFrameCopyingColorKeepsTheColourBytes) {
  ScopedTempDir dir;
  RecordingWriterOptions jpg;
  jpg.color_extension = ".jpg";
  WriteSmallRecording(dir / "source", jpg);
  const Recording source = ReadNativeRecording(dir / "source");
  RecordingWriter writer(dir / "copy", source.metadata(), jpg);
  writer.DeclareFrames(source.Timestamps());
  for (size_t i = 0; i < 3; ++i) {
    writer.WriteFrameCopyingColor(i, source.ColorPath(i), TestDepth(8, 6, 2 - i));
  }
  writer.Finish();
  const Recording copy = ReadNativeRecording(dir / "copy");
  for (size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(ReadFileBytes(copy.ColorPath(i)), ReadFileBytes(source.ColorPath(i))) << i;
    EXPECT_LE(MaxAbsDiff(copy.ReadDepthMeters(i), TestDepth(8, 6, 2 - i)), 0.0005 + 1e-6) << i;
  }
  // A colour file of another type than the writer's is a CheckError.
  RecordingWriter png_writer(dir / "png", source.metadata());
  png_writer.DeclareFrames(source.Timestamps());
  EXPECT_FALSE(CheckErrorMessage([&] {
                 png_writer.WriteFrameCopyingColor(0, source.ColorPath(0), TestDepth(8, 6, 0));
               }).empty());
}

TEST(RecordingWriterTest, DestroyedWithoutFinishLeavesNothing) {
  ScopedTempDir dir;
  const fs::path folder = dir / "take";
  {
    RecordingWriter writer(folder, SmallMetadata());
    writer.AddFrame(1.0, TestColor(10, 7, 0), TestDepth(8, 6, 0));
    writer.AddFrame(2.0, TestColor(10, 7, 1), TestDepth(8, 6, 1));
    // Something staged exists while writing...
    EXPECT_FALSE(NamesIn(dir.path()).empty());
  }
  // ...and nothing once the writer is gone.
  EXPECT_FALSE(fs::exists(folder));
  for (const std::string& name : NamesIn(dir.path())) {
    EXPECT_EQ(name.find(".partial"), std::string::npos) << name;
  }
  EXPECT_TRUE(NamesIn(dir.path()).empty());
}

TEST(RecordingWriterTest, ExceptionWhileWritingLeavesNothing) {
  ScopedTempDir dir;
  const fs::path folder = dir / "take";
  try {
    RecordingWriter writer(folder, SmallMetadata());
    writer.AddFrame(1.0, TestColor(10, 7, 0), TestDepth(8, 6, 0));
    writer.AddFrame(0.5, TestColor(10, 7, 1), TestDepth(8, 6, 1));  // decreasing: throws
    ADD_FAILURE() << "a decreasing timestamp was accepted";
  } catch (const CheckError&) {
  }
  EXPECT_FALSE(fs::exists(folder));
  EXPECT_TRUE(NamesIn(dir.path()).empty());
}

TEST(RecordingWriterTest, WrongFrameSizesAreCheckErrors) {
  ScopedTempDir dir;
  RecordingWriter writer(dir / "take", SmallMetadata());
  EXPECT_THROW(writer.AddFrame(1.0, TestColor(8, 6, 0), TestDepth(8, 6, 0)), CheckError);
  EXPECT_THROW(writer.AddFrame(1.0, TestColor(10, 7, 0), TestDepth(10, 7, 0)), CheckError);
  EXPECT_EQ(writer.NumFrames(), 0u);
  EXPECT_THROW(writer.Finish(), CheckError);  // no frames
}

TEST(RecordingWriterTest, ExistingFolderWithoutForceIsRefusedAndUntouched) {
  ScopedTempDir dir;
  const fs::path folder = dir / "take";
  WriteTestFile(folder / "keep.txt", "precious");
  const std::string message =
      InputErrorMessage([&] { RecordingWriter writer(folder, SmallMetadata()); });
  EXPECT_TRUE(Contains(message, folder.string())) << message;
  EXPECT_TRUE(Contains(message, "--force")) << message;
  EXPECT_EQ(ReadFileBytes(folder / "keep.txt"), "precious");
  EXPECT_EQ(NamesIn(folder), std::vector<std::string>{"keep.txt"});
  EXPECT_EQ(NamesIn(dir.path()), std::vector<std::string>{"take"});
}

TEST(RecordingWriterTest, ForceReplacesTheOldFolder) {
  ScopedTempDir dir;
  const fs::path folder = dir / "take";
  WriteTestFile(folder / "keep.txt", "old");
  RecordingWriterOptions options;
  options.force = true;
  {
    RecordingWriter writer(folder, SmallMetadata(), options);
    writer.AddFrame(1.0, TestColor(10, 7, 0), TestDepth(8, 6, 0));
    // The old folder stays until Finish().
    EXPECT_EQ(ReadFileBytes(folder / "keep.txt"), "old");
    writer.Finish();
  }
  EXPECT_FALSE(fs::exists(folder / "keep.txt"));
  EXPECT_EQ(ReadNativeRecording(folder).NumFrames(), 1u);
  EXPECT_EQ(NamesIn(dir.path()), std::vector<std::string>{"take"});  // no backup left
}

// ---------------------------------------------------------------------------------------------
// ReadNativeRecording errors

TEST(ReadNativeRecordingTest, MissingFolder) {
  ScopedTempDir dir;
  const std::string message = InputErrorMessage([&] { ReadNativeRecording(dir / "nope"); });
  EXPECT_TRUE(Contains(message, (dir / "nope").string())) << message;
}

TEST(ReadNativeRecordingTest, MissingRecordingJson) {
  ScopedTempDir dir;
  WriteSmallRecording(dir / "take");
  fs::remove(dir / "take" / "recording.json");
  const std::string message = InputErrorMessage([&] { ReadNativeRecording(dir / "take"); });
  EXPECT_TRUE(Contains(message, (dir / "take" / "recording.json").string())) << message;
  EXPECT_TRUE(Contains(message, "does not exist")) << message;
}

TEST(ReadNativeRecordingTest, MissingFramesCsv) {
  ScopedTempDir dir;
  WriteSmallRecording(dir / "take");
  fs::remove(dir / "take" / "frames.csv");
  const std::string message = InputErrorMessage([&] { ReadNativeRecording(dir / "take"); });
  EXPECT_TRUE(Contains(message, (dir / "take" / "frames.csv").string())) << message;
  EXPECT_TRUE(Contains(message, "does not exist")) << message;
}

TEST(ReadNativeRecordingTest, ListedFrameFileMissing) {
  ScopedTempDir dir;
  WriteSmallRecording(dir / "take");
  fs::remove(dir / "take" / "color" / "000001.png");  // frame 1 is on line 3
  const std::string message = InputErrorMessage([&] { ReadNativeRecording(dir / "take"); });
  EXPECT_TRUE(Contains(message, "frames.csv line 3")) << message;
  EXPECT_TRUE(Contains(message, "000001.png")) << message;
  EXPECT_TRUE(Contains(message, "does not exist")) << message;
}

TEST(ReadNativeRecordingTest, BadFramesCsvNamesTheFile) {
  ScopedTempDir dir;
  WriteSmallRecording(dir / "take");
  WriteTestFile(dir / "take" / "frames.csv",
                "index,timestamp_s,color,depth\n0,1.0,color/000000.png,depth/000000.png\n"
                "1,oops,color/000001.png,depth/000001.png\n");
  const std::string message = InputErrorMessage([&] { ReadNativeRecording(dir / "take"); });
  EXPECT_TRUE(Contains(message, (dir / "take" / "frames.csv").string() + " line 3")) << message;
}

TEST(ReadNativeRecordingTest, ColourOfTheWrongSize) {
  ScopedTempDir dir;
  WriteSmallRecording(dir / "take");
  const fs::path color = dir / "take" / "color" / "000001.png";
  WriteImage(color, TestColor(12, 9, 0), /*overwrite=*/true);
  const Recording rec = ReadNativeRecording(dir / "take");  // sizes are checked on read
  EXPECT_NO_THROW(rec.ReadFrame(0));
  const std::string message = InputErrorMessage([&] { rec.ReadFrame(1); });
  EXPECT_TRUE(Contains(message, color.string())) << message;
  EXPECT_TRUE(Contains(message, "12x9")) << message;
  EXPECT_TRUE(Contains(message, "10x7")) << message;
}

TEST(ReadNativeRecordingTest, DepthOfTheWrongSize) {
  ScopedTempDir dir;
  WriteSmallRecording(dir / "take");
  const fs::path depth = dir / "take" / "depth" / "000002.png";
  WriteDepthPng16(depth, cv::Mat(5, 4, CV_16UC1, cv::Scalar(1000)), /*overwrite=*/true);
  const Recording rec = ReadNativeRecording(dir / "take");
  const std::string message = InputErrorMessage([&] { rec.ReadFrame(2); });
  EXPECT_TRUE(Contains(message, depth.string())) << message;
  EXPECT_TRUE(Contains(message, "4x5")) << message;
  EXPECT_TRUE(Contains(message, "8x6")) << message;
}

TEST(ReadNativeRecordingTest, TruncatedDepthPng) {
  ScopedTempDir dir;
  WriteSmallRecording(dir / "take");
  const fs::path depth = dir / "take" / "depth" / "000001.png";
  const std::string bytes = ReadFileBytes(depth);
  WriteTestFile(depth, bytes.substr(0, bytes.size() / 2));
  const Recording rec = ReadNativeRecording(dir / "take");
  EXPECT_NO_THROW(rec.ReadFrame(0));
  const std::string message = InputErrorMessage([&] { rec.ReadFrame(1); });
  EXPECT_TRUE(Contains(message, depth.string())) << message;
  EXPECT_TRUE(Contains(message, "truncated")) << message;
}

}  // namespace
}  // namespace pairdepth

namespace pairdepth {
namespace {

// ---------------------------------------------------------------------------------------------
// Container recordings (a FrameSource decodes frame i; no files per frame)

// Frames made on the fly: depth (i + 1) mm everywhere, colour (i, 2i, 3i).
class SyntheticSource : public FrameSource {
 public:
  SyntheticSource(int width, int height) : width_(width), height_(height) {}
  cv::Mat ReadDepthMeters(size_t i) const override {
    return cv::Mat(height_, width_, CV_32FC1, cv::Scalar(0.001f * static_cast<float>(i + 1)));
  }
  cv::Mat ReadColor(size_t i) const override {
    const double v = static_cast<double>(i);
    return cv::Mat(height_, width_, CV_8UC3, cv::Scalar(v, 2 * v, 3 * v));
  }
  std::vector<std::string> Describe() const override { return {"synthetic: 2 tracks"}; }
  int width_, height_;
};

Recording SyntheticContainer(int decoded_width) {
  RecordingMetadata meta;
  meta.depth_camera = PinholeCamera::FromIntrinsics(8, 6, 10.0, 10.0, 3.5, 2.5);
  meta.color_camera = meta.depth_camera;
  std::vector<FrameEntry> frames;
  for (int i = 0; i < 3; ++i) {
    FrameEntry f;
    f.index = 10 + i;
    f.timestamp_s = 0.5 + i / 30.0;
    f.color = "COLOR#" + std::to_string(i);
    f.depth = "DEPTH#" + std::to_string(i);
    frames.push_back(f);
  }
  return Recording("/data/take.mkv", meta, frames, "k4a",
                   std::make_shared<SyntheticSource>(decoded_width, 6));
}

TEST(ContainerRecordingTest, FramesComeFromTheSource) {
  const Recording r = SyntheticContainer(8);
  EXPECT_FALSE(r.HasFrameFiles());
  ASSERT_NE(r.frame_source(), nullptr);
  const RgbdFrame frame = r.ReadFrame(2);
  EXPECT_EQ(frame.index, 12);
  EXPECT_FLOAT_EQ(frame.depth_m.at<float>(0, 0), 0.003f);
  EXPECT_EQ(frame.color.at<cv::Vec3b>(0, 0), cv::Vec3b(2, 4, 6));
  EXPECT_EQ(r.ReadGray(2, 2).size(), cv::Size(4, 3));
  // Masks beside a container are named by frame slot, as `convert` names its files.
  EXPECT_EQ(r.DepthFileName(1).string(), "000001.png");
  EXPECT_THROW(r.ColorPath(0), CheckError);
  EXPECT_EQ(CopyableColorExtension(r), "");
}

TEST(ContainerRecordingTest, ADecodedFrameOfAnotherSizeNamesTheFileAndFrame) {
  const Recording r = SyntheticContainer(9);
  const std::string message = InputErrorMessage([&] { r.ReadDepthMeters(1); });
  EXPECT_TRUE(Contains(message, "/data/take.mkv")) << message;
  EXPECT_TRUE(Contains(message, "DEPTH#1")) << message;
  EXPECT_TRUE(Contains(message, "9x6")) << message;
}

TEST(ContainerRecordingTest, WriteNativeRecordingDecodesEveryFrame) {
  ScopedTempDir tmp;
  const Recording r = SyntheticContainer(8);
  EXPECT_EQ(WriteNativeRecording(r, tmp.path() / "out", RecordingWriterOptions{}), 3u);
  const Recording back = ReadNativeRecording(tmp.path() / "out");
  ASSERT_EQ(back.NumFrames(), 3u);
  EXPECT_EQ(back.frames()[1].index, 11);
  EXPECT_DOUBLE_EQ(back.frames()[1].timestamp_s, r.frames()[1].timestamp_s);
  EXPECT_FLOAT_EQ(back.ReadDepthMeters(1).at<float>(3, 3), 0.002f);
  EXPECT_EQ(back.ReadColor(1).at<cv::Vec3b>(3, 3), cv::Vec3b(1, 2, 3));
  EXPECT_TRUE(back.HasFrameFiles());
}

}  // namespace
}  // namespace pairdepth
