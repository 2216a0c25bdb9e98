#pragma once
// Evaluation of depth methods on a dataset split (paper section 6, Table 1): every method
// predicts depth for every sample of the split, and the metrics of eval/metrics.h are
// computed against the sample's target on its mask.
//
// A method is anything that maps a sample's images to depth (CV_32FC1 metres, 0 = no
// prediction): the raw LQ depth, a tuned filter (eval/methods.h), a network (plugged in
// from exe/ through the same interface). Temporal methods keep state between frames and
// are reset at every sequence start and every gap in the LQ frame numbers.

#include <filesystem>
#include <functional>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "pairdepth/dataset/dataset.h"
#include "pairdepth/eval/metrics.h"
#include "pairdepth/util/json.h"

namespace pairdepth {

// One depth method under evaluation.
class DepthMethod {
 public:
  virtual ~DepthMethod() = default;
  // The name shown in the tables ("raw", "bf", "unet").
  virtual std::string Name() const = 0;
  // Depth for one sample: CV_32FC1 metres of the sample's (LQ depth camera) size, finite,
  // >= 0, 0 = no prediction.
  virtual cv::Mat Predict(const SampleImages& images, const DatasetSample& sample) = 0;
  // Temporal methods: called before the first sample of every run of consecutive frames
  // (a new sequence, or a jump in lq_frame). Predict is then called in order, on one thread.
  virtual void Reset() {}
  // Whether Predict may run on several samples at once from several threads (a stateless,
  // thread-safe method). False: called one sample at a time, in order.
  virtual bool Concurrent() const { return false; }
  // What the report says about the method: parameters, tuning, model path.
  virtual Json Info() const { return Json::object(); }
  // A model folder whose training_log.csv the report plots; empty for none.
  virtual std::filesystem::path ModelDir() const { return {}; }
};

// A stateless method from a callable; `concurrent` says whether it may run in parallel.
using PredictFn = std::function<cv::Mat(const SampleImages&, const DatasetSample&)>;
std::unique_ptr<DepthMethod> MakeFunctionMethod(std::string name, PredictFn predict,
                                                bool concurrent = true, Json info = {});

// --- Splits. ---

// "test" -> {Ptest}, "P1", "P2", "validation" -> {P1, P2}, "all" -> {P1, P2, Ptest}
// (case-insensitive; "Ptest" is accepted for "test"). InputError naming `what` otherwise.
std::vector<Fold> ParseSplit(const std::string& name, const std::string& what = "--split");
// "P1+P2", "Ptest".
std::string FoldsText(const std::vector<Fold>& folds);
// The folds the dataset has samples in and their counts: "P1 (30 samples), P2 (12 samples)".
std::string FoldsPresentText(const DatasetManifest& manifest);

// The samples of `folds`, in manifest order. Throws InputError "<what>: the dataset has no
// samples in <folds>; it has <folds present>" when there are none.
std::vector<const DatasetSample*> SelectSamples(const DatasetManifest& manifest,
                                                const std::vector<Fold>& folds,
                                                const std::string& what = "--split");

// At most `max_samples` of `samples` (0 = all), as contiguous runs so that consecutive
// frames stay consecutive (flicker and temporal methods need them): the budget is shared
// among sequences in proportion to their sample counts (at least one each while the budget
// lasts). With run_samples = 0 each sequence gives one run from its middle; otherwise its
// share is cut into runs of at most run_samples, each from the middle of an equal slice of
// the sequence, so the evaluated frames cover the whole take (a subject that walks away
// for the middle of a take does not decide its score).
std::vector<const DatasetSample*> CapContiguous(const std::vector<const DatasetSample*>& samples,
                                                size_t max_samples, size_t run_samples = 0);

// `count` samples spread evenly over `samples` (the middle of each of `count` equal slices);
// all of them when there are no more than `count`.
std::vector<const DatasetSample*> SpreadSamples(const std::vector<const DatasetSample*>& samples,
                                                size_t count);

// --- Evaluation. ---

struct EvaluateOptions {
  MetricsOptions metrics;
  // Cap on evaluated samples (CapContiguous); 0 = every sample of the split.
  size_t max_frames = 0;
  // Under a cap, the runs of consecutive samples it takes are at most this long and
  // spread over each sequence (CapContiguous); 0 = one run from each sequence's middle.
  size_t run_frames = 8;
  // Samples whose images and predictions are kept for the report's pictures (spread over
  // the evaluated samples).
  size_t visual_frames = 4;
  // Show a progress bar over samples (silent under --quiet).
  bool progress = true;
  void Check() const;  // InputError naming the field
};

struct MethodEvaluation {
  std::string name;
  Json info;
  std::filesystem::path model_dir;
  AggregateMetrics metrics;
  std::vector<FrameMetrics> frames;  // one per evaluated sample
  // The same-pixel comparison, the headline: every metric over only the pixels of R where
  // every evaluated method gave a depth -- with raw among the methods, the pixels the LQ
  // measured -- so methods that fill holes and methods that keep them are scored on
  // exactly the same pixels (and a network is not judged by the holes it fills where the
  // LQ saw nothing). Flicker over pixels common to both frames of a pair.
  AggregateMetrics same_pixels;
  std::vector<FrameMetrics> same_pixel_frames;  // one per evaluated sample
  // same_pixels' RMSE, scored frames and pixels (the names report.json has used).
  std::optional<double> common_rmse_m;
  size_t common_frames = 0;
  size_t common_pixels = 0;  // Σ over frames of the common pixels
  double predict_s = 0.0;    // wall time spent in Predict
};

// The images and every method's prediction for one sample, for the report's pictures.
struct VisualSample {
  DatasetSample sample;
  SampleImages images;
  std::vector<cv::Mat> predictions_m;  // one per method, in method order
};

struct EvaluationResult {
  std::vector<Fold> folds;
  std::vector<DatasetSample> samples;  // the evaluated samples, in order
  size_t split_samples = 0;            // samples in the split before the cap
  size_t consecutive_pairs = 0;        // pairs (t−1, t) of evaluated samples with lq_frame + 1
  std::vector<MethodEvaluation> methods;
  std::vector<VisualSample> visuals;
  MetricsOptions metrics_options;
  // Reference pixels (target and mask) over all evaluated samples, and of them those where
  // the LQ depth has no measurement: when most have none (a target reaching past the LQ's
  // range, --mask none), the scores over all target pixels are decided by hole filling.
  size_t reference_pixels = 0, reference_without_lq = 0;
  double ReferenceWithoutLqShare() const {
    return reference_pixels ? static_cast<double>(reference_without_lq) / reference_pixels : 0.0;
  }
  // What a reader must know before trusting the tables (EvaluationWarnings), in order.
  std::vector<std::string> warnings;
  double load_s = 0.0;     // wall time reading samples
  double elapsed_s = 0.0;  // the whole evaluation
};

// Evaluates `methods` on the samples of `folds` (SelectSamples, then CapContiguous). Samples
// are read once and given to every method; concurrent methods run on several samples at
// once, the others in sample order; Reset() is called on every method before each run of
// consecutive frames. Flicker pairs are consecutive evaluated samples of one sequence whose
// lq_frame differs by the dataset's frame stride (options.frame_stride, 1 when absent). A
// prediction of the wrong type or size, or with negative or non-finite values, throws
// CheckError naming the method.
EvaluationResult Evaluate(const std::filesystem::path& dataset_dir, const DatasetManifest& manifest,
                          const std::vector<Fold>& folds, const std::vector<DepthMethod*>& methods,
                          const EvaluateOptions& options = {});

// The warnings of an evaluation of `manifest`: most reference pixels without an LQ
// measurement (scores over all target pixels decided by hole filling); a dataset without a
// subject mask; targets that disagree with the LQ (the dataset's target check).
std::vector<std::string> EvaluationWarnings(const EvaluationResult& result,
                                            const DatasetManifest& manifest);

}  // namespace pairdepth
