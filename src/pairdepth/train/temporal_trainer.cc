#include "pairdepth/train/temporal_trainer.h"

#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <map>
#include <random>

#include "pairdepth/dataset/torch_dataset.h"
#include "pairdepth/metrics/depth_error.h"
#include "pairdepth/io/image_io.h"
#include "pairdepth/io/visualize.h"
#include "pairdepth/nn/losses.h"
#include "pairdepth/nn/model_io.h"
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
  if (!(val_share >= 0.0 && val_share < 0.5))
    THROW_INPUT_ERROR << "--val-share: need 0 <= share < 0.5";
  if (val_frames < 0) THROW_INPUT_ERROR << "--val-frames: need >= 0";
  if (crop < 16 || crop > 4096) THROW_INPUT_ERROR << "--crop " << crop << ": need 16..4096";
  if (batch < 1 || batch > 1024) THROW_INPUT_ERROR << "--batch " << batch << ": need 1..1024";
  if (!(focus_share >= 0.0 && focus_share <= 1.0)) THROW_INPUT_ERROR << "--focus-share: need 0..1";
  if (steps < 0 || (steps == 0 && init.empty())) {
    THROW_INPUT_ERROR << "--l-steps: need >= 1 (0 only when fine-tuning: no fine-tuning)";
  }
  if (steps_per_epoch < 1) THROW_INPUT_ERROR << "--steps-per-epoch: need >= 1";
  if (!(learning_rate > 0.0) || !(min_learning_rate > 0.0)) THROW_INPUT_ERROR << "--lr: need > 0";
  if (!(plateau_factor > 0.0 && plateau_factor < 1.0))
    THROW_INPUT_ERROR << "--plateau-factor: need 0 < f < 1";
  if (plateau_patience < 0) THROW_INPUT_ERROR << "--plateau-patience: need >= 0";
  if (!(time_limit_s >= 0.0)) THROW_INPUT_ERROR << "--time-limit: need >= 0";
  if (device != "cpu" && device != "cuda") {
    THROW_INPUT_ERROR << "--device '" << device << "': expected cpu or cuda";
  }
}

