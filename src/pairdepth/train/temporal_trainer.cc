#include "pairdepth/train/temporal_trainer.h"

#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <functional>
#include <map>
#include <memory>
#include <random>

#include "pairdepth/dataset/torch_dataset.h"
#include "pairdepth/io/image_io.h"
#include "pairdepth/metrics/depth_error.h"
#include "pairdepth/nn/losses.h"
#include "pairdepth/nn/model_io.h"
#include "pairdepth/train/process_group.h"
#include "pairdepth/train/trainer.h"
#include "pairdepth/train/training_core.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/logging.h"
#include "pairdepth/util/progress.h"

namespace pairdepth {

namespace fs = std::filesystem;

void TemporalTrainOptions::Check() const {
  architecture.Check();
  if (window < 1 || window > 64) THROW_INPUT_ERROR << "--window " << window << ": need 1..64";
  if (chain < 1 || chain > 100000) THROW_INPUT_ERROR << "--l-chain " << chain << ": need 1..100000";
  if (!(max_step_gap_s >= 0.0)) THROW_INPUT_ERROR << "--max-step-gap-ms: need >= 0";
  if (!(max_pair_gap_s > 0.0)) THROW_INPUT_ERROR << "--finetune-max-gap-ms: need > 0";
  CheckSampling();
  distributed.Check();
  if (batch % distributed.world_size != 0) {
    THROW_INPUT_ERROR << "--l-batch " << batch << ": the global batch must split evenly over the "
                      << distributed.world_size << " ranks (WORLD_SIZE)";
  }
  if (steps < 0 || (steps == 0 && init.empty())) {
    THROW_INPUT_ERROR << "--l-steps: need >= 1 (0 only when fine-tuning: no fine-tuning)";
  }
  CheckLoop();
}

Json TemporalTrainOptions::ToJson() const {
  Json j = {{"architecture", TemporalUNetOptionsToJson(architecture)},
            {"window", window},
            {"max_step_gap_s", max_step_gap_s},
            {"max_pair_gap_s", std::isfinite(max_pair_gap_s) ? Json(max_pair_gap_s) : Json()},
            {"init", init.empty() ? "" : fs::absolute(init).lexically_normal().string()}};
  AddToJson(&j);
  // Written only when not 1, so a stack trained before the option existed is still "made
  // with the same options" and its stages are skipped on a rerun.
  if (chain != 1) j["chain"] = chain;
  return j;
}

std::vector<TemporalWindow> MakeTemporalWindows(const std::vector<const DatasetSample*>& samples,
                                                int length, double max_step_gap_s,
                                                double max_pair_gap_s) {
  THROW_CHECK_GT(length, 0);
  std::vector<TemporalWindow> windows;
  size_t chain_start = 0;  // first sample of the current unbroken chain
  for (size_t i = 0; i < samples.size(); ++i) {
    if (i > 0) {
      const DatasetSample& a = *samples[i - 1];
      const DatasetSample& b = *samples[i];
      const double step = b.lq_timestamp_s - a.lq_timestamp_s;
      if (a.sequence != b.sequence || !(step > 0.0) || step > max_step_gap_s) chain_start = i;
    }
    if (i + 1 < chain_start + static_cast<size_t>(length)) continue;
    TemporalWindow w;
    bool any = false;
    for (size_t k = i + 1 - static_cast<size_t>(length); k <= i; ++k) {
      w.samples.push_back(k);
      const bool scored = std::abs(samples[k]->dt_s) <= max_pair_gap_s;
      w.scored.push_back(scored);
      any = any || scored;
    }
    if (any) windows.push_back(std::move(w));
  }
  return windows;
}

double MedianSampleInterval(const std::vector<const DatasetSample*>& samples) {
  std::vector<double> steps;
  for (size_t i = 1; i < samples.size(); ++i) {
    if (samples[i]->sequence != samples[i - 1]->sequence) continue;
    const double step = samples[i]->lq_timestamp_s - samples[i - 1]->lq_timestamp_s;
    if (step > 0.0) steps.push_back(step);
  }
  if (steps.empty()) return 0.0;
  std::nth_element(steps.begin(), steps.begin() + steps.size() / 2, steps.end());
  return steps[steps.size() / 2];
}

TemporalStreams::TemporalStreams(const std::vector<const DatasetSample*>& samples,
                                 const std::vector<TemporalWindow>& windows, int rows, int chain,
                                 double max_step_gap_s, double max_pair_gap_s)
    : windows_(windows), chain_(chain), rows_(static_cast<size_t>(std::max(0, rows))) {
  THROW_CHECK(!windows.empty());
  THROW_CHECK_GT(chain, 0);
  const size_t n = samples.size();
  continues_.assign(n, false);
  scored_.assign(n, false);
  for (size_t i = 0; i < n; ++i) {
    scored_[i] = std::abs(samples[i]->dt_s) <= max_pair_gap_s;
    if (i + 1 < n) {
      const DatasetSample& a = *samples[i];
      const DatasetSample& b = *samples[i + 1];
      const double step = b.lq_timestamp_s - a.lq_timestamp_s;
      continues_[i] = a.sequence == b.sequence && step > 0.0 && step <= max_step_gap_s;
    }
  }
}

bool TemporalStreams::Continues(size_t p) const {
  const size_t length = window_length();
  if (p == 0 || p + length > continues_.size()) return false;
  for (size_t k = p - 1; k + 1 < p + length; ++k) {
    if (!continues_[k]) return false;
  }
  return true;
}

TemporalStreams::Step TemporalStreams::Next(size_t row,
                                            const std::function<uint64_t(uint64_t)>& draw) {
  THROW_CHECK_LT(row, rows_.size());
  Row& r = rows_[row];
  Step out;
  out.restarted = r.left <= 0 || !Continues(r.next);
  if (out.restarted) {
    const uint64_t pick = draw(windows_.size());
    THROW_CHECK_LT(pick, windows_.size());
    out.window = windows_[pick];
    r.left = chain_;
  } else {
    for (size_t k = 0; k < window_length(); ++k) {
      out.window.samples.push_back(r.next + k);
      out.window.scored.push_back(scored_[r.next + k]);
    }
  }
  r.next = out.window.samples.back() + 1;
  --r.left;
  return out;
}

namespace {

// The windows' frames for one batch: per step, [B,...] tensors of the same crop.
struct WindowBatch {
  std::vector<TemporalInput> steps;
  std::vector<torch::Tensor> targets;  // [B,1,c,c]
  std::vector<torch::Tensor> scored;   // [B,1,1,1] 0/1 per step
};

// A training step's batch: the next window of every row of TemporalStreams, each row with
// the crop it drew when its stream began. Rows `first_row` .. first_row + rows - 1 of the
// global batch (a rank's share); each row draws from its own generator, seeded by `seed`
// and its global index, so a row's windows and crops do not depend on how the batch is
// split over ranks.
class WindowSampler {
 public:
  WindowSampler(const SampleStore* store, const std::vector<const DatasetSample*>* samples,
                const std::vector<TemporalWindow>* windows, const TemporalTrainOptions& o,
                uint64_t seed, int first_row, int rows)
      : store_(store),
        streams_(*samples, *windows, rows, o.chain, o.max_step_gap_s, o.max_pair_gap_s),
        o_(o),
        rows_(static_cast<size_t>(rows)) {
    for (int b = 0; b < rows; ++b) {
      // SplitMix64 of the row's global index: well-separated streams for neighbouring rows.
      uint64_t z = seed + 0x9e3779b97f4a7c15ull * static_cast<uint64_t>(first_row + b + 1);
      z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
      z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
      rows_[static_cast<size_t>(b)].rng.seed(z ^ (z >> 31));
    }
  }

