#include "pairdepth/sim/noise.h"

// Sensor models of the simulator. The forms and magnitudes come from these measurements:
//
// [KE12] K. Khoshelham, S. O. Elberink, "Accuracy and resolution of Kinect depth data for
//        indoor mapping applications", Sensors 12(2), 2012. Structured light triangulates
//        z = f b / d, so a disparity error sigma_d gives a depth error (z^2 / (f b)) sigma_d
//        (quadratic growth with distance: a few mm near, ~4 cm at 5 m), and disparity
//        quantised to 1/8 px gives a depth step q(z) = z^2 / (8 f b) (~7 cm at 5 m).
// [NIL12] C. V. Nguyen, S. Izadi, D. Lovell, "Modeling Kinect sensor noise for improved 3D
//        reconstruction and tracking", 3DIMPVT 2012. Axial noise 0.0012 + 0.0019 (z-0.4)^2 m
//        for 10..60 deg, rising steeply as the incidence angle approaches 90 deg with the
//        term theta^2 / (pi/2 - theta)^2; the form Fankhauser et al. refit for Kinect v2.
// [FBK15] P. Fankhauser, M. Bloesch, D. Rodriguez, R. Kaestner, M. Hutter, R. Siegwart,
//        "Kinect v2 for mobile robot navigation: evaluation and modeling", ICAR 2015.
//        sigma_z(z, theta) = 1.5 - 0.5 z + 0.3 z^2 + 0.1 z^1.5 theta^2 / (pi/2 - theta)^2 mm.
// [SLK15] H. Sarbolandi, D. Lefloch, A. Kolb, "Kinect range sensing: structured-light
//        versus time-of-flight Kinect", CVIU 139, 2015. Structured light loses returns in
//        the projector's shadow beside foreground edges, on dark and on oblique surfaces;
//        time of flight gives "flying" (mixed) pixels between the surfaces at depth edges
//        and no return outside its operating range (Kinect v2's specification: 0.5 ..
//        4.5 m).
// [BRE19] A. Breitbarth et al., "Measurement accuracy and dependence on external
//        influences of the iPhone X TrueDepth sensor", Proc. SPIE 11144, 2019. TrueDepth
//        is a short-baseline structured-light (dot projector + IR camera) sensor "with
//        accuracies in the millimetre range" at close range; the LQ defaults (sigma
//        2.4 mm at 0.5 m, 5 mm at 1 m, growing quadratically [KE12]) follow that, and
//        grow faster with distance than the HQ's.
//
// Determinism: every Apply draws exactly ONE 64-bit value from *rng and derives all its
// randomness from it: one generator per image row (splitmix64 of the seed and the row;
// for colour, xoshiro128** in four lanes seeded from that), so the output does not depend
// on how rows are spread over threads.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <vector>

#if defined(__SSE__)
#include <xmmintrin.h>
#endif

#include "pairdepth/sim/splitmix64.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/parallel.h"

namespace pairdepth {
namespace {

constexpr double kPi = 3.14159265358979323846;

// ---------------------------------------------------------------------------------------
// Random numbers.

// Seeds of independent streams derived from one seed.
constexpr uint64_t kStreamField = 1;
constexpr uint64_t kStreamRows = 1000;  // + row index
inline uint64_t StreamSeed(uint64_t seed, uint64_t stream) {
  return SplitMix64Mix(seed ^ SplitMix64(stream));
}

// Tables of the 128-layer ziggurat for the standard normal (Marsaglia & Tsang 2000, "The
// ziggurat method for generating random variables", J. Stat. Software 5(8)).
struct ZigguratTables {
  std::array<uint32_t, 128> kn{};
  std::array<double, 128> wn{};
  std::array<double, 128> fn{};
  ZigguratTables() {
    const double m1 = 2147483648.0;
    double dn = 3.442619855899, tn = dn;
    const double vn = 9.91256303526217e-3;
    const double q = vn / std::exp(-0.5 * dn * dn);
    kn[0] = static_cast<uint32_t>((dn / q) * m1);
    kn[1] = 0;
    wn[0] = q / m1;
    wn[127] = dn / m1;
    fn[0] = 1.0;
    fn[127] = std::exp(-0.5 * dn * dn);
    for (int i = 126; i >= 1; --i) {
      dn = std::sqrt(-2.0 * std::log(vn / dn + std::exp(-0.5 * dn * dn)));
      kn[i + 1] = static_cast<uint32_t>((dn / tn) * m1);
      tn = dn;
      fn[i] = std::exp(-0.5 * dn * dn);
      wn[i] = dn / m1;
    }
  }
};

const ZigguratTables& Ziggurat() {
  static const ZigguratTables tables;
  return tables;
}

// 65536 quantiles of the standard normal, Phi^-1((i + 0.5) / 65536): indexed by 16
// random bits this is a normal draw at a quarter of a 64-bit random number, fine enough
// for image sensor noise (the 1080p colour path draws 6 million normals a frame, where
// the ziggurat costs more than everything else together). Built once by bisection on
// erfc, so it is the same on every platform.
struct NormalQuantileTable {
  std::array<float, 65536> value{};
  NormalQuantileTable() {
    for (int i = 0; i < 65536; ++i) {
      const double p = (i + 0.5) / 65536.0;
      double lo = -10.0, hi = 10.0;
      for (int it = 0; it < 80; ++it) {
        const double mid = 0.5 * (lo + hi);
        const double cdf = 0.5 * std::erfc(-mid / std::sqrt(2.0));
        (cdf < p ? lo : hi) = mid;
      }
      value[i] = static_cast<float>(0.5 * (lo + hi));
    }
  }
};

const NormalQuantileTable& NormalQuantiles() {
  static const NormalQuantileTable table;
  return table;
}

// A small fast generator (splitmix64 stream) owned by one row of one Apply call.
class RowRng {
 public:
  explicit RowRng(uint64_t seed) : state_(seed), zig_(&Ziggurat()) {}
  uint64_t Next() { return SplitMix64Mix(state_ += kSplitMix64Gamma); }
  // Uniform in [0, 1).
  double Uniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }
  // Uniform in (0, 1).
  double UniformOpen() { return (static_cast<double>(Next() >> 11) + 0.5) * 0x1.0p-53; }
  // Standard normal by the ziggurat; layer index and value from separate bits.
  double Normal() {
    const ZigguratTables& z = *zig_;
    for (;;) {
      const uint64_t bits = Next();
      const int iz = static_cast<int>(bits & 127);
      const int32_t hz = static_cast<int32_t>(static_cast<uint32_t>(bits >> 32));
      const int64_t abs_hz = hz < 0 ? -static_cast<int64_t>(hz) : static_cast<int64_t>(hz);
      const double x = hz * z.wn[iz];
      if (abs_hz < static_cast<int64_t>(z.kn[iz])) return x;
      if (iz == 0) {  // the tail beyond r
        const double r = 3.442619855899;
        double tx, ty;
        do {
          tx = -std::log(UniformOpen()) / r;
          ty = -std::log(UniformOpen());
        } while (ty + ty < tx * tx);
        return hz > 0 ? r + tx : -r - tx;
      }
      if (z.fn[iz] + UniformOpen() * (z.fn[iz - 1] - z.fn[iz]) < std::exp(-0.5 * x * x)) return x;
    }
  }

