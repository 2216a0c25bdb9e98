// Throughput of the recording I/O hot paths: decoding and encoding 16-bit depth PNGs
// (every stage reads thousands of them), reading a whole RGB-D frame of a recording, and
// reading / converting an Azure Kinect .mkv (640x576 b16g depth + 1920x1080 MJPEG colour,
// written here with FFmpeg's muxer in k4arecorder's layout; target >= 30 frames/s).
// Prints frames/s; run: ./build/bin/bench_io

#include <benchmark/benchmark.h>

#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "pairdepth/io/image_io.h"
#include "pairdepth/io/k4a_reader.h"
#include "pairdepth/io/recording_writer.h"
#include "pairdepth/io/video.h"

namespace fs = std::filesystem;
using namespace pairdepth;

namespace {

// A depth image with smooth structure, noise and holes, like a real sensor's: its PNG
// compresses about as well as real depth does, which is what decode time depends on.
cv::Mat MakeDepthMeters(int width, int height) {
  cv::Mat depth(height, width, CV_32FC1);
  std::mt19937 rng(7);
  std::normal_distribution<float> noise(0.0f, 0.004f);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const bool hole = ((x / 23 + y / 17) % 11) == 0;
      depth.at<float>(y, x) = hole ? 0.0f : 1.0f + 0.002f * x + 0.001f * y + noise(rng);
    }
  }
  return depth;
}

struct Fixture {
  fs::path dir = fs::temp_directory_path() / "pairdepth-bench-io";
  fs::path png = dir / "depth.png";
  fs::path recording = dir / "recording";
  Fixture() {
    fs::remove_all(dir);
    fs::create_directories(dir);
    WriteDepthMetersPng16(png, MakeDepthMeters(640, 480), 0.001, true);
    RecordingMetadata metadata;
    metadata.sensor = "bench";
    metadata.depth_camera = PinholeCamera::FromIntrinsics(640, 480, 500, 500, 319.5, 239.5);
    metadata.color_camera = metadata.depth_camera;
    RecordingWriter writer(recording, metadata, {true, ".png"});
    cv::Mat color(480, 640, CV_8UC3);
    cv::randu(color, 0, 255);
    for (int i = 0; i < 4; ++i) writer.AddFrame(i / 30.0, color, MakeDepthMeters(640, 480));
    writer.Finish();
  }
  ~Fixture() { fs::remove_all(dir); }
};

Fixture& GetFixture() {
  static Fixture fixture;
  return fixture;
}

void BM_ReadDepthPng16_640x480(benchmark::State& state) {
  const fs::path png = GetFixture().png;
  for (auto _ : state) benchmark::DoNotOptimize(ReadDepthMeters(png, 0.001));
  state.SetItemsProcessed(state.iterations());
  state.SetLabel("frames/s = items/s");
}
BENCHMARK(BM_ReadDepthPng16_640x480)->Unit(benchmark::kMillisecond);

void BM_WriteDepthPng16_640x480(benchmark::State& state) {
  const cv::Mat depth = MakeDepthMeters(640, 480);
  const fs::path out = GetFixture().dir / "out.png";
  for (auto _ : state) WriteDepthMetersPng16(out, depth, 0.001, true);
  state.SetItemsProcessed(state.iterations());
  state.SetLabel("frames/s = items/s");
}
BENCHMARK(BM_WriteDepthPng16_640x480)->Unit(benchmark::kMillisecond);

void BM_ReadRgbdFrame_640x480(benchmark::State& state) {
  const Recording recording = ReadNativeRecording(GetFixture().recording);
  size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(recording.ReadFrame(i++ % recording.NumFrames()));
  }
  state.SetItemsProcessed(state.iterations());
  state.SetLabel("frames/s = items/s");
}
BENCHMARK(BM_ReadRgbdFrame_640x480)->Unit(benchmark::kMillisecond);

// --- Azure Kinect .mkv ---

// A realistic calibration.json (a real device's normalised intrinsics; identity-ish Rt).
std::string K4aCalibrationJson() {
  auto camera = [](const char* location, int width, int height, const char* params,
                   const char* translation) {
    return std::string("{\"Intrinsics\": {\"ModelParameterCount\": 14, \"ModelParameters\": [") +
           params + "], \"ModelType\": \"CALIBRATION_LensDistortionModelBrownConrady\"}, " +
           "\"Location\": \"" + location + "\", \"MetricRadius\": 1.74, \"Rt\": {\"Rotation\": " +
           "[1, 0, 0, 0, 0.99452, -0.10453, 0, 0.10453, 0.99452], \"Translation\": [" +
           translation + "]}, \"SensorHeight\": " + std::to_string(height) +
           ", \"SensorWidth\": " + std::to_string(width) + "}";
  };
  return "{\"CalibrationInformation\": {\"Cameras\": [" +
         camera("CALIBRATION_CameraLocationD0", 1024, 1024,
                "0.51227, 0.49451, 0.49212, 0.49217, 3.1306, 2.3249, 0.13042, 3.4587, 3.3501, "
                "0.66294, 0, 0, -0.0000512, 0.0000813",
                "0, 0, 0") +
         ", " +
         camera("CALIBRATION_CameraLocationPV0", 4096, 3072,
                "0.49676, 0.51086, 0.47091, 0.62745, 0.72275, -2.8856, 1.6327, 0.60220, -2.7196, "
                "1.5651, 0, 0, -0.000143, 0.000783",
                "-0.032, -0.002, 0.004") +
         "]}}";
}

