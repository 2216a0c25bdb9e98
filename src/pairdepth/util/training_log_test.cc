#include "pairdepth/util/training_log.h"

#include <gtest/gtest.h>

#include <cmath>

#include "pairdepth/util/strings.h"
#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

TEST(TrainingLog, ReadsWhatTheTrainersWrite) {
  ScopedTempDir dir;
  std::vector<EpochLog> log(2);
  log[0] = {0, 50, 0.0123456789, 30.5, 22.25, 1e-3};
  log[1] = {1, 100, 0.011, 28.125, 20.0, 5e-4};
  const std::string text = TrainingLogCsv(log);
  EXPECT_EQ(text.substr(0, text.find('\n')), kTrainingLogHeader);
  WriteTestFile(dir / kTrainingLogName, text);
  const TrainingLog read = ReadTrainingLog(dir / kTrainingLogName);
  ASSERT_EQ(read.step.size(), 2u);
  EXPECT_EQ(read.epoch[1], 1.0);
  EXPECT_EQ(read.step[1], 100.0);
  EXPECT_NEAR(read.train_l1_m[0], 0.0123456789, 1e-12);  // 9 significant digits
  EXPECT_EQ(read.val_rmse_mm[1], 28.125);
  EXPECT_EQ(read.val_mae_mm[0], 22.25);
  EXPECT_EQ(read.lr[1], 5e-4);
}

TEST(TrainingLog, ReadsColumnsByNameAndEmptyFieldsAsMissing) {
  ScopedTempDir dir;
  WriteTestFile(dir / "training_log.csv",
                "epoch,step,train_l1_m,val_rmse_mm,val_mae_mm,lr\n"
                "0,10,0.02,,,0.001\n"
                "0,20,0.015,30.5,22.0,0.001\r\n");
  const TrainingLog log = ReadTrainingLog(dir / "training_log.csv");
  ASSERT_EQ(log.step.size(), 2u);
  EXPECT_EQ(log.step[1], 20.0);
  EXPECT_EQ(log.train_l1_m[0], 0.02);
  EXPECT_TRUE(std::isnan(log.val_rmse_mm[0]));
  EXPECT_EQ(log.val_rmse_mm[1], 30.5);
  WriteTestFile(dir / "reordered.csv",
                "lr,step,epoch,val_mae_mm,val_rmse_mm,train_l1_m,extra\n"
                "0.5,7,1,2,3,4,x\n");
  const TrainingLog reordered = ReadTrainingLog(dir / "reordered.csv");
  EXPECT_EQ(reordered.step[0], 7.0);
  EXPECT_EQ(reordered.train_l1_m[0], 4.0);
  EXPECT_EQ(reordered.lr[0], 0.5);
}

TEST(TrainingLog, BadFilesFailNamingTheFileAndTheField) {
  ScopedTempDir dir;
  WriteTestFile(dir / "bad.csv", "epoch,step,train_l1_m,val_rmse_mm,val_mae_mm,lr\n0,x,1,2,3,4\n");
  EXPECT_TRUE(Contains(InputErrorMessage([&] { ReadTrainingLog(dir / "bad.csv"); }),
                       "bad.csv line 2, column step: "));
  WriteTestFile(dir / "short.csv", "epoch,step\n");
  EXPECT_TRUE(Contains(InputErrorMessage([&] { ReadTrainingLog(dir / "short.csv"); }),
                       "short.csv line 1: no column 'train_l1_m'"));
  WriteTestFile(dir / "ragged.csv", "epoch,step,train_l1_m,val_rmse_mm,val_mae_mm,lr\n0,1,2\n");
  EXPECT_TRUE(Contains(InputErrorMessage([&] { ReadTrainingLog(dir / "ragged.csv"); }),
                       "ragged.csv line 2: 3 fields, the header has 6"));
  WriteTestFile(dir / "empty.csv", "");
  EXPECT_TRUE(Contains(InputErrorMessage([&] { ReadTrainingLog(dir / "empty.csv"); }),
                       "empty.csv: empty file"));
  EXPECT_TRUE(
      Contains(InputErrorMessage([&] { ReadTrainingLog(dir / "missing.csv"); }), "missing.csv"));
}

}  // namespace
}  // namespace pairdepth