 private:
  uint64_t state_;
  const ZigguratTables* zig_;
};

// Four-lane vectors (GCC/Clang vector extensions: SSE on x86, portable elsewhere).
typedef float F4 __attribute__((vector_size(16)));
typedef int32_t I4 __attribute__((vector_size(16)));
typedef uint32_t U4 __attribute__((vector_size(16)));

inline F4 SplatF4(float x) { return F4{x, x, x, x}; }
inline F4 And(F4 x, I4 mask) { return reinterpret_cast<F4>(reinterpret_cast<I4>(x) & mask); }
inline F4 Select(I4 mask, F4 a, F4 b) {
  return reinterpret_cast<F4>((reinterpret_cast<I4>(a) & mask) | (reinterpret_cast<I4>(b) & ~mask));
}
inline F4 SqrtF4(F4 x) {
#if defined(__SSE__)
  return _mm_sqrt_ps(x);
#else
  return F4{std::sqrt(x[0]), std::sqrt(x[1]), std::sqrt(x[2]), std::sqrt(x[3])};
#endif
}

// xoshiro128** (D. Blackman, S. Vigna, "Scrambled linear pseudorandom number generators",
// ACM TOMS 47(4), 2021) in four independent 32-bit lanes: 128 random bits per step with
// shifts, additions and xors only, so it vectorises with plain SSE2. Seeded by splitmix64.
class LaneRng {
 public:
  explicit LaneRng(uint64_t seed) {
    uint32_t words[16];
    for (int i = 0; i < 8; ++i) {
      seed += kSplitMix64Gamma;
      const uint64_t z = SplitMix64Mix(seed);
      words[2 * i] = static_cast<uint32_t>(z);
      words[2 * i + 1] = static_cast<uint32_t>(z >> 32);
    }
    for (int lane = 0; lane < 4; ++lane) {
      // (An all-zero state would stay zero; splitmix64 makes one vanishingly unlikely.)
      if ((words[lane] | words[4 + lane] | words[8 + lane] | words[12 + lane]) == 0) {
        words[lane] = 1;
      }
    }
    std::memcpy(&s0_, words, 16);
    std::memcpy(&s1_, words + 4, 16);
    std::memcpy(&s2_, words + 8, 16);
    std::memcpy(&s3_, words + 12, 16);
  }
  U4 Next() {
    const U4 x5 = (s1_ << 2) + s1_;  // s1 * 5
    const U4 rot = (x5 << 7) | (x5 >> 25);
    const U4 result = (rot << 3) + rot;  // * 9
    const U4 t = s1_ << 9;
    s2_ ^= s0_;
    s3_ ^= s1_;
    s1_ ^= s2_;
    s0_ ^= s3_;
    s2_ ^= t;
    s3_ = (s3_ << 11) | (s3_ >> 21);
    return result;
  }

