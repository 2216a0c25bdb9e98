// Quality of a trained UNet on a dataset's test fold, against raw LQ depth: the issue's
// figure. Per-frame RMSE (metrics/depth_error.h: on mask pixels where the reference and the
// prediction are valid), averaged over frames, against
//   - the dataset's HQ-derived targets, and
//   - the simulator's clean LQ-view depth (when the sequence is simulated: its LQ
//     recording's parent folder holds truth.json),
// plus the share of the reference's pixels each method covers, and inference ms/frame.
//
//   ./build/bin/eval_unet --dataset DATASET --model MODEL [--split Ptest] [--frames 0]
//   ./build/bin/eval_unet --dataset DATASET --temporal MODELS [--split Ptest] [--frames 0]
//
// With --temporal the fold's samples stream in order through the stack's U and L (as
// `pairdepth denoise --temporal` runs them) and both are scored the same way, with their
// ratio, plus each one's flicker beyond the scene's motion against clean depth:
// mean |(p_t - p_t-1) - (c_t - c_t-1)| over mask pixels where both frames of the
// prediction p and of clean depth c are valid and c moved by less than 5 mm (0 when the
// method follows the truth). A third row is the classic temporal baseline, U's output
// through a recursive blend o_t = a U_t + (1 - a) o_t-1 on pixels where U moved by less
// than tau (--blend-alpha 0.5, --blend-tau-mm 15).
//
// The last rows bound what a per-pixel temporal filter of U's output can win. The oracle
// knows clean depth c: o_t = c_t + mean_k (U_k - c_k) over the frames k of the last W (this
// one included) where the pixel's clean depth is within 5 mm of c_t and U measured: U's
// error averaged over time at the pixel, for as long as the pixel sees the same surface.
// No filter that averages per pixel does better; only one that follows the surface across
// pixels (motion compensation) can. W = 4 (the paper's window) and W = 30, with the share
// of scored pixels that had more than one frame to average; the same oracle on raw LQ shows
// the sensor's share. The "flow-warped" rows are that motion-compensated oracle: before
// each frame, the past frames are warped into it by the LQ colour's optical flow
// (warp/optical_flow.h, DIS), so a pixel averages the surface point the flow followed.
// A line on the scene's motion says how much of it the flow explains (see Motion).

#include <torch/torch.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>

#include "bench_util.h"
#include "pairdepth/dataset/dataset.h"
#include "pairdepth/infer/temporal_denoiser.h"
#include "pairdepth/metrics/depth_error.h"
#include "pairdepth/nn/model_io.h"
#include "pairdepth/nn/unet.h"
#include "pairdepth/sim/simulator.h"
#include "pairdepth/util/logging.h"
#include "pairdepth/util/parallel.h"
#include "pairdepth/warp/optical_flow.h"

namespace fs = std::filesystem;
using namespace pairdepth;

