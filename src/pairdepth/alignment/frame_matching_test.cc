#include "pairdepth/alignment/frame_matching.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "pairdepth/util/check.h"
#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

// Brute-force Φ for reference.
size_t NearestHq(const std::vector<double>& hq, double t) {
  size_t best = 0;
  for (size_t j = 1; j < hq.size(); ++j) {
    if (std::abs(hq[j] - t) < std::abs(hq[best] - t)) best = j;
  }
  return best;
}

std::vector<double> Timeline(double start, double fps, size_t n, double drop, double jitter,
                             std::mt19937* rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, jitter);
  std::vector<double> t;
  for (size_t i = 0; i < n; ++i) {
    if (u(*rng) < drop) continue;
    t.push_back(start + i / fps + noise(*rng));
  }
  return t;
}

TEST(MatchFrames, NearestWithUnequalRatesDropsAndJitter) {
  std::mt19937 rng(5);
  const std::vector<double> lq = Timeline(1000.0, 30.0, 900, 0.05, 0.001, &rng);
  const std::vector<double> hq = Timeline(1000.0 - 0.037, 29.7, 900, 0.05, 0.001, &rng);
  const double offset = 0.0213;
  const std::vector<FrameMatch> matches = MatchFrames(lq, hq, offset);
  ASSERT_EQ(matches.size(), lq.size());
  for (const FrameMatch& m : matches) {
    EXPECT_EQ(m.hq, NearestHq(hq, lq[m.lq] - offset)) << "LQ frame " << m.lq;
    EXPECT_DOUBLE_EQ(m.dt_s, lq[m.lq] - (hq[m.hq] + offset));
  }
  // Inside the overlap, with ~33 ms periods, no gap exceeds a period (drops widen it).
  for (const FrameMatch& m : matches) {
    if (lq[m.lq] - offset > hq.front() && lq[m.lq] - offset < hq.back()) {
      EXPECT_LT(std::abs(m.dt_s), 0.07);
    }
  }
}

TEST(MatchFrames, BeforeAndAfterTheHqRecordingClampToItsEnds) {
  const std::vector<double> hq = {10.0, 10.1, 10.2};
  const std::vector<FrameMatch> m = MatchFrames({9.0, 10.16, 11.0}, hq, 0.0);
  EXPECT_EQ(m[0].hq, 0u);
  EXPECT_EQ(m[1].hq, 2u);
  EXPECT_EQ(m[2].hq, 2u);
  EXPECT_NEAR(m[2].dt_s, 0.8, 1e-12);
}

TEST(MatchFrames, RejectsBadTimelines) {
  EXPECT_THROW(MatchFrames({1.0}, {}, 0.0), CheckError);
  EXPECT_THROW(MatchFrames({1.0}, {2.0, 1.0}, 0.0), CheckError);
  EXPECT_THROW(MatchFrames({2.0, 2.0}, {1.0, 3.0}, 0.0), CheckError);
}

TEST(BracketFrame, FindsTheSurroundingFramesAndWeight) {
  const std::vector<double> hq = {0.0, 0.033, 0.066, 0.1};
  FrameBracket b;
  ASSERT_TRUE(BracketFrame(hq, 0.05 + 0.01, 0.01, &b));
  EXPECT_EQ(b.hq0, 1u);
  EXPECT_EQ(b.hq1, 2u);
  EXPECT_NEAR(b.alpha, (0.05 - 0.033) / 0.033, 1e-12);
  ASSERT_TRUE(BracketFrame(hq, 0.0, 0.0, &b));
  EXPECT_EQ(b.hq0, 0u);
  EXPECT_DOUBLE_EQ(b.alpha, 0.0);
  EXPECT_FALSE(BracketFrame(hq, 0.1, 0.0, &b));  // the last frame has no successor
  EXPECT_FALSE(BracketFrame(hq, -0.001, 0.0, &b));
}

TEST(CheckTimeline, NamesTheFrame) {
  EXPECT_EQ(CheckTimeline({1.0, 2.0}), "");
  EXPECT_EQ(CheckTimeline({}), "the recording has no frames");
  EXPECT_TRUE(Contains(CheckTimeline({1.0, 2.0, 2.0}), "frame 2: timestamp 2 s does not increase"))
      << CheckTimeline({1.0, 2.0, 2.0});
  EXPECT_TRUE(Contains(CheckTimeline({1.0, NAN}), "frame 1: timestamp is not finite"));
}

TEST(TimeOverlap, ShiftsTheHqTimeline) {
  EXPECT_NEAR(TimeOverlapS({10, 20}, {0, 15}, 10.0), 10.0, 1e-12);
  EXPECT_NEAR(TimeOverlapS({10, 20}, {0, 15}, 0.0), 5.0, 1e-12);
  EXPECT_DOUBLE_EQ(TimeOverlapS({10, 20}, {0, 5}, 0.0), 0.0);
}

}  // namespace
}  // namespace pairdepth