Json TemporalTrainOptions::ToJson() const {
  Json j = {{"architecture", TemporalUNetOptionsToJson(architecture)},
            {"window", window},
            {"max_step_gap_s", max_step_gap_s},
            {"max_pair_gap_s", std::isfinite(max_pair_gap_s) ? Json(max_pair_gap_s) : Json()},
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
            {"seed", seed},
            {"init", init.empty() ? "" : fs::absolute(init).lexically_normal().string()}};
  // Written only when not 1, so a stack trained before the option existed is still "made
  // with the same options" and its stages are skipped on a rerun.
  if (chain != 1) j["chain"] = chain;
  if (!flip) j["flip"] = false;  // only when off, as stacks made before the option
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

using Clock = std::chrono::steady_clock;

// The windows' frames for one batch: per step, [B,...] tensors of the same crop.
struct WindowBatch {
  std::vector<TemporalInput> steps;
  std::vector<torch::Tensor> targets;  // [B,1,c,c]
  std::vector<torch::Tensor> scored;   // [B,1,1,1] 0/1 per step
};

// A training step's batch: the next window of every row of TemporalStreams, each row with
// the crop it drew when its stream began.
class WindowSampler {
 public:
  WindowSampler(const SampleStore* store, const std::vector<const DatasetSample*>* samples,
                const std::vector<TemporalWindow>* windows, const TemporalTrainOptions& o,
                uint64_t seed)
      : store_(store),
        streams_(*samples, *windows, o.batch, o.chain, o.max_step_gap_s, o.max_pair_gap_s),
        o_(o),
        rng_(seed),
        rows_(static_cast<size_t>(o.batch)) {}

  // The next window of every row; restarted[b]: row b began a new stream (its state must
  // start from zeros).
  WindowBatch Next(const torch::Device& device, std::vector<bool>* restarted) {
    const size_t length = streams_.window_length();
    std::vector<std::vector<torch::Tensor>> color(length), depth(length), mask(length),
        first(length), target(length), xy(length), scored(length);
    restarted->assign(rows_.size(), false);
    for (size_t b = 0; b < rows_.size(); ++b) {
      Row& row = rows_[b];
      const TemporalStreams::Step next =
          streams_.Next(b, [this](uint64_t n) { return Uniform(n); });
      const bool restart = next.restarted;
      const std::vector<size_t>& positions = next.window.samples;
      const std::vector<bool>& scored_steps = next.window.scored;
      (*restarted)[b] = restart;
      std::vector<SampleTensors> s;
      for (size_t k : positions) s.push_back(store_->Get(k));
      const int64_t h = s[0].depth_m.size(1), wd = s[0].depth_m.size(2);
      const int64_t ch = std::min<int64_t>(o_.crop, h), cw = std::min<int64_t>(o_.crop, wd);
      if (restart) {
        row.y0 = static_cast<int64_t>(Uniform(h - ch + 1));
        row.x0 = static_cast<int64_t>(Uniform(wd - cw + 1));
        if (Unit() < o_.focus_share) {
          // Centre on a pixel the loss sees in the window's last scored step.
          size_t last = 0;
          for (size_t k = 0; k < scored_steps.size(); ++k) {
            if (scored_steps[k]) last = k;
          }
          const torch::Tensor seen =
              (s[last].target_m.gt(0) & s[last].mask.gt(0)).reshape({-1}).nonzero();
          if (seen.size(0) > 0) {
            const int64_t p = seen[static_cast<int64_t>(Uniform(seen.size(0)))].item<int64_t>();
            row.y0 = std::clamp<int64_t>(p / wd - ch / 2, 0, h - ch);
            row.x0 = std::clamp<int64_t>(p % wd - cw / 2, 0, wd - cw);
          }
        }
        const bool heads = Unit() < 0.5;  // drawn with flips off too: the same windows
        row.flip = o_.flip && heads;
      }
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
      in.first_level_m = torch::stack(first[t]);
      batch.steps.push_back(in.To(device));
      batch.targets.push_back(torch::stack(target[t]).to(device));
      batch.scored.push_back(torch::stack(scored[t]).to(device));
    }
    return batch;
  }

 private:
  struct Row {  // a row's crop, kept while its stream lasts
    int64_t y0 = 0, x0 = 0;
    bool flip = false;
  };
  uint64_t Uniform(uint64_t n) { return n <= 1 ? 0 : rng_() % n; }
  double Unit() { return static_cast<double>(rng_() >> 11) * 0x1.0p-53; }
  const SampleStore* store_;
  TemporalStreams streams_;
  TemporalTrainOptions o_;
  std::mt19937_64 rng_;
  std::vector<Row> rows_;
};

struct Validation {
  double rmse_mm = 0, first_level_rmse_mm = 0;
};

// Streams the validation frames through L as inference does (a fresh state at every
// break), scoring every frame: L's and the first level's mean per-frame RMSE.
Validation Validate(TemporalUNet& model, const SampleStore& val, const std::vector<bool>& starts,
                    const torch::Device& device) {
  std::vector<std::optional<double>> l_rmse, u_rmse;
  const bool was_training = model->is_training();
  model->eval();
  {
    c10::InferenceMode inference;
    TemporalState state;
    for (size_t i = 0; i < val.size(); ++i) {
      if (starts[i]) state.Reset();
      const SampleTensors s = val.Get(i);
      TemporalInput in;
      in.frame.color = s.color.to(torch::kFloat32).div(255.0).unsqueeze(0);
      in.frame.depth_m = s.depth_m.unsqueeze(0);
      in.frame.mask = s.mask.to(torch::kFloat32).unsqueeze(0);
      in.first_level_m = s.first_level_m.unsqueeze(0);
      const cv::Mat pred = DepthTensorToMat(model->forward(in.To(device), &state));
      const cv::Mat target = DepthTensorToMat(s.target_m.unsqueeze(0));
      const cv::Mat mask = DepthTensorToMat(s.mask.to(torch::kFloat32).unsqueeze(0)) > 0.5f;
      const cv::Mat first = DepthTensorToMat(s.first_level_m.unsqueeze(0));
      size_t n = 0;
      l_rmse.push_back(FrameRmseM(pred, target, mask, &n));
      u_rmse.push_back(FrameRmseM(first, target, mask, &n));
    }
  }
  if (was_training) model->train();
  return {MeanFrameRmseM(l_rmse).value_or(0.0) * 1e3, MeanFrameRmseM(u_rmse).value_or(0.0) * 1e3};
}

cv::Mat PlotTemporal(const std::vector<EpochLog>& log, double first_level_mm) {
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
    first.x.push_back(e.step);
    first.y.push_back(first_level_mm);
  }
  PlotOptions o;
  o.title = "temporal model L";
  o.x_label = "step";
  o.y_label = "mm";
  return PlotLines({train, val, first}, o);
}

}  // namespace

