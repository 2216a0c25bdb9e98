#include "pairdepth/train/trainer.h"
// TrainUNet as a sequence of stages: read and split the samples, open (or continue) the
// run folder, build the learner (network, Adam, crop sampler) or load its checkpoint, run
// the steps (each epoch validating, keeping the best model, adjusting the rate; a
// checkpoint every checkpoint_every steps), and finish the model folder.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>

#include "pairdepth/dataset/dataset.h"
#include "pairdepth/dataset/depth_correction.h"
#include "pairdepth/dataset/mask_settings.h"
#include "pairdepth/dataset/torch_dataset.h"
#include "pairdepth/io/image_io.h"
#include "pairdepth/metrics/depth_error.h"
#include "pairdepth/nn/losses.h"
#include "pairdepth/nn/model_io.h"
#include "pairdepth/train/process_group.h"
#include "pairdepth/train/training_core.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/logging.h"
#include "pairdepth/util/progress.h"

namespace pairdepth {

namespace fs = std::filesystem;

void TrainOptions::Check() const {
  architecture.Check();
  if (folds.empty()) THROW_INPUT_ERROR << "--folds: name at least one fold to train on";
  if (std::find(folds.begin(), folds.end(), Fold::kTest) != folds.end()) {
    THROW_INPUT_ERROR << "--folds: Ptest is the test fold; train on P1 and/or P2";
  }
  CheckSampling();
  if (steps < 1) THROW_INPUT_ERROR << "--steps: need >= 1";
  CheckLoop();
  if (checkpoint_every < 1) THROW_INPUT_ERROR << "--checkpoint-every: need >= 1";
  if (warmup_steps < 0) THROW_INPUT_ERROR << "--warmup-steps: need >= 0";
  distributed.Check();
  if (batch % distributed.world_size != 0) {
    THROW_INPUT_ERROR << "--batch " << batch << ": the global batch must split evenly over the "
                      << distributed.world_size << " ranks (WORLD_SIZE)";
  }
  if (lr_schedule != "plateau" && lr_schedule != "cosine") {
    THROW_INPUT_ERROR << "--lr-schedule '" << lr_schedule << "': expected plateau or cosine";
  }
  if (depth_correction_cell_px != 0 &&
      (depth_correction_cell_px < 2 || depth_correction_cell_px > 1024)) {
    THROW_INPUT_ERROR << "--depth-correction-cell " << depth_correction_cell_px
                      << ": need 0 (none) or 2..1024 pixels";
  }
  if (architecture.has_depth_correction()) {
    THROW_INPUT_ERROR << "the architecture's depth correction grid is fitted by the trainer "
                         "(--depth-correction-cell), not given";
  }
}

Json TrainOptions::ToJson() const {
  Json fold_names = Json::array();
  for (Fold f : folds) fold_names.push_back(FoldName(f));
  Json j = {{"architecture", UNetOptionsToJson(architecture)}, {"folds", fold_names}};
  AddToJson(&j);
  // Only when not the plateau default, so models and runs made before the option existed
  // keep their keys (a stack's members are recognised by them).
  if (lr_schedule != "plateau") j["lr_schedule"] = lr_schedule;
  if (warmup_steps > 0) j["warmup_steps"] = warmup_steps;
  if (depth_correction_cell_px > 0) j["depth_correction_cell_px"] = depth_correction_cell_px;
  return j;
}

Json TrainRunKey(const fs::path& dataset_dir, const TrainOptions& options) {
  return {{"dataset", fs::absolute(dataset_dir).lexically_normal().string()},
          {"options", options.ToJson()}};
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

// ---------------------------------------------------------------------------------------------
// The samples and the run folder

// The manifest and its training folds' samples: per sequence in time order, the first ones
// train, the last val_share validate. (Returned by value: moving keeps the samples' pointers
// into the manifest valid.)
struct RunSamples {
  DatasetManifest manifest;
  std::vector<const DatasetSample*> train, val;
};

// InputError naming manifest.json when the training folds hold no sample.
RunSamples ReadRunSamples(const fs::path& dataset_dir, const TrainOptions& o) {
  RunSamples samples;
  samples.manifest = ReadManifest(dataset_dir);
  const DatasetManifest& m = samples.manifest;
  std::map<std::string, std::vector<const DatasetSample*>> by_sequence;
  for (const DatasetSample* s : m.SamplesIn(o.folds)) by_sequence[s->sequence].push_back(s);
  for (const SequenceSplit& split : SplitSequences(m, by_sequence, o.val_share)) {
    samples.train.insert(samples.train.end(), split.train.begin(), split.train.end());
    samples.val.insert(samples.val.end(), split.held.begin(), split.held.end());
  }
  if (samples.train.empty()) {
    std::string present;
    for (const DatasetSequence& s : m.sequences) present += " " + s.name + "=" + FoldName(s.fold);
    THROW_INPUT_ERROR << (dataset_dir / "manifest.json").string()
                      << ": no samples in the training folds (the dataset's sequences:" << present
                      << ")";
  }
  return samples;
}

// "<out>.partial", continued only with --resume and the same key (TrainRunKey).
std::unique_ptr<ResumableDirectory> OpenRunFolder(const fs::path& dataset_dir, const fs::path& out,
                                                  const TrainOptions& o) {
  ResumableDirectoryOptions folder;
  folder.policy = ResumePolicy::kExplicit;
  folder.force = o.force;
  folder.resume = o.resume;
  folder.other_key_refusal =
      "is a run with another dataset or options; rerun with the same ones, or pass --force "
      "(without --resume) to start over";
  folder.unfinished_refusal =
      "holds an unfinished run; pass --resume to continue it or --force to start over";
  return std::make_unique<ResumableDirectory>(out, TrainRunKey(dataset_dir, o), folder);
}

// model.json's training section: the dataset, its training sequences, the sample counts,
// the mask settings (in the form denoise reads back: dataset/mask_settings.h, so it makes
// the same mask) and the options.
Json TrainingRecord(const fs::path& dataset_dir, const RunSamples& samples, const TrainOptions& o) {
  const DatasetManifest& manifest = samples.manifest;
  Json sequences = Json::array();
  for (const DatasetSequence& s : manifest.sequences) {
    if (std::find(o.folds.begin(), o.folds.end(), s.fold) != o.folds.end()) {
      sequences.push_back(s.name);
    }
  }
  const Json mask = MaskSettingsToJson(MaskSettingsFromDatasetOptions(
      JsonField((dataset_dir / "manifest.json").string(), &manifest.options)));
  return {{"dataset", fs::absolute(dataset_dir).lexically_normal().string()},
          {"sequences", sequences},
          {"train_samples", samples.train.size()},
          {"val_samples", samples.val.size()},
          {"mask", mask},
          {"options", o.ToJson()}};
}

// At most `count` validation frames of `available`, spread evenly (the middle of each of
// `count` equal stretches).
std::vector<size_t> SpreadValidationFrames(size_t available, int count) {
  std::vector<size_t> frames;
  const size_t n = std::min<size_t>(static_cast<size_t>(count), available);
  for (size_t k = 0; k < n; ++k) frames.push_back((2 * k + 1) * available / (2 * n));
  return frames;
}

// ---------------------------------------------------------------------------------------------
// The learner and its checkpoint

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

// The LQ sensor's static depth distortion (dataset/depth_correction.h) from up to 256
// evenly spread training pairs: the grid for frames the size of the first.
DepthCorrection FitDepthCorrection(const SampleStore& store, int cell_px) {
  DepthCorrectionOptions options;
  options.cell_px = cell_px;
  const size_t count = std::min<size_t>(256, store.size());
  const SampleTensors first = store.Get(0);
  const cv::Size frame(static_cast<int>(first.depth_m.size(2)),
                       static_cast<int>(first.depth_m.size(1)));
  DepthCorrectionFitter fitter(options, DepthCorrectionGrid(frame, cell_px));
  for (size_t k = 0; k < count; ++k) {
    const SampleTensors t = store.Get(k * store.size() / count);
    const torch::Tensor lq = t.depth_m.contiguous(), target = t.target_m.contiguous();
    const int h = static_cast<int>(lq.size(1)), w = static_cast<int>(lq.size(2));
    fitter.Add(cv::Mat(h, w, CV_32FC1, lq.data_ptr<float>()),
               cv::Mat(h, w, CV_32FC1, target.data_ptr<float>()));
  }
  return fitter.Fit();
}

// A fresh UNet (weights drawn from torch's generator) on `device`, in training mode, with
// the depth correction fitted to the training pairs when the options ask for one (its
// summary in *correction_summary, null without).
UNet TrainableUNet(const TrainOptions& o, const SampleStore& train, const torch::Device& device,
                   Json* correction_summary) {
  UNetOptions architecture = o.architecture;
  DepthCorrection correction;
  if (o.depth_correction_cell_px > 0) {
    correction = FitDepthCorrection(train, o.depth_correction_cell_px);
  }
  *correction_summary = correction.Summary();
  if (!correction.empty()) {
    architecture.depth_correction_cols = correction.cols();
    architecture.depth_correction_rows = correction.rows();
  }
  UNet model(architecture, NormalizationFrom(train));
  if (!correction.empty()) {
    const cv::Mat& grid = correction.inverse_offset_per_m;
    model->set_depth_correction(DepthCorrectionTensor(grid));
    spdlog::info(
        "depth correction: {} x {} cells from {} training pairs, global offset {:.5f} 1/m, RMS "
        "change {:.1f} mm at 2 m",
        grid.cols, grid.rows, correction.pairs, correction.global_offset_per_m,
        1e3 * correction.RmsChangeAtM(2.0));
  }
  model->to(device);
  model->train();
  return model;
}

CropOptions CropsOf(const TrainOptions& o) {
  CropOptions crops;
  crops.crop = o.crop;
  crops.batch = o.batch;
  crops.focus_share = o.focus_share;
  crops.flip = o.flip;
  crops.color_jitter = o.color_jitter;
  return crops;
}

// What the steps change and a checkpoint keeps: the network, Adam and the crop sampler.
struct Learner {
  Learner(const TrainOptions& o, const SampleStore* train, const torch::Device& device)
      : model(TrainableUNet(o, *train, device, &depth_correction)),
        adam(model->parameters(), torch::optim::AdamOptions(o.learning_rate)),
        sampler(train, CropsOf(o), o.seed ^ 0x9e3779b97f4a7c15ull),
        sampler_batch(o.batch) {}
  Json depth_correction;  // the fit's summary (null without one); before `model`, which fills it
  UNet model;
  torch::optim::Adam adam;
  CropSampler sampler;
  int sampler_batch;  // the global batch
  // Data-parallel: the gradients' all-reduce, overlapped with backward (set once the group
  // has formed and the weights are final: it hooks the parameters).
  std::unique_ptr<GradientReducer> reducer;
};

// What a checkpoint holds besides the weights and the optimiser (checkpoint/state.json).
using RunState = TrainingProgress;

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

Json RunStateToJson(const RunState& st, double seconds, const std::string& sampler) {
  Json log = Json::array();
  for (const EpochLog& e : st.log) log.push_back(EpochLogToJson(e));
  return {{"step", st.step},
          {"learning_rate", st.learning_rate},
          {"best_val", std::isfinite(st.best_val) ? Json(st.best_val) : Json()},
          {"best_mae", st.best_mae},
          {"best_epoch", st.best_epoch},
          {"bad_epochs", st.bad_epochs},
          {"epoch_loss_sum", st.loss.sum},
          {"epoch_loss_count", st.loss.count},
          {"seconds", seconds},
          {"sampler", sampler},
          {"log", log}};
}

// The run state of state.json, and the sampler's generator state in `sampler`.
RunState RunStateFromJson(const fs::path& file, std::string* sampler) {
  const Json state = ReadJsonFile(file);
  const JsonField f(file.string(), &state);
  RunState st;
  st.step = static_cast<int>(f["step"].Integer());
  st.learning_rate = f["learning_rate"].FiniteDouble();
  st.best_val = f["best_val"].IsNull() ? std::numeric_limits<double>::infinity()
                                       : f["best_val"].FiniteDouble();
  st.best_mae = f["best_mae"].FiniteDouble();
  st.best_epoch = static_cast<int>(f["best_epoch"].Integer());
  st.bad_epochs = static_cast<int>(f["bad_epochs"].Integer());
  st.loss.sum = f["epoch_loss_sum"].FiniteDouble();
  st.loss.count = static_cast<int>(f["epoch_loss_count"].Integer());
  st.seconds = f["seconds"].FiniteDouble();
  *sampler = f["sampler"].String();
  for (size_t k = 0; k < f["log"].ArraySize(); ++k) {
    st.log.push_back(EpochLogFromJson(f["log"][k]));
  }
  return st;
}

// Writes the checkpoint atomically file by file: the weights, Adam's state, the run state.
void SaveCheckpoint(const fs::path& ckpt, Learner& learner, const Json& training,
                    const RunState& st, double seconds) {
  SaveModel(ckpt, learner.model, training, Json::object(), true);
  const fs::path opt_tmp = ckpt / "optimizer.pt.tmp";
  torch::save(learner.adam, opt_tmp.string());
  fs::rename(opt_tmp, ckpt / "optimizer.pt");
  WriteJsonFile(ckpt / "state.json", RunStateToJson(st, seconds, learner.sampler.State()), true);
}

// Continues a stopped run: the learner as `ckpt` holds it, and its run state.
RunState LoadCheckpoint(const fs::path& ckpt, const torch::Device& device, Learner* learner) {
  LoadedModel loaded = LoadModel(ckpt, device);
  {
    torch::NoGradGuard no_grad;
    const auto src = loaded.model->named_parameters();
    for (auto& p : learner->model->named_parameters()) p.value().copy_(src[p.key()]);
    const auto src_b = loaded.model->named_buffers();
    for (auto& b : learner->model->named_buffers()) b.value().copy_(src_b[b.key()]);
  }
  learner->model->set_normalization(loaded.info.normalization);
  torch::load(learner->adam, (ckpt / "optimizer.pt").string());
  std::string sampler;
  RunState st = RunStateFromJson(ckpt / "state.json", &sampler);
  learner->sampler.SetState(sampler);
  SetLearningRate(learner->adam, st.learning_rate);
  return st;
}

// ---------------------------------------------------------------------------------------------
// The steps

UNetInput ToInput(const CropBatch& b, const torch::Device& device) {
  UNetInput in;
  in.color = b.color;
  in.depth_m = b.depth_m;
  in.mask = b.mask;
  std::vector<torch::Tensor> grids, sources;
  bool any_flipped = false;
  for (size_t k = 0; k < b.y0.size(); ++k) {
    grids.push_back(MeshGrid(b.depth_m.size(2), b.depth_m.size(3), b.frame_height[k],
                             b.frame_width[k], b.y0[k], b.x0[k]));
    // A mirrored crop's pixels came from the mirrored positions (the depth correction's
    // field must be mirrored with them; the XY channels keep the region's position).
    const bool flipped = k < b.flipped.size() && b.flipped[k];
    any_flipped = any_flipped || flipped;
    sources.push_back(flipped ? grids.back().flip({3}) : grids.back());
  }
  in.xy = torch::cat(grids, 0);
  if (any_flipped) in.source_xy = torch::cat(sources, 0);
  return in.To(device);
}

// Sets the rate of the step about to run under the warm-up's ramp or the cosine (plateau:
// the rate stays as it stands). A function of the step, so a resumed run continues it
// exactly.
void ApplySchedule(const TrainOptions& o, int step, double* rate, torch::optim::Adam* adam) {
  const bool cosine = o.lr_schedule == "cosine";
  const bool warming = step < o.warmup_steps;
  if (!cosine && !warming) return;
  double r = *rate;
  if (cosine) {
    // Half a cosine over the run.
    const double phase = M_PI * static_cast<double>(step) / static_cast<double>(o.steps);
    r = o.min_learning_rate +
        (o.learning_rate - o.min_learning_rate) * 0.5 * (1.0 + std::cos(phase));
  }
  if (warming) r = o.learning_rate * (step + 1) / static_cast<double>(o.warmup_steps);
  *rate = r;
  SetLearningRate(*adam, r);
}

// One optimiser step on the next batch of crops; returns its masked L1 loss (metres).
// Distributed: this rank's slice of the global batch, the loss normalised by the global
// count of loss pixels and the gradients summed over the ranks, which is the single
// process's step on the whole batch (to float rounding).
double TrainStep(Learner* learner, const torch::Device& device, ProcessGroup* group) {
  if (group == nullptr) {
    const CropBatch batch = learner->sampler.Next();
    const UNetInput in = ToInput(batch, device);
    learner->adam.zero_grad();
    const torch::Tensor pred = learner->model->forward(in);
    const torch::Tensor loss = MaskedL1Loss(pred, batch.target_m.to(device), in.mask);
    loss.backward();
    learner->adam.step();
    return loss.item<double>();
  }
  const int per_rank = learner->sampler_batch / group->size();
  const CropBatch batch =
      learner->sampler.NextSlice(group->rank() * per_rank, (group->rank() + 1) * per_rank);
  const UNetInput in = ToInput(batch, device);
  learner->adam.zero_grad();
  const torch::Tensor pred = learner->model->forward(in);
  const torch::Tensor target = batch.target_m.to(device);
  const torch::Tensor valid = LossMask(target, in.mask);
  const torch::Tensor sum = (pred.masked_select(valid) - target.masked_select(valid)).abs().sum();
  std::vector<torch::Tensor> stats{
      torch::stack({sum.detach().to(torch::kFloat64), valid.sum().to(torch::kFloat64)})
          .to(torch::kCPU)};
  group->AllReduceSum(stats);
  const double count = stats[0][1].item<double>();
  learner->reducer->Arm();
  (sum / std::max(1.0, count)).backward();
  learner->reducer->Finish();
  learner->adam.step();
  return count > 0 ? stats[0][0].item<double>() / count : 0.0;
}

struct Validation {
  double rmse_mm = 0, mae_mm = 0;
};

// The sums behind the validation figures: per-frame RMSE (metres) over the frames that have
// loss pixels, and MAE (metres) over the same frames.
struct ValidationSums {
  double rmse_sum_m = 0, rmse_frames = 0, mae_sum_m = 0, mae_frames = 0;
  Validation Figures() const {
    Validation v;
    v.rmse_mm = rmse_frames > 0 ? rmse_sum_m / rmse_frames * 1e3 : 0.0;
    v.mae_mm = mae_frames > 0 ? 1e3 * mae_sum_m / mae_frames : 0.0;
    return v;
  }
};

// Per-frame RMSE (metrics/depth_error.h, the evaluation's definition) and MAE over the same
// pixels, on whole validation frames.
ValidationSums ValidateSums(UNet& model, const SampleStore& val, const std::vector<size_t>& frames,
                            const torch::Device& device) {
  ValidationSums sums;
  for (size_t i : frames) {
    const SampleTensors s = val.Get(i);
    const UNetInput in = WholeFrameInput(s);
    const cv::Mat pred = DepthTensorToMat(PredictDepth(model, in.To(device), false));
    const cv::Mat target = DepthTensorToMat(s.target_m.unsqueeze(0));
    const cv::Mat mask = DepthTensorToMat(in.mask) > 0.5f;
    size_t n = 0;
    const std::optional<double> rmse = FrameRmseM(pred, target, mask, &n);
    if (rmse) {
      sums.rmse_sum_m += *rmse;
      sums.rmse_frames += 1;
    }
    if (n > 0) {
      cv::Mat err;
      cv::absdiff(pred, target, err);
      const cv::Mat p = (target > 0.0f) & mask & (pred > 0.0f);
      sums.mae_sum_m += cv::mean(err, p)[0];
      sums.mae_frames += 1;
    }
  }
  return sums;
}

// The figures over `frames`; distributed, each rank validates every size-th frame from its
// rank and the sums are reduced: the figures a single process gets over all of them.
Validation Validate(UNet& model, const SampleStore& val, const std::vector<size_t>& frames,
                    const torch::Device& device, ProcessGroup* group) {
  if (group == nullptr) return ValidateSums(model, val, frames, device).Figures();
  group->BroadcastModule(*model, true);  // rank 0's BatchNorm statistics, as it saves them
  std::vector<size_t> mine;
  for (size_t k = static_cast<size_t>(group->rank()); k < frames.size();
       k += static_cast<size_t>(group->size())) {
    mine.push_back(frames[k]);
  }
  const ValidationSums local = ValidateSums(model, val, mine, device);
  const std::vector<double> a =
      group->SumOverRanks({local.rmse_sum_m, local.rmse_frames, local.mae_sum_m, local.mae_frames});
  return ValidationSums{a[0], a[1], a[2], a[3]}.Figures();
}

// What the steps read and where they write, fixed for the run.
struct RunContext {
  const TrainOptions& options;
  torch::Device device;
  const SampleStore& val_store;
  std::vector<size_t> val_frames;
  fs::path folder;                // the run folder: the best model and the log so far
  fs::path ckpt;                  // its checkpoint
  Json training;                  // model.json's training section
  ProcessGroup* group = nullptr;  // a data-parallel run's; rank 0 alone writes
  bool root() const { return group == nullptr || group->rank() == 0; }
};

// The end of an epoch: validation, the log, the best model saved when it improved,
// otherwise the plateau rule (not under the cosine or during the warm-up).
void EndEpoch(const RunContext& run, Learner* learner, RunState* st) {
  const TrainOptions& o = run.options;
  EpochLog e = NextEpochLog(st->log, st->step, st->loss, st->learning_rate);
  const Validation v = run.val_frames.empty() ? Validation{e.train_l1_m * 1e3, e.train_l1_m * 1e3}
                                              : Validate(learner->model, run.val_store,
                                                         run.val_frames, run.device, run.group);
  e.val_rmse_mm = v.rmse_mm;
  e.val_mae_mm = v.mae_mm;
  st->log.push_back(e);
  st->loss = EpochLoss{};
  spdlog::info(
      "epoch {} (step {}): train L1 {:.2f} mm, validation RMSE {:.2f} mm, MAE {:.2f} mm, lr "
      "{:.2g}",
      e.epoch, e.step, e.train_l1_m * 1e3, e.val_rmse_mm, e.val_mae_mm, e.learning_rate);
  if (IsImprovement(v.rmse_mm, st->best_val)) {
    st->best_val = v.rmse_mm;
    st->best_mae = v.mae_mm;
    st->best_epoch = e.epoch;
    st->bad_epochs = 0;
    if (run.root())
      SaveModel(run.folder, learner->model, run.training,
                {{"val_rmse_mm", v.rmse_mm},
                 {"val_mae_mm", v.mae_mm},
                 {"epoch", e.epoch},
                 {"step", e.step}},
                true);
  } else if (o.lr_schedule == "cosine" || st->step < o.warmup_steps) {
    ++st->bad_epochs;  // no reductions under the cosine or during the warm-up
  } else if (PlateauRule{o.plateau_factor, o.plateau_patience, o.min_learning_rate}.Update(
                 false, &st->bad_epochs, &st->learning_rate)) {
    SetLearningRate(learner->adam, st->learning_rate);
  }
  if (run.root()) {
    WriteFileAtomic(run.folder / kTrainingLogName, TrainingLogCsv(st->log), true, false);
  }
}

// Runs the steps from st->step to the last (or to the first epoch end past the time
// limit), checkpointing on the way. Returns false when options.stop_after_step stopped it
// (as a kill would: the run folder stays for --resume).
bool RunSteps(const RunContext& run, const RunClock& clock, Learner* learner, RunState* st) {
  const TrainOptions& o = run.options;
  ProgressBar bar("train", static_cast<size_t>(o.steps), "steps");
  if (o.time_limit_s > 0) bar.SetTimeLimit(std::max(1.0, o.time_limit_s - st->seconds));
  if (st->step > 0) bar.Advance(static_cast<size_t>(st->step));
  while (st->step < o.steps) {
    ApplySchedule(o, st->step, &st->learning_rate, &learner->adam);
    st->loss.Add(TrainStep(learner, run.device, run.group));
    ++st->step;
    bar.Advance();
    bool stop_now = false;
    if (st->step % o.steps_per_epoch == 0 || st->step == o.steps) {
      EndEpoch(run, learner, st);
      stop_now = o.time_limit_s > 0 && clock.Elapsed() > o.time_limit_s;
      // Every rank stops at the same epoch end: rank clocks differ.
      if (run.group != nullptr) stop_now = run.group->Max(stop_now ? 1.0 : 0.0) > 0.5;
    }
    if (run.root() && (st->step % o.checkpoint_every == 0 || st->step == o.steps || stop_now)) {
      SaveCheckpoint(run.ckpt, *learner, run.training, *st, clock.Elapsed());
    }
    if (o.stop_after_step && o.stop_after_step(st->step)) return false;
    if (stop_now) break;
  }
  return true;
}

// ---------------------------------------------------------------------------------------------
// The finished model folder

// The metrics of model.json: the best validation, the run's length and speed, and the
// warning when it did not learn (also logged).
Json FinalMetrics(const RunState& st, double seconds, double samples_per_s,
                  const std::string& warning) {
  Json metrics = {
      {"val_rmse_mm", st.best_val},    {"val_mae_mm", st.best_mae}, {"best_epoch", st.best_epoch},
      {"epochs", st.log.size()},       {"steps", st.step},          {"train_seconds", seconds},
      {"samples_per_s", samples_per_s}};
  if (!warning.empty()) {
    spdlog::warn("train: {}", warning);
    metrics["warning"] = warning;
  }
  return metrics;
}

// The best model with its metrics, the log and the loss curve; the checkpoint removed;
// the folder moved to its final name.
void FinishModelFolder(const RunContext& run, const RunState& st, const Json& metrics,
                       ResumableDirectory* folder) {
  LoadedModel best = LoadModel(run.folder, torch::kCPU);
  SaveModel(run.folder, best.model, run.training, metrics, true);
  WriteFileAtomic(run.folder / kTrainingLogName, TrainingLogCsv(st.log), true, false);
  WriteImage(run.folder / "loss.png", PlotTrainingCurves(st.log, "UNet training"), true);
  fs::remove_all(run.ckpt);
  folder->Commit();
}

}  // namespace

TrainReport TrainUNet(const fs::path& dataset_dir, const fs::path& out, const TrainOptions& o) {
  o.Check();
  const bool root = o.distributed.rank == 0;
  if (root) CheckOutputPathFree(out, o.force);
  const torch::Device device = TrainingDevice(o.device);
  const RunSamples samples = ReadRunSamples(dataset_dir, o);
  // Every rank joins before rank 0 claims the run folder, so a refusal there (a run to
  // resume or replace) ends the others at once, by the closed connection.
  const std::unique_ptr<ProcessGroup> group = ProcessGroup::Join(o.distributed, device);
  std::unique_ptr<ResumableDirectory> folder;
  if (root) folder = OpenRunFolder(dataset_dir, out, o);
  // The other ranks read rank 0's checkpoint from the shared filesystem to resume.
  const fs::path run_folder = root ? folder->path() : ResumableDirectory::PartialPath(out);
  const fs::path ckpt = run_folder / "checkpoint";
  if (root) fs::create_directories(ckpt);

  torch::manual_seed(o.seed);
  const SampleStore train_store(dataset_dir, &samples.manifest, samples.train, o.cache_bytes);
  const SampleStore val_store(dataset_dir, &samples.manifest, samples.val, o.cache_bytes / 8);
  const std::vector<size_t> val_frames = SpreadValidationFrames(val_store.size(), o.val_frames);
  Learner learner(o, &train_store, device);
  // A run resumed before its first checkpoint starts from step 0, as a fresh one would.
  RunState st;
  st.learning_rate = o.learning_rate;
  bool resume = root && folder->resumed() && fs::is_regular_file(ckpt / "state.json");
  if (group != nullptr) resume = group->Max(resume ? 1.0 : 0.0) > 0.5;
  if (resume) st = LoadCheckpoint(ckpt, device, &learner);
  // Every rank starts from rank 0's weights.
  if (group != nullptr) {
    group->BroadcastModule(*learner.model);
    learner.reducer = std::make_unique<GradientReducer>(group.get(), *learner.model);
  }
  RunContext run{
      o, device, val_store, val_frames, run_folder, ckpt, TrainingRecord(dataset_dir, samples, o)};
  run.group = group.get();
  if (group != nullptr) run.training["distributed"] = o.distributed.ToJson();
  if (!learner.depth_correction.is_null()) {
    run.training["depth_correction"] = learner.depth_correction;
  }

  TrainReport report;
  report.train_samples = samples.train.size();
  report.val_samples = samples.val.size();
  report.cached_samples = train_store.cached();
  const RunClock clock{st.seconds};
  const int first_step = st.step;
  const bool complete = RunSteps(run, clock, &learner, &st);
  report.steps = st.step;
  report.seconds = clock.Elapsed();
  report.world_size = o.distributed.world_size;
  if (group != nullptr) report.collective_s = group->collective_seconds();
  if (!complete) return report;

  const double rate = (st.step - first_step) * o.batch / std::max(1e-9, clock.ThisRun());
  report.warning = NotLearningWarning(st.log, st.best_val);
  if (root) {
    FinishModelFolder(run, st, FinalMetrics(st, report.seconds, rate, report.warning),
                      folder.get());
  }
  // The run ends for every rank when rank 0 has written the model (a stack's next member
  // then starts from a finished one).
  if (group != nullptr) group->Barrier();
  report.complete = true;
  report.samples_per_s = rate;
  report.best_val_rmse_mm = st.best_val;
  report.best_val_mae_mm = st.best_mae;
  report.best_epoch = st.best_epoch;
  report.log = st.log;
  return report;
}

}  // namespace pairdepth
