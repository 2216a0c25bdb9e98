#include "pairdepth/align/motion_signal.h"

#include <gtest/gtest.h>

#include <cmath>

namespace pairdepth {
namespace {

// A motion signal at 30 Hz over `seconds` whose shape does not repeat within the lags
// searched, sampled on a clock that reads `clock_offset_s` at true time 0.
MotionSignal Signal(double seconds, double clock_offset_s) {
  MotionSignal s;
  for (double t = 0.0; t < seconds; t += 1.0 / 30) {
    s.times_s.push_back(t + clock_offset_s);
    s.values.push_back(std::sin(1.3 * t) + std::pow(std::sin(3.7 * t), 2) + 0.1 * t);
  }
  return s;
}

TEST(CrossCorrelateMotion, FindsTheClockOffset) {
  // t_lq = t_hq + Δ with Δ = 0.2 s: the LQ clock reads 0.2 s more for the same instant.
  const MotionSignal lq = Signal(10.0, 0.2), hq = Signal(10.0, 0.0);
  const auto [lag, peak] = CrossCorrelateMotion(lq, hq, 0.0, 0.5);
  EXPECT_NEAR(lag, 0.2, 0.0051);
  EXPECT_GT(peak, 0.99);
}

TEST(CrossCorrelateMotion, NoLagCountsWithoutHalfASecondOfOverlap) {
  const MotionSignal lq = Signal(0.4, 0.0), hq = Signal(0.4, 0.0);
  EXPECT_EQ(CrossCorrelateMotion(lq, hq, 0.0, 0.1).second, -2.0);
}

}  // namespace
}  // namespace pairdepth
