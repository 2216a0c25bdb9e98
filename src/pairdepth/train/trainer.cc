#include "pairdepth/train/trainer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <system_error>

#include "pairdepth/dataset/dataset.h"
#include "pairdepth/dataset/mask_settings.h"
#include "pairdepth/dataset/torch_dataset.h"
#include "pairdepth/metrics/depth_error.h"
#include "pairdepth/io/image_io.h"
#include "pairdepth/io/visualize.h"
#include "pairdepth/nn/losses.h"
#include "pairdepth/nn/model_io.h"
#include "pairdepth/train/training_core.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/logging.h"
#include "pairdepth/util/parallel.h"
#include "pairdepth/util/progress.h"

namespace pairdepth {

namespace fs = std::filesystem;

void TrainOptions::Check() const {
  architecture.Check();
  if (folds.empty()) THROW_INPUT_ERROR << "--folds: name at least one fold to train on";
  if (std::find(folds.begin(), folds.end(), Fold::kTest) != folds.end()) {
    THROW_INPUT_ERROR << "--folds: Ptest is the test fold; train on P1 and/or P2";
  }
  if (!(val_share >= 0.0 && val_share < 0.5)) THROW_INPUT_ERROR << "--val-share: need 0 <= share < 0.5";
  if (val_frames < 0) THROW_INPUT_ERROR << "--val-frames: need >= 0";
  if (crop < 16 || crop > 4096) THROW_INPUT_ERROR << "--crop " << crop << ": need 16..4096";
  if (batch < 1 || batch > 1024) THROW_INPUT_ERROR << "--batch " << batch << ": need 1..1024";
  if (!(focus_share >= 0.0 && focus_share <= 1.0)) THROW_INPUT_ERROR << "--focus-share: need 0..1";
  if (steps < 1) THROW_INPUT_ERROR << "--steps: need >= 1";
  if (steps_per_epoch < 1) THROW_INPUT_ERROR << "--steps-per-epoch: need >= 1";
  if (checkpoint_every < 1) THROW_INPUT_ERROR << "--checkpoint-every: need >= 1";
  if (!(learning_rate > 0.0) || !(min_learning_rate > 0.0)) THROW_INPUT_ERROR << "--lr: need > 0";
  if (!(plateau_factor > 0.0 && plateau_factor < 1.0)) THROW_INPUT_ERROR << "--plateau-factor: need 0 < f < 1";
  if (plateau_patience < 0) THROW_INPUT_ERROR << "--plateau-patience: need >= 0";
  if (warmup_steps < 0) THROW_INPUT_ERROR << "--warmup-steps: need >= 0";
  if (lr_schedule != "plateau" && lr_schedule != "cosine") {
    THROW_INPUT_ERROR << "--lr-schedule '" << lr_schedule << "': expected plateau or cosine";
  }
  if (!(time_limit_s >= 0.0)) THROW_INPUT_ERROR << "--time-limit: need >= 0";
  if (device != "cpu" && device != "cuda") {
    THROW_INPUT_ERROR << "--device '" << device << "': expected cpu or cuda";
  }
}

Json TrainOptions::ToJson() const {
  Json fold_names = Json::array();
  for (Fold f : folds) fold_names.push_back(FoldName(f));
  Json j = {{"architecture", UNetOptionsToJson(architecture)},
          {"folds", fold_names},
          {"val_share", val_share},
          {"val_frames", val_frames},
          {"crop", crop},
          {"batch", batch},
          {"focus_share", focus_share},
          {"steps", steps},
          {"steps_per_epoch", steps_per_epoch},
          {"learning_rate", learning_rate},
          {"plateau_factor", plateau_factor},
          {"plateau_patience", plateau_patience},
          {"min_learning_rate", min_learning_rate},
          {"seed", seed}};
  // Only when not the plateau default, so models and runs made before the option existed
  // keep their keys (a stack's members are recognised by them).
  if (lr_schedule != "plateau") j["lr_schedule"] = lr_schedule;
  if (warmup_steps > 0) j["warmup_steps"] = warmup_steps;
  if (!flip) j["flip"] = false;  // only when off, as models made before the option
  return j;
}

void SetTrainingThreads(int threads) {
  THROW_CHECK_GT(threads, 0);
  torch::set_num_threads(threads);
}

std::string NotLearningWarning(const std::vector<EpochLog>& log, double best_val_rmse_mm) {
  if (log.size() < 3 || !(log.front().val_rmse_mm > 0.0)) return "";
  if (best_val_rmse_mm < 0.95 * log.front().val_rmse_mm) return "";
  char text[512];
  std::snprintf(text, sizeof text,
                "the model did not learn: its best validation RMSE (%.2f mm) is within 5 %% of "
                "the first epoch's (%.2f mm) after %d steps, so it stayed near its start (the "
                "identity on hole-filled LQ depth); retrain with --warmup-steps 200 or a lower "
                "--lr (e.g. 3e-4)",
                best_val_rmse_mm, log.front().val_rmse_mm, log.back().step);
  return text;
}

namespace {

// Training and validation samples: per training sequence, in time order, the last
// val_share go to validation.
void SplitSamples(const DatasetManifest& m, const TrainOptions& o,
                  std::vector<const DatasetSample*>* train, std::vector<const DatasetSample*>* val) {
  std::map<std::string, std::vector<const DatasetSample*>> by_sequence;
  for (const DatasetSample* s : m.SamplesIn(o.folds)) by_sequence[s->sequence].push_back(s);
  for (const SequenceSplit& split : SplitSequences(m, by_sequence, o.val_share)) {
    train->insert(train->end(), split.train.begin(), split.train.end());
    val->insert(val->end(), split.held.begin(), split.held.end());
  }
}

// Input normalisation from the training data: mean and spread of valid LQ depth over up
// to 32 evenly spread samples.
InputNormalization NormalizationFrom(const SampleStore& store) {
  InputNormalization n;
  const size_t count = std::min<size_t>(32, store.size());
  double sum = 0, sum_sq = 0, pixels = 0;
  for (size_t k = 0; k < count; ++k) {
    const torch::Tensor d = store.Get(k * store.size() / count).depth_m;
    const torch::Tensor v = d.masked_select(d.gt(0)).to(torch::kFloat64);
    sum += v.sum().item<double>();
    sum_sq += v.square().sum().item<double>();
    pixels += static_cast<double>(v.numel());
  }
  if (pixels > 0) {
    const double mean = sum / pixels;
    n.depth_offset_m = mean;
    n.depth_scale_m = std::max(0.05, std::sqrt(std::max(0.0, sum_sq / pixels - mean * mean)));
  }
  return n;
}

UNetInput ToInput(const CropBatch& b, const torch::Device& device) {
  UNetInput in;
  in.color = b.color;
  in.depth_m = b.depth_m;
  in.mask = b.mask;
  std::vector<torch::Tensor> grids;
  for (size_t k = 0; k < b.y0.size(); ++k) {
    grids.push_back(MeshGrid(b.depth_m.size(2), b.depth_m.size(3), b.frame_height[k],
                             b.frame_width[k], b.y0[k], b.x0[k]));
  }
  in.xy = torch::cat(grids, 0);
  return in.To(device);
}

struct Validation {
  double rmse_mm = 0, mae_mm = 0;
};

// Per-frame RMSE (metrics/depth_error.h, the evaluation's definition) and MAE over the same
// pixels, averaged over frames, on whole validation frames.
Validation Validate(UNet& model, const SampleStore& val, const std::vector<size_t>& frames,
                    const torch::Device& device) {
  std::vector<std::optional<double>> rmses;
  double mae_sum = 0;
  int mae_frames = 0;
  for (size_t i : frames) {
    const SampleTensors s = val.Get(i);
    UNetInput in;
    in.color = s.color.to(torch::kFloat32).div(255.0).unsqueeze(0);
    in.depth_m = s.depth_m.unsqueeze(0);
    in.mask = s.mask.to(torch::kFloat32).unsqueeze(0);
    const cv::Mat pred = DepthTensorToMat(PredictDepth(model, in.To(device), false));
    const cv::Mat target = DepthTensorToMat(s.target_m.unsqueeze(0));
    cv::Mat mask = DepthTensorToMat(s.mask.to(torch::kFloat32).unsqueeze(0)) > 0.5f;
    size_t n = 0;
    rmses.push_back(FrameRmseM(pred, target, mask, &n));
    if (n > 0) {
      cv::Mat err;
      cv::absdiff(pred, target, err);
      const cv::Mat p = (target > 0.0f) & mask & (pred > 0.0f);
      mae_sum += cv::mean(err, p)[0];
      ++mae_frames;
    }
  }
  Validation v;
  v.rmse_mm = MeanFrameRmseM(rmses).value_or(0.0) * 1e3;
  v.mae_mm = mae_frames ? 1e3 * mae_sum / mae_frames : 0.0;
  return v;
}

Json EpochLogToJson(const EpochLog& e) {
  return {{"epoch", e.epoch},           {"step", e.step},
          {"train_l1_m", e.train_l1_m}, {"val_rmse_mm", e.val_rmse_mm},
          {"val_mae_mm", e.val_mae_mm}, {"learning_rate", e.learning_rate}};
}

EpochLog EpochLogFromJson(const JsonField& f) {
  EpochLog e;
  e.epoch = static_cast<int>(f["epoch"].Integer());
  e.step = static_cast<int>(f["step"].Integer());
  e.train_l1_m = f["train_l1_m"].FiniteDouble();
  e.val_rmse_mm = f["val_rmse_mm"].FiniteDouble();
  e.val_mae_mm = f["val_mae_mm"].FiniteDouble();
  e.learning_rate = f["learning_rate"].FiniteDouble();
  return e;
}

// What a checkpoint holds besides the weights and the optimiser.
struct RunState {
  int step = 0;
  double learning_rate = 0;
  double best_val = std::numeric_limits<double>::infinity();
  double best_mae = 0;
  int best_epoch = 0;
  int bad_epochs = 0;
  double epoch_loss_sum = 0;
  int epoch_loss_count = 0;
  double seconds = 0;  // training time of earlier runs
  std::string sampler;
  std::vector<EpochLog> log;
};

cv::Mat PlotTraining(const std::vector<EpochLog>& log) {
  PlotSeries train, val;
  train.label = "train L1 (mm)";
  val.label = "validation RMSE (mm)";
  val.color = cv::Scalar(40, 40, 220);
  for (const EpochLog& e : log) {
    train.x.push_back(e.step);
    train.y.push_back(e.train_l1_m * 1e3);
    val.x.push_back(e.step);
    val.y.push_back(e.val_rmse_mm);
  }
  PlotOptions o;
  o.title = "UNet training";
  o.x_label = "step";
  o.y_label = "mm";
  return PlotLines({train, val}, o);
}

}  // namespace

TrainReport TrainUNet(const fs::path& dataset_dir, const fs::path& out, const TrainOptions& o) {
  o.Check();
  const auto start = std::chrono::steady_clock::now();
  std::error_code ec;
  if (fs::exists(out, ec) && !o.force) {
    THROW_INPUT_ERROR << out.string() << " already exists; pass --force to replace it";
  }
  const torch::Device device = TrainingDevice(o.device);
  const DatasetManifest manifest = ReadManifest(dataset_dir);
  std::vector<const DatasetSample*> train_samples, val_samples;
  SplitSamples(manifest, o, &train_samples, &val_samples);
  if (train_samples.empty()) {
    std::string present;
    for (const DatasetSequence& s : manifest.sequences) present += " " + s.name + "=" + FoldName(s.fold);
    THROW_INPUT_ERROR << (dataset_dir / "manifest.json").string()
                      << ": no samples in the training folds (the dataset's sequences:" << present
                      << ")";
  }

  fs::path partial = out;
  partial += ".partial";
  const fs::path ckpt = partial / "checkpoint";
  const Json key = {{"dataset", fs::absolute(dataset_dir).lexically_normal().string()},
                    {"options", o.ToJson()}};
  bool resuming = false;
  if (fs::exists(partial, ec)) {
    if (o.resume && fs::is_regular_file(ckpt / "state.json", ec)) {
      const Json state = ReadJsonFile(ckpt / "state.json");
      if (!state.contains("key") || state["key"] != key) {
        THROW_INPUT_ERROR << partial.string()
                          << " is a run with another dataset or options; rerun with the same ones, "
                             "or pass --force (without --resume) to start over";
      }
      resuming = true;
    } else if (o.force && !o.resume) {
      fs::remove_all(partial);
    } else {
      THROW_INPUT_ERROR << partial.string()
                        << " holds an unfinished run; pass --resume to continue it or --force to "
                           "start over";
    }
  } else if (o.resume) {
    THROW_INPUT_ERROR << "--resume: no unfinished run at " << partial.string();
  }
  fs::create_directories(ckpt);

  torch::manual_seed(o.seed);
  const SampleStore train_store(dataset_dir, &manifest, train_samples, o.cache_bytes);
  const SampleStore val_store(dataset_dir, &manifest, val_samples, o.cache_bytes / 8);
  std::vector<size_t> val_frames;
  const size_t nv = std::min<size_t>(static_cast<size_t>(o.val_frames), val_store.size());
  for (size_t k = 0; k < nv; ++k) val_frames.push_back((2 * k + 1) * val_store.size() / (2 * nv));

  UNet model(o.architecture, NormalizationFrom(train_store));
  model->to(device);
  model->train();
  torch::optim::Adam adam(model->parameters(), torch::optim::AdamOptions(o.learning_rate));
  CropOptions crops;
  crops.crop = o.crop;
  crops.batch = o.batch;
  crops.focus_share = o.focus_share;
  crops.flip = o.flip;
  CropSampler sampler(&train_store, crops, o.seed ^ 0x9e3779b97f4a7c15ull);

  RunState st;
  st.learning_rate = o.learning_rate;
  if (resuming) {
    LoadedModel loaded = LoadModel(ckpt, device);
    {
      torch::NoGradGuard no_grad;
      const auto src = loaded.model->named_parameters();
      for (auto& p : model->named_parameters()) p.value().copy_(src[p.key()]);
      const auto src_b = loaded.model->named_buffers();
      for (auto& b : model->named_buffers()) b.value().copy_(src_b[b.key()]);
    }
    model->set_normalization(loaded.info.normalization);
    torch::load(adam, (ckpt / "optimizer.pt").string());
    const Json state = ReadJsonFile(ckpt / "state.json");
    const JsonField f((ckpt / "state.json").string(), &state);
    st.step = static_cast<int>(f["step"].Integer());
    st.learning_rate = f["learning_rate"].FiniteDouble();
    st.best_val = f["best_val"].IsNull() ? std::numeric_limits<double>::infinity()
                                         : f["best_val"].FiniteDouble();
    st.best_mae = f["best_mae"].FiniteDouble();
    st.best_epoch = static_cast<int>(f["best_epoch"].Integer());
    st.bad_epochs = static_cast<int>(f["bad_epochs"].Integer());
    st.epoch_loss_sum = f["epoch_loss_sum"].FiniteDouble();
    st.epoch_loss_count = static_cast<int>(f["epoch_loss_count"].Integer());
    st.seconds = f["seconds"].FiniteDouble();
    st.sampler = f["sampler"].String();
    sampler.SetState(st.sampler);
    for (size_t k = 0; k < f["log"].ArraySize(); ++k) st.log.push_back(EpochLogFromJson(f["log"][k]));
    SetLearningRate(adam, st.learning_rate);
  }

  // The model's own record: dataset, folds, masks (denoise makes the same mask), options.
  Json sequences = Json::array();
  for (const DatasetSequence& s : manifest.sequences) {
    if (std::find(o.folds.begin(), o.folds.end(), s.fold) != o.folds.end()) sequences.push_back(s.name);
  }
  // The dataset's mask settings, in the form denoise reads back (dataset/mask_settings.h).
  const Json mask = MaskSettingsToJson(
      MaskSettingsFromDatasetOptions(JsonField((dataset_dir / "manifest.json").string(), &manifest.options)));
  const Json training = {{"dataset", fs::absolute(dataset_dir).lexically_normal().string()},
                         {"sequences", sequences},
                         {"train_samples", train_samples.size()},
                         {"val_samples", val_samples.size()},
                         {"mask", mask},
                         {"options", o.ToJson()}};

  auto save_checkpoint = [&](double seconds_now) {
    Json log = Json::array();
    for (const EpochLog& e : st.log) log.push_back(EpochLogToJson(e));
    SaveModel(ckpt, model, training, Json::object(), true);
    const fs::path opt_tmp = ckpt / "optimizer.pt.tmp";
    torch::save(adam, opt_tmp.string());
    fs::rename(opt_tmp, ckpt / "optimizer.pt");
    const Json state = {{"key", key},
                        {"step", st.step},
                        {"learning_rate", st.learning_rate},
                        {"best_val", std::isfinite(st.best_val) ? Json(st.best_val) : Json()},
                        {"best_mae", st.best_mae},
                        {"best_epoch", st.best_epoch},
                        {"bad_epochs", st.bad_epochs},
                        {"epoch_loss_sum", st.epoch_loss_sum},
                        {"epoch_loss_count", st.epoch_loss_count},
                        {"seconds", seconds_now},
                        {"sampler", sampler.State()},
                        {"log", log}};
    WriteJsonFile(ckpt / "state.json", state, true);
  };

  TrainReport report;
  report.train_samples = train_samples.size();
  report.val_samples = val_samples.size();
  report.cached_samples = train_store.cached();
  const auto run_start = std::chrono::steady_clock::now();
  auto elapsed = [&] {
    return st.seconds +
           std::chrono::duration<double>(std::chrono::steady_clock::now() - run_start).count();
  };
  const int first_step = st.step;
  {
    ProgressBar bar("train", static_cast<size_t>(o.steps), "steps");
    if (o.time_limit_s > 0) bar.SetTimeLimit(std::max(1.0, o.time_limit_s - st.seconds));
    if (st.step > 0) bar.Advance(static_cast<size_t>(st.step));
    const bool cosine = o.lr_schedule == "cosine";
    while (st.step < o.steps) {
      // The schedule is a function of the step, so a resumed run continues it exactly.
      const bool warming = st.step < o.warmup_steps;
      if (cosine || warming) {
        double rate = st.learning_rate;
        if (cosine) {
          // Half a cosine over the run.
          const double phase = M_PI * static_cast<double>(st.step) / static_cast<double>(o.steps);
          rate = o.min_learning_rate +
                 (o.learning_rate - o.min_learning_rate) * 0.5 * (1.0 + std::cos(phase));
        }
        if (warming) rate = o.learning_rate * (st.step + 1) / static_cast<double>(o.warmup_steps);
        st.learning_rate = rate;
        SetLearningRate(adam, st.learning_rate);
      }
      const CropBatch batch = sampler.Next();
      const UNetInput in = ToInput(batch, device);
      adam.zero_grad();
      const torch::Tensor pred = model->forward(in);
      const torch::Tensor loss = MaskedL1Loss(pred, batch.target_m.to(device), in.mask);
      loss.backward();
      adam.step();
      st.epoch_loss_sum += loss.item<double>();
      ++st.epoch_loss_count;
      ++st.step;
      bar.Advance();
      bool stop_now = false;
      if (st.step % o.steps_per_epoch == 0 || st.step == o.steps) {
        EpochLog e;
        e.epoch = static_cast<int>(st.log.size()) + 1;
        e.step = st.step;
        e.train_l1_m = st.epoch_loss_count ? st.epoch_loss_sum / st.epoch_loss_count : 0.0;
        e.learning_rate = st.learning_rate;
        const Validation v = val_frames.empty() ? Validation{e.train_l1_m * 1e3, e.train_l1_m * 1e3}
                                                : Validate(model, val_store, val_frames, device);
        e.val_rmse_mm = v.rmse_mm;
        e.val_mae_mm = v.mae_mm;
        st.log.push_back(e);
        st.epoch_loss_sum = 0;
        st.epoch_loss_count = 0;
        spdlog::info("epoch {} (step {}): train L1 {:.2f} mm, validation RMSE {:.2f} mm, MAE {:.2f} mm, lr {:.2g}",
                     e.epoch, e.step, e.train_l1_m * 1e3, e.val_rmse_mm, e.val_mae_mm, e.learning_rate);
        if (v.rmse_mm < st.best_val * (1.0 - 1e-4)) {
          st.best_val = v.rmse_mm;
          st.best_mae = v.mae_mm;
          st.best_epoch = e.epoch;
          st.bad_epochs = 0;
          SaveModel(partial, model, training,
                    {{"val_rmse_mm", v.rmse_mm}, {"val_mae_mm", v.mae_mm}, {"epoch", e.epoch}, {"step", e.step}},
                    true);
        } else if (cosine || st.step < o.warmup_steps) {
          ++st.bad_epochs;  // no reductions under the cosine or during the warm-up
        } else if (PlateauRule{o.plateau_factor, o.plateau_patience, o.min_learning_rate}.Update(
                       false, &st.bad_epochs, &st.learning_rate)) {
          SetLearningRate(adam, st.learning_rate);
        }
        WriteFileAtomic(partial / kTrainingLogName, TrainingLogCsv(st.log), true, false);
        if (o.time_limit_s > 0 && elapsed() > o.time_limit_s) stop_now = true;
      }
      if (st.step % o.checkpoint_every == 0 || st.step == o.steps || stop_now) save_checkpoint(elapsed());
      if (o.stop_after_step && o.stop_after_step(st.step)) {
        report.steps = st.step;
        report.seconds = elapsed();
        return report;  // as if killed: the partial run stays for --resume
      }
      if (stop_now) break;
    }
  }

  // Finish: the best model with its metrics, the log, the curve; then rename.
  const double seconds = elapsed();
  const double rate = (st.step - first_step) * o.batch /
                      std::max(1e-9, std::chrono::duration<double>(std::chrono::steady_clock::now() - run_start).count());
  LoadedModel best = LoadModel(partial, torch::kCPU);
  report.warning = NotLearningWarning(st.log, st.best_val);
  Json metrics = {{"val_rmse_mm", st.best_val},
                  {"val_mae_mm", st.best_mae},
                  {"best_epoch", st.best_epoch},
                  {"epochs", st.log.size()},
                  {"steps", st.step},
                  {"train_seconds", seconds},
                  {"samples_per_s", rate}};
  if (!report.warning.empty()) {
    spdlog::warn("train: {}", report.warning);
    metrics["warning"] = report.warning;
  }
  SaveModel(partial, best.model, training, metrics, true);
  WriteFileAtomic(partial / kTrainingLogName, TrainingLogCsv(st.log), true, false);
  WriteImage(partial / "loss.png", PlotTraining(st.log), true);
  fs::remove_all(ckpt);
  if (fs::exists(out, ec)) fs::remove_all(out);
  fs::rename(partial, out, ec);
  if (ec) THROW_INPUT_ERROR << "cannot move " << partial.string() << " to " << out.string() << ": " << ec.message();

  report.complete = true;
  report.steps = st.step;
  report.seconds = seconds;
  report.samples_per_s = rate;
  report.best_val_rmse_mm = st.best_val;
  report.best_val_mae_mm = st.best_mae;
  report.best_epoch = st.best_epoch;
  report.log = st.log;
  (void)start;
  return report;
}

}  // namespace pairdepth