TemporalTrainReport TrainTemporal(const fs::path& dataset_dir, const fs::path& out,
                                  const std::string& u_fnv1a64,
                                  const InputNormalization& normalization,
                                  const TemporalTrainOptions& options) {
  TemporalTrainOptions o = options;
  o.Check();
  std::error_code ec;
  if (fs::exists(out, ec) && !o.force) {
    THROW_INPUT_ERROR << out.string() << " already exists; pass --force to replace it";
  }
  const torch::Device device = TrainingDevice(o.device);
  const DatasetManifest manifest = ReadManifest(dataset_dir);
  const std::string manifest_file = (dataset_dir / "manifest.json").string();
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

  // P1+P2 samples by sequence in time order; the end of each is validation.
  std::map<std::string, std::vector<const DatasetSample*>> by_sequence;
  for (const DatasetSample* s : manifest.SamplesIn({Fold::kP1, Fold::kP2})) {
    if (s->first_level_depth.empty()) {
      THROW_INPUT_ERROR << manifest_file << ": sample " << s->sequence << " #" << s->lq_index
                        << " has no first-level prediction; run pairdepth train --stage predict";
    }
    by_sequence[s->sequence].push_back(s);
  }
  std::vector<const DatasetSample*> train_samples, val_samples;
  std::vector<bool> val_starts;
  const size_t sequences = std::max<size_t>(1, by_sequence.size());
  const size_t val_per_sequence =
      o.val_frames == 0 ? 0 : std::max<size_t>(1, static_cast<size_t>(o.val_frames) / sequences);
  for (const SequenceSplit& split : SplitSequences(manifest, by_sequence, o.val_share)) {
    train_samples.insert(train_samples.end(), split.train.begin(), split.train.end());
    // Validation: the first val_per_sequence of the held-out end, streamed in order.
    const size_t take = std::min(split.held.size(), val_per_sequence);
    for (size_t k = 0; k < take; ++k) {
      val_samples.push_back(split.held[k]);
      val_starts.push_back(k == 0);
    }
  }
  const double interval = MedianSampleInterval(train_samples);
  if (o.max_step_gap_s == 0.0) o.max_step_gap_s = interval > 0 ? 2.5 * interval : 0.1;
  for (size_t i = 1; i < val_samples.size(); ++i) {
    if (val_samples[i]->lq_timestamp_s - val_samples[i - 1]->lq_timestamp_s > o.max_step_gap_s) {
      val_starts[i] = true;
    }
  }
  const std::vector<TemporalWindow> windows =
      MakeTemporalWindows(train_samples, o.window, o.max_step_gap_s, o.max_pair_gap_s);
  if ((windows.empty() || o.steps == 0) && !o.init.empty()) {
    // Fine-tuning with no pair close enough in time (two sensors whose frames keep the same
    // phase can have none within 5 ms): the model stays as it was, and says so.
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
    fs::path partial = out;
    partial += ".partial";
    if (fs::exists(partial, ec)) fs::remove_all(partial);
    SaveTemporalModel(partial, init.model, training, init.info.metrics, false);
    for (const char* extra : {kTrainingLogName, "loss.png"}) {
      if (fs::exists(o.init / extra, ec)) fs::copy_file(o.init / extra, partial / extra);
    }
    if (fs::exists(out, ec)) fs::remove_all(out);
    fs::rename(partial, out);
    TemporalTrainReport report;
    report.best_val_rmse_mm = init.info.metrics.value("val_rmse_mm", 0.0);
    report.first_level_val_rmse_mm = init.info.metrics.value("first_level_val_rmse_mm", 0.0);
    return report;
  }
  if (windows.empty()) {
    THROW_INPUT_ERROR << manifest_file << ": no window of " << o.window
                      << " consecutive training samples (at most " << o.max_step_gap_s * 1e3
                      << " ms apart"
                      << (std::isfinite(o.max_pair_gap_s)
                              ? ", with a pair within " + std::to_string(o.max_pair_gap_s * 1e3) +
                                    " ms"
                              : std::string())
                      << ") in P1+P2";
  }

  fs::path partial = out;
  partial += ".partial";
  // Stage-level resume: start over. The folder is made by the first save, so a run that
  // fails while reading its samples leaves none behind.
  if (fs::exists(partial, ec)) fs::remove_all(partial);

  torch::manual_seed(o.seed);
  const SampleStore train_store(dataset_dir, &manifest, train_samples, o.cache_bytes);
  const SampleStore val_store(dataset_dir, &manifest, val_samples, o.cache_bytes / 8);

  TemporalUNet model(o.architecture, normalization);
  std::string init_fnv;
  if (!o.init.empty()) {
    LoadedTemporalModel init = LoadTemporalModel(o.init, torch::kCPU);
    model = init.model;
    o.architecture = init.info.architecture;
    init_fnv = init.info.weights_fnv1a64;
    model->set_normalization(normalization);
  }
  model->to(device);
  model->train();
  torch::optim::Adam adam(model->parameters(), torch::optim::AdamOptions(o.learning_rate));
  WindowSampler sampler(&train_store, &train_samples, &windows, o, o.seed ^ 0x6a09e667f3bcc909ull);

  const Json training = {{"dataset", fs::absolute(dataset_dir).lexically_normal().string()},
                         {"stack", {{"U_fnv1a64", u_fnv1a64}}},
                         {"first_level", manifest.first_level},
                         {"max_step_gap_s", o.max_step_gap_s},
                         {"median_sample_interval_s", interval},
                         {"init_fnv1a64", init_fnv},
                         {"train_windows", windows.size()},
                         {"val_frames", val_samples.size()},
                         {"options", options.ToJson()},  // as given: the stage's resume key
                         {"resolved_options", o.ToJson()}};

  TemporalTrainReport report;
  report.train_windows = windows.size();
  report.val_frames = val_samples.size();
  const Validation start_val =
      val_samples.empty() ? Validation{} : Validate(model, val_store, val_starts, device);
  report.first_level_val_rmse_mm = start_val.first_level_rmse_mm;
  spdlog::info(
      "L: {} training windows of {}, {} validation frames; first level {:.2f} mm, "
      "L at start {:.2f} mm",
      windows.size(), o.window, val_samples.size(), start_val.first_level_rmse_mm,
      start_val.rmse_mm);
  double best_val = std::numeric_limits<double>::infinity();
  int bad_epochs = 0;
  double lr = o.learning_rate, loss_sum = 0;
  int loss_count = 0;
  std::vector<EpochLog> log;
  const auto start = Clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(Clock::now() - start).count(); };
  int step = 0;
  {
    ProgressBar bar("train L", static_cast<size_t>(o.steps), "steps");
    if (o.time_limit_s > 0) bar.SetTimeLimit(o.time_limit_s);
    TemporalState carried;  // each row's state at the end of its last window, detached
    while (step < o.steps) {
      std::vector<bool> restarted;
      const WindowBatch batch = sampler.Next(device, &restarted);
      adam.zero_grad();
      TemporalState state = std::move(carried);
      if (std::all_of(restarted.begin(), restarted.end(), [](bool r) { return r; })) {
        state.Reset();
      } else {
        state.ResetRows(restarted);
      }
      torch::Tensor loss = torch::zeros({}, torch::TensorOptions().device(device));
      int scored_steps = 0;
      for (size_t t = 0; t < batch.steps.size(); ++t) {
        const torch::Tensor pred = model->forward(batch.steps[t], &state);
        if (batch.scored[t].sum().item<float>() == 0.0f) continue;
        loss = loss +
               MaskedL1Loss(pred, batch.targets[t], batch.steps[t].frame.mask * batch.scored[t]);
        ++scored_steps;
      }
      carried = o.chain > 1 ? state.Detached() : TemporalState{};
      // A batch of continued windows may have no scored step (fine-tuning): the streams
      // move on, but there is nothing to learn from.
      if (scored_steps == 0) continue;
      loss = loss / scored_steps;
      loss.backward();
      adam.step();
      loss_sum += loss.item<double>();
      ++loss_count;
      ++step;
      bar.Advance();
      if (step % o.steps_per_epoch == 0 || step == o.steps) {
        EpochLog e;
        e.epoch = static_cast<int>(log.size()) + 1;
        e.step = step;
        e.train_l1_m = loss_count ? loss_sum / loss_count : 0.0;
        e.learning_rate = lr;
        const Validation v = val_samples.empty() ? Validation{e.train_l1_m * 1e3, 0}
                                                 : Validate(model, val_store, val_starts, device);
        e.val_rmse_mm = v.rmse_mm;
        log.push_back(e);
        loss_sum = 0;
        loss_count = 0;
        spdlog::info(
            "L epoch {} (step {}): train L1 {:.2f} mm, validation RMSE {:.2f} mm "
            "(first level {:.2f} mm), lr {:.2g}",
            e.epoch, e.step, e.train_l1_m * 1e3, e.val_rmse_mm, report.first_level_val_rmse_mm, lr);
        if (v.rmse_mm < best_val * (1.0 - 1e-4)) {
          best_val = v.rmse_mm;
          report.best_epoch = e.epoch;
          bad_epochs = 0;
          SaveTemporalModel(partial, model, training,
                            {{"val_rmse_mm", v.rmse_mm},
                             {"first_level_val_rmse_mm", report.first_level_val_rmse_mm},
                             {"epoch", e.epoch},
                             {"step", e.step}},
                            true);
        } else if (PlateauRule{o.plateau_factor, o.plateau_patience, o.min_learning_rate}.Update(
                       false, &bad_epochs, &lr)) {
          SetLearningRate(adam, lr);
        }
        WriteFileAtomic(partial / kTrainingLogName, TrainingLogCsv(log), true, false);
        if (o.time_limit_s > 0 && elapsed() > o.time_limit_s) break;
      }
    }
  }
  const double seconds = elapsed();
  LoadedTemporalModel best = LoadTemporalModel(partial, torch::kCPU);
  SaveTemporalModel(
      partial, best.model, training,
      {{"val_rmse_mm", best_val},
       {"first_level_val_rmse_mm", report.first_level_val_rmse_mm},
       {"ratio_to_first_level",
        report.first_level_val_rmse_mm > 0 ? best_val / report.first_level_val_rmse_mm : 0.0},
       {"best_epoch", report.best_epoch},
       {"epochs", log.size()},
       {"steps", step},
       {"train_seconds", seconds}},
      true);
  WriteImage(partial / "loss.png", PlotTemporal(log, report.first_level_val_rmse_mm), true);
  if (fs::exists(out, ec)) fs::remove_all(out);
  fs::rename(partial, out, ec);
  if (ec)
    THROW_INPUT_ERROR << "cannot move " << partial.string() << " to " << out.string() << ": "
                      << ec.message();
  report.steps = step;
  report.seconds = seconds;
  report.best_val_rmse_mm = best_val;
  return report;
}

}  // namespace pairdepth