namespace {

// Per-frame RMSE, coverage and gross errors (off the reference by more than 10 % of its
// depth: another surface, such as a background painted into the subject), pooled.
struct Score {
  std::vector<std::optional<double>> rmse;
  double coverage_sum = 0;
  int coverage_frames = 0;
  size_t scored = 0, gross = 0;
  void Add(const cv::Mat& pred, const cv::Mat& reference, const cv::Mat& mask) {
    size_t n = 0;
    rmse.push_back(FrameRmseM(pred, reference, mask, &n));
    const cv::Mat referenced = (reference > 0.0f) & mask;
    const int ref = cv::countNonZero(referenced);
    if (ref > 0) {
      coverage_sum += static_cast<double>(n) / ref;
      ++coverage_frames;
    }
    cv::Mat error;
    cv::absdiff(pred, reference, error);
    const cv::Mat scored_pixels = referenced & (pred > 0.0f);
    scored += static_cast<size_t>(cv::countNonZero(scored_pixels));
    gross += static_cast<size_t>(cv::countNonZero(scored_pixels & (error > reference * 0.1)));
  }
  double MeanMm() const { return MeanFrameRmseM(rmse).value_or(0.0) * 1e3; }
  double Coverage() const { return coverage_frames ? coverage_sum / coverage_frames : 0.0; }
  double GrossPercent() const { return scored ? 100.0 * gross / scored : 0.0; }
};

// U's (or raw's) error averaged over a window of frames with clean depth as the oracle (see
// the top of the file). Feed frames in order; Reset() at a new sequence.
class OracleAverage {
 public:
  static constexpr float kSameSurfaceM = 0.005f;
  explicit OracleAverage(int window) : window_(window) {}
  void Reset() { past_.clear(); }
  // The oracle's output for this frame (0 where p or c is 0). *averaged: the pixels that
  // had more than one frame to average. With a backward flow from the previous frame
  // (warp/optical_flow.h), the past frames are first warped into this one: the motion-
  // compensated oracle follows a surface point across pixels as far as the flow does.
  cv::Mat Next(const cv::Mat& p, const cv::Mat& c, cv::Mat* averaged,
               const cv::Mat& flow = cv::Mat()) {
    if (!flow.empty()) {
      for (Frame& k : past_) {
        k.error = WarpToCurrent(k.error, flow);
        k.clean = WarpToCurrent(k.clean, flow);
        k.valid = WarpToCurrent(k.valid, flow);
      }
    }
    Frame frame{cv::Mat::zeros(p.size(), CV_32FC1), c, (p > 0.0f) & (c > 0.0f)};
    cv::subtract(p, c, frame.error, frame.valid);
    past_.push_back(frame);
    if (static_cast<int>(past_.size()) > window_) past_.pop_front();
    cv::Mat sum = cv::Mat::zeros(p.size(), CV_32FC1), count = sum.clone();
    for (const Frame& k : past_) {
      const cv::Mat use = k.valid & frame.valid & (cv::abs(k.clean - c) < kSameSurfaceM);
      cv::add(sum, k.error, sum, use);
      cv::add(count, 1.0f, count, use);
    }
    cv::Mat mean, out = cv::Mat::zeros(p.size(), CV_32FC1);
    cv::divide(sum, cv::max(count, 1.0f), mean);
    cv::add(c, mean, out, frame.valid);
    *averaged = count > 1.5f;
    return out;
  }

