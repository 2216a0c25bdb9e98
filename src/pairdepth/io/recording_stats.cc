#include "pairdepth/io/recording_stats.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <mutex>
#include <sstream>

#include "pairdepth/util/check.h"
#include "pairdepth/util/parallel.h"
#include "pairdepth/util/progress.h"
#include "pairdepth/util/stats.h"

namespace pairdepth {

void RecordingStatsOptions::Check() const {
  if (sample_frames < 0) {
    THROW_INPUT_ERROR << "--sample-frames: must be >= 0 (0 = every frame), got " << sample_frames;
  }
  if (!std::isfinite(gap_factor) || gap_factor <= 1.0) {
    THROW_INPUT_ERROR << "--gap-factor: must be a number above 1, got " << gap_factor;
  }
}

TimingStats ComputeTimingStats(const std::vector<double>& timestamps_s, double gap_factor) {
  TimingStats stats;
  stats.frame_count = timestamps_s.size();
  if (timestamps_s.size() < 2) return stats;
  std::vector<double> intervals;
  for (size_t i = 1; i < timestamps_s.size(); ++i) {
    const double dt = timestamps_s[i] - timestamps_s[i - 1];
    THROW_CHECK_GT(dt, 0.0);
    intervals.push_back(dt);
  }
  stats.duration_s = timestamps_s.back() - timestamps_s.front();
  stats.fps_mean = (timestamps_s.size() - 1) / stats.duration_s;
  const double median = Median(intervals);
  stats.interval_median_ms = median * 1e3;
  stats.fps_nominal = 1.0 / median;
  stats.largest_gap_ms = *std::max_element(intervals.begin(), intervals.end()) * 1e3;
  double sum = 0.0, sum_sq = 0.0;
  size_t regular = 0;
  for (double dt : intervals) {
    if (dt > gap_factor * median) {
      ++stats.gap_count;
      stats.dropped_frames += static_cast<size_t>(std::max(1.0, std::round(dt / median) - 1.0));
    } else {
      sum += dt;
      sum_sq += dt * dt;
      ++regular;
    }
  }
  if (regular > 1) {
    const double mean = sum / regular;
    stats.interval_jitter_ms = std::sqrt(std::max(0.0, sum_sq / regular - mean * mean)) * 1e3;
  }
  return stats;
}

RecordingStats ComputeRecordingStats(const Recording& recording,
                                     const RecordingStatsOptions& options) {
  options.Check();
  RecordingStats stats;
  stats.timing = ComputeTimingStats(recording.Timestamps(), options.gap_factor);

  const size_t n = recording.NumFrames();
  std::vector<size_t> sampled;
  if (options.sample_frames == 0 || static_cast<size_t>(options.sample_frames) >= n) {
    for (size_t i = 0; i < n; ++i) sampled.push_back(i);
  } else {
    const size_t k = static_cast<size_t>(options.sample_frames);
    for (size_t j = 0; j < k; ++j) {
      sampled.push_back(k == 1 ? 0 : static_cast<size_t>(std::llround(j * (n - 1.0) / (k - 1))));
    }
  }
  // Every 4th valid pixel of each sampled frame feeds the percentiles: plenty for a summary,
  // and it bounds the memory for long recordings. Counted over valid pixels (not by pixel
  // position), so the sample is never empty when a frame has any valid depth.
  std::vector<float> depths;
  size_t valid = 0, total = 0;
  double min_m = INFINITY, max_m = 0.0;
  std::mutex mutex;
  ProgressBar progress("info: reading frames", sampled.size(), "frames");
  ParallelFor(0, sampled.size(), [&](size_t j) {
    const RgbdFrame frame = recording.ReadFrame(sampled[j]);
    std::vector<float> local;
    size_t local_valid = 0;
    double local_min = INFINITY, local_max = 0.0;
    for (int y = 0; y < frame.depth_m.rows; ++y) {
      const float* row = frame.depth_m.ptr<float>(y);
      for (int x = 0; x < frame.depth_m.cols; ++x) {
        if (row[x] > 0.0f) {
          if (local_valid % 4 == 0) local.push_back(row[x]);
          ++local_valid;
          local_min = std::min<double>(local_min, row[x]);
          local_max = std::max<double>(local_max, row[x]);
        }
      }
    }
    std::lock_guard<std::mutex> lock(mutex);
    valid += local_valid;
    total += frame.depth_m.total();
    min_m = std::min(min_m, local_min);
    max_m = std::max(max_m, local_max);
    depths.insert(depths.end(), local.begin(), local.end());
    progress.Advance();
  });
  progress.Finish();
  stats.depth.frames_sampled = sampled.size();
  stats.depth.valid_share = total > 0 ? static_cast<double>(valid) / total : 0.0;
  if (!depths.empty()) {
    stats.depth.min_m = min_m;
    stats.depth.max_m = max_m;
    stats.depth.p05_m = QuantileInPlace(&depths, 0.05);
    stats.depth.median_m = QuantileInPlace(&depths, 0.5);
    stats.depth.p95_m = QuantileInPlace(&depths, 0.95);
  }
  return stats;
}

Json RecordingInfoToJson(const Recording& recording, const RecordingStats& stats) {
  // Depth statistics come from float images: round to the micrometre so the JSON shows
  // 2.702, not 2.702000141143799.
  const auto um = [](double value_m) { return std::round(value_m * 1e6) / 1e6; };
  const RecordingMetadata& m = recording.metadata();
  const TimingStats& t = stats.timing;
  const DepthStats& d = stats.depth;
  Json container = nullptr;
  if (const FrameSource* source = recording.frame_source()) container = source->Describe();
  return Json{
      {"path", recording.root().string()},
      {"container", container},
      {"format", recording.source_format()},
      {"sensor", m.sensor},
      {"depth_camera", CameraToJson(m.depth_camera)},
      {"color_camera", CameraToJson(m.color_camera)},
      {"color_from_depth", Rigid3dToJson(m.color_from_depth)},
      {"registered", m.IsRegistered()},
      {"depth_unit_m", m.depth_unit_m},
      {"frame_count", t.frame_count},
      {"first_timestamp_s", recording.NumFrames() ? recording.frames().front().timestamp_s : 0.0},
      {"duration_s", t.duration_s},
      {"fps_mean", t.fps_mean},
      {"fps_nominal", t.fps_nominal},
      {"interval_median_ms", t.interval_median_ms},
      {"jitter_ms", t.interval_jitter_ms},
      {"largest_gap_ms", t.largest_gap_ms},
      {"gap_count", t.gap_count},
      {"dropped_frames", t.dropped_frames},
      {"depth_frames_sampled", d.frames_sampled},
      {"valid_depth_share", d.valid_share},
      {"depth_min_m", um(d.min_m)},
      {"depth_p05_m", um(d.p05_m)},
      {"depth_median_m", um(d.median_m)},
      {"depth_p95_m", um(d.p95_m)},
      {"depth_max_m", um(d.max_m)},
  };
}

std::string RecordingInfoToText(const Recording& recording, const RecordingStats& stats) {
  const RecordingMetadata& m = recording.metadata();
  const TimingStats& t = stats.timing;
  const DepthStats& d = stats.depth;
  std::ostringstream out;
  char line[256];
  out << "recording     " << recording.root().string() << " (" << recording.source_format()
      << ")\n";
  if (const FrameSource* source = recording.frame_source()) {
    for (const std::string& described : source->Describe()) {
      out << "              " << described << "\n";
    }
  }
  out << "sensor        " << (m.sensor.empty() ? "(not named)" : m.sensor) << "\n";
  out << "depth camera  " << m.depth_camera << "\n";
  out << "colour camera " << m.color_camera << (m.IsRegistered() ? "  (registered to depth)" : "")
      << "\n";
  if (!m.IsRegistered()) out << "color_from_depth " << m.color_from_depth << "\n";
  std::snprintf(line, sizeof(line), "depth unit    %.6g m\n", m.depth_unit_m);
  out << line;
  std::snprintf(line, sizeof(line), "frames        %zu over %.3f s\n", t.frame_count, t.duration_s);
  out << line;
  std::snprintf(line, sizeof(line),
                "frame rate    %.2f fps mean, %.2f fps nominal (median interval %.2f ms)\n",
                t.fps_mean, t.fps_nominal, t.interval_median_ms);
  out << line;
  std::snprintf(line, sizeof(line),
                "timing        jitter %.2f ms, largest gap %.2f ms, %zu gaps, %zu dropped "
                "frames\n",
                t.interval_jitter_ms, t.largest_gap_ms, t.gap_count, t.dropped_frames);
  out << line;
  std::snprintf(line, sizeof(line),
                "depth         %.1f%% valid; range %.3f-%.3f m (5%% %.3f, median %.3f, 95%% "
                "%.3f) over %zu frames\n",
                100.0 * d.valid_share, d.min_m, d.max_m, d.p05_m, d.median_m, d.p95_m,
                d.frames_sampled);
  out << line;
  return out.str();
}

}  // namespace pairdepth