 private:
  U4 s0_, s1_, s2_, s3_;
};

// Pixels per block of the colour sensor's loop (24 samples: six vectors, three steps of
// LaneRng).
constexpr int kColorBlock = 8;

// ---------------------------------------------------------------------------------------
// Helpers.

// A clean depth value, 0 for nothing (also for NaN, infinite or negative input).
inline float CleanDepth(float z) {
  return (z > 0.0f && z < std::numeric_limits<float>::infinity()) ? z : 0.0f;
}

// A unit-variance, zero-mean smooth random field of width x height: standard normal
// values on a grid of cells of about cell_px, upsampled bicubically (cv::resize), then
// standardised. The grid extends two cells beyond the image on every side so that the
// bicubic kernel never reaches the replicated border (stationary statistics up to the
// image edge).
cv::Mat SmoothUnitField(int width, int height, double cell_px, uint64_t seed) {
  // A field smoother than one cell across the whole image is (almost) constant; capping
  // the cell bounds the size of the upsampled grid.
  const double cell =
      std::min(std::max(cell_px, 1.0), static_cast<double>(std::max(width, height)));
  constexpr int kMargin = 2;
  const int grid_w = static_cast<int>(std::ceil(width / cell)) + 2 * kMargin;
  const int grid_h = static_cast<int>(std::ceil(height / cell)) + 2 * kMargin;
  cv::Mat grid(grid_h, grid_w, CV_32FC1);
  RowRng rng(seed);
  for (int r = 0; r < grid_h; ++r) {
    float* row = grid.ptr<float>(r);
    for (int c = 0; c < grid_w; ++c) row[c] = static_cast<float>(rng.Normal());
  }
  const int big_w = static_cast<int>(std::lround(grid_w * cell));
  const int big_h = static_cast<int>(std::lround(grid_h * cell));
  cv::Mat big;
  cv::resize(grid, big, cv::Size(big_w, big_h), 0, 0, cv::INTER_CUBIC);
  const int off_x = static_cast<int>(std::lround(kMargin * cell));
  const int off_y = static_cast<int>(std::lround(kMargin * cell));
  cv::Mat field = big(cv::Rect(off_x, off_y, width, height)).clone();
  // Standardise in a fixed order (deterministic whatever the thread count).
  double sum = 0.0, sum_sq = 0.0;
  for (int r = 0; r < height; ++r) {
    const float* row = field.ptr<float>(r);
    double row_sum = 0.0, row_sq = 0.0;
    for (int c = 0; c < width; ++c) {
      row_sum += row[c];
      row_sq += static_cast<double>(row[c]) * row[c];
    }
    sum += row_sum;
    sum_sq += row_sq;
  }
  const double n = static_cast<double>(width) * height;
  const double mean = sum / n;
  const double var = std::max(sum_sq / n - mean * mean, 0.0);
  if (var < 1e-20) {
    field.setTo(0.0f);
    return field;
  }
  const double inv_std = 1.0 / std::sqrt(var);
  for (int r = 0; r < height; ++r) {
    float* row = field.ptr<float>(r);
    for (int c = 0; c < width; ++c) row[c] = static_cast<float>((row[c] - mean) * inv_std);
  }
  return field;
}

// Option checks: the message names the struct and field.
void RequireFinite(const char* owner, const char* field, double value) {
  if (!std::isfinite(value)) {
    THROW_INPUT_ERROR << owner << "." << field << ": must be a finite number, got " << value;
  }
}
void RequireAtLeast(const char* owner, const char* field, double value, double lower) {
  RequireFinite(owner, field, value);
  if (value < lower) {
    THROW_INPUT_ERROR << owner << "." << field << ": must be >= " << lower << ", got " << value;
  }
}
void RequirePositive(const char* owner, const char* field, double value) {
  RequireFinite(owner, field, value);
  if (value <= 0.0) {
    THROW_INPUT_ERROR << owner << "." << field << ": must be > 0, got " << value;
  }
}
void RequireUnit(const char* owner, const char* field, double value) {
  RequireFinite(owner, field, value);
  if (value < 0.0 || value > 1.0) {
    THROW_INPUT_ERROR << owner << "." << field << ": must be in [0, 1], got " << value;
  }
}

// The buffers a depth model reads: depth and incidence, and albedo where need_albedo.
void CheckRenderBuffers(const RenderBuffers& clean, int width, int height, bool need_albedo) {
  THROW_CHECK_MSG(!clean.depth_m.empty() && clean.depth_m.type() == CV_32FC1,
                  "RenderBuffers.depth_m must be CV_32FC1");
  THROW_CHECK_EQ(clean.depth_m.cols, width);
  THROW_CHECK_EQ(clean.depth_m.rows, height);
  THROW_CHECK_MSG(!need_albedo || (clean.albedo.type() == CV_32FC1 &&
                                   clean.albedo.size() == clean.depth_m.size()),
                  "RenderBuffers.albedo must be CV_32FC1 of the depth's size");
  THROW_CHECK_MSG(
      clean.cos_incidence.type() == CV_32FC1 && clean.cos_incidence.size() == clean.depth_m.size(),
      "RenderBuffers.cos_incidence must be CV_32FC1 of the depth's size");
}

}  // namespace

// ---------------------------------------------------------------------------------------
// Options.

