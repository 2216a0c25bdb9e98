#include "pairdepth/train/training_core.h"

#include <algorithm>
#include <cmath>

#include "pairdepth/io/visualize.h"
#include "pairdepth/util/check.h"

namespace pairdepth {

torch::Device TrainingDevice(const std::string& device) {
  if (device == "cuda" && !torch::cuda::is_available()) {
    THROW_INPUT_ERROR << "--device cuda: this LibTorch has no CUDA device available";
  }
  return torch::Device(device == "cuda" ? torch::kCUDA : torch::kCPU);
}

std::vector<SequenceSplit> SplitSequences(
    const DatasetManifest& manifest,
    std::map<std::string, std::vector<const DatasetSample*>>& by_sequence, double val_share) {
  std::vector<SequenceSplit> splits;
  for (const DatasetSequence& seq : manifest.sequences) {
    auto it = by_sequence.find(seq.name);
    if (it == by_sequence.end()) continue;
    std::vector<const DatasetSample*>& list = it->second;
    std::sort(list.begin(), list.end(), [](const DatasetSample* a, const DatasetSample* b) {
      return a->lq_frame < b->lq_frame;
    });
    size_t held = static_cast<size_t>(std::ceil(val_share * static_cast<double>(list.size())));
    if (val_share == 0.0) held = 0;
    held = std::min(held, list.size() > 1 ? list.size() - 1 : 0);
    SequenceSplit split;
    split.train.assign(list.begin(), list.end() - static_cast<std::ptrdiff_t>(held));
    split.held.assign(list.end() - static_cast<std::ptrdiff_t>(held), list.end());
    splits.push_back(std::move(split));
  }
  return splits;
}

torch::Tensor DepthCorrectionTensor(const cv::Mat& grid) {
  THROW_CHECK_EQ(grid.type(), CV_32FC1);
  const cv::Mat c = grid.isContinuous() ? grid : grid.clone();
  return torch::from_blob(const_cast<float*>(c.ptr<float>()), {1, 1, c.rows, c.cols}).clone();
}

UNetInput WholeFrameInput(const SampleTensors& sample) {
  UNetInput in;
  in.color = sample.color.to(torch::kFloat32).div(255.0).unsqueeze(0);
  in.depth_m = sample.depth_m.unsqueeze(0);
  in.mask = sample.mask.to(torch::kFloat32).unsqueeze(0);
  return in;
}

void SetLearningRate(torch::optim::Adam& adam, double learning_rate) {
  for (auto& group : adam.param_groups()) {
    static_cast<torch::optim::AdamOptions&>(group.options()).lr(learning_rate);
  }
}

bool PlateauRule::Update(bool improved, int* bad_epochs, double* rate) const {
  if (improved) {
    *bad_epochs = 0;
    return false;
  }
  if (++*bad_epochs <= patience) return false;
  *rate = std::max(min_rate, *rate * factor);
  *bad_epochs = 0;
  return true;
}

void EpochLoss::Add(double loss) {
  sum += loss;
  ++count;
}

EpochLog NextEpochLog(const std::vector<EpochLog>& log, int step, const EpochLoss& loss,
                      double learning_rate) {
  EpochLog e;
  e.epoch = static_cast<int>(log.size()) + 1;
  e.step = step;
  e.train_l1_m = loss.Mean();
  e.learning_rate = learning_rate;
  return e;
}

bool IsImprovement(double val_rmse_mm, double best_mm) {
  return val_rmse_mm < best_mm * (1.0 - 1e-4);
}

cv::Mat PlotTrainingCurves(const std::vector<EpochLog>& log, const std::string& title,
                           std::optional<double> first_level_mm) {
  PlotSeries train, val, first;
  train.label = "train L1 (mm)";
  val.label = "validation RMSE (mm)";
  val.color = cv::Scalar(40, 40, 220);
  first.label = "first level, validation RMSE (mm)";
  first.color = cv::Scalar(40, 160, 40);
  for (const EpochLog& e : log) {
    train.x.push_back(e.step);
    train.y.push_back(e.train_l1_m * 1e3);
    val.x.push_back(e.step);
    val.y.push_back(e.val_rmse_mm);
    if (first_level_mm) {
      first.x.push_back(e.step);
      first.y.push_back(*first_level_mm);
    }
  }
  PlotOptions o;
  o.title = title;
  o.x_label = "step";
  o.y_label = "mm";
  if (first_level_mm) return PlotLines({train, val, first}, o);
  return PlotLines({train, val}, o);
}

}  // namespace pairdepth
