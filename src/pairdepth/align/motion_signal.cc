#include "pairdepth/align/motion_signal.h"

#include <algorithm>
#include <cmath>
#include <mutex>
#include <opencv2/imgproc.hpp>

#include "pairdepth/align/features.h"
#include "pairdepth/util/parallel.h"
#include "pairdepth/util/progress.h"

namespace pairdepth {

namespace {

// Mean absolute difference of consecutive frames, at the midpoint times.
MotionSignal SignalOf(const Recording& recording, const std::vector<cv::Mat>& small) {
  MotionSignal signal;
  const std::vector<double> times = recording.Timestamps();
  for (size_t i = 1; i < small.size(); ++i) {
    cv::Mat diff;
    cv::absdiff(small[i], small[i - 1], diff);
    signal.times_s.push_back(0.5 * (times[i] + times[i - 1]));
    signal.values.push_back(cv::mean(diff)[0]);
  }
  return signal;
}

// Every frame as 80 × 60 grey.
std::vector<cv::Mat> ReadSmallFrames(const Recording& recording, const std::string& label) {
  const int reduction = DecodeReduction(recording.metadata().color_camera.width, 120);
  std::vector<cv::Mat> small(recording.NumFrames());
  ProgressBar progress(label, small.size(), "frames");
  std::mutex mutex;
  ParallelFor(0, small.size(), [&](size_t i) {
    cv::Mat gray = recording.ReadGray(i, reduction);
    cv::Mat resized;
    cv::resize(gray, resized, cv::Size(80, 60), 0, 0, cv::INTER_AREA);
    small[i] = resized;
    std::lock_guard<std::mutex> lock(mutex);
    progress.Advance();
  });
  return small;
}

// Resamples a signal onto a uniform grid (linear interpolation; constant beyond its ends).
std::vector<double> Resample(const MotionSignal& s, double start_s, double step_s, size_t n) {
  std::vector<double> out(n, 0.0);
  size_t k = 0;
  for (size_t i = 0; i < n; ++i) {
    const double t = start_s + step_s * static_cast<double>(i);
    while (k + 1 < s.times_s.size() && s.times_s[k + 1] < t) ++k;
    if (k + 1 >= s.times_s.size()) {
      out[i] = s.values.back();
    } else if (t <= s.times_s[k]) {
      out[i] = s.values[k];
    } else {
      const double a = (t - s.times_s[k]) / (s.times_s[k + 1] - s.times_s[k]);
      out[i] = (1 - a) * s.values[k] + a * s.values[k + 1];
    }
  }
  return out;
}

}  // namespace

MotionSignal ComputeMotionSignal(const Recording& recording, const std::string& progress_label) {
  return SignalOf(recording, ReadSmallFrames(recording, progress_label));
}

std::pair<double, double> CrossCorrelateMotion(const MotionSignal& lq, const MotionSignal& hq,
                                               double centre_s, double half_range_s) {
  constexpr double kStep = 0.005;
  const double start = lq.times_s.front();
  const size_t n = static_cast<size_t>((lq.times_s.back() - start) / kStep) + 1;
  const std::vector<double> a = Resample(lq, start, kStep, n);
  double best_lag = centre_s, best = -2.0;
  const int lags = static_cast<int>(std::ceil(half_range_s / kStep));
  for (int l = -lags; l <= lags; ++l) {
    const double lag = centre_s + l * kStep;
    // The HQ signal at LQ time t is hq(t − lag); only overlapping samples count.
    const long long lo = std::max<long long>(
        0, static_cast<long long>(std::ceil((hq.times_s.front() + lag - start) / kStep)));
    const long long hi = std::min<long long>(
        static_cast<long long>(n) - 1,
        static_cast<long long>(std::floor((hq.times_s.back() + lag - start) / kStep)));
    if (hi - lo + 1 < 100) continue;  // under 0.5 s of overlap says nothing
    const size_t count = static_cast<size_t>(hi - lo + 1);
    const std::vector<double> b = Resample(hq, start + lo * kStep - lag, kStep, count);
    double mx = 0, my = 0;
    for (size_t k = 0; k < count; ++k) {
      mx += a[lo + k];
      my += b[k];
    }
    mx /= count;
    my /= count;
    double sxy = 0, sxx = 0, syy = 0;
    for (size_t k = 0; k < count; ++k) {
      sxy += (a[lo + k] - mx) * (b[k] - my);
      sxx += (a[lo + k] - mx) * (a[lo + k] - mx);
      syy += (b[k] - my) * (b[k] - my);
    }
    if (sxx <= 0 || syy <= 0) continue;
    const double r = sxy / std::sqrt(sxx * syy);
    if (r > best) {
      best = r;
      best_lag = lag;
    }
  }
  return {best_lag, best};
}

}  // namespace pairdepth
