#include "pairdepth/util/stats.h"

#include <gtest/gtest.h>

namespace pairdepth {
namespace {

TEST(Quantile, NearestRankElementOfTheSample) {
  const std::vector<double> v = {5, 1, 4, 2, 3};
  EXPECT_EQ(Quantile(v, 0.0), 1.0);
  EXPECT_EQ(Quantile(v, 1.0), 5.0);
  EXPECT_EQ(Quantile(v, 0.5), 3.0);
  EXPECT_EQ(Quantile(v, 0.1), 1.0);    // rank 0.4 -> 0
  EXPECT_EQ(Quantile(v, 0.9), 5.0);    // rank 3.6 -> 4
  EXPECT_EQ(Quantile(v, 0.625), 4.0);  // rank 2.5 rounds up
  // Even count: the upper median, as values[n / 2] after sorting.
  EXPECT_EQ(Quantile({4, 1, 3, 2}, 0.5), 3.0);
  EXPECT_EQ(Quantile({}, 0.5), 0.0);
  std::vector<float> f = {3.f, 1.f, 2.f};
  EXPECT_EQ(QuantileInPlace(&f, 0.5), 2.f);
  EXPECT_EQ(QuantileInPlace(&f, 2.0), 3.f);  // q clamped to [0, 1]
}

TEST(Median, MeanOfTheTwoMiddleForAnEvenCount) {
  EXPECT_EQ(Median({3, 1, 2}), 2.0);
  EXPECT_EQ(Median({4, 1, 3, 2}), 2.5);
  EXPECT_EQ(Median({7}), 7.0);
  EXPECT_EQ(Median({}), 0.0);
}

}  // namespace
}  // namespace pairdepth