void LqDepthNoiseOptions::Check() const {
  const char* o = "LqDepthNoiseOptions";
  RequireAtLeast(o, "sigma0_m", sigma0_m, 0.0);
  RequireAtLeast(o, "sigma2_per_m", sigma2_per_m, 0.0);
  RequireAtLeast(o, "lowfreq_ratio", lowfreq_ratio, 0.0);
  RequireAtLeast(o, "lowfreq_cell_px", lowfreq_cell_px, 1.0);
  RequireUnit(o, "lowfreq_temporal_share", lowfreq_temporal_share);
  RequirePositive(o, "baseline_m", baseline_m);
  RequirePositive(o, "subpixel", subpixel);
  RequireFinite(o, "disparity_offset_px", disparity_offset_px);
  if (std::abs(disparity_offset_px) >= 1.0) {
    THROW_INPUT_ERROR << o << ".disparity_offset_px: must be within (-1, 1) px, got "
                      << disparity_offset_px;
  }
  RequirePositive(o, "edge_jump_m", edge_jump_m);
  if (shadow_band_px < 0) {
    THROW_INPUT_ERROR << o << ".shadow_band_px: must be >= 0, got " << shadow_band_px;
  }
  RequireUnit(o, "edge_dropout", edge_dropout);
  RequireUnit(o, "dark_albedo", dark_albedo);
  RequireUnit(o, "dark_dropout", dark_dropout);
  RequireUnit(o, "grazing_cos", grazing_cos);
  RequireUnit(o, "grazing_dropout", grazing_dropout);
  RequireAtLeast(o, "min_range_m", min_range_m, 0.0);
  RequireFinite(o, "max_range_m", max_range_m);
  if (max_range_m <= min_range_m) {
    THROW_INPUT_ERROR << o << ".max_range_m: must be above min_range_m (" << min_range_m
                      << "), got " << max_range_m;
  }
  RequireAtLeast(o, "range_falloff_m", range_falloff_m, 0.0);
  if (range_falloff_m > max_range_m) {
    THROW_INPUT_ERROR << o << ".range_falloff_m: must be <= max_range_m (" << max_range_m
                      << "), got " << range_falloff_m;
  }
}

void HqDepthNoiseOptions::Check() const {
  const char* o = "HqDepthNoiseOptions";
  RequireAtLeast(o, "scale", scale, 0.0);
  RequirePositive(o, "edge_jump_m", edge_jump_m);
  RequireUnit(o, "flying_pixel_share", flying_pixel_share);
  RequireAtLeast(o, "min_range_m", min_range_m, 0.0);
  RequireFinite(o, "max_range_m", max_range_m);
  if (max_range_m <= min_range_m) {
    THROW_INPUT_ERROR << o << ".max_range_m: must be above min_range_m (" << min_range_m
                      << "), got " << max_range_m;
  }
  RequireUnit(o, "grazing_cos", grazing_cos);
}

void ColorSensorOptions::Check() const {
  const char* o = "ColorSensorOptions";
  RequirePositive(o, "exposure", exposure);
  for (int i = 0; i < 3; ++i) {
    static const char* const kNames[3] = {"white_balance[0] (B)", "white_balance[1] (G)",
                                          "white_balance[2] (R)"};
    RequirePositive(o, kNames[i], white_balance[i]);
  }
  RequirePositive(o, "gamma", gamma);
  RequireAtLeast(o, "read_noise_dn", read_noise_dn, 0.0);
  RequireAtLeast(o, "shot_noise_dn", shot_noise_dn, 0.0);
  RequireUnit(o, "vignetting", vignetting);
}

// ---------------------------------------------------------------------------------------
// LQ: structured light (iPhone X TrueDepth-like).

LqDepthNoise::LqDepthNoise(const LqDepthNoiseOptions& options, const PinholeCamera& camera,
                           uint64_t device_seed)
    : options_(options), camera_(camera) {
  options_.Check();
  camera_.Check();
  static_field_ = SmoothUnitField(camera_.width, camera_.height, options_.lowfreq_cell_px,
                                  StreamSeed(device_seed, kStreamField));
}

double LqDepthNoise::BiasM(double z_m) const {
  if (!(z_m > 0.0)) return 0.0;
  const double fb = camera_.fx * options_.baseline_m;
  return fb / (fb / z_m + options_.disparity_offset_px) - z_m;
}

double LqDepthNoise::ErrorSigmaM(double z_m) const {
  if (!(z_m > 0.0)) return 0.0;
  const LqDepthNoiseOptions& o = options_;
  const double sigma = o.sigma0_m + o.sigma2_per_m * z_m * z_m;
  // Depth step of one disparity level [KE12]: q = z^2 / (f b subpixel). q^2 / 12 is the
  // variance of the rounding error averaged over where z falls between two levels; on one
  // plane the measured figure differs by a few percent where q exceeds the other noise
  // (at 2.5 m with f = 594 px, q = 6.6 cm against 2.7 cm of white plus low-frequency noise:
  // about +-6%).
  const double q = z_m * z_m / (camera_.fx * o.baseline_m * o.subpixel);
  return std::sqrt(sigma * sigma * (1.0 + o.lowfreq_ratio * o.lowfreq_ratio) + q * q / 12.0);
}