 private:
  struct Frame {
    cv::Mat error, clean, valid;  // p - c where valid; c; p > 0 and c > 0
  };
  int window_;
  std::deque<Frame> past_;
};

// How the scene moves between consecutive frames, on mask pixels where both frames' clean
// depth is valid: the optical flow's mean length, and the share of pixels whose clean depth
// stays within OracleAverage::kSameSurfaceM, in place and after warping the previous frame
// by the flow. What the flow cannot explain is motion along the ray (towards or away from
// the camera), which no warp of the image undoes.
struct Motion {
  double flow_px = 0, same = 0, same_warped = 0;
  int frames = 0;
  void Add(const cv::Mat& flow, const cv::Mat& c, const cv::Mat& c_prev, const cv::Mat& mask) {
    if (c.empty() || c_prev.empty()) return;
    const cv::Mat warped = WarpToCurrent(c_prev, flow);
    const cv::Mat both = mask & (c > 0.0f) & (c_prev > 0.0f);
    const cv::Mat both_warped = mask & (c > 0.0f) & (warped > 0.0f);
    const int n = cv::countNonZero(both), n_warped = cv::countNonZero(both_warped);
    if (n == 0 || n_warped == 0) return;
    std::vector<cv::Mat> xy;
    cv::split(flow, xy);
    cv::Mat length;
    cv::magnitude(xy[0], xy[1], length);
    flow_px += cv::mean(length, both)[0];
    const float tol = OracleAverage::kSameSurfaceM;
    same += cv::countNonZero(both & (cv::abs(c - c_prev) < tol)) / static_cast<double>(n);
    same_warped +=
        cv::countNonZero(both_warped & (cv::abs(c - warped) < tol)) / static_cast<double>(n_warped);
    ++frames;
  }
};

// Mean |(p - p_prev) - (c - c_prev)| over mask pixels where all four are valid and the
// clean depth moved less than kStaticM (static or slowly moving surfaces: at a moving edge
// clean depth jumps by the depth step, which no per-pixel filter follows), per frame.
struct Flicker {
  static constexpr float kStaticM = 0.005f;
  double sum = 0;
  int frames = 0;
  void Add(const cv::Mat& p, const cv::Mat& p_prev, const cv::Mat& c, const cv::Mat& c_prev,
           const cv::Mat& mask) {
    if (p_prev.empty() || c_prev.empty() || c.empty()) return;
    const cv::Mat valid = (p > 0.0f) & (p_prev > 0.0f) & (c > 0.0f) & (c_prev > 0.0f) & mask &
                          (cv::abs(c - c_prev) < kStaticM);
    if (cv::countNonZero(valid) == 0) return;
    sum += cv::mean(cv::abs((p - p_prev) - (c - c_prev)), valid)[0];
    ++frames;
  }
  double MeanMm() const { return frames ? 1e3 * sum / frames : 0.0; }
};

// The sample's mask, or every pixel when it has none.
cv::Mat MaskOrAll(const SampleImages& im) {
  return im.mask.empty() ? cv::Mat(im.lq_depth_m.size(), CV_8UC1, cv::Scalar(255)) : im.mask;
}

// The mask pixels where raw LQ measured a depth.
cv::Mat Measured(const SampleImages& im) { return (im.lq_depth_m > 0.0f) & MaskOrAll(im); }

int EvalTemporal(const fs::path& dataset, const DatasetManifest& manifest,
                 const std::vector<const DatasetSample*>& samples,
                 const std::map<std::string, std::unique_ptr<SimulationTruth>>& truths,
                 const fs::path& stack, const std::string& split, double blend_alpha,
                 double blend_tau_m) {
  TemporalDenoiser denoiser(stack);
  // [0] U, [1] L, [2] U through the recursive blend; _t against targets, _c against clean depth;
  // _same on raw's pixels.
  Score raw_t, raw_c, t[3], c[3], t_same[3], c_same[3];
  Flicker flicker[3];
  // Oracles: [0] U over 4 frames, [1] U over 30, [2] raw over 4, [3] raw over 30; [4], [5]
  // U over 4 and 30 frames, motion-compensated by the LQ colour's optical flow.
  constexpr int kOracles = 6;
  OracleAverage oracle[kOracles] = {OracleAverage(4),  OracleAverage(30), OracleAverage(4),
                                    OracleAverage(30), OracleAverage(4),  OracleAverage(30)};
  Score o_t[kOracles], o_c[kOracles];
  double averaged_share[kOracles] = {0, 0, 0, 0, 0, 0};
  cv::Mat prev_color;
  Motion motion;
  int averaged_frames = 0;
  cv::Mat prev[3], prev_clean;
  std::string prev_sequence;
  double seconds = 0;
  for (const DatasetSample* s : samples) {
    const SampleImages im = LoadSample(dataset, manifest, *s);
    if (s->sequence != prev_sequence) {
      denoiser.Reset();
      prev[0] = prev[1] = prev[2] = prev_clean = prev_color = cv::Mat();
      for (OracleAverage& o : oracle) o.Reset();
      prev_sequence = s->sequence;
    }
    const auto t0 = std::chrono::steady_clock::now();
    cv::Mat pred[3];
    pred[1] =
        denoiser.Next(im.lq_color, im.lq_depth_m, im.mask, s->lq_timestamp_s, false, &pred[0]);
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    // The classic temporal baseline: o_t = a U_t + (1 - a) o_t-1 where U moved by less than
    // tau since the last output (static or slow surfaces), else U_t.
    pred[2] = pred[0].clone();
    if (!prev[2].empty()) {
      const cv::Mat close =
          (cv::abs(pred[0] - prev[2]) < blend_tau_m) & (prev[2] > 0.0f) & (pred[0] > 0.0f);
      const cv::Mat blend = blend_alpha * pred[0] + (1.0 - blend_alpha) * prev[2];
      blend.copyTo(pred[2], close);
    }
    const cv::Mat measured = Measured(im);
    const cv::Mat mask = MaskOrAll(im);
    raw_t.Add(im.lq_depth_m, im.target_depth_m, mask);
    cv::Mat clean;
    if (auto it = truths.find(s->sequence); it != truths.end()) {
      clean = it->second->ReadCleanDepth(s->lq_frame);
      raw_c.Add(im.lq_depth_m, clean, mask);
      const int scored = cv::countNonZero(mask & (clean > 0.0f));
      const cv::Mat flow = prev_color.empty() ? cv::Mat() : BackwardFlow(prev_color, im.lq_color);
      if (!flow.empty()) motion.Add(flow, clean, prev_clean, mask);
      for (int k = 0; k < kOracles; ++k) {
        cv::Mat averaged;
        const cv::Mat o = oracle[k].Next(k < 2 || k >= 4 ? pred[0] : im.lq_depth_m, clean,
                                         &averaged, k >= 4 ? flow : cv::Mat());
        o_t[k].Add(o, im.target_depth_m, mask);
        o_c[k].Add(o, clean, mask);
        if (scored > 0) averaged_share[k] += cv::countNonZero(averaged & mask) / double(scored);
      }
      if (scored > 0) ++averaged_frames;
    }
    for (int k = 0; k < 3; ++k) {
      t[k].Add(pred[k], im.target_depth_m, mask);
      t_same[k].Add(pred[k], im.target_depth_m, measured);
      if (!clean.empty()) {
        c[k].Add(pred[k], clean, mask);
        c_same[k].Add(pred[k], clean, measured);
        flicker[k].Add(pred[k], prev[k], clean, prev_clean, mask);
      }
      prev[k] = pred[k];
    }
    prev_clean = clean;
    prev_color = im.lq_color;
  }
  std::printf("%zu frames of fold %s streamed through %s (%zu streams)\n", samples.size(),
              split.c_str(), stack.string().c_str(), denoiser.streams());
  std::printf("%-22s %12s %12s %16s %16s %14s %13s\n", "", "vs target", "vs clean",
              "raw's px, target", "raw's px, clean", "flicker (clean)", "gross, clean");
  std::printf("%-22s %9.2f mm %9.2f mm %16s %16s %14s %12.2f%%\n", "raw LQ", raw_t.MeanMm(),
              raw_c.MeanMm(), "", "", "", raw_c.GrossPercent());
  const char* names[3] = {"U", "U -> L (streaming)", "U, recursive blend"};
  for (int k = 0; k < 3; ++k) {
    std::printf("%-22s %9.2f mm %9.2f mm %13.2f mm %13.2f mm %11.2f mm %12.2f%%\n", names[k],
                t[k].MeanMm(), c[k].MeanMm(), t_same[k].MeanMm(), c_same[k].MeanMm(),
                flicker[k].MeanMm(), c[k].GrossPercent());
  }
  const char* oracle_names[kOracles] = {"oracle: U, 4 frames",       "oracle: U, 30 frames",
                                        "oracle: raw, 4 frames",     "oracle: raw, 30 frames",
                                        "oracle: U, 4, flow-warped", "oracle: U, 30, flow-warped"};
  for (int k = 0; k < kOracles; ++k) {
    const bool raw = k == 2 || k == 3;  // compared with raw LQ, not U
    const double base = raw ? raw_t.MeanMm() : t[0].MeanMm();
    std::printf(
        "%-26s %9.2f mm %9.2f mm   (%.3f x %s; %.0f%% of the pixels averaged over > 1 frame)\n",
        oracle_names[k], o_t[k].MeanMm(), o_c[k].MeanMm(), base > 0 ? o_t[k].MeanMm() / base : 0.0,
        raw ? "raw" : "U", averaged_frames ? 100.0 * averaged_share[k] / averaged_frames : 0.0);
  }
  if (motion.frames > 0) {
    std::printf(
        "scene motion: optical flow %.2f px/frame on the mask; a pixel's clean depth stays "
        "within %.0f mm to the next frame on %.0f%% of the mask, %.0f%% after warping by the "
        "flow\n",
        motion.flow_px / motion.frames, 1e3 * OracleAverage::kSameSurfaceM,
        100.0 * motion.same / motion.frames, 100.0 * motion.same_warped / motion.frames);
  }
  const auto ratio = [](double a, double b) { return b > 0 ? a / b : 0.0; };
  std::printf(
      "L / U: %.3f against targets, %.3f against clean depth, %.3f and %.3f on raw's "
      "pixels; flicker %.3f (target: RMSE <= 0.80)\n",
      ratio(t[1].MeanMm(), t[0].MeanMm()), ratio(c[1].MeanMm(), c[0].MeanMm()),
      ratio(t_same[1].MeanMm(), t_same[0].MeanMm()), ratio(c_same[1].MeanMm(), c_same[0].MeanMm()),
      ratio(flicker[1].MeanMm(), flicker[0].MeanMm()));
  std::printf("U / raw: %.3f against targets, %.3f against clean depth\n",
              ratio(t[0].MeanMm(), raw_t.MeanMm()), ratio(c[0].MeanMm(), raw_c.MeanMm()));
  std::printf("streaming U + L %.0f ms/frame on %d threads\n", 1e3 * seconds / samples.size(),
              GetNumThreads());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("Quality of a trained UNet on a dataset's test fold, against raw LQ depth");
  std::string dataset, model_dir, temporal, split = "Ptest";
  int frames = 0, threads = 0;
  app.add_option("--dataset", dataset, "Dataset folder")->required();
  CLI::Option* model_option = app.add_option("--model", model_dir, "Model folder");
  app.add_option("--temporal", temporal,
                 "Stack folder (train --stage all): stream the fold through U and L, score both")
      ->excludes(model_option);
  double blend_alpha = 0.5, blend_tau_mm = 15.0;
  app.add_option("--blend-alpha", blend_alpha,
                 "--temporal: weight of the new frame in the recursive-blend baseline")
      ->check(CLI::Range(0.0, 1.0));
  app.add_option("--blend-tau-mm", blend_tau_mm,
                 "--temporal: the blend averages pixels whose U depth moved less than this")
      ->check(CLI::PositiveNumber);
  app.add_option("--split", split, "Fold to evaluate (P1, P2 or Ptest)");
  app.add_option("--frames", frames, "Evaluate at most this many frames, spread evenly (0 = all)");
  app.add_option("--threads", threads, "Threads (0 = all cores)");
  bool person = false;
  app.add_flag("--person", person,
               "Score the single-frame model against clean depth on the simulator's person "
               "mask (truth/mask) instead of the dataset's mask: the subject, whatever mask the "
               "dataset was built with; the prediction is masked as denoise gives it");
  CLI11_PARSE(app, argc, argv);
  if (model_dir.empty() == temporal.empty()) {
    std::fprintf(stderr, "eval_unet: pass --model MODEL or --temporal MODELS\n");
    return 2;
  }
  bench::InitBenchProcess(threads);
  torch::set_num_threads(GetNumThreads());

  // Bad input (a missing dataset or model, a broken stack) is one line and exit code 1.
  try {
    return [&]() -> int {
      const DatasetManifest manifest = ReadManifest(dataset);
      std::vector<const DatasetSample*> samples = manifest.SamplesIn({ParseFoldName(split)});
      if (samples.empty()) {
        std::fprintf(stderr, "no samples in fold %s\n", split.c_str());
        return 1;
      }
      if (!temporal.empty() && frames > 0 && static_cast<size_t>(frames) < samples.size()) {
        samples.resize(frames);  // a stream needs consecutive frames: the first ones
      } else if (frames > 0 && static_cast<size_t>(frames) < samples.size()) {
        std::vector<const DatasetSample*> spread;
        for (int k = 0; k < frames; ++k)
          spread.push_back(samples[(2 * k + 1) * samples.size() / (2 * frames)]);
        samples = spread;
      }
      std::map<std::string, std::unique_ptr<SimulationTruth>> truths;
      for (const DatasetSequence& s : manifest.sequences) {
        const fs::path seq = fs::path(s.lq_path).parent_path();
        if (fs::exists(seq / "truth.json"))
          truths[s.name] = std::make_unique<SimulationTruth>(ReadSimulationTruth(seq));
      }
      if (!temporal.empty())
        return EvalTemporal(dataset, manifest, samples, truths, temporal, split, blend_alpha,
                            blend_tau_mm * 1e-3);
      LoadedModel model = LoadModel(model_dir);
      ToChannelsLast(model.model);

      // unet_*_same: the UNet on raw's pixels only (where the LQ measured a depth), so that the
      // holes it fills (and raw leaves unscored) are not in the comparison.
      Score raw_t, unet_t, raw_c, unet_c, unet_t_same, unet_c_same;
      double infer_s = 0;
      for (const DatasetSample* s : samples) {
        const SampleImages im = LoadSample(dataset, manifest, *s);
        const auto t0 = std::chrono::steady_clock::now();
        // With --person the prediction is multiplied by the mask, as `pairdepth denoise`
        // gives it, so that the person's pixels outside the model's mask count as unanswered.
        const cv::Mat pred = DepthTensorToMat(PredictDepth(
            model.model, UNetInputFromMats(im.lq_color, im.lq_depth_m, im.mask), person));
        infer_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        raw_t.Add(im.lq_depth_m, im.target_depth_m, im.mask);
        unet_t.Add(pred, im.target_depth_m, im.mask);
        const cv::Mat measured = Measured(im);
        unet_t_same.Add(pred, im.target_depth_m, measured);
        auto it = truths.find(s->sequence);
        if (it != truths.end()) {
          const cv::Mat clean = it->second->ReadCleanDepth(s->lq_frame);
          const cv::Mat truth_mask = person ? it->second->ReadMask(s->lq_frame) > 127 : im.mask;
          raw_c.Add(im.lq_depth_m, clean, truth_mask);
          unet_c.Add(pred, clean, truth_mask);
          unet_c_same.Add(pred, clean, truth_mask & (im.lq_depth_m > 0.0f));
        }
      }
      std::printf("%zu frames of fold %s, model %s (width %d)%s\n", samples.size(), split.c_str(),
                  model_dir.c_str(), model.info.architecture.width,
                  person ? "; vs clean on the simulator's person mask" : "");
      std::printf("%-22s %12s %10s %8s %12s %10s %8s\n", "", "vs target", "coverage", "gross",
                  "vs clean", "coverage", "gross");
      auto row = [](const char* name, const Score& t, const Score& c) {
        std::printf("%-22s %9.2f mm %9.0f%% %7.2f%% %9.2f mm %9.0f%% %7.2f%%\n", name, t.MeanMm(),
                    100 * t.Coverage(), t.GrossPercent(), c.MeanMm(), 100 * c.Coverage(),
                    c.GrossPercent());
      };
      row("raw LQ", raw_t, raw_c);
      row("UNet", unet_t, unet_c);
      row("UNet on raw's pixels", unet_t_same, unet_c_same);
      std::printf("gross: the share of scored pixels off by more than 10 %% of the depth\n");
      std::printf("UNet / raw: %.3f against targets, %.3f against clean depth (target <= 0.55)\n",
                  unet_t.MeanMm() / raw_t.MeanMm(),
                  raw_c.MeanMm() > 0 ? unet_c.MeanMm() / raw_c.MeanMm() : 0.0);
      std::printf("on raw's pixels: %.3f against targets, %.3f against clean depth\n",
                  unet_t_same.MeanMm() / raw_t.MeanMm(),
                  raw_c.MeanMm() > 0 ? unet_c_same.MeanMm() / raw_c.MeanMm() : 0.0);
      std::printf("inference %.0f ms/frame on %d threads\n", 1e3 * infer_s / samples.size(),
                  GetNumThreads());
      return 0;
    }();
  } catch (const std::exception& error) {
    std::fprintf(stderr, "eval_unet: %s\n", error.what());
    return 1;
  }
}
