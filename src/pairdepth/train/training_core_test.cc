// The trainers' shared pieces: each sequence's held-out end, the plateau rule, the device.

#include "pairdepth/train/training_core.h"

#include <gtest/gtest.h>

#include "pairdepth/train/temporal_trainer.h"
#include "pairdepth/train/trainer.h"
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

// The options' JSON is the resume key and model.json's record: the shared fields
// (TrainingLoopOptions) keep the keys each trainer wrote before they had one home.
std::vector<std::string> Keys(const Json& j) {
  std::vector<std::string> keys;
  for (const auto& item : j.items()) keys.push_back(item.key());
  return keys;
}

TEST(TrainingLoopOptions, EachTrainerKeepsItsKeys) {
  EXPECT_EQ(Keys(TrainOptions().ToJson()),
            (std::vector<std::string>{"architecture", "batch", "crop", "depth_correction_cell_px",
                                      "focus_share", "folds", "learning_rate", "min_learning_rate",
                                      "plateau_factor", "plateau_patience", "seed", "steps",
                                      "steps_per_epoch", "val_frames", "val_share"}));
  EXPECT_EQ(
      Keys(TemporalTrainOptions().ToJson()),
      (std::vector<std::string>{"architecture", "batch", "chain", "crop", "focus_share", "init",
                                "learning_rate", "max_pair_gap_s", "max_step_gap_s",
                                "min_learning_rate", "plateau_factor", "plateau_patience", "seed",
                                "steps", "steps_per_epoch", "val_frames", "val_share", "window"}));
  TrainOptions u;
  u.flip = false;
  u.lr_schedule = "cosine";
  u.warmup_steps = 40;
  const Json j = u.ToJson();
  EXPECT_EQ(j["flip"], false);
  EXPECT_EQ(j["lr_schedule"], "cosine");
  EXPECT_EQ(j["warmup_steps"], 40);
  u.depth_correction_cell_px = 0;  // none: the key of every model trained before it
  EXPECT_FALSE(u.ToJson().contains("depth_correction_cell_px"));
}

TEST(TrainingLoopOptions, LHasItsOwnDefaults) {
  const TemporalTrainOptions l;
  const TrainOptions u;
  EXPECT_EQ(l.val_frames, 16);
  EXPECT_EQ(l.crop, 96);
  EXPECT_EQ(l.batch, 4);
  EXPECT_EQ(l.steps, 1000);
  EXPECT_EQ(l.steps_per_epoch, 50);
  EXPECT_EQ(l.learning_rate, 5e-4);
  EXPECT_EQ(u.val_frames, 8);
  EXPECT_EQ(u.crop, 128);
  EXPECT_EQ(u.batch, 8);
  EXPECT_EQ(u.steps, 2000);
  EXPECT_EQ(u.steps_per_epoch, 100);
  EXPECT_EQ(u.learning_rate, 1e-3);
  EXPECT_EQ(l.ToJson()["val_frames"], 16);
}

TEST(TrainingLoopOptions, ChecksNameTheFlag) {
  TemporalTrainOptions l;
  l.crop = 8;
  EXPECT_NE(InputErrorMessage([&] { l.Check(); }).find("--crop 8: need 16..4096"),
            std::string::npos);
  TrainOptions u;
  u.plateau_factor = 2;
  EXPECT_NE(InputErrorMessage([&] { u.Check(); }).find("--plateau-factor"), std::string::npos);
}

}  // namespace
}  // namespace pairdepth
