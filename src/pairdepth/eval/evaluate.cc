#include "pairdepth/eval/evaluate.h"

#include <algorithm>
#include <cfloat>
#include <chrono>
#include <map>
#include <optional>
#include <set>

#include "pairdepth/util/check.h"
#include "pairdepth/util/parallel.h"
#include "pairdepth/util/progress.h"
#include "pairdepth/util/strings.h"
#include "pairdepth/util/timer.h"

namespace pairdepth {
namespace {

using Clock = std::chrono::steady_clock;

class FunctionMethod : public DepthMethod {
 public:
  FunctionMethod(std::string name, PredictFn predict, bool concurrent, Json info)
      : name_(std::move(name)),
        predict_(std::move(predict)),
        concurrent_(concurrent),
        info_(std::move(info)) {}
  std::string Name() const override { return name_; }
  cv::Mat Predict(const SampleImages& images, const DatasetSample& sample) override {
    return predict_(images, sample);
  }
  bool Concurrent() const override { return concurrent_; }
  Json Info() const override { return info_.is_null() ? Json::object() : info_; }

 private:
  std::string name_;
  PredictFn predict_;
  bool concurrent_;
  Json info_;
};

void CheckPrediction(const cv::Mat& pred, const SampleImages& images, const std::string& method,
                     const DatasetSample& sample) {
  const std::string where =
      "method '" + method + "' on " + sample.sequence + " frame " + std::to_string(sample.lq_index);
  THROW_CHECK_MSG(pred.type() == CV_32FC1, where << " returned a non-CV_32FC1 image");
  THROW_CHECK_MSG(pred.size() == images.target_depth_m.size(),
                  where << " returned " << pred.cols << "x" << pred.rows << ", the sample is "
                        << images.target_depth_m.cols << "x" << images.target_depth_m.rows);
  THROW_CHECK_MSG(cv::checkRange(pred, true, nullptr, 0.0, FLT_MAX),
                  where << " returned negative or non-finite depth");
}

}  // namespace

std::unique_ptr<DepthMethod> MakeFunctionMethod(std::string name, PredictFn predict,
                                                bool concurrent, Json info) {
  THROW_CHECK(predict);
  return std::make_unique<FunctionMethod>(std::move(name), std::move(predict), concurrent,
                                          std::move(info));
}

std::vector<Fold> ParseSplit(const std::string& name, const std::string& what) {
  const std::string lower = ToLower(name);
  if (lower == "test" || lower == "ptest") return {Fold::kTest};
  if (lower == "p1") return {Fold::kP1};
  if (lower == "p2") return {Fold::kP2};
  if (lower == "validation" || lower == "val") return {Fold::kP1, Fold::kP2};
  if (lower == "all") return {Fold::kP1, Fold::kP2, Fold::kTest};
  THROW_INPUT_ERROR << what << ": unknown split '" << name
                    << "' (expected test, P1, P2, validation or all)";
}

std::string FoldsText(const std::vector<Fold>& folds) {
  std::string text;
  for (const Fold fold : folds) text += (text.empty() ? "" : "+") + FoldName(fold);
  return text;
}

std::string FoldsPresentText(const DatasetManifest& manifest) {
  std::string text;
  for (const Fold fold : {Fold::kP1, Fold::kP2, Fold::kTest}) {
    const size_t count = manifest.SamplesIn({fold}).size();
    if (count == 0) continue;
    text +=
        (text.empty() ? "" : ", ") + FoldName(fold) + " (" + std::to_string(count) + " samples)";
  }
  return text.empty() ? "no samples" : text;
}

std::vector<const DatasetSample*> SelectSamples(const DatasetManifest& manifest,
                                                const std::vector<Fold>& folds,
                                                const std::string& what) {
  THROW_CHECK(!folds.empty());
  std::vector<const DatasetSample*> samples = manifest.SamplesIn(folds);
  if (samples.empty()) {
    THROW_INPUT_ERROR << what << ": the dataset has no samples in " << FoldsText(folds)
                      << "; it has " << FoldsPresentText(manifest);
  }
  return samples;
}

std::vector<const DatasetSample*> CapContiguous(const std::vector<const DatasetSample*>& samples,
                                                size_t max_samples, size_t run_samples) {
  if (max_samples == 0 || samples.size() <= max_samples) return samples;
  // Group by sequence, in order of first appearance.
  std::vector<std::string> names;
  std::map<std::string, std::vector<const DatasetSample*>> groups;
  for (const DatasetSample* s : samples) {
    if (groups.find(s->sequence) == groups.end()) names.push_back(s->sequence);
    groups[s->sequence].push_back(s);
  }
  const size_t total = samples.size();
  std::vector<size_t> alloc(names.size(), 0);
  std::vector<std::pair<double, size_t>> remainders;
  size_t used = 0;
  for (size_t k = 0; k < names.size(); ++k) {
    const double exact =
        static_cast<double>(max_samples) * groups[names[k]].size() / static_cast<double>(total);
    alloc[k] = static_cast<size_t>(exact);
    used += alloc[k];
    remainders.push_back({exact - static_cast<double>(alloc[k]), k});
  }
  std::stable_sort(remainders.begin(), remainders.end(),
                   [](const auto& a, const auto& b) { return a.first > b.first; });
  for (size_t r = 0; used < max_samples && r < remainders.size(); ++r) {
    ++alloc[remainders[r].second];
    ++used;
  }
  // At least one sample per sequence while the budget lasts: take from the largest runs.
  for (size_t k = 0; k < names.size(); ++k) {
    if (alloc[k] > 0) continue;
    const size_t largest =
        static_cast<size_t>(std::max_element(alloc.begin(), alloc.end()) - alloc.begin());
    if (alloc[largest] <= 1) break;
    --alloc[largest];
    alloc[k] = 1;
  }
  std::vector<const DatasetSample*> out;
  for (size_t k = 0; k < names.size(); ++k) {
    const std::vector<const DatasetSample*>& group = groups[names[k]];
    // alloc[k] samples as `runs` runs of (nearly) equal length, each in the middle of its
    // own equal slice of the sequence: the runs cover the take from end to end.
    const size_t runs =
        run_samples == 0 || alloc[k] == 0 ? 1 : (alloc[k] + run_samples - 1) / run_samples;
    for (size_t r = 0; r < runs; ++r) {
      const size_t length = alloc[k] / runs + (r < alloc[k] % runs ? 1 : 0);
      const size_t slice_begin = r * group.size() / runs;
      const size_t slice_end = (r + 1) * group.size() / runs;
      const size_t first = slice_begin + (slice_end - slice_begin - length) / 2;
      out.insert(out.end(), group.begin() + static_cast<std::ptrdiff_t>(first),
                 group.begin() + static_cast<std::ptrdiff_t>(first + length));
    }
  }
  return out;
}

std::vector<const DatasetSample*> SpreadSamples(const std::vector<const DatasetSample*>& samples,
                                                size_t count) {
  if (samples.size() <= count) return samples;
  std::vector<const DatasetSample*> out;
  for (size_t k = 0; k < count; ++k) {
    out.push_back(samples[(2 * k + 1) * samples.size() / (2 * count)]);
  }
  return out;
}

namespace {

// The builder's --frame-stride (manifest options.frame_stride; 1 when absent).
size_t DatasetFrameStride(const DatasetManifest& manifest) {
  const Json& o = manifest.options;
  if (o.is_object() && o.contains("frame_stride") && o["frame_stride"].is_number_integer() &&
      o["frame_stride"].get<long long>() >= 1) {
    return static_cast<size_t>(o["frame_stride"].get<long long>());
  }
  return 1;
}

// Which samples start a run of consecutive samples: a new sequence or a jump in lq_frame by
// more than the dataset's frame stride (a dataset built with --frame-stride 2 holds every
// second frame; a larger jump is a pair the time-gap filter dropped). `consecutive_pairs`
// counts the samples that do not.
std::vector<bool> RunStarts(const std::vector<const DatasetSample*>& samples, size_t stride,
                            size_t* consecutive_pairs) {
  std::vector<bool> starts_run(samples.size(), true);
  for (size_t i = 1; i < samples.size(); ++i) {
    starts_run[i] = samples[i]->sequence != samples[i - 1]->sequence ||
                    samples[i]->lq_frame != samples[i - 1]->lq_frame + stride;
    if (!starts_run[i]) ++*consecutive_pairs;
  }
  return starts_run;
}

// Which of n samples the report shows: `count` of them, one in the middle of each of
// `count` equal slices.
std::vector<bool> VisualSamples(size_t n, size_t count) {
  std::vector<bool> is_visual(n, false);
  const size_t shown = std::min(count, n);
  for (size_t k = 0; k < shown; ++k) is_visual[(2 * k + 1) * n / (2 * shown)] = true;
  return is_visual;
}

// One method's flicker per evaluated sample (FrameFlickerM; none at a run's start) and the
// pixels it is over: on the mask, and on the pixels every method answered.
struct MethodFlicker {
  explicit MethodFlicker(size_t n) : all(n), same(n), all_pixels(n, 0), same_pixels(n, 0) {}
  std::vector<std::optional<double>> all, same;
  std::vector<size_t> all_pixels, same_pixels;
};

// Samples [begin, begin + images.size()) of the evaluation, between reading and scoring.
struct Chunk {
  size_t begin = 0;
  std::vector<SampleImages> images;
  std::vector<std::vector<cv::Mat>> preds;  // [method][sample in the chunk]
  std::vector<cv::Mat> common;              // the mask pixels every method answered
};

// The previous chunk's last sample: the first of a flicker pair across chunks.
struct LastSample {
  SampleImages images;
  cv::Mat common;
  std::vector<cv::Mat> preds;  // one per method
};

// Reads samples [begin, end) in parallel; adds the time it took to `load_s`.
Chunk LoadChunk(const std::filesystem::path& dataset_dir, const DatasetManifest& manifest,
                const std::vector<const DatasetSample*>& samples, size_t begin, size_t end,
                double* load_s) {
  Chunk chunk;
  chunk.begin = begin;
  chunk.images.resize(end - begin);
  const Clock::time_point load_start = Clock::now();
  ParallelFor(0, chunk.images.size(), [&](size_t i) {
    chunk.images[i] = LoadSample(dataset_dir, manifest, *samples[begin + i]);
  });
  *load_s += SecondsSince(load_start);
  return chunk;
}

// Every method's prediction of the chunk's samples, checked (CheckPrediction): concurrent
// methods in parallel, after one Reset() when a run starts in the chunk; the others in
// order, reset at every run start. Adds each method's time to its predict_s.
void PredictChunk(const std::vector<DepthMethod*>& methods,
                  const std::vector<const DatasetSample*>& samples,
                  const std::vector<bool>& starts_run, Chunk* chunk,
                  std::vector<MethodEvaluation>* evaluations) {
  const size_t c0 = chunk->begin, count = chunk->images.size();
  const std::vector<SampleImages>& images = chunk->images;
  chunk->preds.assign(methods.size(), std::vector<cv::Mat>(count));
  for (size_t m = 0; m < methods.size(); ++m) {
    DepthMethod& method = *methods[m];
    std::vector<cv::Mat>& preds = chunk->preds[m];
    const Clock::time_point predict_start = Clock::now();
    if (method.Concurrent()) {
      for (size_t i = 0; i < count; ++i) {
        if (starts_run[c0 + i]) {
          method.Reset();
          break;
        }
      }
      ParallelFor(0, count,
                  [&](size_t i) { preds[i] = method.Predict(images[i], *samples[c0 + i]); });
    } else {
      for (size_t i = 0; i < count; ++i) {
        if (starts_run[c0 + i]) method.Reset();
        preds[i] = method.Predict(images[i], *samples[c0 + i]);
      }
    }
    (*evaluations)[m].predict_s += SecondsSince(predict_start);
    for (size_t i = 0; i < count; ++i) {
      CheckPrediction(preds[i], images[i], method.Name(), *samples[c0 + i]);
    }
  }
}

// The pixels every method answered, per sample, for the same-pixel comparison (into
// chunk->common), and each sample's reference pixels (target and mask) and those of them
// without an LQ measurement.
void FindCommonPixels(Chunk* chunk, std::vector<size_t>* reference,
                      std::vector<size_t>* reference_without_lq) {
  const size_t c0 = chunk->begin;
  chunk->common.resize(chunk->images.size());
  ParallelFor(0, chunk->images.size(), [&](size_t i) {
    const SampleImages& im = chunk->images[i];
    cv::Mat& common = chunk->common[i];
    common = im.mask.empty() ? cv::Mat(im.target_depth_m.size(), CV_8UC1, cv::Scalar(255))
                             : (im.mask != 0);
    const cv::Mat referenced = common & (im.target_depth_m > 0.0f);
    (*reference)[c0 + i] = static_cast<size_t>(cv::countNonZero(referenced));
    (*reference_without_lq)[c0 + i] =
        static_cast<size_t>(cv::countNonZero(referenced & (im.lq_depth_m <= 0.0f)));
    for (const std::vector<cv::Mat>& preds : chunk->preds) common &= preds[i] > 0.0f;
  });
}

// Every method's frame metrics of the chunk's samples (on the mask and on the common
// pixels) and, where a sample continues a run, its flicker against the sample before
// (`prev` for the chunk's first).
void ScoreChunk(const Chunk& chunk, const LastSample& prev, const std::vector<bool>& starts_run,
                const MetricsOptions& options, std::vector<MethodEvaluation>* evaluations,
                std::vector<MethodFlicker>* flicker) {
  const size_t c0 = chunk.begin, num_methods = chunk.preds.size();
  ParallelFor(0, chunk.images.size() * num_methods, [&](size_t job) {
    const size_t i = job / num_methods;
    const size_t m = job % num_methods;
    const SampleImages& im = chunk.images[i];
    const cv::Mat& pred = chunk.preds[m][i];
    MethodEvaluation& e = (*evaluations)[m];
    e.frames[c0 + i] = ComputeFrameMetrics(pred, im.target_depth_m, im.mask, options);
    e.same_pixel_frames[c0 + i] =
        ComputeFrameMetrics(pred, im.target_depth_m, chunk.common[i], options);
    if (starts_run[c0 + i]) return;
    const SampleImages& prev_im = i > 0 ? chunk.images[i - 1] : prev.images;
    const cv::Mat& prev_pred = i > 0 ? chunk.preds[m][i - 1] : prev.preds[m];
    const cv::Mat& prev_common = i > 0 ? chunk.common[i - 1] : prev.common;
    MethodFlicker& f = (*flicker)[m];
    f.all[c0 + i] = FrameFlickerM(prev_pred, pred, prev_im.target_depth_m, im.target_depth_m,
                                  prev_im.mask, im.mask, options, &f.all_pixels[c0 + i]);
    f.same[c0 + i] = FrameFlickerM(prev_pred, pred, prev_im.target_depth_m, im.target_depth_m,
                                   prev_common, chunk.common[i], options, &f.same_pixels[c0 + i]);
  });
}

// The chunk's samples the report shows (is_visual), with every method's prediction.
void KeepVisuals(const Chunk& chunk, const std::vector<const DatasetSample*>& samples,
                 const std::vector<bool>& is_visual, std::vector<VisualSample>* visuals) {
  for (size_t i = 0; i < chunk.images.size(); ++i) {
    if (!is_visual[chunk.begin + i]) continue;
    VisualSample visual;
    visual.sample = *samples[chunk.begin + i];
    visual.images = chunk.images[i];
    for (const std::vector<cv::Mat>& preds : chunk.preds) visual.predictions_m.push_back(preds[i]);
    visuals->push_back(std::move(visual));
  }
}

LastSample LastOf(const Chunk& chunk) {
  LastSample last;
  last.images = chunk.images.back();
  last.common = chunk.common.back();
  for (const std::vector<cv::Mat>& preds : chunk.preds) last.preds.push_back(preds.back());
  return last;
}

// The result before scoring: the evaluated samples and one MethodEvaluation per method,
// sized for n samples.
EvaluationResult StartResult(const std::vector<Fold>& folds, size_t split_samples,
                             const std::vector<const DatasetSample*>& samples,
                             const std::vector<DepthMethod*>& methods,
                             const MetricsOptions& metrics) {
  EvaluationResult result;
  result.folds = folds;
  result.split_samples = split_samples;
  result.metrics_options = metrics;
  for (const DatasetSample* s : samples) result.samples.push_back(*s);
  result.methods.resize(methods.size());
  for (size_t m = 0; m < methods.size(); ++m) {
    MethodEvaluation& e = result.methods[m];
    e.name = methods[m]->Name();
    e.info = methods[m]->Info();
    e.model_dir = methods[m]->ModelDir();
    e.frames.resize(samples.size());
    e.same_pixel_frames.resize(samples.size());
  }
  return result;
}

// Each method's metrics over its frames and flicker, on the mask and on the same pixels.
void AggregateMethods(const std::vector<MethodFlicker>& flicker, const MetricsOptions& options,
                      std::vector<MethodEvaluation>* evaluations) {
  for (size_t m = 0; m < evaluations->size(); ++m) {
    MethodEvaluation& e = (*evaluations)[m];
    e.metrics = AggregateFrameMetrics(e.frames, flicker[m].all, flicker[m].all_pixels, options);
    e.same_pixels = AggregateFrameMetrics(e.same_pixel_frames, flicker[m].same,
                                          flicker[m].same_pixels, options);
    e.common_rmse_m = e.same_pixels.rmse_m;
    e.common_frames = e.same_pixels.scored_frames;
    e.common_pixels = e.same_pixels.pixels;
  }
}

}  // namespace

void EvaluateOptions::Check() const { metrics.Check(); }

EvaluationResult Evaluate(const std::filesystem::path& dataset_dir, const DatasetManifest& manifest,
                          const std::vector<Fold>& folds, const std::vector<DepthMethod*>& methods,
                          const EvaluateOptions& options) {
  options.Check();
  THROW_CHECK(!methods.empty());
  for (const DepthMethod* m : methods) THROW_CHECK_NOTNULL(m);
  const Clock::time_point start = Clock::now();
  const std::vector<const DatasetSample*> split = SelectSamples(manifest, folds);
  const std::vector<const DatasetSample*> samples =
      CapContiguous(split, options.max_frames, options.run_frames);
  const size_t n = samples.size();
  EvaluationResult result = StartResult(folds, split.size(), samples, methods, options.metrics);
  const std::vector<bool> starts_run =
      RunStarts(samples, DatasetFrameStride(manifest), &result.consecutive_pairs);
  const std::vector<bool> is_visual = VisualSamples(n, options.visual_frames);
  std::vector<MethodFlicker> flicker(methods.size(), MethodFlicker(n));
  std::vector<size_t> reference(n, 0), reference_without_lq(n, 0);

  std::optional<ProgressBar> progress;
  if (options.progress) progress.emplace("evaluate", n, "frames");
  // Samples go in chunks: read in parallel, then every method over the chunk, then the
  // metrics; the previous chunk's last sample is kept for the flicker of the next one.
  const size_t chunk_size =
      std::max<size_t>(4, 2 * static_cast<size_t>(std::max(1, GetNumThreads())));
  LastSample prev;
  prev.preds.resize(methods.size());
  for (size_t c0 = 0; c0 < n; c0 += chunk_size) {
    Chunk chunk =
        LoadChunk(dataset_dir, manifest, samples, c0, std::min(n, c0 + chunk_size), &result.load_s);
    PredictChunk(methods, samples, starts_run, &chunk, &result.methods);
    FindCommonPixels(&chunk, &reference, &reference_without_lq);
    ScoreChunk(chunk, prev, starts_run, options.metrics, &result.methods, &flicker);
    KeepVisuals(chunk, samples, is_visual, &result.visuals);
    prev = LastOf(chunk);
    if (progress) progress->Advance(chunk.images.size());
  }
  if (progress) progress->Finish();

  AggregateMethods(flicker, options.metrics, &result.methods);
  for (size_t i = 0; i < n; ++i) {
    result.reference_pixels += reference[i];
    result.reference_without_lq += reference_without_lq[i];
  }
  result.warnings = EvaluationWarnings(result, manifest);
  result.elapsed_s = SecondsSince(start);
  return result;
}

std::vector<std::string> EvaluationWarnings(const EvaluationResult& result,
                                            const DatasetManifest& manifest) {
  std::vector<std::string> warnings;
  char text[512];
  const double without_lq = result.ReferenceWithoutLqShare();
  if (without_lq > 0.5) {
    std::snprintf(text, sizeof text,
                  "%.0f %% of the scored target pixels have no LQ measurement (the target "
                  "reaches where the LQ sees nothing: beyond its range, or its holes)%s: the "
                  "scores over all target pixels are decided by how each method fills those "
                  "holes; the same-pixel table (where the LQ measured) is the one to read",
                  100 * without_lq,
                  manifest.mask_source == "none"
                      ? ", and the dataset has no subject mask (--mask none; build it with "
                        "--mask range or --mask folder to score the subject)"
                      : "");
    warnings.push_back(text);
  }
  std::set<std::string> sequences;
  for (const DatasetSample& s : result.samples) sequences.insert(s.sequence);
  for (const DatasetSequence& q : manifest.sequences) {
    if (!sequences.count(q.name) || q.DisagreeingShare() <= kTargetCheckWarnShare) continue;
    std::snprintf(text, sizeof text,
                  "%s: %.2f %% of its target pixels are far off the LQ depth (the dataset's "
                  "target check): a method that matches the LQ is charged for targets of the "
                  "wrong surface there",
                  q.name.c_str(), 100 * q.DisagreeingShare());
    warnings.push_back(text);
  }
  return warnings;
}

}  // namespace pairdepth
