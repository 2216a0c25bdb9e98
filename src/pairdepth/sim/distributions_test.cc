#include "pairdepth/sim/distributions.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <limits>
#include <random>

namespace pairdepth {
namespace {

// Golden values: the first numbers of std::mt19937_64(12345), printed once with
// libstdc++'s (GCC 12) std::generate_canonical, std::uniform_real_distribution and
// std::normal_distribution at full precision (%.17g). They pin the simulator's takes: a
// change here changes every recording a seed makes.
TEST(Distributions, UniformCanonicalGoldenValues) {
  std::mt19937_64 rng(12345);
  EXPECT_EQ(UniformCanonical(&rng), 0.35762972288842593);
  EXPECT_EQ(UniformCanonical(&rng), 0.40044261704406114);
  EXPECT_EQ(UniformCanonical(&rng), 0.68938331700276845);
  EXPECT_EQ(UniformCanonical(&rng), 0.55973557064111568);
}

TEST(Distributions, UniformRealGoldenValues) {
  std::mt19937_64 rng(12345);
  EXPECT_EQ(UniformReal(&rng, -2.0, 3.0), -0.21185138555787031);
  EXPECT_EQ(UniformReal(&rng, -2.0, 3.0), 0.0022130852203057216);
  EXPECT_EQ(UniformReal(&rng, -2.0, 3.0), 1.4469165850138421);
  EXPECT_EQ(UniformReal(&rng, -2.0, 3.0), 0.79867785320557827);
}

TEST(Distributions, NormalGoldenValues) {
  std::mt19937_64 rng(12345);
  NormalDistribution normal;
  EXPECT_EQ(normal.Draw(&rng), -1.1784196917749639);
  EXPECT_EQ(normal.Draw(&rng), -1.6851782669497066);  // the kept second number of the pair
  EXPECT_EQ(normal.Draw(&rng), 0.57812684744895293);
  EXPECT_EQ(normal.Draw(&rng), 1.8328707475822872);
  EXPECT_EQ(normal.Draw(&rng), -1.3777961036954232);

  std::mt19937_64 rng2(12345);
  NormalDistribution scaled(1.5, 0.25);
  EXPECT_EQ(scaled.Draw(&rng2), 1.2053950770562589);
  EXPECT_EQ(scaled.Draw(&rng2), 1.0787054332625734);
  EXPECT_EQ(scaled.Draw(&rng2), 1.6445317118622382);
}

// The kept number lives in the object: a fresh object draws a fresh pair.
TEST(Distributions, NormalKeepsTheSecondNumberPerObject) {
  std::mt19937_64 a(7), b(7);
  NormalDistribution one;
  const double first = one.Draw(&a);
  const double second = one.Draw(&a);  // no draw from `a`
  NormalDistribution fresh;
  EXPECT_EQ(fresh.Draw(&b), first);
  NormalDistribution another;  // draws the next pair from `b`
  const double third = another.Draw(&b);
  EXPECT_NE(third, second);
  EXPECT_EQ(one.Draw(&a), third);
}

// An engine that returns 2^64 - 1 (rounds to 2^64 as a double): the clamp below 1.
struct MaxEngine {
  using result_type = uint64_t;
  static constexpr result_type min() { return 0; }
  static constexpr result_type max() { return std::numeric_limits<uint64_t>::max(); }
  result_type operator()() { return max(); }
};

TEST(Distributions, UniformCanonicalStaysBelowOne) {
  MaxEngine engine;
  EXPECT_EQ(UniformCanonical(&engine), std::nextafter(1.0, 0.0));
  EXPECT_LT(UniformReal(&engine, 0.0, 1.0), 1.0);
}

#ifdef __GLIBCXX__
// On libstdc++, the functions are its std:: distributions, number for number.
TEST(Distributions, EqualLibstdcxxStdDistributions) {
  {
    std::mt19937_64 a(20), b(20);
    for (int i = 0; i < 100000; ++i) {
      ASSERT_EQ(UniformCanonical(&a), (std::generate_canonical<double, 53>(b))) << i;
    }
  }
  {
    std::mt19937_64 a(21), b(21);
    for (int i = 0; i < 100000; ++i) {
      const double lo = i % 7 - 3.0, hi = lo + 0.5 + i % 5;
      ASSERT_EQ(UniformReal(&a, lo, hi), std::uniform_real_distribution<double>(lo, hi)(b)) << i;
    }
  }
  {
    std::mt19937_64 a(22), b(22);
    NormalDistribution ours(0.5, 2.0);
    std::normal_distribution<double> theirs(0.5, 2.0);
    for (int i = 0; i < 100000; ++i) ASSERT_EQ(ours.Draw(&a), theirs(b)) << i;
  }
  {
    MaxEngine a, b;
    EXPECT_EQ(UniformCanonical(&a), (std::generate_canonical<double, 53>(b)));
  }
}
#endif

}  // namespace
}  // namespace pairdepth
