#include "pairdepth/alignment/timeline.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace pairdepth {
namespace {

struct Stamps {
  std::vector<double> capture, stamp;
  std::vector<long long> index;
};

// A sensor at `fps` from t = 100 s: capture k at 100 + k / fps, stamped with Gaussian
// noise of `noise_s`, `drop` of the frames lost.
Stamps MakeStamps(int frames, double fps, double noise_s, double drop, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Stamps s;
  for (int k = 0; k < frames; ++k) {
    const double capture = 100.0 + k / fps;
    const double stamp = capture + noise_s * n(rng);
    if (u(rng) < drop && k > 0) continue;
    if (!s.stamp.empty() && stamp <= s.stamp.back()) continue;
    s.capture.push_back(capture);
    s.stamp.push_back(stamp);
    s.index.push_back(k);
  }
  return s;
}

TEST(FitRegularClock, RecoversTheCaptureGridFromNoisyStampsWithDrops) {
  // A 3 s take at 29.7 fps, 3 ms of stamp noise, 2 % dropped: the stamps are off by up to
  // ~9 ms; the fitted instants by a few tenths of a millisecond.
  const Stamps s = MakeStamps(90, 29.7, 0.003, 0.02, 3);
  const ClockFit fit = FitRegularClock(s.stamp);
  ASSERT_TRUE(fit.regular) << fit.reason;
  EXPECT_NEAR(fit.period_s, 1.0 / 29.7, 2e-5);
  EXPECT_NEAR(fit.noise_s, 0.003, 0.0012);
  double worst_stamp = 0, worst_fit = 0;
  for (size_t i = 0; i < s.stamp.size(); ++i) {
    EXPECT_EQ(fit.slots[i], s.index[i] - s.index[0]) << i;
    worst_stamp = std::max(worst_stamp, std::abs(s.stamp[i] - s.capture[i]));
    worst_fit = std::max(worst_fit, std::abs(fit.fitted_s[i] - s.capture[i]));
  }
  EXPECT_GT(worst_stamp, 0.006);
  EXPECT_LT(worst_fit, 0.0012);
  // Its σ at the take's middle is about σ/√N.
  const double sd = fit.MeanInstantStd(0, fit.slots.back());
  EXPECT_NEAR(sd, fit.noise_s / std::sqrt(static_cast<double>(s.stamp.size())), 0.2 * sd);
}

TEST(FitRegularClock, ItsUncertaintyIsCalibrated) {
  // Over 300 takes, the error of the fitted instant at the middle of the take has the
  // spread MeanInstantStd says.
  double sum_sq = 0, sum_sd = 0;
  const int takes = 300;
  for (int k = 0; k < takes; ++k) {
    const Stamps s = MakeStamps(90, 30.0, 0.002, 0.01, 100 + k);
    const ClockFit fit = FitRegularClock(s.stamp);
    ASSERT_TRUE(fit.regular) << fit.reason;
    const long long last = fit.slots.back();
    const double mid = 0.5 * static_cast<double>(last);
    const double fitted = fit.start_s + fit.period_s * mid;
    const double truth = s.capture[0] + mid / 30.0;
    sum_sq += (fitted - truth) * (fitted - truth);
    sum_sd += fit.MeanInstantStd(0, last);
  }
  const double rms = std::sqrt(sum_sq / takes), mean_sd = sum_sd / takes;
  EXPECT_NEAR(rms / mean_sd, 1.0, 0.15);
  EXPECT_LT(rms, 0.0003);  // 2 ms of noise per stamp: 0.2 ms for the take
}

TEST(FitRegularClock, ExactStampsAreTheirOwnGrid) {
  const Stamps s = MakeStamps(40, 30.0, 0.0, 0.0, 1);
  const ClockFit fit = FitRegularClock(s.stamp);
  ASSERT_TRUE(fit.regular) << fit.reason;
  for (size_t i = 0; i < s.stamp.size(); ++i) EXPECT_NEAR(fit.fitted_s[i], s.stamp[i], 1e-9);
}

TEST(FitRegularClock, ALoneHiccupIsAnOutlierNotARefusal) {
  Stamps s = MakeStamps(90, 30.0, 0.001, 0.0, 4);
  s.stamp[40] += 0.012;  // one frame stamped 12 ms late
  const ClockFit fit = FitRegularClock(s.stamp);
  ASSERT_TRUE(fit.regular) << fit.reason;
  EXPECT_EQ(fit.outliers, 1);
  EXPECT_NEAR(fit.fitted_s[40], s.capture[40], 0.001);
}

TEST(FitRegularClock, AGapHalfAPeriodOffIsOneStampsNoiseNotARefusal) {
  // 30 s at 30 fps with 3 ms of stamp noise: two neighbours 8 ms late and 8 ms early leave
  // a gap of 17 ms, 0.52 period (once in a few thousand gaps at this noise). The slots
  // and the fitted instants must come out as for any other take.
  Stamps s = MakeStamps(900, 30.0, 0.003, 0.01, 8);
  s.stamp[400] = s.capture[400] + 0.008;
  s.stamp[401] = s.capture[401] - 0.008;
  ASSERT_EQ(s.index[401] - s.index[400], 1);
  ASSERT_LT((s.stamp[401] - s.stamp[400]) * 30.0, 0.55);
  const ClockFit fit = FitRegularClock(s.stamp);
  ASSERT_TRUE(fit.regular) << fit.reason;
  double worst_fit = 0;
  for (size_t i = 0; i < s.stamp.size(); ++i) {
    EXPECT_EQ(fit.slots[i], s.index[i] - s.index[0]) << i;
    worst_fit = std::max(worst_fit, std::abs(fit.fitted_s[i] - s.capture[i]));
  }
  EXPECT_LT(worst_fit, 0.0005);

  // A dropped capture between a late and an early stamp: a gap of 1.46 periods rounds to
  // one slot, not two; the slots read from the line put it right.
  Stamps d = MakeStamps(900, 30.0, 0.003, 0.0, 9);
  d.stamp.erase(d.stamp.begin() + 500);
  d.capture.erase(d.capture.begin() + 500);
  d.index.erase(d.index.begin() + 500);
  d.stamp[499] = d.capture[499] + 0.009;
  d.stamp[500] = d.capture[500] - 0.009;
  ASSERT_LT((d.stamp[500] - d.stamp[499]) * 30.0, 1.5);
  const ClockFit dropped = FitRegularClock(d.stamp);
  ASSERT_TRUE(dropped.regular) << dropped.reason;
  for (size_t i = 0; i < d.stamp.size(); ++i) EXPECT_EQ(dropped.slots[i], d.index[i]) << i;
}

TEST(FitRegularClock, RefusesStampsWhoseGapsOftenFallBetweenWholePeriods) {
  // Every tenth gap is 1.5 periods (a sensor that skips half a frame now and then): 10 %
  // of the gaps are on no grid.
  std::vector<double> t{0.0};
  for (int k = 1; k < 200; ++k) t.push_back(t.back() + (k % 10 == 0 ? 1.5 : 1.0) / 30.0);
  const ClockFit fit = FitRegularClock(t);
  EXPECT_FALSE(fit.regular);
  EXPECT_NE(fit.reason.find("19 of 199 gaps are no whole number of frame periods"),
            std::string::npos)
      << fit.reason;
}

TEST(FitRegularClock, RefusesAChangeOfRateAJumpAndTooFewStamps) {
  // 30 fps, then 24 fps (an auto-exposure slowing the sensor): the gaps are 1.25 periods,
  // within the slot tolerance, so it is the drift test that must see it.
  std::vector<double> rate;
  for (int k = 0; k < 60; ++k) rate.push_back(k / 30.0);
  for (int k = 1; k <= 40; ++k) rate.push_back(59 / 30.0 + k / 24.0);
  const ClockFit changed = FitRegularClock(rate);
  EXPECT_FALSE(changed.regular);
  EXPECT_NE(changed.reason.find("drift"), std::string::npos) << changed.reason;

  Stamps s = MakeStamps(120, 30.0, 0.001, 0.0, 5);
  for (size_t i = 60; i < s.stamp.size(); ++i) s.stamp[i] += 0.006;  // a 6 ms jump
  const ClockFit jumped = FitRegularClock(s.stamp);
  EXPECT_FALSE(jumped.regular);
  EXPECT_NE(jumped.reason.find("frame 60: the stamps drift"), std::string::npos) << jumped.reason;

  const ClockFit few = FitRegularClock({0.0, 0.033, 0.066});
  EXPECT_FALSE(few.regular);
  EXPECT_NE(few.reason.find("at least 8"), std::string::npos) << few.reason;

  // Stamps of a sensor with no fixed rate (gaps anywhere between 20 and 45 ms).
  std::mt19937 rng(6);
  std::uniform_real_distribution<double> gap(0.020, 0.045);
  std::vector<double> free_running{0.0};
  for (int k = 0; k < 80; ++k) free_running.push_back(free_running.back() + gap(rng));
  EXPECT_FALSE(FitRegularClock(free_running).regular);
}

}  // namespace
}  // namespace pairdepth
