#include "pairdepth/align/aligner.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <limits>
#include <map>
#include <mutex>
#include <numeric>
#include <opencv2/imgproc.hpp>
#include <set>

#include "pairdepth/align/align_context.h"
#include "pairdepth/align/extrinsic.h"
#include "pairdepth/align/motion_signal.h"
#include "pairdepth/align/rematch.h"
#include "pairdepth/alignment/frame_matching.h"
#include "pairdepth/alignment/timeline.h"
#include "pairdepth/io/visualize.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/parallel.h"
#include "pairdepth/util/progress.h"
#include "pairdepth/util/stats.h"
#include "pairdepth/util/strings.h"
#include "pairdepth/util/timer.h"
#include "pairdepth/warp/warp.h"

namespace pairdepth {

void AlignOptions::Check() const {
  features.Check();
  auto fail = [](const std::string& option, const std::string& problem) {
    THROW_INPUT_ERROR << option << ": " << problem;
  };
  if (feature_width < 64) fail("--feature-width", "must be at least 64 pixels");
  if (frames < 0) fail("--frames", "must be >= 0 (0 = all)");
  if (block_length < 2) fail("--block-length", "must be at least 2");
  if (stride < 1) fail("--stride", "must be at least 1");
  if (!std::isfinite(time_offset_guess_s)) fail("--offset-guess", "must be finite");
  if (!(max_offset_s > 0.0) || !std::isfinite(max_offset_s)) fail("--max-offset", "must be > 0");
  if (!(search_window_s > 0.0)) fail("--search-window", "must be > 0");
  if (!(curve_step_s > 0.0) || curve_step_s > search_window_s) {
    fail("--curve-step", "must be > 0 and at most the search window");
  }
  if (rematch_iterations < 0) fail("--rematch-iterations", "must be >= 0");
  if (start_stride < 1) fail("--start-stride", "must be at least 1");
  if (!(rematch_radius_px > 0.0)) fail("--rematch-radius", "must be > 0");
  if (!(robust_scale_px > 0.0)) fail("--robust-scale", "must be > 0");
  if (!(frame_jitter_s >= 0.0) || frame_jitter_s > 0.1)
    fail("--frame-jitter", "must be in [0, 0.1] s");
  if (!(inlier_threshold_px > 0.0)) fail("--inlier-threshold", "must be > 0");
  if (min_inliers < 6) fail("--min-inliers", "must be at least 6");
  if (!(min_confidence >= 0.0 && min_confidence < 1.0))
    fail("--min-confidence", "must be in [0, 1)");
  if (!(max_time_offset_std_s > 0.0)) fail("--max-offset-std", "must be > 0");
  if (min_moving < 1) fail("--min-moving", "must be at least 1");
  if (!(regular_clock_jitter_s >= 0.0) || regular_clock_jitter_s > 0.1)
    fail("--regular-clock-jitter", "must be in [0, 0.1] s");
  if (!(hq_frame_jitter_s >= 0.0) || hq_frame_jitter_s > 0.1)
    fail("--hq-frame-jitter", "must be in [0, 0.1] s");
  if (time_offset_given && !std::isfinite(time_offset_s)) fail("--time-offset", "must be finite");
  if (!(max_gap_s > 0.0) || max_gap_s > 1.0) fail("--max-gap-ms", "must be in (0, 1000] ms");
  if (spread_groups < 0 || spread_groups == 1 || spread_groups == 2 || spread_groups > 64)
    fail("--spread-groups", "must be 0 (off) or 3 to 64");
  if (!(max_rotation_std_deg > 0.0)) fail("--max-rotation-std", "must be > 0");
  if (!(max_translation_std_m > 0.0)) fail("--max-translation-std", "must be > 0");
}

namespace {

// Each correspondence's reprojection error counts up to this in the loss over Δ, so that
// wrong matches do not dominate it.
constexpr double kCurveTruncationPx = 10.0;
// The inliers required per LQ frame used, at most (AlignOptions::min_inliers over the take).
constexpr size_t kMinInliersPerFrame = 20;
// Points that move at least this much carry information about Δ.
constexpr double kMovingPointM = 0.005;

// Direct (descriptor) correspondences of LQ frame i with both HQ frames of a bracket.
void AppendTriples(const AlignContext& ctx, size_t i, size_t j0, size_t j1,
                   std::vector<Correspondence>* out) {
  const auto m0 = ctx.matches.find({i, j0});
  const auto m1 = ctx.matches.find({i, j1});
  if (m0 == ctx.matches.end() || m1 == ctx.matches.end()) return;
  const Features& f_lq = ctx.lq_features.at(i);
  const Features& f0 = ctx.hq_data.at(j0).features;
  const Features& f1 = ctx.hq_data.at(j1).features;
  if (j0 == j1) {
    for (const auto& [a, b] : m0->second) {
      out->push_back(MakeTriple(ctx, i, j0, j1, f_lq.pixels[a], f0.points[b], f0.points[b]));
    }
    return;
  }
  std::map<int, int> second;
  for (const auto& [a, b] : m1->second) second[a] = b;
  for (const auto& [a, b0] : m0->second) {
    const auto it = second.find(a);
    if (it == second.end()) continue;
    const Eigen::Vector3d& p0 = f0.points[b0];
    const Eigen::Vector3d& p1 = f1.points[it->second];
    if ((p1 - p0).norm() > kMaxPointMotionM) continue;
    out->push_back(MakeTriple(ctx, i, j0, j1, f_lq.pixels[a], p0, p1));
  }
}

std::vector<Correspondence> DirectTriples(const AlignContext& ctx, double time_offset_s) {
  std::vector<Correspondence> out;
  for (size_t i : ctx.lq_used) {
    FrameBracket b;
    if (!PairAt(ctx, i, time_offset_s, &b)) continue;
    AppendTriples(ctx, i, b.hq0, b.hq1, &out);
  }
  return out;
}

// Loss of the direct triples over a grid of Δ with the extrinsic held fixed.
std::vector<LossCurvePoint> ComputeLossCurve(const AlignContext& ctx, const Rigid3d& lq_from_hq,
                                             double centre_s, double half_width_s, double step_s) {
  const int n = static_cast<int>(std::round(half_width_s / step_s));
  std::vector<LossCurvePoint> curve(2 * n + 1);
  ParallelFor(0, curve.size(), [&](size_t k) {
    const double offset = centre_s + (static_cast<int>(k) - n) * step_s;
    // Static points add the same floor at every offset; moving ones make the dip. (Moving
    // points alone give a noisier curve: many of them are descriptor mismatches.)
    double sum = 0.0;
    int n = 0;
    for (const Correspondence& c : DirectTriples(ctx, offset)) {
      sum +=
          std::min(kCurveTruncationPx, ReprojectionErrorPx(c, ctx.projection, lq_from_hq, offset));
      ++n;
    }
    curve[k].time_offset_s = offset;
    curve[k].correspondences = n;
    curve[k].loss_px = n == 0 ? kCurveTruncationPx : sum / n;
  });
  return curve;
}

// Keeps the correspondences within `threshold_px` under the estimate.
std::vector<Correspondence> Inliers(const std::vector<Correspondence>& all, const LqProjection& lq,
                                    const Rigid3d& lq_from_hq, double time_offset_s,
                                    double threshold_px) {
  std::vector<Correspondence> kept;
  for (const Correspondence& c : all) {
    if (ReprojectionErrorPx(c, lq, lq_from_hq, time_offset_s) <= threshold_px) kept.push_back(c);
  }
  return kept;
}

int CountMoving(const std::vector<Correspondence>& cs) {
  int n = 0;
  for (const Correspondence& c : cs) n += (c.hq_point1 - c.hq_point0).norm() >= kMovingPointM;
  return n;
}

std::string DescribeRecording(const Recording& r) { return r.root().string(); }

// Wall and process CPU time of each stage, into the result and the log.
class StageLog {
 public:
  explicit StageLog(AlignmentResult* result) : result_(result) {}
  void Record(const std::string& name, double wall_s, double cpu_s) {
    result_->stage_seconds.emplace_back(name, wall_s);
    result_->stage_cpu_seconds.emplace_back(name, cpu_s);
    spdlog::info("align: {} took {:.2f} s (CPU {:.2f} s)", name, wall_s, cpu_s);
  }
  void Record(const std::string& name, const StageTimer& since) {
    Record(name, since.WallSeconds(), since.CpuSeconds());
  }