namespace {

// What every row of one LQ frame reads.
struct LqFrame {
  const LqDepthNoiseOptions* options = nullptr;
  const RenderBuffers* clean = nullptr;
  uint64_t seed = 0;  // the frame's draw: one row stream each
  // The low-frequency error field: static_weight * the device's static field +
  // frame_weight * the frame's own (frame_field; empty when lowfreq_temporal_share is 0).
  bool use_lowfreq = false;
  float static_weight = 0.0f, frame_weight = 0.0f;
  const cv::Mat* static_field = nullptr;
  cv::Mat frame_field;
  // Disparity: fb_sub / z levels of 1/subpixel px, plus offset_levels (the device's
  // disparity offset); level_depth[k] = fb_sub / k tabulated for the levels of depths
  // beyond 5 cm (a division per pixel otherwise).
  double fb_sub = 0.0, offset_levels = 0.0;
  std::vector<float> level_depth;
};

std::vector<float> DisparityLevelDepths(double fb_sub) {
  const int64_t table_levels =
      std::min<int64_t>(static_cast<int64_t>(std::ceil(fb_sub / 0.05)) + 1, 1 << 16);
  std::vector<float> level_depth(static_cast<size_t>(table_levels));
  for (int64_t k = 1; k < table_levels; ++k) {
    level_depth[static_cast<size_t>(k)] = static_cast<float>(fb_sub / static_cast<double>(k));
  }
  return level_depth;
}

// For each column of a row of clean depths zc, the nearest foreground edge to its right
// (a column e where the depth falls by more than `jump` from e - 1 to e), the width if
// none.
void NextFallingEdges(const std::vector<float>& zc, float jump, std::vector<int>* next_fall) {
  const int width = static_cast<int>(zc.size());
  next_fall->resize(zc.size());
  for (int c = width - 1, nearest = width; c >= 0; --c) {
    (*next_fall)[c] = nearest;
    if (c > 0 && zc[c] > 0.0f && zc[c - 1] - zc[c] > jump) nearest = c;
  }
}

// Projector shadow [SLK15]: the projector sits to the camera's RIGHT (+x), so the part of
// the background that the camera sees but the projector cannot light lies immediately to
// the LEFT of a foreground object (f b (1/z_near - 1/z_far) px wide in reality; a fixed
// shadow_band_px here). Column c is in the band when, within `band` px to its right, there
// is a foreground edge (NextFallingEdges) onto a surface nearer than it by more than
// `jump`. Steep but continuous slopes cast no shadow.
bool InProjectorShadow(const std::vector<float>& zc, const std::vector<int>& next_fall, int c,
                       int band, float jump) {
  const int width = static_cast<int>(zc.size());
  for (int e = next_fall[c]; e <= c + band && e < width; e = next_fall[e]) {
    if (zc[c] - zc[e] > jump) return true;
  }
  return false;
}

// The probability that column c (clean depth z = zc[c] in range, not shadowed) returns a
// depth: random dropout beside any depth discontinuity (both sides), weak returns from
// dark and from oblique surfaces [SLK15], and the range falloff: dropout rising smoothly
// (smoothstep) from 0 at range_falloff_m to 1 at max_range_m, as the projected dots fade
// with distance. z_up and z_down: the rows above and below (null at the image's edge).
double LqReturnProbability(const LqDepthNoiseOptions& o, const std::vector<float>& zc,
                           const float* z_up, const float* z_down, float albedo, float cos_inc,
                           int c, float jump) {
  const int width = static_cast<int>(zc.size());
  const float z = zc[c];
  double keep = 1.0;
  auto is_jump = [&](float zn) { return zn > 0.0f && std::abs(zn - z) > jump; };
  if ((c > 0 && is_jump(zc[c - 1])) || (c + 1 < width && is_jump(zc[c + 1])) ||
      (z_up != nullptr && is_jump(CleanDepth(z_up[c]))) ||
      (z_down != nullptr && is_jump(CleanDepth(z_down[c])))) {
    keep *= 1.0 - o.edge_dropout;
  }
  if (albedo < o.dark_albedo) keep *= 1.0 - o.dark_dropout;
  if (cos_inc < o.grazing_cos) keep *= 1.0 - o.grazing_dropout;
  if (z > o.range_falloff_m) {
    const double falloff_width = o.max_range_m - o.range_falloff_m;
    const double t = (z - o.range_falloff_m) / falloff_width;  // falloff < z < max
    keep *= 1.0 - t * t * (3.0 - 2.0 * t);
  }
  return keep;
}

// The depth the sensor reports for a noisy depth: disparity quantised to 1/subpixel px
// [KE12], the device's disparity offset added before the rounding (as a calibration error
// of the matcher would be); 0 where there is no match (disparity 0).
float QuantisedLqDepth(const LqFrame& f, double noisy) {
  if (!(noisy > 1e-6)) return 0.0f;  // (also keeps the level count below in range)
  const int64_t levels = static_cast<int64_t>(f.fb_sub / noisy + f.offset_levels + 0.5);
  if (levels < 1) return 0.0f;
  const int64_t table_levels = static_cast<int64_t>(f.level_depth.size());
  return levels < table_levels ? f.level_depth[static_cast<size_t>(levels)]
                               : static_cast<float>(f.fb_sub / static_cast<double>(levels));
}

// Row r of the noisy LQ depth: (4) holes decided on the clean geometry, then (1) + (2)
// correlated and white axial noise, sigma(z) = sigma0 + sigma2 z^2 [KE12], then (3) the
// disparity quantisation. Draws from the row's own stream.
void NoisyLqRow(const LqFrame& f, int r, float* out_row) {
  const LqDepthNoiseOptions& o = *f.options;
  const RenderBuffers& clean = *f.clean;
  const int width = clean.depth_m.cols, height = clean.depth_m.rows;
  RowRng row_rng(StreamSeed(f.seed, kStreamRows + static_cast<uint64_t>(r)));
  const float* z_row = clean.depth_m.ptr<float>(r);
  const float* z_up = r > 0 ? clean.depth_m.ptr<float>(r - 1) : nullptr;
  const float* z_down = r + 1 < height ? clean.depth_m.ptr<float>(r + 1) : nullptr;
  const float* albedo = clean.albedo.ptr<float>(r);
  const float* cos_inc = clean.cos_incidence.ptr<float>(r);
  const float* s_field = f.static_field->ptr<float>(r);
  const float* f_field = f.frame_field.empty() ? nullptr : f.frame_field.ptr<float>(r);
  const float jump = static_cast<float>(o.edge_jump_m);
  std::vector<float> zc(static_cast<size_t>(width));
  for (int c = 0; c < width; ++c) zc[c] = CleanDepth(z_row[c]);
  std::vector<int> next_fall;
  NextFallingEdges(zc, jump, &next_fall);
  for (int c = 0; c < width; ++c) {
    out_row[c] = 0.0f;
    const float z = zc[c];
    if (z <= 0.0f || z < o.min_range_m || z >= o.max_range_m) continue;
    if (InProjectorShadow(zc, next_fall, c, o.shadow_band_px, jump)) continue;
    const double keep = LqReturnProbability(o, zc, z_up, z_down, albedo[c], cos_inc[c], c, jump);
    if (keep < 1.0 && row_rng.Uniform() >= keep) continue;
    const double sigma = o.sigma0_m + o.sigma2_per_m * static_cast<double>(z) * z;
    double field = 0.0;
    if (f.use_lowfreq) {
      field = f.static_weight * s_field[c];
      if (f_field != nullptr) field += f.frame_weight * f_field[c];
      field *= o.lowfreq_ratio;
    }
    const double noisy = z + sigma * (field + row_rng.Normal());
    out_row[c] = QuantisedLqDepth(f, noisy);
  }
}

}  // namespace

