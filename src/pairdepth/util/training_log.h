#pragma once
// A model folder's training_log.csv: one line per epoch, written by both trainers (the
// UNet's and the temporal model's) and read by the evaluation report's loss plot. One
// module writes and parses it, so the two sides cannot drift apart.
//
//   epoch,step,train_l1_m,val_rmse_mm,val_mae_mm,lr
//
// The reader finds the columns by name (extra columns are ignored) and reads an empty
// field as a missing value (NaN).

#include <filesystem>
#include <string>
#include <vector>

namespace pairdepth {

inline constexpr const char* kTrainingLogName = "training_log.csv";
inline constexpr const char* kTrainingLogHeader = "epoch,step,train_l1_m,val_rmse_mm,val_mae_mm,lr";

// One epoch's line.
struct EpochLog {
  int epoch = 0, step = 0;
  double train_l1_m = 0, val_rmse_mm = 0, val_mae_mm = 0, learning_rate = 0;
};

// The file's text: the header, then one line per epoch (9 significant digits).
std::string TrainingLogCsv(const std::vector<EpochLog>& log);

// The file as columns (NaN for an empty field).
struct TrainingLog {
  std::vector<double> epoch, step, train_l1_m, val_rmse_mm, val_mae_mm, lr;
};
// InputError "<file> line L, column C: ..." for a malformed file or a missing column.
TrainingLog ReadTrainingLog(const std::filesystem::path& csv_path);

}  // namespace pairdepth
