#include "pairdepth/dataset/folds.h"

#include <gtest/gtest.h>

#include <algorithm>

#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

TEST(AssignFolds, EverySequenceOneFoldWithTestAndBalancedTrainingFolds) {
  const std::vector<size_t> frames = {900, 880, 910, 300, 905, 890, 600, 870, 900, 895};
  FoldOptions options;
  options.seed = 7;
  const std::vector<Fold> folds = AssignFolds(frames, options);
  ASSERT_EQ(folds.size(), frames.size());
  EXPECT_EQ(std::count(folds.begin(), folds.end(), Fold::kTest), 2);  // 20 % of 10
  size_t p1 = 0, p2 = 0;
  for (size_t k = 0; k < frames.size(); ++k) {
    if (folds[k] == Fold::kP1) p1 += frames[k];
    if (folds[k] == Fold::kP2) p2 += frames[k];
  }
  EXPECT_GT(p1, 0u);
  EXPECT_GT(p2, 0u);
  // Greedy dealing keeps the two within one sequence's frames of each other.
  EXPECT_LE(std::max(p1, p2) - std::min(p1, p2), 910u);
  // Reproducible by seed; another seed gives another draw.
  EXPECT_EQ(AssignFolds(frames, options), folds);
  bool differs = false;
  for (uint64_t seed = 0; seed < 5 && !differs; ++seed) {
    options.seed = 100 + seed;
    differs = AssignFolds(frames, options) != folds;
  }
  EXPECT_TRUE(differs);
}

TEST(AssignFolds, FewSequences) {
  EXPECT_EQ(AssignFolds({10}, {}), (std::vector<Fold>{Fold::kP1}));
  EXPECT_EQ(AssignFolds({10, 10}, {}), (std::vector<Fold>{Fold::kP1, Fold::kP2}));
  const std::vector<Fold> three = AssignFolds({10, 10, 10}, {});
  EXPECT_EQ(std::count(three.begin(), three.end(), Fold::kTest), 1);
  EXPECT_EQ(std::count(three.begin(), three.end(), Fold::kP1), 1);
  EXPECT_EQ(std::count(three.begin(), three.end(), Fold::kP2), 1);
  FoldOptions all_test;
  all_test.test_share = 0.9;  // still leaves one sequence each for P1 and P2
  const std::vector<Fold> four = AssignFolds({1, 2, 3, 4}, all_test);
  EXPECT_EQ(std::count(four.begin(), four.end(), Fold::kTest), 2);
  EXPECT_EQ(ParseFoldName("Ptest"), Fold::kTest);
  EXPECT_TRUE(Contains(InputErrorMessage([] { ParseFoldName("P3"); }), "expected P1, P2 or Ptest"));
}

}  // namespace
}  // namespace pairdepth