  // The next window of every row; restarted[b]: row b began a new stream (its state must
  // start from zeros).
  WindowBatch Next(const torch::Device& device, std::vector<bool>* restarted) {
    const size_t length = streams_.window_length();
    std::vector<std::vector<torch::Tensor>> color(length), depth(length), mask(length),
        first(length), target(length), xy(length), source_xy(length), scored(length);
    restarted->assign(rows_.size(), false);
    for (size_t b = 0; b < rows_.size(); ++b) {
      Row& row = rows_[b];
      const TemporalStreams::Step next =
          streams_.Next(b, [&row](uint64_t n) { return Uniform(row.rng, n); });
      const bool restart = next.restarted;
      const std::vector<size_t>& positions = next.window.samples;
      const std::vector<bool>& scored_steps = next.window.scored;
      (*restarted)[b] = restart;
      std::vector<SampleTensors> s;
      for (size_t k : positions) s.push_back(store_->Get(k));
      const int64_t h = s[0].depth_m.size(1), wd = s[0].depth_m.size(2);
      const int64_t ch = std::min<int64_t>(o_.crop, h), cw = std::min<int64_t>(o_.crop, wd);
      if (restart) DrawCrop(s, scored_steps, ch, cw, &row);
      auto crop = [&](const torch::Tensor& t) {
        torch::Tensor c = t.slice(1, row.y0, row.y0 + ch).slice(2, row.x0, row.x0 + cw);
        return row.flip ? c.flip({2}) : c;
      };
      const torch::Tensor grid = MeshGrid(ch, cw, h, wd, row.y0, row.x0).squeeze(0);
      for (size_t t = 0; t < length; ++t) {
        THROW_CHECK_MSG(s[t].first_level_m.defined(), "sample without a first-level prediction");
        color[t].push_back(crop(s[t].color).to(torch::kFloat32).div(255.0));
        depth[t].push_back(crop(s[t].depth_m));
        mask[t].push_back(crop(s[t].mask).to(torch::kFloat32));
        first[t].push_back(crop(s[t].first_level_m));
        target[t].push_back(crop(s[t].target_m));
        xy[t].push_back(grid);
        // Where a mirrored crop's pixels came from (the depth correction's field).
        source_xy[t].push_back(row.flip ? grid.flip({2}) : grid);
        scored[t].push_back(torch::full({1, 1, 1}, scored_steps[t] ? 1.0f : 0.0f));
      }
    }
    WindowBatch batch;
    for (size_t t = 0; t < length; ++t) {
      TemporalInput in;
      in.frame.color = torch::stack(color[t]);
      in.frame.depth_m = torch::stack(depth[t]);
      in.frame.mask = torch::stack(mask[t]);
      in.frame.xy = torch::stack(xy[t]);
      in.frame.source_xy = torch::stack(source_xy[t]);
      in.first_level_m = torch::stack(first[t]);
      batch.steps.push_back(in.To(device));
      batch.targets.push_back(torch::stack(target[t]).to(device));
      batch.scored.push_back(torch::stack(scored[t]).to(device));
    }
    return batch;
  }

