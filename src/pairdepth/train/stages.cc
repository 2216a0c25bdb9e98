#include "pairdepth/train/stages.h"

#include <cmath>

#include "pairdepth/dataset/dataset.h"
#include "pairdepth/nn/model_io.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/logging.h"
#include "pairdepth/util/progress.h"

namespace pairdepth {

namespace fs = std::filesystem;

TrainStage ParseTrainStage(const std::string& name) {
  if (name == "unets") return TrainStage::kUNets;
  if (name == "predict") return TrainStage::kPredict;
  if (name == "temporal") return TrainStage::kTemporal;
  if (name == "finetune") return TrainStage::kFinetune;
  if (name == "all") return TrainStage::kAll;
  THROW_INPUT_ERROR << "--stage '" << name
                    << "': expected unet, unets, predict, temporal, finetune or all";
  return TrainStage::kAll;
}

void StackOptions::Check() const {
  unet.Check();
  // L's ranks are the first level's (its own `distributed` is set by the stages).
  TemporalTrainOptions l = temporal;
  l.distributed = unet.distributed;
  l.Check();
  if (finetune_steps < 0) THROW_INPUT_ERROR << "--finetune-steps: need >= 0";
  if (!(finetune_max_gap_s > 0.0)) THROW_INPUT_ERROR << "--finetune-max-gap-ms: need > 0";
  if (!(finetune_learning_rate > 0.0)) THROW_INPUT_ERROR << "--finetune-lr: need > 0";
  if (!(finetune_time_limit_s >= 0.0)) THROW_INPUT_ERROR << "--finetune-time-limit-min: need >= 0";
}

namespace {

// The key a temporal stage's output is recognised by: what it was trained from and how.
Json TemporalKey(const fs::path& dataset, const std::string& u_fnv, const Json& first_level,
                 const TemporalTrainOptions& o) {
  std::string init_fnv;
  if (!o.init.empty()) init_fnv = ReadTemporalModelInfo(o.init).weights_fnv1a64;
  return {{"dataset", fs::absolute(dataset).lexically_normal().string()},
          {"U_fnv1a64", u_fnv},
          {"init_fnv1a64", init_fnv},
          {"first_level", first_level},
          {"options", o.ToJson()}};
}

Json KeyOf(const TemporalModelInfo& info) {
  const Json& t = info.training;
  if (!t.is_object()) return Json();
  return {{"dataset", t.value("dataset", std::string())},
          {"U_fnv1a64", t.contains("stack") ? t["stack"].value("U_fnv1a64", std::string()) : ""},
          {"init_fnv1a64", t.value("init_fnv1a64", std::string())},
          {"first_level", t.contains("first_level") ? t["first_level"] : Json()},
          {"options", t.contains("options") ? t["options"] : Json()}};
}

// What L takes from the stack's U (its weights are read for the depth correction's grid).
FirstLevelModel ReadFirstLevel(const fs::path& u_folder) {
  const LoadedModel u = LoadModel(u_folder);
  FirstLevelModel first;
  first.weights_fnv1a64 = u.info.weights_fnv1a64;
  first.normalization = u.info.normalization;
  const torch::Tensor& grid = u.model->depth_correction();
  if (grid.defined()) {
    const torch::Tensor g = grid.to(torch::kCPU, torch::kFloat32).contiguous();
    first.depth_correction.inverse_offset_per_m =
        cv::Mat(static_cast<int>(g.size(2)), static_cast<int>(g.size(3)), CV_32FC1,
                const_cast<float*>(g.data_ptr<float>()))
            .clone();
  }
  return first;
}

// Trains one temporal stage into models/name unless it is there with the same key.
bool RunTemporalStage(const fs::path& dataset, const fs::path& models, const std::string& name,
                      const FirstLevelModel& u, const Json& first_level,
                      const TemporalTrainOptions& o, bool force, TemporalTrainReport* report) {
  const std::string& u_fnv = u.weights_fnv1a64;
  const fs::path out = models / name;
  std::error_code ec;
  if (fs::exists(out / kModelJsonFile, ec)) {
    bool same = false;
    try {
      same = KeyOf(ReadTemporalModelInfo(out)) == TemporalKey(dataset, u_fnv, first_level, o);
    } catch (const InputError&) {
      same = false;
    }
    if (same) {
      spdlog::info("stacking: {} is trained with these inputs; skipped", out.string());
      return false;
    }
    if (!force) {
      THROW_INPUT_ERROR << out.string()
                        << " was trained from other inputs (dataset, U, first-level predictions "
                           "or options); pass --force to retrain it";
    }
  }
  TemporalTrainOptions run = o;
  run.force = true;  // replaced only at the end, by rename
  *report = TrainTemporal(dataset, out, u, run);
  return true;
}

Json MemberSummary(const fs::path& folder) {
  std::error_code ec;
  if (!fs::exists(folder / kModelJsonFile, ec)) return Json();
  try {
    if (ReadModelType(folder) == kTemporalModelType) {
      const TemporalModelInfo info = ReadTemporalModelInfo(folder);
      return {{"weights_fnv1a64", info.weights_fnv1a64}, {"metrics", info.metrics}};
    }
    const ModelInfo info = ReadModelInfo(folder);
    return {{"weights_fnv1a64", info.weights_fnv1a64},
            {"sequences", info.training.value("sequences", Json::array())},
            {"metrics", info.metrics}};
  } catch (const InputError&) {
    return Json();
  }
}

Json WriteStackJson(const fs::path& dataset, const fs::path& models) {
  Json members = Json::object();
  for (const char* name : {kStackU1, kStackU2, kStackU, kStackLPretrain, kStackL}) {
    const Json m = MemberSummary(models / name);
    if (!m.is_null()) members[name] = m;
  }
  const Json stack = {{"format", "pairdepth-stack"},
                      {"version", 1},
                      {"dataset", fs::absolute(dataset).lexically_normal().string()},
                      {"members", members}};
  WriteJsonFile(models / kStackJsonFile, stack, true);
  return stack;
}

}  // namespace

StackReport TrainStack(const fs::path& dataset, const fs::path& models, TrainStage stage,
                       const StackOptions& options) {
  options.Check();
  std::error_code ec;
  if (fs::exists(models, ec) && !fs::is_directory(models, ec)) {
    THROW_INPUT_ERROR << models.string() << " exists and is not a folder";
  }
  if (fs::exists(models / kModelJsonFile, ec)) {
    THROW_INPUT_ERROR << models.string()
                      << " holds a single model (model.json); a stack needs its own folder";
  }
  // The folder is made by the first stage that writes (after its own checks), so a refused
  // run leaves nothing behind.
  StackReport report;
  const bool all = stage == TrainStage::kAll;
  const int total = all ? 4 : 1;
  int index = 0;
  const auto prefix = [&](const std::string& name) {
    ++index;
    return total > 1 ? "[" + std::to_string(index) + "/4 " + name + "] " : "[" + name + "] ";
  };

  // Data-parallel: every stage runs on every rank, each on its own group (the first
  // level's members on MASTER_PORT, +1, +2; the predictions on +3, L-pretrain +4, L +5), so
  // that no rank can join the group of the stage before; rank 0 alone writes stack.json.
  const DistributedOptions& dist = options.unet.distributed;
  const auto on_port = [&dist](int offset) {
    DistributedOptions d = dist;
    d.master_port += offset;
    return d;
  };
  const bool root = dist.rank == 0;
  const auto write_stack_json = [&] {
    if (root) report.summary = WriteStackJson(dataset, models);
  };
  if (all || stage == TrainStage::kUNets) {
    ScopedProgressPrefix p(prefix("unets"));
    TrainOptions o = options.unet;
    o.force = options.force;
    report.first_level = TrainFirstLevel(dataset, models, o);
    write_stack_json();
  }
  if (all || stage == TrainStage::kPredict) {
    ScopedProgressPrefix p(prefix("predict"));
    PredictOptions o;
    o.device = options.unet.device;
    o.force = options.force;
    o.distributed = on_port(3);
    report.predict = PredictFirstLevel(dataset, models, o);
    write_stack_json();
  }
  if (all || stage == TrainStage::kTemporal || stage == TrainStage::kFinetune) {
    const DatasetManifest manifest = ReadManifest(dataset);
    if (manifest.first_level.is_null()) {
      THROW_INPUT_ERROR << (dataset / "manifest.json").string()
                        << ": no first-level predictions; run pairdepth train --stage predict "
                           "(or --stage all) first";
    }
    if (!fs::exists(models / kStackU / kModelJsonFile, ec)) {
      THROW_INPUT_ERROR << (models / kStackU).string()
                        << ": missing; run pairdepth train --stage unets (or --stage all) first";
    }
    const FirstLevelModel u = ReadFirstLevel(models / kStackU);
    if (all || stage == TrainStage::kTemporal) {
      ScopedProgressPrefix p(prefix("temporal"));
      TemporalTrainOptions o = options.temporal;
      o.init.clear();
      o.distributed = on_port(4);
      report.temporal_trained =
          RunTemporalStage(dataset, models, kStackLPretrain, u, manifest.first_level, o,
                           options.force, &report.temporal);
      write_stack_json();
    }
    if (all || stage == TrainStage::kFinetune) {
      ScopedProgressPrefix p(prefix("finetune"));
      if (!fs::exists(models / kStackLPretrain / kModelJsonFile, ec)) {
        THROW_INPUT_ERROR << (models / kStackLPretrain).string()
                          << ": missing; run pairdepth train --stage temporal first";
      }
      TemporalTrainOptions o = options.temporal;
      o.init = models / kStackLPretrain;
      o.max_pair_gap_s = options.finetune_max_gap_s;
      o.steps = options.finetune_steps;  // 0: L is L-pretrain as it is
      o.learning_rate = options.finetune_learning_rate;
      o.time_limit_s = options.finetune_time_limit_s;
      o.distributed = on_port(5);
      // The windows must stay the frames L-pretrain learnt on: the same step gap.
      o.max_step_gap_s =
          ReadTemporalModelInfo(models / kStackLPretrain).training.value("max_step_gap_s", 0.0);
      report.finetune_trained = RunTemporalStage(dataset, models, kStackL, u, manifest.first_level,
                                                 o, options.force, &report.finetune);
      write_stack_json();
    }
  }
  return report;
}

}  // namespace pairdepth