cv::Mat LqDepthNoise::Apply(const RenderBuffers& clean, std::mt19937_64* rng) const {
  THROW_CHECK_NOTNULL(rng);
  const int width = camera_.width, height = camera_.height;
  CheckRenderBuffers(clean, width, height, /*need_albedo=*/true);
  const LqDepthNoiseOptions& o = options_;
  LqFrame frame;
  frame.options = &o;
  frame.clean = &clean;
  frame.seed = (*rng)();  // the only draw from *rng

  // (1) Low-frequency error field: sqrt(1 - share) * static + sqrt(share) * per frame.
  const double share = o.lowfreq_temporal_share;
  frame.use_lowfreq = o.lowfreq_ratio > 0.0;
  frame.static_weight = static_cast<float>(std::sqrt(1.0 - share));
  frame.frame_weight = static_cast<float>(std::sqrt(share));
  frame.static_field = &static_field_;
  if (frame.use_lowfreq && share > 0.0) {
    frame.frame_field =
        SmoothUnitField(width, height, o.lowfreq_cell_px, StreamSeed(frame.seed, kStreamField));
  }
  frame.fb_sub = camera_.fx * o.baseline_m * o.subpixel;
  frame.offset_levels = o.disparity_offset_px * o.subpixel;
  frame.level_depth = DisparityLevelDepths(frame.fb_sub);

  cv::Mat out(height, width, CV_32FC1);
  ParallelFor(0, static_cast<size_t>(height), [&](size_t row_index) {
    const int r = static_cast<int>(row_index);
    NoisyLqRow(frame, r, out.ptr<float>(r));
  });
  return out;
}

// ---------------------------------------------------------------------------------------
// HQ: time of flight (Kinect v2-like).

HqDepthNoise::HqDepthNoise(const HqDepthNoiseOptions& options) : options_(options) {
  options_.Check();
}

double HqDepthNoise::AxialSigmaM(double z_m, double theta_rad) const {
  // [FBK15]; theta is kept below 1.5 rad (86 deg), where the angle term is 450 times
  // 0.1 z^1.5 mm, so that the formula stays finite for surfaces seen edge-on.
  constexpr double kMaxTheta = 1.5;
  const double z = std::max(z_m, 0.0);
  const double theta = std::clamp(std::abs(theta_rad), 0.0, kMaxTheta);
  const double angle = theta * theta / ((kPi / 2 - theta) * (kPi / 2 - theta));
  const double sigma_mm = 1.5 - 0.5 * z + 0.3 * z * z + 0.1 * z * std::sqrt(z) * angle;
  return options_.scale * sigma_mm * 1e-3;
}