 private:
  AlignmentResult* result_;
};

// ---------------------------------------------------------------------------------------
// 0. The inputs: usable timelines that can overlap.

// InputError for a timeline that is not strictly increasing, or too short to find Δ in.
void CheckTimelines(const AlignContext& ctx) {
  for (const auto& [rec, times, name] :
       {std::tuple(ctx.lq, &ctx.lq_times, "LQ"), std::tuple(ctx.hq, &ctx.hq_times, "HQ")}) {
    const std::string problem = CheckTimeline(*times);
    if (!problem.empty()) {
      THROW_INPUT_ERROR << DescribeRecording(*rec) << ": " << name << " recording: " << problem;
    }
    if (times->size() < 3 && !ctx.options.time_offset_given) {
      THROW_INPUT_ERROR << DescribeRecording(*rec) << ": " << name << " recording has "
                        << times->size()
                        << " frames; finding the clock offset needs at least 3 (a still pair "
                           "aligns with --time-offset 0)";
    }
  }
}

// With Δ given: every LQ frame with an HQ frame within the gap counts, and none is an
// InputError. A still pair (fewer paired frames than a block) has its matches from a frame
// or two, so its features are taken at twice the width (the cost is a few frames' worth);
// returns whether it is one.
bool PrepareGivenOffset(AlignContext* ctx) {
  AlignOptions& options = ctx->options;
  size_t paired = 0;
  for (const FrameMatch& m : MatchFrames(ctx->lq_times, ctx->hq_times, options.time_offset_s)) {
    paired += std::abs(m.dt_s) <= options.max_gap_s;
  }
  const bool still = paired > 0 && paired < static_cast<size_t>(options.block_length);
  if (still) {
    options.feature_width *= 2;
    spdlog::info("align: {} paired frames (a still pair): features at {} pixels wide", paired,
                 options.feature_width);
  }
  if (paired == 0) {
    THROW_INPUT_ERROR << "--time-offset " << FormatDouble(options.time_offset_s)
                      << " s pairs no LQ frame with an HQ frame within "
                      << FormatDouble(options.max_gap_s * 1e3) << " ms: LQ "
                      << DescribeRecording(*ctx->lq) << " covers "
                      << FormatDouble(ctx->lq_times.front()) << " to "
                      << FormatDouble(ctx->lq_times.back()) << " s, HQ "
                      << DescribeRecording(*ctx->hq) << " covers "
                      << FormatDouble(ctx->hq_times.front()) << " to "
                      << FormatDouble(ctx->hq_times.back())
                      << " s (t_lq = t_hq + Δ; raise --max-gap-ms or check the offset)";
  }
  return still;
}

// A take shorter than the frame budget (fewer LQ frames than --frames) has its features
// taken wider, by --frames over the frames it has, up to twice --feature-width: a short
// take's Δ rests on the few frames that carry motion, and finer keypoints fix it better,
// while the features' pixels stay within about 1.4 times those of a take that fills the
// budget. Measured (eval_align --seeds 8 --seconds 3, 90 frames each, the HQ's keypoints
// then at 960 instead of 640 px): |Δ error| worst 2.76 -> 1.07 ms, median 0.76 -> 0.57 ms,
// the extrinsic's errors within its σ both ways, the time 2.1x (docs/align.md).
void ScaleFeaturesToFrameBudget(AlignContext* ctx) {
  AlignOptions& o = ctx->options;
  const int width = ShortTakeFeatureWidth(o, ctx->lq_times.size());
  if (width == o.feature_width) return;
  o.feature_width = width;
  spdlog::info("align: a short take ({} LQ frames, --frames {}): features at {} pixels wide",
               ctx->lq_times.size(), o.frames, o.feature_width);
}

// With Δ searched: InputError unless some allowed offset leaves 0.5 s in common.
void CheckOverlap(const AlignContext& ctx) {
  const AlignOptions& options = ctx.options;
  double best = 0.0;
  for (double o = options.time_offset_guess_s - options.max_offset_s;
       o <= options.time_offset_guess_s + options.max_offset_s + 1e-12;
       o += std::max(0.01, options.max_offset_s / 200)) {
    best = std::max(best, TimeOverlapS(ctx.lq_times, ctx.hq_times, o));
  }
  if (best < 0.5) {
    THROW_INPUT_ERROR << "the recordings do not overlap in time: LQ " << DescribeRecording(*ctx.lq)
                      << " covers " << FormatDouble(ctx.lq_times.front()) << " to "
                      << FormatDouble(ctx.lq_times.back()) << " s, HQ "
                      << DescribeRecording(*ctx.hq) << " covers "
                      << FormatDouble(ctx.hq_times.front()) << " to "
                      << FormatDouble(ctx.hq_times.back()) << " s, and offsets within "
                      << FormatDouble(options.time_offset_guess_s) << " ± "
                      << FormatDouble(options.max_offset_s)
                      << " s leave under 0.5 s in common (set --offset-guess / --max-offset)";
  }
}

double MedianFramePeriodS(const std::vector<double>& times_s, double fallback_s) {
  std::vector<double> gaps;
  for (size_t j = 1; j < times_s.size(); ++j) gaps.push_back(times_s[j] - times_s[j - 1]);
  return gaps.empty() ? fallback_s : Quantile(gaps, 0.5);
}

// Each clock's stamps fitted to a frame grid (options.regular_clocks): a regular one has
// its fitted instants put in place of the stamps and its frames' time-error prior
// narrowed; recorded in `result`.
void RegularizeClocks(AlignContext* ctx, Alignment* result) {
  AlignOptions& options = ctx->options;
  for (const auto& [times, fit, record, jitter, name] :
       {std::tuple(&ctx->lq_times, &ctx->lq_clock, &result->lq_clock, &options.frame_jitter_s,
                   "LQ"),
        std::tuple(&ctx->hq_times, &ctx->hq_clock, &result->hq_clock, &options.hq_frame_jitter_s,
                   "HQ")}) {
    *fit = FitRegularClock(*times);
    record->regular = fit->regular;
    record->reason = fit->reason;
    record->period_s = fit->period_s;
    record->noise_s = fit->noise_s;
    record->outliers = fit->outliers;
    record->used = fit->regular && options.regular_clocks;
    if (record->used) {
      *times = fit->fitted_s;
      *jitter = std::min(*jitter, options.regular_clock_jitter_s);
      spdlog::info(
          "align: {} clock regular: {:.3f} fps, stamps scatter {:.2f} ms about the frame grid "
          "({} off it); using the fitted capture instants",
          name, 1.0 / fit->period_s, fit->noise_s * 1e3, fit->outliers);
    } else if (options.regular_clocks && times->size() >= 8) {
      spdlog::info("align: {} clock not regular ({}); using the stamps as they are", name,
                   fit->reason);
    }
    record->frame_jitter_s = *jitter;
  }
}

// Δ's 1-σ from the fitted clocks: the uncertainty of each fitted grid at the middle of
// the frames the solve used (what a constant shift of their instants does to Δ).
double ClockTimeOffsetStd(const AlignContext& ctx, const Alignment& result) {
  if (ctx.lq_used.empty()) return 0.0;
  double variance = 0.0;
  if (result.lq_clock.used) {
    const double s = ctx.lq_clock.MeanInstantStd(ctx.lq_clock.slots[ctx.lq_used.front()],
                                                 ctx.lq_clock.slots[ctx.lq_used.back()]);
    variance += s * s;
  }
  if (result.hq_clock.used && !result.frames.empty()) {
    size_t first = ctx.hq_times.size(), last = 0;
    for (const AlignedFrame& f : result.frames) {
      first = std::min(first, f.hq0);
      last = std::max(last, f.hq1);
    }
    if (first <= last) {
      const double s =
          ctx.hq_clock.MeanInstantStd(ctx.hq_clock.slots[first], ctx.hq_clock.slots[last]);
      variance += s * s;
    }
  }
  return std::sqrt(variance);
}

// The context before any frame is read: the effective options, the timelines (checked),
// the LQ projection and the decode reductions.
AlignContext MakeContext(const Recording& lq, const Recording& hq, const AlignOptions& options,
                         Alignment* result) {
  AlignContext ctx;
  ctx.lq = &lq;
  ctx.hq = &hq;
  ctx.options = options;
  ctx.lq_times = lq.Timestamps();
  ctx.hq_times = hq.Timestamps();
  CheckTimelines(ctx);
  RegularizeClocks(&ctx, result);
  const bool still = options.time_offset_given && PrepareGivenOffset(&ctx);
  if (!options.time_offset_given) CheckOverlap(ctx);
  if (!still) ScaleFeaturesToFrameBudget(&ctx);
  const RecordingMetadata& lq_meta = lq.metadata();
  const RecordingMetadata& hq_meta = hq.metadata();
  ctx.projection.color_camera = lq_meta.color_camera;
  ctx.projection.color_from_depth = lq_meta.color_from_depth;
  ctx.lq_reduction = DecodeReduction(lq_meta.color_camera.width, ctx.options.feature_width);
  ctx.hq_reduction = DecodeReduction(hq_meta.color_camera.width, ctx.options.feature_width);
  ctx.lq_width = lq_meta.color_camera.width;
  ctx.lq_height = lq_meta.color_camera.height;
  ctx.hq_period_s = MedianFramePeriodS(ctx.hq_times, ctx.options.max_gap_s);
  return ctx;
}

// The recordings the result belongs to.
void DescribeRecordings(const AlignContext& ctx, Alignment* result) {
  result->lq_path = ctx.lq->root().string();
  result->hq_path = ctx.hq->root().string();
  result->lq_frames = ctx.lq->NumFrames();
  result->hq_frames = ctx.hq->NumFrames();
  // The recordings' own stamps (ctx's may be the fitted clocks').
  result->lq_first_timestamp_s = ctx.lq->frames().front().timestamp_s;
  result->hq_first_timestamp_s = ctx.hq->frames().front().timestamp_s;
}

// ---------------------------------------------------------------------------------------
// 1. The window of Δ the feature search covers.

struct SearchWindow {
  double centre_s = 0.0;      // Δ is searched in centre ± half_width
  double half_width_s = 0.0;  // 0 with Δ given
};

// The HQ-clock interval any Δ in the window may pair LQ frame i with.
std::pair<double, double> HqInterval(const AlignContext& ctx, const SearchWindow& w, size_t i) {
  return std::make_pair(ctx.lq_times[i] - w.centre_s - w.half_width_s - ctx.hq_period_s,
                        ctx.lq_times[i] - w.centre_s + w.half_width_s + ctx.hq_period_s);
}

// Guess ± the search window; a single Δ when given; with a wider allowed offset, centred
// on the peak of the motion signals' cross-correlation (recorded in `result`, and an
// AlignmentRefused when they do not correlate), kept inside the allowed range.
SearchWindow FindSearchWindow(const AlignContext& ctx, const MotionSignal& lq_motion,
                              Alignment* result) {
  const AlignOptions& options = ctx.options;
  SearchWindow w;
  w.centre_s = options.time_offset_given ? options.time_offset_s : options.time_offset_guess_s;
  w.half_width_s =
      options.time_offset_given ? 0.0 : std::min(options.search_window_s, options.max_offset_s);
  if (options.time_offset_given || !(options.max_offset_s > options.search_window_s)) return w;
  const MotionSignal hq_motion = ComputeMotionSignal(*ctx.hq, "motion (HQ)");
  const auto [lag, peak] =
      CrossCorrelateMotion(lq_motion, hq_motion, options.time_offset_guess_s, options.max_offset_s);
  result->presearch_used = true;
  result->presearch_offset_s = lag;
  result->presearch_peak = peak;
  spdlog::info("align: motion cross-correlation peak {:.3f} at Δ = {:.3f} s", peak, lag);
  if (!(peak > 0.2)) {
    throw AlignmentRefused(
        "cannot narrow the clock offset: the motion of the two recordings does not "
        "correlate (peak " +
        FormatDouble(std::round(peak * 1000) / 1000) + ") within ±" +
        FormatDouble(options.max_offset_s) +
        " s; is the scene static, or are these recordings of different takes? Give "
        "--offset-guess and a smaller --max-offset if you know the offset roughly");
  }
  const double lo =
      std::max(lag - w.half_width_s, options.time_offset_guess_s - options.max_offset_s);
  const double hi =
      std::min(lag + w.half_width_s, options.time_offset_guess_s + options.max_offset_s);
  w.centre_s = 0.5 * (lo + hi);
  w.half_width_s = 0.5 * (hi - lo);
  return w;
}

// ---------------------------------------------------------------------------------------
// 2. The LQ frames used, and the HQ frames they may pair with.

// LQ frames whose whole search window has HQ frames (with Δ given: that pair at Δ).
std::vector<size_t> UsableLqFrames(const AlignContext& ctx, const SearchWindow& w) {
  std::vector<size_t> usable;
  for (size_t i = 0; i < ctx.lq_times.size(); ++i) {
    if (ctx.options.time_offset_given) {
      FrameBracket b;
      if (PairAt(ctx, i, w.centre_s, &b)) usable.push_back(i);
      continue;
    }
    const auto [a, b] = HqInterval(ctx, w, i);
    if (a >= ctx.hq_times.front() && b <= ctx.hq_times.back()) usable.push_back(i);
  }
  return usable;
}

// One block per equal segment of the usable frames: the block_length frames (every
// stride-th) with the most motion, or all a segment has when it is too short for one.
void SelectMovingBlocks(const std::vector<size_t>& usable,
                        const std::vector<double>& motion_per_frame, const AlignOptions& options,
                        std::vector<size_t>* used, std::map<size_t, int>* block_of) {
  const int block_span = (options.block_length - 1) * options.stride + 1;
  const int blocks =
      std::max(1, (options.frames + options.block_length - 1) / options.block_length);
  const size_t n = usable.size();
  for (int b = 0; b < blocks; ++b) {
    const size_t seg_begin = n * b / blocks, seg_end = n * (b + 1) / blocks;
    if (seg_end <= seg_begin + block_span - 1) {
      for (size_t k = seg_begin; k < seg_end; k += options.stride) {
        used->push_back(usable[k]);
        block_of->emplace(usable[k], b);
      }
      continue;
    }
    size_t best_start = seg_begin;
    double best_motion = -1.0;
    for (size_t s = seg_begin; s + block_span <= seg_end; ++s) {
      double m = 0.0;
      for (int k = 0; k < options.block_length; ++k)
        m += motion_per_frame[usable[s + k * options.stride]];
      if (m > best_motion) {
        best_motion = m;
        best_start = s;
      }
    }
    for (int k = 0; k < options.block_length; ++k) {
      used->push_back(usable[best_start + k * options.stride]);
      block_of->emplace(usable[best_start + k * options.stride], b);
    }
  }
}

// Fills ctx->lq_used (sorted) and ctx->lq_block: blocks of consecutive frames with the
// most motion, every stride-th frame with frames == 0, all paired ones of a still pair.
void ChooseLqFrames(const SearchWindow& w, const MotionSignal& lq_motion, AlignContext* ctx) {
  const AlignOptions& options = ctx->options;
  const std::vector<size_t> usable = UsableLqFrames(*ctx, w);
  const size_t block_length = static_cast<size_t>(options.block_length);
  if (options.time_offset_given && usable.size() < block_length) {
    // A few paired frames (still pairs): use them all, one block.
    for (size_t k = 0; k < usable.size(); k += options.stride) {
      ctx->lq_used.push_back(usable[k]);
      ctx->lq_block[usable[k]] = 0;
    }
  } else if (usable.size() < block_length) {
    THROW_INPUT_ERROR << "the recordings overlap in time for only " << usable.size()
                      << " LQ frames at offsets near " << FormatDouble(w.centre_s)
                      << " s; alignment needs at least " << options.block_length;
  } else if (options.frames == 0) {
    for (size_t k = 0; k < usable.size(); k += options.stride) {
      ctx->lq_used.push_back(usable[k]);
      ctx->lq_block[usable[k]] = static_cast<int>(ctx->lq_used.size() - 1) / options.block_length;
    }
  } else {
    std::vector<double> motion_per_frame(ctx->lq_times.size(), 0.0);
    for (size_t i = 1; i < ctx->lq_times.size(); ++i) motion_per_frame[i] = lq_motion.values[i - 1];
    SelectMovingBlocks(usable, motion_per_frame, options, &ctx->lq_used, &ctx->lq_block);
  }
  std::sort(ctx->lq_used.begin(), ctx->lq_used.end());
  ctx->lq_used.erase(std::unique(ctx->lq_used.begin(), ctx->lq_used.end()), ctx->lq_used.end());
}

// With Δ given the direct matches only start re-matching (RANSAC, one refinement), which
// then finds every used frame's correspondences, so every start_stride-th frame is enough
// (a 30 s take: 32 of 128, ~1300 RANSAC inliers) and only their brackets need raw HQ
// keypoints. Without Δ the loss curve needs every frame's direct matches, without
// re-matching they are the answer, and a take of fewer than start_stride blocks keeps all.
void ChooseStartFrames(AlignContext* ctx) {
  const AlignOptions& options = ctx->options;
  const size_t stride = static_cast<size_t>(options.start_stride);
  const bool subset = options.time_offset_given && options.rematch_iterations > 0 &&
                      ctx->lq_used.size() >= stride * options.block_length;
  for (size_t u = 0; u < ctx->lq_used.size(); ++u) {
    if (!subset || u % stride == 0) ctx->lq_start.insert(ctx->lq_used[u]);
  }
}

// The HQ frames (sorted) any candidate Δ may pair the used LQ frames with; with Δ given,
// also their neighbours for the quadratic path and the brackets of frames that are not
// start frames, named in *track_only (read without keypoints).
std::vector<size_t> NeededHqFrames(const AlignContext& ctx, const SearchWindow& w,
                                   std::set<size_t>* track_only) {
  std::set<size_t> needed;
  for (size_t i : ctx.lq_used) {
    if (ctx.options.time_offset_given) {
      FrameBracket b;
      if (PairAt(ctx, i, w.centre_s, &b)) {
        std::set<size_t>& into = ctx.lq_start.count(i) > 0 ? needed : *track_only;
        into.insert(b.hq0);
        into.insert(b.hq1);
        // The neighbours that complete a bracket to three for the quadratic path: only
        // tracked into, so read without keypoints.
        if (ctx.options.quadratic_motion && b.hq0 != b.hq1) {
          if (b.hq0 > 0) track_only->insert(b.hq0 - 1);
          if (b.hq1 + 1 < ctx.hq_times.size()) track_only->insert(b.hq1 + 1);
        }
      }
      continue;
    }
    const auto [a, b] = HqInterval(ctx, w, i);
    auto it = std::lower_bound(ctx.hq_times.begin(), ctx.hq_times.end(), a);
    if (it != ctx.hq_times.begin()) --it;
    for (; it != ctx.hq_times.end() && *it <= b; ++it) needed.insert(it - ctx.hq_times.begin());
    if (it != ctx.hq_times.end()) needed.insert(it - ctx.hq_times.begin());
  }
  for (size_t j : needed) track_only->erase(j);
  needed.insert(track_only->begin(), track_only->end());
  return std::vector<size_t>(needed.begin(), needed.end());
}

// ---------------------------------------------------------------------------------------
// 3. Features, once per frame.

// The feature-resolution colour cameras and scales, from the decoded size of a first frame.
void SetFeatureCameras(size_t hq_frame, AlignContext* ctx) {
  const PinholeCamera& lq_color = ctx->lq->metadata().color_camera;
  const PinholeCamera& hq_color = ctx->hq->metadata().color_camera;
  const cv::Mat probe_lq = ctx->lq->ReadGray(ctx->lq_used.front(), ctx->lq_reduction);
  ctx->lq_feature_camera = lq_color.Rescaled(probe_lq.cols, probe_lq.rows);
  ctx->lq_scale = static_cast<double>(probe_lq.cols) / lq_color.width;
  const cv::Mat probe_hq = ctx->hq->ReadGray(hq_frame, ctx->hq_reduction);
  ctx->hq_feature_camera = hq_color.Rescaled(probe_hq.cols, probe_hq.rows);
  ctx->hq_scale = static_cast<double>(probe_hq.cols) / hq_color.width;
}

// LQ frame i's keypoints and, when re-matching refines them, its contrast-normalised grey.
Features LqFrameFeatures(const AlignContext& ctx, size_t i, cv::Mat* normalized) {
  const cv::Mat gray = ctx.lq->ReadGray(i, ctx.lq_reduction);
  THROW_CHECK_EQ(gray.cols, ctx.lq_feature_camera.width);
  if (ctx.options.refine_keypoints && ctx.options.rematch_iterations > 0) {
    *normalized = ContrastNormalized(gray);
  }
  return ExtractFeatures(gray, ctx.lq_scale, ctx.options.features);
}

// HQ frame j decoded for the solver: grey colour, depth (InputError when it has no valid
// pixel), depth in the colour camera, and keypoints lifted to 3D in the HQ depth frame.
HqFrameData ReadHqFrame(const AlignContext& ctx, const DepthWarper& hq_to_color, size_t j) {
  const Recording& hq = *ctx.hq;
  const RecordingMetadata& hq_meta = hq.metadata();
  const AlignOptions& options = ctx.options;
  HqFrameData data;
  data.gray = hq.ReadGray(j, ctx.hq_reduction);
  data.depth_m = hq.ReadDepthMeters(j);
  if (cv::countNonZero(data.depth_m) == 0) {
    THROW_INPUT_ERROR << hq.DepthPath(j).string()
                      << ": HQ depth has no valid pixel; alignment lifts HQ keypoints "
                         "to 3D with HQ depth";
  }
  data.color_view_depth_m = hq_to_color.Warp(data.depth_m, hq_meta.color_from_depth);
  if (ctx.hq_track_only.count(j) > 0) return data;  // tracked into, never matched
  // Detect on at most --feature-width pixels (SIFT's cost grows fast with size; its
  // scale invariance covers the HQ camera's finer angular resolution), but keep the
  // larger decode for reprojecting HQ colour into the LQ view.
  if (data.gray.cols > options.feature_width * 5 / 4) {
    cv::Mat small;
    const double f = static_cast<double>(options.feature_width) / data.gray.cols;
    cv::resize(data.gray, small, cv::Size(), f, f, cv::INTER_AREA);
    data.features = ExtractFeatures(
        small, static_cast<double>(small.cols) / hq_meta.color_camera.width, options.features);
  } else {
    data.features = ExtractFeatures(data.gray, ctx.hq_scale, options.features);
  }
  const Rigid3d depth_from_color = hq_meta.color_from_depth.Inverse();
  std::vector<bool> keep(data.features.size(), false);
  data.features.points.resize(data.features.size());
  for (size_t q = 0; q < data.features.size(); ++q) {
    const Eigen::Vector2d reduced = (data.features.pixels[q].array() + 0.5) * ctx.hq_scale - 0.5;
    keep[q] = LiftPixel(data.color_view_depth_m, ctx.hq_feature_camera, reduced, depth_from_color,
                        &data.features.points[q]);
  }
  data.features.Select(keep);
  return data;
}

// Fills ctx->lq_features (the used LQ frames) and ctx->hq_data (`hq_frames`).
void ComputeFeatures(const std::vector<size_t>& hq_frames, AlignContext* ctx) {
  SetFeatureCameras(hq_frames.front(), ctx);
  const DepthWarper hq_to_color(ctx->hq->metadata().depth_camera, ctx->hq_feature_camera,
                                SplatOptions());
  // Every entry exists before the parallel loop fills them.
  for (size_t i : ctx->lq_used) {
    ctx->lq_features[i];
    ctx->lq_normalized[i];
  }
  for (size_t j : hq_frames) ctx->hq_data[j];
  const size_t n_lq = ctx->lq_used.size();
  ProgressBar progress("features", n_lq + hq_frames.size(), "frames");
  std::mutex mutex;
  ParallelFor(0, n_lq + hq_frames.size(), [&](size_t k) {
    if (k < n_lq) {
      const size_t i = ctx->lq_used[k];
      ctx->lq_features.at(i) = LqFrameFeatures(*ctx, i, &ctx->lq_normalized.at(i));
    } else {
      const size_t j = hq_frames[k - n_lq];
      ctx->hq_data.at(j) = ReadHqFrame(*ctx, hq_to_color, j);
    }
    std::lock_guard<std::mutex> lock(mutex);
    progress.Advance();
  });
}

// ---------------------------------------------------------------------------------------
// 4. Matches of every used LQ frame with the HQ frames of its window, into ctx->matches.

void MatchWindowFrames(const std::vector<size_t>& hq_frames, const SearchWindow& w,
                       AlignContext* ctx) {
  std::vector<std::pair<size_t, size_t>> pairs;
  for (size_t i : ctx->lq_start) {
    const auto [a, b] = HqInterval(*ctx, w, i);
    for (size_t j : hq_frames) {
      if (ctx->hq_track_only.count(j) > 0) continue;
      if (ctx->hq_times[j] >= a - ctx->hq_period_s && ctx->hq_times[j] <= b + ctx->hq_period_s)
        pairs.emplace_back(i, j);
    }
  }
  for (const auto& p : pairs) ctx->matches[p];
  ProgressBar progress("matching", pairs.size(), "pairs");
  std::mutex mutex;
  ParallelFor(0, pairs.size(), [&](size_t k) {
    const auto [i, j] = pairs[k];
    ctx->matches.at(pairs[k]) =
        MatchFeatures(ctx->lq_features.at(i), ctx->hq_data.at(j).features, ctx->options.features);
    std::lock_guard<std::mutex> lock(mutex);
    progress.Advance();
  });
}

// ---------------------------------------------------------------------------------------
// 5. The robust start.

// --min-inliers, but no more than kMinInliersPerFrame per LQ frame used (a still pair
// has one frame; whether its extrinsic is determined is the σ test's to say).
int RequiredInliers(const AlignContext& ctx) {
  return static_cast<int>(
      std::min<size_t>(ctx.options.min_inliers, kMinInliersPerFrame * ctx.lq_used.size()));
}

// The direct matches of every used LQ frame with its nearest HQ frame at Δ, as static
// correspondences.
std::vector<Correspondence> NearestFrameMatches(const AlignContext& ctx, double time_offset_s) {
  std::vector<Correspondence> pooled;
  for (const FrameMatch& m : MatchFrames(ctx.lq_times, ctx.hq_times, time_offset_s)) {
    if (!ctx.lq_features.count(m.lq)) continue;
    const auto it = ctx.matches.find({m.lq, m.hq});
    if (it == ctx.matches.end()) continue;
    const Features& f_lq = ctx.lq_features.at(m.lq);
    const Features& f_hq = ctx.hq_data.at(m.hq).features;
    for (const auto& [a, b] : it->second) {
      pooled.push_back(
          Correspondence::Static(f_lq.pixels[a], f_hq.points[b], static_cast<int>(m.lq)));
    }
  }
  return pooled;
}

// The extrinsic to start from: the given one, or RANSAC PnP over the nearest-frame matches
// at the window's centre refined with Δ held (AlignmentRefused when too few agree).
Rigid3d RobustStart(const AlignContext& ctx, double centre_s, int min_inliers) {
  const AlignOptions& options = ctx.options;
  if (options.extrinsic_given) return options.extrinsic;
  const std::vector<Correspondence> pooled = NearestFrameMatches(ctx, centre_s);
  RansacResult ransac;
  // The start needs a quarter of the inliers required at the end: a still pair has one
  // frame of direct matches, and re-matching finds the rest.
  if (!EstimateExtrinsicRansac(pooled, ctx.projection, options.inlier_threshold_px,
                               std::max(12, min_inliers / 4), &ransac)) {
    throw AlignmentRefused(
        "cannot fix the extrinsic: only " + std::to_string(pooled.size()) +
        " keypoint matches between LQ and HQ colour over " + std::to_string(ctx.lq_start.size()) +
        " frames, and fewer than " + std::to_string(std::max(12, min_inliers / 4)) +
        " (a quarter of the " + std::to_string(min_inliers) +
        " inliers required, --min-inliers) agree on one rig pose. Are the cameras looking at the "
        "same textured scene, is HQ depth valid where the keypoints are, and is the scene lit?");
  }
  std::vector<Correspondence> inliers;
  for (int k : ransac.inliers) inliers.push_back(pooled[k]);
  RefineOptions refine;
  refine.robust_scale_px = options.robust_scale_px;
  refine.refine_time_offset = false;
  refine.compute_covariance = false;
  const Rigid3d lq_from_hq =
      RefineExtrinsic(inliers, ctx.projection, ransac.lq_from_hq, centre_s, refine).lq_from_hq;
  spdlog::info("align: RANSAC start from {} of {} matches", ransac.inliers.size(), pooled.size());
  return lq_from_hq;
}

// ---------------------------------------------------------------------------------------
// 6. Coarse Δ and joint refinement.

struct Estimate {
  Rigid3d lq_from_hq;
  double time_offset_s = 0.0;
};

// The joint solve's options (without the covariance; the final solve adds it).
RefineOptions JointRefineOptions(const AlignOptions& options) {
  RefineOptions refine;
  refine.robust_scale_px = options.robust_scale_px;
  refine.compute_covariance = false;
  refine.frame_time_jitter_s = options.frame_jitter_s;
  refine.hq_frame_time_jitter_s = options.hq_frame_jitter_s;
  refine.refine_time_offset = !options.time_offset_given;
  refine.refine_extrinsic = !options.extrinsic_given;
  return refine;
}

// Δ at the minimum of a coarse loss curve with the start extrinsic, then joint refinements
// on the direct triples near the estimate until Δ settles (at most 4; 1 with Δ given).
Estimate CoarseSearch(const AlignContext& ctx, const SearchWindow& w, const Rigid3d& start,
                      const RefineOptions& refine) {
  const AlignOptions& options = ctx.options;
  const double centre = w.centre_s, window = w.half_width_s;
  Estimate e{start, centre};
  if (!options.time_offset_given) {
    const double coarse_step = std::max(options.curve_step_s, 0.001);
    const std::vector<LossCurvePoint> curve =
        ComputeLossCurve(ctx, e.lq_from_hq, centre, window, coarse_step);
    e.time_offset_s =
        std::min_element(curve.begin(), curve.end(), [](const auto& a, const auto& b) {
          return a.loss_px < b.loss_px;
        })->time_offset_s;
  }
  for (int round = 0; round < (options.time_offset_given ? 1 : 4); ++round) {
    const std::vector<Correspondence> triples =
        Inliers(DirectTriples(ctx, e.time_offset_s), ctx.projection, e.lq_from_hq, e.time_offset_s,
                3 * kCurveTruncationPx);
    const RefineResult solution =
        RefineExtrinsic(triples, ctx.projection, e.lq_from_hq, e.time_offset_s, refine);
    const bool settled = std::abs(solution.time_offset_s - e.time_offset_s) < 1e-5;
    e.lq_from_hq = solution.lq_from_hq;
    e.time_offset_s = std::clamp(solution.time_offset_s, centre - window, centre + window);
    if (settled) break;
  }
  return e;
}

// ---------------------------------------------------------------------------------------
// 7. Re-matching, the final solve and the uncertainties.

struct Rematched {
  Estimate estimate;
  std::vector<Correspondence> inliers;  // within the inlier threshold under `estimate`
  int iterations = 0;                   // rounds whose correspondences were used
  double wall_s = 0.0, cpu_s = 0.0;     // time of the re-matching alone (not the solves)
};

// Rounds of re-matching against HQ colour reprojected into the LQ view with the estimate
// and joint refinement on what it finds, until the estimate stops changing.
Rematched Rematch(const AlignContext& ctx, const SearchWindow& w, const Estimate& start,
                  const RefineOptions& refine, int min_inliers) {
  const AlignOptions& options = ctx.options;
  const double centre = w.centre_s, window = w.half_width_s;
  const RematchWarpers warpers(ctx);
  Rematched r;
  r.estimate = start;
  Rigid3d& lq_from_hq = r.estimate.lq_from_hq;
  double& offset = r.estimate.time_offset_s;
  r.inliers = Inliers(DirectTriples(ctx, offset), ctx.projection, lq_from_hq, offset,
                      options.inlier_threshold_px);
  for (int it = 0; it < options.rematch_iterations; ++it) {
    const double radius = it == 0 ? options.rematch_radius_px : 0.67 * options.rematch_radius_px;
    const StageTimer rematch_timer;
    const std::vector<Correspondence> rematched =
        RematchedTriples(ctx, warpers, lq_from_hq, offset, radius);
    r.wall_s += rematch_timer.WallSeconds();
    r.cpu_s += rematch_timer.CpuSeconds();
    // Re-matching that finds far fewer correspondences than the current set (tiny images,
    // where the eroded reprojected view leaves little) must not replace it: a solve on a
    // handful of points goes anywhere.
    if (rematched.size() < std::max<size_t>(min_inliers, r.inliers.size() / 2)) {
      spdlog::info("align: re-match {} found only {} correspondences (have {}); keeping those",
                   it + 1, rematched.size(), r.inliers.size());
      break;
    }
    const Rigid3d before = lq_from_hq;
    const double offset_before = offset;
    const RefineResult solution =
        RefineExtrinsic(rematched, ctx.projection, lq_from_hq, offset, refine);
    lq_from_hq = solution.lq_from_hq;
    offset = std::clamp(solution.time_offset_s, centre - window, centre + window);
    r.inliers = Inliers(rematched, ctx.projection, lq_from_hq, offset, options.inlier_threshold_px);
    r.iterations = it + 1;
    const double dr = RotationDifferenceDeg(before, lq_from_hq);
    const double dt = TranslationDifferenceM(before, lq_from_hq);
    spdlog::info(
        "align: re-match {}: {} correspondences, {} inliers, change {:.4f} deg {:.2f} mm "
        "{:.3f} ms",
        it + 1, rematched.size(), r.inliers.size(), dr, dt * 1e3, (offset - offset_before) * 1e3);
    if (dr < 0.002 && dt < 1e-4 && std::abs(offset - offset_before) < 5e-5) break;
  }
  return r;
}

// The final joint solve on the inliers (`refine` with the covariance), its covariance σs
// into `result`. *covariance_ok: whether the covariance bounds the solution (nothing to
// bound when both Δ and the extrinsic are given).
Estimate FinalSolve(const AlignContext& ctx, const std::vector<Correspondence>& inliers,
                    const Estimate& start, const RefineOptions& refine, bool* covariance_ok,
                    Alignment* result) {
  const RefineResult solution =
      RefineExtrinsic(inliers, ctx.projection, start.lq_from_hq, start.time_offset_s, refine);
  *covariance_ok =
      solution.covariance_ok || (ctx.options.time_offset_given && ctx.options.extrinsic_given);
  result->covariance_time_offset_std_s = solution.time_offset_std_s;
  result->covariance_rotation_std_deg = solution.rotation_std_deg;
  result->covariance_translation_std_m = solution.translation_std_m;
  result->rotation_translation_correlation = solution.rotation_translation_correlation;
  return {solution.lq_from_hq, solution.time_offset_s};
}

// The spread of the solution re-solved with each group of `grouped` (by
// Correspondence::group) left out in turn.
Alignment::Spread LeaveGroupsOut(const AlignContext& ctx, std::vector<Correspondence> grouped,
                                 const Estimate& e, const RefineOptions& refine) {
  TakeCorrespondences take;
  take.projection = ctx.projection;
  take.time_offset_s = e.time_offset_s;
  take.refine_time_offset = refine.refine_time_offset;
  take.correspondences = std::move(grouped);
  RigRefineResult rig;
  rig.lq_from_hq = e.lq_from_hq;
  rig.time_offset_s = {e.time_offset_s};
  const SolutionSpread spread = JackknifeSpread({take}, rig, refine);
  Alignment::Spread out;
  out.groups = spread.groups;
  out.time_offset_std_s = spread.time_offset_std_s[0];
  out.rotation_std_deg = spread.rotation_std_deg;
  out.translation_std_m = spread.translation_std_m;
  return out;
}

// The spreads with groups of the final correspondences left out, into `result`: image
// tiles (3 × 3), and frame blocks (merged to spread_groups) when the take has at least 4.
void MeasureSpreads(const AlignContext& ctx, const std::vector<Correspondence>& inliers,
                    const Estimate& e, const RefineOptions& refine, Alignment* result) {
  if (!(ctx.options.spread_groups > 0 && !inliers.empty())) return;
  // Blocks renumbered 0..blocks-1 in order.
  std::map<int, int> renumber;
  for (const auto& [frame, block] : ctx.lq_block) renumber.emplace(block, 0);
  int blocks = 0;
  for (auto& [block, index] : renumber) index = blocks++;
  const int groups = std::min(ctx.options.spread_groups, blocks);
  const StageTimer spread_timer;
  std::vector<Correspondence> by_tile = inliers;
  for (Correspondence& c : by_tile) c.group = ImageTile3x3(c.lq_pixel, ctx.lq_width, ctx.lq_height);
  result->spread_tiles = LeaveGroupsOut(ctx, std::move(by_tile), e, refine);
  if (blocks >= 4) {
    std::vector<Correspondence> by_block = inliers;
    for (Correspondence& c : by_block) {
      c.group = renumber.at(ctx.lq_block.at(static_cast<size_t>(c.frame))) * groups / blocks;
    }
    result->spread_blocks = LeaveGroupsOut(ctx, std::move(by_block), e, refine);
  }
  spdlog::info("align: spread over {} image tiles and {} frame-block groups took {:.2f} s",
               result->spread_tiles.groups, result->spread_blocks.groups,
               spread_timer.WallSeconds());
}

// ---------------------------------------------------------------------------------------
// 8. The reported curve, the statistics and the verdicts.

// The loss curve over the window (direct matches, final extrinsic) and the confidence
// that it singles out Δ, into `result` (nothing with Δ given).
void ReportLossCurve(const AlignContext& ctx, const SearchWindow& w, const Estimate& e,
                     Alignment* result) {
  const AlignOptions& options = ctx.options;
  if (options.time_offset_given) return;
  const double offset = e.time_offset_s;
  result->loss_curve =
      ComputeLossCurve(ctx, e.lq_from_hq, w.centre_s, w.half_width_s, options.curve_step_s);
  double at_best = std::numeric_limits<double>::max();
  std::vector<double> far;
  for (const LossCurvePoint& p : result->loss_curve) {
    if (std::abs(p.time_offset_s - offset) <= 0.5 * options.curve_step_s + 1e-9) {
      at_best = std::min(at_best, p.loss_px);
    }
    if (std::abs(p.time_offset_s - offset) >= ctx.hq_period_s) far.push_back(p.loss_px);
  }
  if (at_best == std::numeric_limits<double>::max()) {
    // Δ outside the sampled grid (at its edge): evaluate directly.
    at_best = ComputeLossCurve(ctx, e.lq_from_hq, offset, 0.0, options.curve_step_s)[0].loss_px;
  }
  const double far_loss = far.empty() ? at_best : Quantile(far, 0.5);
  result->confidence = far_loss > 0 ? std::clamp(1.0 - at_best / far_loss, 0.0, 1.0) : 0.0;
}

// The solution, where Δ and the extrinsic came from, and their σs: the largest of the
// covariance's and the spreads' (a given Δ has σ 0, a given extrinsic keeps its own).
void ReportEstimate(const AlignOptions& options, const Estimate& e, Alignment* result) {
  const Alignment::Spread& tiles = result->spread_tiles;
  const Alignment::Spread& blocks = result->spread_blocks;
  result->time_offset_std_s = std::max(
      {result->covariance_time_offset_std_s, tiles.time_offset_std_s, blocks.time_offset_std_s});
  if (options.time_offset_given) result->time_offset_std_s = 0.0;
  result->time_offset_s = e.time_offset_s;
  result->time_offset_source = options.time_offset_given ? "given" : "estimated";
  result->lq_from_hq = e.lq_from_hq;
  if (options.extrinsic_given) {
    result->extrinsic_source =
        options.extrinsic_source.empty() ? "given" : options.extrinsic_source;
    result->rotation_std_deg = options.extrinsic_rotation_std_deg;
    result->translation_std_m = options.extrinsic_translation_std_m;
  } else {
    result->rotation_std_deg = std::max(
        {result->covariance_rotation_std_deg, tiles.rotation_std_deg, blocks.rotation_std_deg});
    result->translation_std_m = std::max(
        {result->covariance_translation_std_m, tiles.translation_std_m, blocks.translation_std_m});
  }
}

// Each used LQ frame: its bracket at Δ and the residuals of its correspondences.
std::vector<AlignedFrame> AlignedFrames(const AlignContext& ctx,
                                        const std::map<size_t, std::vector<double>>& errors,
                                        double time_offset_s) {
  std::vector<AlignedFrame> frames;
  for (size_t i : ctx.lq_used) {
    AlignedFrame f;
    f.lq = i;
    FrameBracket b;
    if (PairAt(ctx, i, time_offset_s, &b)) {
      f.hq0 = b.hq0;
      f.hq1 = b.hq1;
      f.alpha = b.alpha;
    }
    const auto it = errors.find(i);
    if (it != errors.end()) {
      f.correspondences = static_cast<int>(it->second.size());
      f.inliers =
          static_cast<int>(std::count_if(it->second.begin(), it->second.end(), [&](double e) {
            return e <= ctx.options.inlier_threshold_px;
          }));
      f.median_px = Quantile(it->second, 0.5);
    }
    frames.push_back(f);
  }
  return frames;
}

// The final correspondences' residuals (overall and per frame), how many move, and the
// depth of their points in the LQ camera, into `result`.
void ReportResiduals(const AlignContext& ctx, const std::vector<Correspondence>& final_set,
                     const Estimate& e, Alignment* result) {
  result->moving_correspondences = CountMoving(final_set);
  result->quadratic_correspondences = 0;
  for (const Correspondence& c : final_set) {
    result->quadratic_correspondences +=
        c.quadratic && (c.hq_point1 - c.hq_point0).norm() >= kMovingPointM;
  }
  std::vector<double> depths;
  for (const Correspondence& c : final_set) {
    depths.push_back((e.lq_from_hq * c.PointAt(e.time_offset_s)).z());
  }
  result->inlier_depth_median_m = Quantile(depths, 0.5);
  result->inlier_depth_p10_m = Quantile(depths, 0.1);
  result->inlier_depth_p90_m = Quantile(depths, 0.9);
  std::vector<double> errors;
  std::map<size_t, std::vector<double>> per_frame;
  for (const Correspondence& c : final_set) {
    const double err = ReprojectionErrorPx(c, ctx.projection, e.lq_from_hq, e.time_offset_s);
    errors.push_back(err);
    per_frame[c.frame].push_back(err);
  }
  result->correspondences = static_cast<int>(final_set.size());
  result->inliers = static_cast<int>(std::count_if(errors.begin(), errors.end(), [&](double err) {
    return err <= ctx.options.inlier_threshold_px;
  }));
  result->median_px = Quantile(errors, 0.5);
  result->p90_px = Quantile(errors, 0.9);
  result->frames = AlignedFrames(ctx, per_frame, e.time_offset_s);
}

// AlignmentRefused with fewer than `min_inliers` inliers after refinement.
void CheckEnoughInliers(const AlignOptions& options, int min_inliers, const Alignment& result) {
  if (result.inliers >= min_inliers) return;
  throw AlignmentRefused("cannot fix the extrinsic: " + std::to_string(result.inliers) +
                         " inlier correspondences after refinement, fewer than the " +
                         std::to_string(min_inliers) + " required (--min-inliers " +
                         std::to_string(options.min_inliers) + ", at most " +
                         std::to_string(kMinInliersPerFrame) + " per LQ frame used)");
}

// An estimated extrinsic whose σ exceeds its bounds is not determined: AlignmentRefused,
// or with keep_undetermined flagged in `result` with the reason as a warning.
void CheckExtrinsicDetermined(const AlignOptions& options, Alignment* result) {
  if (options.extrinsic_given) return;
  if (!(result->rotation_std_deg > options.max_rotation_std_deg ||
        result->translation_std_m > options.max_translation_std_m)) {
    return;
  }
  const Alignment::Spread& tiles = result->spread_tiles;
  const Alignment::Spread& blocks = result->spread_blocks;
  char what[1024];
  std::snprintf(what, sizeof(what),
                "the extrinsic is not determined: its 1-sigma uncertainty is %.3f deg and "
                "%.1f mm (--max-rotation-std %.2f deg, --max-translation-std-mm %.0f; the "
                "covariance says %.3f deg and %.1f mm; the solutions with each of %d image "
                "tiles left out spread %.3f deg and %.1f mm, with each of %d groups of frame "
                "blocks %.3f deg and %.1f mm; rotation and translation correlate %.3f). The "
                "%d inlier points lie at %.2f-%.2f m (10-90 %%) from the LQ camera: rotation "
                "and translation trade off when the matched points are nearly planar or "
                "cover little of the image. Record texture at several depths across the view "
                "(room walls, furniture within the HQ range), or give a known rig with "
                "--extrinsic",
                result->rotation_std_deg, result->translation_std_m * 1e3,
                options.max_rotation_std_deg, options.max_translation_std_m * 1e3,
                result->covariance_rotation_std_deg, result->covariance_translation_std_m * 1e3,
                tiles.groups, tiles.rotation_std_deg, tiles.translation_std_m * 1e3, blocks.groups,
                blocks.rotation_std_deg, blocks.translation_std_m * 1e3,
                result->rotation_translation_correlation, result->inliers,
                result->inlier_depth_p10_m, result->inlier_depth_p90_m);
  if (!options.keep_undetermined) {
    throw AlignmentRefused(std::string(what) + " (--keep-undetermined writes it, flagged)");
  }
  result->extrinsic_determined = false;
  result->warnings.push_back(what);
  spdlog::warn("align: {}", what);
}

// An estimated Δ is refused (AlignmentRefused) when too few points move, the loss does not
// single it out, or its σ is unbounded or above max_time_offset_std_s.
void CheckTimeOffsetDetermined(const AlignContext& ctx, bool covariance_ok,
                               const Alignment& result) {
  const AlignOptions& options = ctx.options;
  if (options.time_offset_given) return;
  if (!(result.moving_correspondences < options.min_moving ||
        result.confidence < options.min_confidence || !covariance_ok ||
        result.time_offset_std_s > options.max_time_offset_std_s)) {
    return;
  }
  const double frame_ms = ctx.hq_period_s * 1e3;
  throw AlignmentRefused(
      "cannot fix the clock offset: " + std::to_string(result.moving_correspondences) +
      " matched points move between HQ frames (--min-moving " + std::to_string(options.min_moving) +
      "), the loss over Δ has confidence " +
      FormatDouble(std::round(result.confidence * 1000) / 1000) + " (--min-confidence " +
      FormatDouble(options.min_confidence) + ") and Δ's uncertainty is " +
      (covariance_ok ? FormatDouble(std::round(result.time_offset_std_s * 1e5) / 100) + " ms"
                     : std::string("unbounded")) +
      ". The scene looks static over the frames used: record someone moving in view of both "
      "cameras (one frame is " +
      FormatDouble(std::round(frame_ms * 10) / 10) +
      " ms, and a static scene looks the same at every offset). If the sensors are "
      "synchronised, or these are still captures, give the offset: --time-offset 0 (the "
      "extrinsic is solved alone).");
}

}  // namespace

int ShortTakeFeatureWidth(const AlignOptions& o, size_t lq_frames) {
  if (!o.short_take_features || o.frames <= 0) return o.feature_width;
  const size_t stride = static_cast<size_t>(std::max(1, o.stride));
  const size_t available = (lq_frames + stride - 1) / stride;
  if (available == 0 || available >= static_cast<size_t>(o.frames)) return o.feature_width;
  const double factor = std::min(2.0, static_cast<double>(o.frames) / available);
  return static_cast<int>(std::lround(o.feature_width * factor));
}

AlignmentResult AlignRecordings(const Recording& lq, const Recording& hq,
                                const AlignOptions& requested) {
  requested.Check();
  const StageTimer start;
  AlignmentResult result;
  StageLog log(&result);
  // The effective options: a still pair's or a short take's features are taken wider
  // (PrepareGivenOffset, ScaleFeaturesToFrameBudget).
  AlignContext ctx = MakeContext(lq, hq, requested, &result);
  const AlignOptions& options = ctx.options;
  result.feature_width_used = options.feature_width;
  DescribeRecordings(ctx, &result);

  // 1. Motion signals, and the cross-correlation pre-search for wide offset ranges.
  StageTimer t;
  const MotionSignal lq_motion = ComputeMotionSignal(lq, "motion (LQ)");
  const SearchWindow window = FindSearchWindow(ctx, lq_motion, &result);
  log.Record("motion signal", t);

  // 2. LQ frames: blocks of consecutive frames with the most motion; 3. their features
  // and those of the HQ frames near them.
  t = StageTimer();
  ChooseLqFrames(window, lq_motion, &ctx);
  ChooseStartFrames(&ctx);
  result.start_frames = static_cast<int>(ctx.lq_start.size());
  const std::vector<size_t> hq_frames = NeededHqFrames(ctx, window, &ctx.hq_track_only);
  spdlog::info("align: {} LQ frames in blocks ({} for the start), {} HQ frames near them",
               ctx.lq_used.size(), ctx.lq_start.size(), hq_frames.size());
  ComputeFeatures(hq_frames, &ctx);
  log.Record("features", t);

  // 4. Matches of every LQ frame with the HQ frames of its window, cached.
  t = StageTimer();
  MatchWindowFrames(hq_frames, window, &ctx);
  log.Record("matching", t);

  // 5. Robust start at the window's centre: nearest-frame matches, RANSAC PnP.
  t = StageTimer();
  const int min_inliers = RequiredInliers(ctx);
  const Rigid3d start_extrinsic = RobustStart(ctx, window.centre_s, min_inliers);
  log.Record("robust start", t);

  // 6. Coarse Δ from the loss curve, then joint refinement.
  t = StageTimer();
  const RefineOptions refine = JointRefineOptions(options);
  const Estimate coarse = CoarseSearch(ctx, window, start_extrinsic, refine);
  log.Record("coarse search", t);

  // 7. Re-match against HQ colour reprojected into the LQ view; refine; repeat. Then the
  // final solve with the covariance, and the spreads with the same options.
  t = StageTimer();
  const Rematched rematched = Rematch(ctx, window, coarse, refine, min_inliers);
  result.rematch_iterations = rematched.iterations;
  RefineOptions final_refine = refine;
  final_refine.compute_covariance = true;
  bool covariance_ok = false;
  const Estimate solution =
      FinalSolve(ctx, rematched.inliers, rematched.estimate, final_refine, &covariance_ok, &result);
  MeasureSpreads(ctx, rematched.inliers, solution, final_refine, &result);
  // Reported apart: warping HQ colour into the LQ view, detecting and matching there
  // ("re-matching"), and the Ceres solves between ("refinement").
  log.Record("re-matching", rematched.wall_s, rematched.cpu_s);
  log.Record("refinement", t.WallSeconds() - rematched.wall_s, t.CpuSeconds() - rematched.cpu_s);

  // 8. The reported curve (direct matches, final extrinsic), the statistics, the verdicts.
  t = StageTimer();
  ReportLossCurve(ctx, window, solution, &result);
  ReportEstimate(options, solution, &result);
  ReportResiduals(ctx, rematched.inliers, solution, &result);
  if (!options.time_offset_given) {
    result.clock_time_offset_std_s = ClockTimeOffsetStd(ctx, result);
    result.time_offset_std_s = std::hypot(result.time_offset_std_s, result.clock_time_offset_std_s);
  }
  result.final_correspondences = rematched.inliers;
  result.projection = ctx.projection;
  log.Record("statistics", t);
  log.Record("total", start.WallSeconds(), start.CpuSeconds());

  CheckEnoughInliers(options, min_inliers, result);
  CheckExtrinsicDetermined(options, &result);
  CheckTimeOffsetDetermined(ctx, covariance_ok, result);
  return result;
}

}  // namespace pairdepth
