// The trainers' shared pieces: each sequence's held-out end, the plateau rule, the device.

#include "pairdepth/train/training_core.h"

#include <gtest/gtest.h>

#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

TEST(SplitSequences, HoldsOutTheEndOfEachSequenceInTime) {
  DatasetManifest m;
  for (const char* name : {"a", "b", "c"}) {
    DatasetSequence s;
    s.name = name;
    m.sequences.push_back(s);
  }
  std::vector<DatasetSample> samples(6);
  const size_t frames[] = {40, 10, 30, 20, 50};  // sequence a, out of time order
  for (size_t i = 0; i < 5; ++i) {
    samples[i].sequence = "a";
    samples[i].lq_frame = frames[i];
  }
  samples[5].sequence = "b";
  std::map<std::string, std::vector<const DatasetSample*>> by_sequence;
  for (const DatasetSample& s : samples) by_sequence[s.sequence].push_back(&s);

  const std::vector<SequenceSplit> split = SplitSequences(m, by_sequence, 0.3);
  ASSERT_EQ(split.size(), 2u);  // "c" has no samples
  // a: ceil(0.3 × 5) = 2 held, the latest in time.
  ASSERT_EQ(split[0].train.size(), 3u);
  ASSERT_EQ(split[0].held.size(), 2u);
  EXPECT_EQ(split[0].train[0]->lq_frame, 10u);
  EXPECT_EQ(split[0].train[2]->lq_frame, 30u);
  EXPECT_EQ(split[0].held[0]->lq_frame, 40u);
  EXPECT_EQ(split[0].held[1]->lq_frame, 50u);
  // b: one sample always trains.
  EXPECT_EQ(split[1].train.size(), 1u);
  EXPECT_TRUE(split[1].held.empty());
  // No validation share: nothing held.
  EXPECT_TRUE(SplitSequences(m, by_sequence, 0.0)[0].held.empty());
}

TEST(PlateauRule, ReducesAfterPatienceEpochsWithoutImprovement) {
  const PlateauRule rule{0.5, 2, 1e-4};
  double rate = 1e-3;
  int bad = 0;
  EXPECT_FALSE(rule.Update(false, &bad, &rate));
  EXPECT_FALSE(rule.Update(false, &bad, &rate));
  EXPECT_TRUE(rule.Update(false, &bad, &rate));  // the third epoch without improvement
  EXPECT_DOUBLE_EQ(rate, 5e-4);
  EXPECT_EQ(bad, 0);
  EXPECT_FALSE(rule.Update(false, &bad, &rate));
  EXPECT_FALSE(rule.Update(true, &bad, &rate));  // an improvement restarts the count
  EXPECT_EQ(bad, 0);
  for (int k = 0; k < 30; ++k) rule.Update(false, &bad, &rate);
  EXPECT_DOUBLE_EQ(rate, 1e-4);  // never below the floor
}

TEST(TrainingDevice, CpuAlwaysCudaOnlyWhenPresent) {
  EXPECT_TRUE(TrainingDevice("cpu").is_cpu());
  if (!torch::cuda::is_available()) {
    EXPECT_TRUE(Contains(InputErrorMessage([] { TrainingDevice("cuda"); }),
                         "this LibTorch has no CUDA device"));
  }
}

}  // namespace
}  // namespace pairdepth