cv::Mat HqDepthNoise::Apply(const RenderBuffers& clean, std::mt19937_64* rng) const {
  THROW_CHECK_NOTNULL(rng);
  THROW_CHECK(!clean.depth_m.empty());
  const int width = clean.depth_m.cols, height = clean.depth_m.rows;
  // (The time-of-flight model does not read the albedo.)
  CheckRenderBuffers(clean, width, height, /*need_albedo=*/false);
  const uint64_t seed = (*rng)();  // the only draw from *rng
  const HqDepthNoiseOptions& o = options_;
  const float jump = static_cast<float>(o.edge_jump_m);

  // The clean depth where a return comes back (a surface in the operating range, not too
  // oblique), else 0.
  cv::Mat returns(height, width, CV_32FC1);
  ParallelFor(0, static_cast<size_t>(height), [&](size_t row_index) {
    const int r = static_cast<int>(row_index);
    const float* z_row = clean.depth_m.ptr<float>(r);
    const float* cos_inc = clean.cos_incidence.ptr<float>(r);
    float* out_row = returns.ptr<float>(r);
    for (int c = 0; c < width; ++c) {
      const float z = CleanDepth(z_row[c]);
      const bool ok =
          z > 0.0f && z >= o.min_range_m && z <= o.max_range_m && cos_inc[c] >= o.grazing_cos;
      out_row[c] = ok ? z : 0.0f;
    }
  });

  cv::Mat out(height, width, CV_32FC1);
  ParallelFor(0, static_cast<size_t>(height), [&](size_t row_index) {
    const int r = static_cast<int>(row_index);
    RowRng row_rng(StreamSeed(seed, kStreamRows + row_index));
    const float* z_row = returns.ptr<float>(r);
    const float* z_up = r > 0 ? returns.ptr<float>(r - 1) : nullptr;
    const float* z_down = r + 1 < height ? returns.ptr<float>(r + 1) : nullptr;
    const float* cos_inc = clean.cos_incidence.ptr<float>(r);
    float* out_row = out.ptr<float>(r);
    for (int c = 0; c < width; ++c) {
      out_row[c] = 0.0f;
      const float z = z_row[c];
      if (z <= 0.0f) continue;
      // Flying pixels [SLK15]: next to a depth jump between two valid returns, the pixel
      // mixes both and reads a depth between them. The neighbour across the largest jump.
      float other = 0.0f, largest = jump;
      auto consider = [&](float zn) {
        if (zn > 0.0f && std::abs(zn - z) > largest) {
          largest = std::abs(zn - z);
          other = zn;
        }
      };
      if (c > 0) consider(z_row[c - 1]);
      if (c + 1 < width) consider(z_row[c + 1]);
      if (z_up != nullptr) consider(z_up[c]);
      if (z_down != nullptr) consider(z_down[c]);
      if (other > 0.0f && row_rng.Uniform() < o.flying_pixel_share) {
        const double t = row_rng.UniformOpen();
        const float lo = std::min(z, other), hi = std::max(z, other);
        float mixed = static_cast<float>(z + t * (static_cast<double>(other) - z));
        if (!(mixed > lo && mixed < hi)) mixed = 0.5f * (lo + hi);  // strictly between
        out_row[c] = mixed;
        continue;
      }
      const double cos_clamped = std::clamp(static_cast<double>(cos_inc[c]), 0.0, 1.0);
      const double sigma = AxialSigmaM(z, std::acos(cos_clamped));
      const double noisy = z + sigma * row_rng.Normal();
      out_row[c] = noisy > 0.0 ? static_cast<float>(noisy) : 0.0f;
    }
  });
  return out;
}

// ---------------------------------------------------------------------------------------
// Colour.

namespace {

// Radial vignetting about the image centre, 1 - vignetting at the corners: the leading
// r^2 term of natural (cos^4) vignetting and lens shading. The gain of sample i of row r
// (pixel i / 3, channel i % 3) is gain[ch] (1 - k (dx^2 + dy^2)) =
// row_gain[i] * RowVignette(r) - col_term[i], tabulated per column.
struct ColorGains {
  int blocks = 0;  // blocks of kColorBlock pixels per row (the last one maybe partial)
  std::vector<float> row_gain, col_term;  // per sample, padded to whole blocks with 0
  double cy = 0.0, vignette_per_r2 = 0.0;
  float RowVignette(int r) const {
    return static_cast<float>(1.0 - vignette_per_r2 * (r - cy) * (r - cy));
  }
};

ColorGains ColorSensorGains(const ColorSensorOptions& o, int width, int height) {
  ColorGains g;
  const double cx = 0.5 * (width - 1);
  g.cy = 0.5 * (height - 1);
  const double corner_sq = std::max(cx * cx + g.cy * g.cy, 1e-12);
  g.vignette_per_r2 = o.vignetting / corner_sq;
  const std::array<double, 3> gain = {o.exposure * o.white_balance[0],
                                      o.exposure * o.white_balance[1],
                                      o.exposure * o.white_balance[2]};
  g.blocks = (width + kColorBlock - 1) / kColorBlock;
  const size_t padded = static_cast<size_t>(g.blocks) * kColorBlock * 3;
  g.row_gain.assign(padded, 0.0f);
  g.col_term.assign(padded, 0.0f);
  for (int c = 0; c < width; ++c) {
    for (int ch = 0; ch < 3; ++ch) {
      g.row_gain[3 * c + ch] = static_cast<float>(gain[ch]);
      g.col_term[3 * c + ch] =
          static_cast<float>(gain[ch] * g.vignette_per_r2 * (c - cx) * (c - cx));
    }
  }
  return g;
}

// Noise in 8-bit DN of the linear signal, the linear camera model of EMVA Standard 1288
// (and Healey & Kondepudy 1994, "Radiometric CCD camera calibration and noise
// estimation", IEEE TPAMI 16(3)): shot noise (Poisson, variance proportional to the
// signal) scaled to shot_noise_dn at mid grey, plus signal-independent Gaussian read
// noise; then the display gamma (gamma_lut: 65536 bins of [0, 1) to 8 bits).
struct ColorNoise {
  F4 shot_var;                       // variance (DN^2) per unit of linear value
  F4 read_var;                       // DN^2
  const float* quantiles = nullptr;  // NormalQuantiles()
  const uint8_t* gamma_lut = nullptr;
};

// Row r of the 8-bit image from row r of the linear image (`in`, width pixels): gain and
// vignetting, noise, gamma. Blocks of kColorBlock pixels, 3 * kColorBlock samples in
// 4-wide vectors; the last, partial block of a row goes through a zero-padded copy.
void NoisyColorRow(const ColorGains& gains, const ColorNoise& noise, const float* in, int r,
                   int width, LaneRng* row_rng, uint8_t* out_row) {
  const F4 zero = SplatF4(0.0f), top = SplatF4(65535.0f);
  const F4 row_vignette = SplatF4(gains.RowVignette(r));
  constexpr int kSamples = 3 * kColorBlock;
  for (int b = 0; b < gains.blocks; ++b) {
    const int c0 = b * kColorBlock;
    const int n = 3 * std::min(kColorBlock, width - c0);  // samples in this block
    alignas(16) float tail[kSamples];
    const float* src = in + 3 * c0;
    if (n < kSamples) {
      std::fill(tail, tail + kSamples, 0.0f);
      std::copy(src, src + n, tail);
      src = tail;
    }
    // One 16-bit quantile index per sample.
    alignas(16) uint32_t bits[kSamples / 2];
    for (int k = 0; k < kSamples / 8; ++k) {
      const U4 x = row_rng->Next();
      std::memcpy(bits + 4 * k, &x, sizeof(x));
    }
    alignas(16) int32_t index[kSamples];
    for (int k = 0; k < kSamples; k += 4) {
      F4 v, g, t;
      std::memcpy(&v, src + k, sizeof(v));
      std::memcpy(&g, &gains.row_gain[3 * c0 + k], sizeof(g));
      std::memcpy(&t, &gains.col_term[3 * c0 + k], sizeof(t));
      // (Assembled in registers: four scalar stores read back as one vector would stall.)
      const uint32_t b0 = bits[k / 2], b1 = bits[k / 2 + 1];
      const F4 nrm = {noise.quantiles[b0 & 0xFFFF], noise.quantiles[b0 >> 16],
                      noise.quantiles[b1 & 0xFFFF], noise.quantiles[b1 >> 16]};
      v = And(v, (v - v) == zero);  // NaN and infinities -> 0
      v *= g * row_vignette - t;
      const F4 sigma_dn = SqrtF4(noise.shot_var * And(v, v > zero) + noise.read_var);
      v += sigma_dn * nrm * (1.0f / 255.0f);
      v *= 65536.0f;
      v = And(v, v > zero);  // also NaN -> 0
      v = Select(v < top, v, top);
      const I4 i4 = __builtin_convertvector(v, I4);
      std::memcpy(index + k, &i4, sizeof(i4));
    }
    uint8_t* dst = out_row + 3 * c0;
    for (int k = 0; k < n; ++k) dst[k] = noise.gamma_lut[index[k]];
  }
}

}  // namespace

