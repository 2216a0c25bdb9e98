#pragma once
// Sensor models of the simulator: what a lower-quality structured-light sensor (iPhone X
// TrueDepth-like, "LQ") and a higher-quality time-of-flight sensor (Kinect v2-like, "HQ")
// make of the clean depth and colour a camera sees. Each model is deterministic for its
// random generator's state. All depth is float metres, 0 = no measurement.
//
// Sources for the models' forms and magnitudes are cited beside each parameter in
// noise.cc and in docs/simulator.md.

#include <cstdint>
#include <opencv2/core.hpp>
#include <random>
#include <vector>

#include "pairdepth/sim/scene.h"

namespace pairdepth {

struct LqDepthNoiseOptions {
  // Axial (along-the-ray) white noise: sigma(z) = sigma0 + sigma2 * z^2 (metres), the
  // quadratic growth of triangulation-based sensors.
  double sigma0_m = 0.0015;
  double sigma2_per_m = 0.0035;
  // Spatially correlated low-frequency error: a smooth random field (cells of about
  // lowfreq_cell_px) of standard deviation lowfreq_ratio * sigma(z), part new each frame
  // (lowfreq_temporal_share), part static: a fixed pattern of the device (the static field
  // is drawn from the device's seed, so every take recorded with one device has it).
  double lowfreq_ratio = 0.6;
  double lowfreq_cell_px = 48.0;
  double lowfreq_temporal_share = 0.5;
  // Disparity quantisation: depth from disparity f*b/z rounded to 1/subpixel px.
  double baseline_m = 0.02;
  double subpixel = 8.0;
  // Calibration error of the device: every disparity reads this much too large (px), so
  // depth comes out nearer by about z^2 * offset / (f b): a bias growing with distance,
  // the same in every take (2.5 mm at 1 m, 10 mm at 2 m with f = 594 px, b = 2 cm).
  double disparity_offset_px = 0.03;
  // Holes: shadow band at depth discontinuities, discontinuity threshold and band width.
  // The projector sits on the camera's right (+x), so the shadow falls on the background
  // just left of a foreground edge, as with Kinect v1.
  double edge_jump_m = 0.05;
  int shadow_band_px = 4;
  double edge_dropout = 0.5;     // probability of losing a pixel next to any edge
  double dark_albedo = 0.05;     // surfaces darker than this lose returns...
  double dark_dropout = 0.5;     // ...with this probability
  double grazing_cos = 0.3;      // surfaces seen more obliquely than this...
  double grazing_dropout = 0.7;  // ...lose returns with this probability
  double range_falloff_m = 2.8;  // returns start to fail beyond this distance...
  double max_range_m = 4.0;      // ...and none come back beyond this
  double min_range_m = 0.2;
  void Check() const;
};

struct HqDepthNoiseOptions {
  // Kinect v2 axial noise, Fankhauser et al. 2015: sigma_z(z, theta) =
  // 1.5 - 0.5 z + 0.3 z^2 + 0.1 z^1.5 theta^2 / (pi/2 - theta)^2 (mm), scaled by `scale`.
  double scale = 1.0;
  // Flying pixels: at a depth jump over edge_jump_m, a pixel next to it takes a value
  // between the two surfaces with this probability (time-of-flight mixed pixels).
  double edge_jump_m = 0.05;
  double flying_pixel_share = 0.3;
  double min_range_m = 0.5;  // Kinect v2 operating range
  double max_range_m = 4.5;
  double grazing_cos = 0.1;  // no return beyond this obliquity
  void Check() const;
};

struct ColorSensorOptions {
  // Exposure gain and per-channel white balance (B, G, R) of this sensor, applied to the
  // linear colour before gamma; the LQ and HQ simulated sensors get different values.
  double exposure = 1.0;
  cv::Vec3d white_balance{1.0, 1.0, 1.0};
  double gamma = 2.2;
  // Sensor noise: Gaussian read noise plus shot noise, in 8-bit digital numbers at mid grey.
  double read_noise_dn = 1.5;
  double shot_noise_dn = 2.0;
  // Radial vignetting: brightness falls by this share at the image corners.
  double vignetting = 0.15;
  void Check() const;
};

class LqDepthNoise {
 public:
  // `camera` gives the focal length (for disparity quantisation) and image size (for the
  // static part of the low-frequency field, drawn from `device_seed`).
  LqDepthNoise(const LqDepthNoiseOptions& options, const PinholeCamera& camera,
               uint64_t device_seed);
  // Noisy depth (CV_32FC1) from a render of the LQ camera. `rng` draws the per-frame noise.
  cv::Mat Apply(const RenderBuffers& clean, std::mt19937_64* rng) const;
  // The model's standard deviation of the depth error at distance z on a fronto-parallel
  // surface: white, low-frequency and quantisation parts combined (the figure the
  // simulator's tests measure).
  double ErrorSigmaM(double z_m) const;
  // The mean error at distance z from the disparity offset (negative: nearer), before
  // quantisation: f b / (f b / z + offset) - z.
  double BiasM(double z_m) const;
  const LqDepthNoiseOptions& options() const { return options_; }

 private:
  LqDepthNoiseOptions options_;
  PinholeCamera camera_;
  cv::Mat static_field_;  // CV_32FC1 unit-variance smooth field
};

class HqDepthNoise {
 public:
  explicit HqDepthNoise(const HqDepthNoiseOptions& options);
  // Noisy depth (CV_32FC1) from a render of the HQ depth camera; reads its depth and
  // incidence only (kRenderDepth | kRenderCosIncidence is enough).
  cv::Mat Apply(const RenderBuffers& clean, std::mt19937_64* rng) const;
  // sigma_z at distance z and incidence angle theta (radians), metres.
  double AxialSigmaM(double z_m, double theta_rad = 0.0) const;
  const HqDepthNoiseOptions& options() const { return options_; }

 private:
  HqDepthNoiseOptions options_;
};

class ColorSensor {
 public:
  explicit ColorSensor(const ColorSensorOptions& options);
  // 8-bit BGR (CV_8UC3) from linear colour (CV_32FC3).
  cv::Mat Apply(const cv::Mat& linear_bgr, std::mt19937_64* rng) const;
  // The same into *out, reusing its memory when it has the size and is not shared (a
  // fresh 1080p image costs page faults each frame).
  void Apply(const cv::Mat& linear_bgr, std::mt19937_64* rng, cv::Mat* out) const;
  const ColorSensorOptions& options() const { return options_; }

 private:
  ColorSensorOptions options_;
  std::vector<uint8_t> gamma_lut_;  // linear value bin (65536 over [0, 1)) -> 8-bit output
};

}  // namespace pairdepth
