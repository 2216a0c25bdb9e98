#pragma once
// A tiny dataset on disk with known depth, for the eval tests (test-only, header-only).
//
// Two sequences of 24×16 frames: "a" (fold P1, LQ frames 0..5) and "b" (fold Ptest, LQ
// frames 0, 1, 2, 4, 5: a gap after 2). The target is a plane at 1.2 m in the left half
// and 2.2 m in the right half, static over time; the LQ depth is the target plus
// ±`noise_m` in a checkerboard that flips sign every frame, with a hole in the first
// column; the target has a hole in the last column; the mask leaves out the top row.

#include <cmath>
#include <filesystem>
#include <opencv2/core.hpp>
#include <string>

#include "pairdepth/dataset/dataset.h"
#include "pairdepth/io/image_io.h"

namespace pairdepth {
namespace testing_dataset {

inline constexpr int kWidth = 24;
inline constexpr int kHeight = 16;
inline constexpr double kUnitM = 0.0001;

inline cv::Mat TargetDepth() {
  cv::Mat t(kHeight, kWidth, CV_32FC1);
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) t.at<float>(y, x) = x < kWidth / 2 ? 1.2f : 2.2f;
  }
  t.col(kWidth - 1).setTo(0.0f);
  return t;
}

inline cv::Mat LqDepth(size_t frame, double noise_m) {
  cv::Mat d(kHeight, kWidth, CV_32FC1);
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      const int sign = ((x + y + static_cast<int>(frame)) % 2 == 0) ? 1 : -1;
      d.at<float>(y, x) = static_cast<float>((x < kWidth / 2 ? 1.2 : 2.2) + sign * noise_m);
    }
  }
  d.col(0).setTo(0.0f);
  return d;
}

inline cv::Mat Mask() {
  cv::Mat m(kHeight, kWidth, CV_8UC1, cv::Scalar(255));
  m.row(0).setTo(0);
  return m;
}

// Writes the dataset's images under `dir` and returns its manifest.
inline DatasetManifest WriteTestDataset(const std::filesystem::path& dir, double noise_m = 0.012) {
  DatasetManifest manifest;
  manifest.mask_source = "folder";
  manifest.max_gap_s = 0.015;
  const std::pair<const char*, Fold> sequences[] = {{"a", Fold::kP1}, {"b", Fold::kTest}};
  for (const auto& [name, fold] : sequences) {
    DatasetSequence seq;
    seq.name = name;
    seq.fold = fold;
    seq.lq_camera = PinholeCamera::FromIntrinsics(kWidth, kHeight, 20, 20, 12, 8);
    seq.depth_unit_m = kUnitM;
    for (size_t frame = 0; frame < 6; ++frame) {
      if (std::string(name) == "b" && frame == 3) continue;
      DatasetSample s;
      s.sequence = name;
      s.fold = fold;
      s.lq_frame = frame;
      s.lq_index = static_cast<long long>(frame);
      s.hq_index = static_cast<long long>(frame);
      s.lq_timestamp_s = frame / 30.0;
      const std::string stem = std::string(name) + "/%s/" + std::to_string(frame) + ".png";
      auto path = [&](const char* kind) {
        char text[128];
        std::snprintf(text, sizeof text, stem.c_str(), kind);
        return std::string(text);
      };
      s.lq_color = path("lq_color");
      s.lq_depth = path("lq_depth");
      s.target_depth = path("target_depth");
      s.target_color = path("target_color");
      s.mask = path("mask");
      std::filesystem::create_directories((dir / s.lq_color).parent_path());
      std::filesystem::create_directories((dir / s.lq_depth).parent_path());
      std::filesystem::create_directories((dir / s.target_depth).parent_path());
      std::filesystem::create_directories((dir / s.target_color).parent_path());
      std::filesystem::create_directories((dir / s.mask).parent_path());
      cv::Mat color(kHeight, kWidth, CV_8UC3);
      for (int y = 0; y < kHeight; ++y) {
        for (int x = 0; x < kWidth; ++x) {
          color.at<cv::Vec3b>(y, x) =
              x < kWidth / 2 ? cv::Vec3b(40, 60, 80) : cv::Vec3b(200, 180, 160);
        }
      }
      WriteImage(dir / s.lq_color, color, true);
      WriteImage(dir / s.target_color, color, true);
      WriteDepthMetersPng16(dir / s.lq_depth, LqDepth(frame, noise_m), kUnitM, true);
      WriteDepthMetersPng16(dir / s.target_depth, TargetDepth(), kUnitM, true);
      WriteImage(dir / s.mask, Mask(), true);
      s.mask_share = 1.0 - 1.0 / kHeight;
      s.target_valid_share = 1.0 - 1.0 / kWidth;
      manifest.samples.push_back(s);
      ++seq.samples;
      ++seq.lq_frames;
    }
    manifest.sequences.push_back(seq);
  }
  return manifest;
}

}  // namespace testing_dataset
}  // namespace pairdepth