ColorSensor::ColorSensor(const ColorSensorOptions& options) : options_(options) {
  options_.Check();
  // Gamma encoding out = round(255 * v^(1/gamma)) as thresholds on the linear value:
  // out >= k exactly when v >= ((k - 0.5) / 255)^gamma. Tabulated once per sensor over
  // 65536 bins of [0, 1) (a bin is 1.5e-5 wide, so only the very darkest bins, where one
  // bin spans up to 2 DN, round differently from the exact curve; the noise dithers those).
  std::array<float, 257> threshold{};
  threshold[0] = -std::numeric_limits<float>::infinity();
  for (int k = 1; k <= 255; ++k) {
    threshold[k] = static_cast<float>(std::pow((k - 0.5) / 255.0, options_.gamma));
  }
  threshold[256] = std::numeric_limits<float>::infinity();
  gamma_lut_.resize(65536);
  int k = 0;
  for (int i = 0; i < 65536; ++i) {
    const float v = (i + 0.5f) / 65536.0f;
    while (k < 255 && v >= threshold[k + 1]) ++k;
    gamma_lut_[i] = static_cast<uint8_t>(k);
  }
}

cv::Mat ColorSensor::Apply(const cv::Mat& linear_bgr, std::mt19937_64* rng) const {
  cv::Mat out;
  Apply(linear_bgr, rng, &out);
  return out;
}

void ColorSensor::Apply(const cv::Mat& linear_bgr, std::mt19937_64* rng, cv::Mat* out) const {
  THROW_CHECK_NOTNULL(rng);
  THROW_CHECK_NOTNULL(out);
  THROW_CHECK_MSG(out != &linear_bgr, "ColorSensor::Apply cannot work in place");
  THROW_CHECK_MSG(!linear_bgr.empty() && linear_bgr.type() == CV_32FC3,
                  "ColorSensor::Apply needs a CV_32FC3 image");
  const uint64_t seed = (*rng)();  // the only draw from *rng
  const ColorSensorOptions& o = options_;
  const int width = linear_bgr.cols, height = linear_bgr.rows;
  const ColorGains gains = ColorSensorGains(o, width, height);
  ColorNoise noise;
  const double shot_var_per_value = o.shot_noise_dn * o.shot_noise_dn / 0.5;  // DN^2 at 0.5
  const double read_var = o.read_noise_dn * o.read_noise_dn;
  noise.shot_var = SplatF4(static_cast<float>(shot_var_per_value));
  noise.read_var = SplatF4(static_cast<float>(read_var));
  noise.quantiles = NormalQuantiles().value.data();
  noise.gamma_lut = gamma_lut_.data();

  if (out->u != nullptr && out->u->refcount > 1) out->release();  // never write shared data
  out->create(height, width, CV_8UC3);
  ParallelFor(0, static_cast<size_t>(height), [&](size_t row_index) {
    const int r = static_cast<int>(row_index);
    LaneRng row_rng(StreamSeed(seed, kStreamRows + row_index));
    NoisyColorRow(gains, noise, linear_bgr.ptr<float>(r), r, width, &row_rng, out->ptr<uint8_t>(r));
  });
}

}  // namespace pairdepth