 private:
  struct Row {
    std::mt19937_64 rng;  // the row's own draws
    // The row's crop, kept while its stream lasts.
    int64_t y0 = 0, x0 = 0;
    bool flip = false;
  };

  // A new stream's ch × cw crop of the window `s`: uniform, or with probability
  // focus_share centred on a pixel the loss sees in its last scored step; flipped with
  // probability 1/2 when flips are on.
  void DrawCrop(const std::vector<SampleTensors>& s, const std::vector<bool>& scored_steps,
                int64_t ch, int64_t cw, Row* out) {
    const int64_t h = s[0].depth_m.size(1), wd = s[0].depth_m.size(2);
    Row& row = *out;
    std::mt19937_64& rng = row.rng;
    row.y0 = static_cast<int64_t>(Uniform(rng, h - ch + 1));
    row.x0 = static_cast<int64_t>(Uniform(rng, wd - cw + 1));
    if (Unit(rng) < o_.focus_share) {
      size_t last = 0;
      for (size_t k = 0; k < scored_steps.size(); ++k) {
        if (scored_steps[k]) last = k;
      }
      const torch::Tensor seen =
          (s[last].target_m.gt(0) & s[last].mask.gt(0)).reshape({-1}).nonzero();
      if (seen.size(0) > 0) {
        const int64_t p = seen[static_cast<int64_t>(Uniform(rng, seen.size(0)))].item<int64_t>();
        row.y0 = std::clamp<int64_t>(p / wd - ch / 2, 0, h - ch);
        row.x0 = std::clamp<int64_t>(p % wd - cw / 2, 0, wd - cw);
      }
    }
    const bool heads = Unit(rng) < 0.5;  // drawn with flips off too: the same windows
    row.flip = o_.flip && heads;
  }
  static uint64_t Uniform(std::mt19937_64& rng, uint64_t n) { return n <= 1 ? 0 : rng() % n; }
  static double Unit(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }
  const SampleStore* store_;
  TemporalStreams streams_;
  TemporalTrainOptions o_;
  std::vector<Row> rows_;
};

struct Validation {
  double rmse_mm = 0, first_level_rmse_mm = 0;
};

// Streams the validation frames through L as inference does (a fresh state at every
// break), scoring every frame: L's and the first level's mean per-frame RMSE. Distributed,
// each rank streams every size-th stream (a run from one start to the next) from its rank
// and the sums are reduced: the figures one process gets over all of them.
Validation Validate(TemporalUNet& model, const SampleStore& val, const std::vector<bool>& starts,
                    const torch::Device& device, ProcessGroup* group) {
  // Per-frame RMSE sums and counts: L's, then the first level's.
  double sums[4] = {0, 0, 0, 0};
  const bool was_training = model->is_training();
  if (group != nullptr) group->BroadcastModule(*model, true);  // rank 0's BatchNorm statistics
  model->eval();
  {
    c10::InferenceMode inference;
    TemporalState state;
    const size_t ranks = group == nullptr ? 1 : static_cast<size_t>(group->size());
    const size_t rank = group == nullptr ? 0 : static_cast<size_t>(group->rank());
    size_t stream = 0;
    for (size_t i = 0; i < val.size(); ++i) {
      if (starts[i]) {
        if (i > 0) ++stream;
        state.Reset();
      }
      if (stream % ranks != rank) continue;
      const SampleTensors s = val.Get(i);
      TemporalInput in;
      in.frame = WholeFrameInput(s);
      in.first_level_m = s.first_level_m.unsqueeze(0);
      const cv::Mat pred = DepthTensorToMat(model->forward(in.To(device), &state));
      const cv::Mat target = DepthTensorToMat(s.target_m.unsqueeze(0));
      const cv::Mat mask = DepthTensorToMat(in.frame.mask) > 0.5f;
      const cv::Mat first = DepthTensorToMat(s.first_level_m.unsqueeze(0));
      size_t n = 0;
      if (const std::optional<double> l = FrameRmseM(pred, target, mask, &n)) {
        sums[0] += *l;
        sums[1] += 1;
      }
      if (const std::optional<double> u = FrameRmseM(first, target, mask, &n)) {
        sums[2] += *u;
        sums[3] += 1;
      }
    }
  }
  if (was_training) model->train();
  if (group != nullptr) {
    const std::vector<double> all = group->SumOverRanks({sums[0], sums[1], sums[2], sums[3]});
    std::copy(all.begin(), all.end(), sums);
  }
  return {sums[1] > 0 ? sums[0] / sums[1] * 1e3 : 0.0, sums[3] > 0 ? sums[2] / sums[3] * 1e3 : 0.0};
}

// ---------------------------------------------------------------------------------------------
// The samples and windows

// Warns when the dataset keeps one LQ frame in several (its build's --frame-stride): L would
// learn from frames further apart than it is fed. Not when fine-tuning (the warning was
// given when its init was trained).
void WarnOfFrameStride(const DatasetManifest& manifest, const std::string& manifest_file,
                       const TemporalTrainOptions& o) {
  const int stride = manifest.options.is_object() && manifest.options.contains("frame_stride") &&
                             manifest.options.at("frame_stride").is_number_integer()
                         ? manifest.options.at("frame_stride").get<int>()
                         : 1;
  if (stride > 1 && o.init.empty()) {
    // Measured (docs/training.md): an L trained on every second frame and run on every
    // frame reaches 0.868 x U where one trained on every frame reaches 0.811 x.
    spdlog::warn(
        "{}: the dataset keeps one LQ frame in {} (--frame-stride {}), so L learns from "
        "frames {} times further apart than `denoise --temporal` feeds it; build the dataset "
        "with --frame-stride 1 for the temporal model",
        manifest_file, stride, stride, stride);
  }
}

// L's samples: the P1+P2 ones, per sequence in time order, the first to train; of each
// held-out end the first (val_frames / sequences, at least one), streamed in order, to
// validate, val_starts[k] marking a sequence's first.
struct TemporalSamples {
  std::vector<const DatasetSample*> train, val;
  std::vector<bool> val_starts;
};

// InputError naming manifest.json when a sample has no first-level prediction.
TemporalSamples SplitTemporalSamples(const DatasetManifest& manifest,
                                     const std::string& manifest_file,
                                     const TemporalTrainOptions& o) {
  std::map<std::string, std::vector<const DatasetSample*>> by_sequence;
  for (const DatasetSample* s : manifest.SamplesIn({Fold::kP1, Fold::kP2})) {
    if (s->first_level_depth.empty()) {
      THROW_INPUT_ERROR << manifest_file << ": sample " << s->sequence << " #" << s->lq_index
                        << " has no first-level prediction; run pairdepth train --stage predict";
    }
    by_sequence[s->sequence].push_back(s);
  }
  TemporalSamples samples;
  const size_t sequences = std::max<size_t>(1, by_sequence.size());
  const size_t val_per_sequence =
      o.val_frames == 0 ? 0 : std::max<size_t>(1, static_cast<size_t>(o.val_frames) / sequences);
  for (const SequenceSplit& split : SplitSequences(manifest, by_sequence, o.val_share)) {
    samples.train.insert(samples.train.end(), split.train.begin(), split.train.end());
    const size_t take = std::min(split.held.size(), val_per_sequence);
    for (size_t k = 0; k < take; ++k) {
      samples.val.push_back(split.held[k]);
      samples.val_starts.push_back(k == 0);
    }
  }
  return samples;
}

// A validation stream also starts afresh after a gap longer than `max_step_gap_s`.
void MarkValidationBreaks(double max_step_gap_s, TemporalSamples* samples) {
  const std::vector<const DatasetSample*>& val = samples->val;
  for (size_t i = 1; i < val.size(); ++i) {
    if (val[i]->lq_timestamp_s - val[i - 1]->lq_timestamp_s > max_step_gap_s) {
      samples->val_starts[i] = true;
    }
  }
}

[[noreturn]] void ThrowNoWindows(const std::string& manifest_file, const TemporalTrainOptions& o) {
  THROW_INPUT_ERROR << manifest_file << ": no window of " << o.window
                    << " consecutive training samples (at most " << o.max_step_gap_s * 1e3
                    << " ms apart"
                    << (std::isfinite(o.max_pair_gap_s)
                            ? ", with a pair within " + std::to_string(o.max_pair_gap_s * 1e3) +
                                  " ms"
                            : std::string())
                    << ") in P1+P2";
  std::abort();  // not reached: THROW_INPUT_ERROR throws
}

// The run folder: "<out>.partial", started over every time (the stage restarts whole).
ResumableDirectoryOptions RestartFolder(bool force) {
  ResumableDirectoryOptions folder;
  folder.policy = ResumePolicy::kRestart;
  folder.force = force;
  return folder;
}

// Fine-tuning with nothing to learn from (no steps asked for, or no window with a pair
// close enough in time: two sensors whose frames keep the same phase can have none within
// 5 ms): `out` is the init model as it is, its training section saying why.
TemporalTrainReport KeepInitModel(const fs::path& out, const std::string& manifest_file,
                                  const TemporalTrainOptions& options,
                                  const TemporalTrainOptions& o) {
  if (o.steps > 0) {
    spdlog::warn(
        "{}: no window of {} training samples has a pair within {:.1f} ms; {} is "
        "kept as it is (no fine-tuning)",
        manifest_file, o.window, o.max_pair_gap_s * 1e3, o.init.string());
  }
  LoadedTemporalModel init = LoadTemporalModel(o.init, torch::kCPU);
  Json training = init.info.training;
  training["options"] = options.ToJson();
  training["resolved_options"] = o.ToJson();
  training["init_fnv1a64"] = init.info.weights_fnv1a64;
  training["finetune_skipped"] = o.steps == 0
                                     ? "no fine-tuning steps asked for"
                                     : "no training window has a pair within max_pair_gap_s";
  ResumableDirectory folder(out, options.ToJson(), RestartFolder(o.force));
  SaveTemporalModel(folder.path(), init.model, training, init.info.metrics, false);
  std::error_code ec;
  for (const char* extra : {kTrainingLogName, "loss.png"}) {
    if (fs::exists(o.init / extra, ec)) fs::copy_file(o.init / extra, folder.path() / extra);
  }
  folder.Commit();
  TemporalTrainReport report;
  report.best_val_rmse_mm = init.info.metrics.value("val_rmse_mm", 0.0);
  report.first_level_val_rmse_mm = init.info.metrics.value("first_level_val_rmse_mm", 0.0);
  return report;
}

// ---------------------------------------------------------------------------------------------
// The learner and the steps

// L at its start: the zero-head identity, or (fine-tuning) the init model's weights, whose
// architecture then replaces o->architecture; with the stack's input normalisation and
// (a fresh L) U's depth correction, on `device`, in training mode. `init_fnv` gets the
// init's weights checksum ("" without).
TemporalUNet TrainableTemporalUNet(const FirstLevelModel& u, const torch::Device& device,
                                   TemporalTrainOptions* o, std::string* init_fnv) {
  const InputNormalization& normalization = u.normalization;
  const cv::Mat& grid = u.depth_correction.inverse_offset_per_m;
  if (!grid.empty()) {
    o->architecture.depth_correction_cols = grid.cols;
    o->architecture.depth_correction_rows = grid.rows;
  }
  TemporalUNet model(o->architecture, normalization);
  if (!grid.empty()) {
    model->set_depth_correction(DepthCorrectionTensor(grid));
  }
  init_fnv->clear();
  if (!o->init.empty()) {
    LoadedTemporalModel init = LoadTemporalModel(o->init, torch::kCPU);
    model = init.model;
    o->architecture = init.info.architecture;
    *init_fnv = init.info.weights_fnv1a64;
    model->set_normalization(normalization);
  }
  model->to(device);
  model->train();
  return model;
}

// One optimiser step on the next windows of every stream, carrying each row's state from
// its last window (`carried`, detached; reset where a row restarted). Returns the mean
// masked L1 over the scored steps, or nothing when no step of the batch is scored (the
// streams moved on, but there is nothing to learn from: fine-tuning). Distributed
// (`reducer` set): this rank's rows; a step counts when any rank's row scores it, each
// step's L1 is normalised by its pixel count over all ranks and the gradients are summed,
// which is the one-process step on the whole batch (to float rounding).
std::optional<double> TemporalTrainStep(const TemporalTrainOptions& o, const torch::Device& device,
                                        TemporalUNet& model, torch::optim::Adam* adam,
                                        WindowSampler* sampler, TemporalState* carried,
                                        ProcessGroup* group, GradientReducer* reducer) {
  std::vector<bool> restarted;
  const WindowBatch batch = sampler->Next(device, &restarted);
  adam->zero_grad();
  TemporalState state = std::move(*carried);
  if (std::all_of(restarted.begin(), restarted.end(), [](bool r) { return r; })) {
    state.Reset();
  } else {
    state.ResetRows(restarted);
  }
  const size_t length = batch.steps.size();
  // Per step: the L1 sum, the loss pixels, the scored rows (this rank's, then reduced).
  std::vector<torch::Tensor> sums(length);
  torch::Tensor stats = torch::zeros({3 * static_cast<int64_t>(length)}, torch::kFloat64);
  for (size_t t = 0; t < length; ++t) {
    const torch::Tensor pred = model->forward(batch.steps[t], &state);
    const torch::Tensor valid =
        LossMask(batch.targets[t], batch.steps[t].frame.mask * batch.scored[t]);
    sums[t] = (pred.masked_select(valid) - batch.targets[t].masked_select(valid)).abs().sum();
    stats[3 * t] = sums[t].detach().to(torch::kFloat64).cpu();
    stats[3 * t + 1] = valid.sum().to(torch::kFloat64).cpu();
    stats[3 * t + 2] = batch.scored[t].sum().to(torch::kFloat64).cpu();
  }
  *carried = o.chain > 1 ? state.Detached() : TemporalState{};
  if (group != nullptr) {
    std::vector<torch::Tensor> one{stats};
    group->AllReduceSum(one);
  }
  const auto st = stats.accessor<double, 1>();
  torch::Tensor loss = torch::zeros({}, torch::TensorOptions().device(device));
  double value = 0;
  int scored_steps = 0;
  for (size_t t = 0; t < length; ++t) {
    if (st[3 * t + 2] == 0.0) continue;
    const double count = std::max(1.0, st[3 * t + 1]);
    loss = loss + sums[t] / count;
    value += st[3 * t] / count;
    ++scored_steps;
  }
  if (scored_steps == 0) return std::nullopt;  // alike on every rank: the reduced counts
  loss = loss / scored_steps;
  if (reducer != nullptr) reducer->Arm();
  loss.backward();
  if (reducer != nullptr) reducer->Finish();
  adam->step();
  return value / scored_steps;
}

// What the steps read and where they write, fixed for the run.
struct TemporalRun {
  const TemporalTrainOptions& options;  // resolved (the step gap, the init's architecture)
  torch::Device device;
  const SampleStore& val_store;
  const std::vector<bool>& val_starts;
  double first_level_val_rmse_mm;  // the first level on the validation frames
  fs::path folder;                 // the run folder: the best model and the log so far
  Json training;                   // model.json's training section
  ProcessGroup* group = nullptr;   // a data-parallel run's; rank 0 alone writes
  GradientReducer* reducer = nullptr;
  bool root() const { return group == nullptr || group->rank() == 0; }
};

// How the steps went: the log, the best validation and its epoch, the steps run.
using TemporalProgress = TrainingProgress;

// The end of an epoch: validation, the log, the best model saved when it improved,
// otherwise the plateau rule.
void EndTemporalEpoch(const TemporalRun& run, TemporalUNet& model, torch::optim::Adam* adam,
                      TemporalProgress* p) {
  const TemporalTrainOptions& o = run.options;
  EpochLog e = NextEpochLog(p->log, p->step, p->loss, p->learning_rate);
  const Validation v = run.val_starts.empty()
                           ? Validation{e.train_l1_m * 1e3, 0}
                           : Validate(model, run.val_store, run.val_starts, run.device, run.group);
  e.val_rmse_mm = v.rmse_mm;
  p->log.push_back(e);
  p->loss = EpochLoss{};
  if (run.root()) {
    spdlog::info(
        "L epoch {} (step {}): train L1 {:.2f} mm, validation RMSE {:.2f} mm "
        "(first level {:.2f} mm), lr {:.2g}",
        e.epoch, e.step, e.train_l1_m * 1e3, e.val_rmse_mm, run.first_level_val_rmse_mm,
        p->learning_rate);
  }
  // Every rank takes the same decisions: the validation figures are the reduced ones.
  if (IsImprovement(v.rmse_mm, p->best_val)) {
    p->best_val = v.rmse_mm;
    p->best_epoch = e.epoch;
    p->bad_epochs = 0;
    if (run.root()) {
      SaveTemporalModel(run.folder, model, run.training,
                        {{"val_rmse_mm", v.rmse_mm},
                         {"first_level_val_rmse_mm", run.first_level_val_rmse_mm},
                         {"epoch", e.epoch},
                         {"step", e.step}},
                        true);
    }
  } else if (PlateauRule{o.plateau_factor, o.plateau_patience, o.min_learning_rate}.Update(
                 false, &p->bad_epochs, &p->learning_rate)) {
    SetLearningRate(*adam, p->learning_rate);
  }
  if (run.root()) {
    WriteFileAtomic(run.folder / kTrainingLogName, TrainingLogCsv(p->log), true, false);
  }
}

// Runs all the steps, or up to the first epoch end past the time limit.
TemporalProgress RunTemporalSteps(const TemporalRun& run, const RunClock& clock,
                                  TemporalUNet& model, torch::optim::Adam* adam,
                                  WindowSampler* sampler) {
  const TemporalTrainOptions& o = run.options;
  TemporalProgress p;
  p.learning_rate = o.learning_rate;
  ProgressBar bar("train L", static_cast<size_t>(o.steps), "steps");
  if (o.time_limit_s > 0) bar.SetTimeLimit(o.time_limit_s);
  TemporalState carried;  // each row's state at the end of its last window, detached
  while (p.step < o.steps) {
    const std::optional<double> loss =
        TemporalTrainStep(o, run.device, model, adam, sampler, &carried, run.group, run.reducer);
    if (!loss) continue;
    p.loss.Add(*loss);
    ++p.step;
    bar.Advance();
    if (p.step % o.steps_per_epoch == 0 || p.step == o.steps) {
      EndTemporalEpoch(run, model, adam, &p);
      bool stop_now = o.time_limit_s > 0 && clock.Elapsed() > o.time_limit_s;
      // Every rank stops at the same epoch end: rank clocks differ.
      if (run.group != nullptr) stop_now = run.group->Max(stop_now ? 1.0 : 0.0) > 0.5;
      if (stop_now) break;
    }
  }
  return p;
}

// The best model with its metrics and the loss curve, moved to its final name.
void FinishTemporalFolder(const TemporalRun& run, const TemporalProgress& p, double seconds,
                          ResumableDirectory* folder) {
  const double first = run.first_level_val_rmse_mm;
  LoadedTemporalModel best = LoadTemporalModel(run.folder, torch::kCPU);
  SaveTemporalModel(run.folder, best.model, run.training,
                    {{"val_rmse_mm", p.best_val},
                     {"first_level_val_rmse_mm", first},
                     {"ratio_to_first_level", first > 0 ? p.best_val / first : 0.0},
                     {"best_epoch", p.best_epoch},
                     {"epochs", p.log.size()},
                     {"steps", p.step},
                     {"train_seconds", seconds}},
                    true);
  WriteImage(run.folder / "loss.png", PlotTrainingCurves(p.log, "temporal model L", first), true);
  folder->Commit();
}

}  // namespace

TemporalTrainReport TrainTemporal(const fs::path& dataset_dir, const fs::path& out,
                                  const FirstLevelModel& u, const TemporalTrainOptions& options) {
  const std::string& u_fnv1a64 = u.weights_fnv1a64;
  TemporalTrainOptions o = options;  // resolved below: the step gap, the init's architecture
  o.Check();
  const bool root = o.distributed.rank == 0;
  if (root) CheckOutputPathFree(out, o.force);
  const torch::Device device = TrainingDevice(o.device);
  const DatasetManifest manifest = ReadManifest(dataset_dir);
  const std::string manifest_file = (dataset_dir / "manifest.json").string();
  if (root) WarnOfFrameStride(manifest, manifest_file, o);
  TemporalSamples samples = SplitTemporalSamples(manifest, manifest_file, o);
  const double interval = MedianSampleInterval(samples.train);
  if (o.max_step_gap_s == 0.0) o.max_step_gap_s = interval > 0 ? 2.5 * interval : 0.1;
  MarkValidationBreaks(o.max_step_gap_s, &samples);
  const std::vector<TemporalWindow> windows =
      MakeTemporalWindows(samples.train, o.window, o.max_step_gap_s, o.max_pair_gap_s);
  if (windows.empty() && o.init.empty()) ThrowNoWindows(manifest_file, o);
  // Every rank joins before rank 0 claims the run folder, so a refusal there ends the
  // others at once, by the closed connection.
  const std::unique_ptr<ProcessGroup> group = ProcessGroup::Join(o.distributed, device);
  if ((windows.empty() || o.steps == 0) && !o.init.empty()) {
    TemporalTrainReport kept;
    if (root) kept = KeepInitModel(out, manifest_file, options, o);
    if (group != nullptr) group->Barrier();
    return kept;
  }
  std::unique_ptr<ResumableDirectory> folder;
  if (root)
    folder = std::make_unique<ResumableDirectory>(out, options.ToJson(), RestartFolder(o.force));

  torch::manual_seed(o.seed);
  const SampleStore train_store(dataset_dir, &manifest, samples.train, o.cache_bytes);
  const SampleStore val_store(dataset_dir, &manifest, samples.val, o.cache_bytes / 8);
  std::string init_fnv;
  TemporalUNet model = TrainableTemporalUNet(u, device, &o, &init_fnv);
  std::unique_ptr<GradientReducer> reducer;
  if (group != nullptr) {
    group->BroadcastModule(*model);  // every rank starts from rank 0's weights
    reducer = std::make_unique<GradientReducer>(group.get(), *model);
  }
  torch::optim::Adam adam(model->parameters(), torch::optim::AdamOptions(o.learning_rate));
  const int rows = o.batch / o.distributed.world_size;
  WindowSampler sampler(&train_store, &samples.train, &windows, o, o.seed ^ 0x6a09e667f3bcc909ull,
                        o.distributed.rank * rows, rows);
  Json training = {{"dataset", fs::absolute(dataset_dir).lexically_normal().string()},
                   {"stack", {{"U_fnv1a64", u_fnv1a64}}},
                   {"first_level", manifest.first_level},
                   {"max_step_gap_s", o.max_step_gap_s},
                   {"median_sample_interval_s", interval},
                   {"init_fnv1a64", init_fnv},
                   {"train_windows", windows.size()},
                   {"val_frames", samples.val.size()},
                   {"options", options.ToJson()},  // as given: the stage's resume key
                   {"resolved_options", o.ToJson()}};
  if (group != nullptr) training["distributed"] = o.distributed.ToJson();

  TemporalTrainReport report;
  report.train_windows = windows.size();
  report.val_frames = samples.val.size();
  const Validation start_val =
      samples.val.empty() ? Validation{}
                          : Validate(model, val_store, samples.val_starts, device, group.get());
  report.first_level_val_rmse_mm = start_val.first_level_rmse_mm;
  if (root) {
    spdlog::info(
        "L: {} training windows of {}, {} validation frames; first level {:.2f} mm, "
        "L at start {:.2f} mm",
        windows.size(), o.window, samples.val.size(), start_val.first_level_rmse_mm,
        start_val.rmse_mm);
  }
  TemporalRun run{o,
                  device,
                  val_store,
                  samples.val_starts,
                  start_val.first_level_rmse_mm,
                  root ? folder->path() : fs::path(),
                  training};
  run.group = group.get();
  run.reducer = reducer.get();
  const RunClock clock;
  const TemporalProgress p = RunTemporalSteps(run, clock, model, &adam, &sampler);
  const double seconds = clock.Elapsed();
  if (root) FinishTemporalFolder(run, p, seconds, folder.get());
  // The stage ends for every rank when rank 0 has written the model.
  if (group != nullptr) group->Barrier();
  report.steps = p.step;
  report.seconds = seconds;
  report.best_val_rmse_mm = p.best_val;
  report.best_epoch = p.best_epoch;
  if (group != nullptr) report.collective_s = group->collective_seconds();
  return report;
}

}  // namespace pairdepth
