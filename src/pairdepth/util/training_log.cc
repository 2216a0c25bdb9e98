#include "pairdepth/util/training_log.h"

#include <cmath>
#include <cstdio>
#include <sstream>
#include <string_view>
#include <utility>

#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/strings.h"

namespace pairdepth {

std::string TrainingLogCsv(const std::vector<EpochLog>& log) {
  std::ostringstream out;
  out << kTrainingLogHeader << "\n";
  char line[256];
  for (const EpochLog& e : log) {
    std::snprintf(line, sizeof line, "%d,%d,%.9g,%.9g,%.9g,%.9g\n", e.epoch, e.step, e.train_l1_m,
                  e.val_rmse_mm, e.val_mae_mm, e.learning_rate);
    out << line;
  }
  return out.str();
}

TrainingLog ReadTrainingLog(const std::filesystem::path& csv_path) {
  const std::string text = ReadTextFile(csv_path);
  const std::vector<std::string_view> lines = SplitLines(text);
  const std::string name = csv_path.string();
  if (lines.empty() || Trim(lines[0]).empty()) THROW_INPUT_ERROR << name << ": empty file";
  const std::vector<std::string_view> header = Split(lines[0], ',');
  TrainingLog log;
  const std::pair<const char*, std::vector<double>*> columns[] = {
      {"epoch", &log.epoch},           {"step", &log.step},
      {"train_l1_m", &log.train_l1_m}, {"val_rmse_mm", &log.val_rmse_mm},
      {"val_mae_mm", &log.val_mae_mm}, {"lr", &log.lr}};
  std::vector<int> index;
  for (const auto& [column, values] : columns) {
    int found = -1;
    for (size_t c = 0; c < header.size(); ++c) {
      if (Trim(header[c]) == column) found = static_cast<int>(c);
    }
    if (found < 0) {
      THROW_INPUT_ERROR << name << " line 1: no column '" << column << "' (expected "
                        << kTrainingLogHeader << ")";
    }
    index.push_back(found);
  }
  for (size_t l = 1; l < lines.size(); ++l) {
    if (Trim(lines[l]).empty()) continue;
    const std::vector<std::string_view> fields = Split(lines[l], ',');
    if (fields.size() != header.size()) {
      THROW_INPUT_ERROR << name << " line " << l + 1 << ": " << fields.size()
                        << " fields, the header has " << header.size();
    }
    for (size_t c = 0; c < index.size(); ++c) {
      const std::string_view field = Trim(fields[static_cast<size_t>(index[c])]);
      columns[c].second->push_back(
          field.empty() ? std::nan("")
                        : ParseFiniteDouble(field, name + " line " + std::to_string(l + 1) +
                                                       ", column " + columns[c].first));
    }
  }
  return log;
}

}  // namespace pairdepth