struct K4aFixture {
  static constexpr int kFrames = 60;
  fs::path dir = fs::temp_directory_path() / "pairdepth-bench-k4a";
  fs::path mkv = dir / "take.mkv";
  K4aFixture() {
    fs::remove_all(dir);
    fs::create_directories(dir);
    MatroskaWriter writer(mkv);
    const int color = writer.AddVideoTrack("COLOR", Fourcc("MJPG"), 1920, 1080, 24, 30.0,
                                           {{"K4A_COLOR_TRACK", "1"}});
    const int depth = writer.AddVideoTrack("DEPTH", Fourcc("b16g"), 640, 576, 16, 30.0,
                                           {{"K4A_DEPTH_TRACK", "2"}});
    writer.AddAttachment("calibration.json", "application/octet-stream", K4aCalibrationJson(),
                         {{"K4A_CALIBRATION_FILE", "calibration.json"}});
    writer.SetTag("K4A_DEPTH_MODE", "NFOV_UNBINNED");
    writer.SetTag("K4A_START_OFFSET_NS", "180000000");
    // A photo-like colour frame (smooth shading, edges, sensor noise): JPEG decode time
    // depends on the content.
    cv::Mat image(1080, 1920, CV_8UC3);
    cv::Mat noise(1080, 1920, CV_8UC3);
    std::mt19937 rng(3);
    for (int y = 0; y < image.rows; ++y) {
      for (int x = 0; x < image.cols; ++x) {
        image.at<cv::Vec3b>(y, x) =
            cv::Vec3b(static_cast<uchar>(60 + x / 16), static_cast<uchar>(40 + y / 8),
                      static_cast<uchar>(((x / 97 + y / 61) % 5) * 40));
      }
    }
    cv::randn(noise, 0, 6);
    image += noise;
    std::vector<uint8_t> jpeg;
    cv::imencode(".jpg", image, jpeg, {cv::IMWRITE_JPEG_QUALITY, 90});
    const cv::Mat depth_m = MakeDepthMeters(640, 576);
    std::vector<uint8_t> big_endian(640 * 576 * 2);
    for (int p = 0; p < 640 * 576; ++p) {
      const auto mm = static_cast<uint16_t>(depth_m.ptr<float>()[p] * 1000.0f + 0.5f);
      big_endian[2 * p] = static_cast<uint8_t>(mm >> 8);
      big_endian[2 * p + 1] = static_cast<uint8_t>(mm & 0xff);
    }
    for (int k = 0; k < kFrames; ++k) {
      const int64_t ns = 33'000'000LL * k;
      writer.WritePacket(color, ns, jpeg.data(), jpeg.size());
      writer.WritePacket(depth, ns, big_endian.data(), big_endian.size());
    }
    writer.Finish();
  }
  ~K4aFixture() { fs::remove_all(dir); }
};

K4aFixture& GetK4aFixture() {
  static K4aFixture fixture;
  return fixture;
}

// Opens the .mkv and decodes every frame (depth and colour) with `threads` readers, as
// the commands do; items = frames.
void BM_ReadK4aMkv_640x576_1080pMjpeg(benchmark::State& state) {
  const fs::path mkv = GetK4aFixture().mkv;
  const int threads = static_cast<int>(state.range(0));
  size_t frames = 0;
  for (auto _ : state) {
    const Recording recording = ReadK4aRecording(mkv, {});
    std::vector<std::thread> workers;
    for (int t = 0; t < threads; ++t) {
      workers.emplace_back([&, t] {
        for (size_t i = static_cast<size_t>(t); i < recording.NumFrames(); i += threads) {
          benchmark::DoNotOptimize(recording.ReadFrame(i));
        }
      });
    }
    for (std::thread& worker : workers) worker.join();
    frames += recording.NumFrames();
  }
  state.SetItemsProcessed(static_cast<int64_t>(frames));
  state.SetLabel("frames/s = items/s");
}
BENCHMARK(BM_ReadK4aMkv_640x576_1080pMjpeg)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// `pairdepth convert take.mkv out/`: read, decode and write the native recording (depth
// PNG16, colour PNG).
void BM_ConvertK4aMkv_640x576_1080pMjpeg(benchmark::State& state) {
  K4aFixture& fixture = GetK4aFixture();
  size_t frames = 0;
  for (auto _ : state) {
    const Recording recording = ReadK4aRecording(fixture.mkv, {});
    RecordingWriterOptions options;
    options.force = true;
    frames += WriteNativeRecording(recording, fixture.dir / "converted", options);
  }
  state.SetItemsProcessed(static_cast<int64_t>(frames));
  state.SetLabel("frames/s = items/s");
}
BENCHMARK(BM_ConvertK4aMkv_640x576_1080pMjpeg)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
