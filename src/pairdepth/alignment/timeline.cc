#include "pairdepth/alignment/timeline.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "pairdepth/util/stats.h"

namespace pairdepth {

namespace {

constexpr size_t kMinStamps = 8;
// A gap lies within this share of a period of a whole number of periods, but for a few
// (kMaxOffGridGaps of them at most: at the largest stamp noise a grid allows, an eighth of
// a period, 1 % of the gaps are beyond).
constexpr double kSlotTolerance = 0.45;
constexpr double kMaxOffGridGaps = 0.02;
// Residual window of the drift test (frames), and how far its median may stray: this many
// of its own standard errors, plus a floor for the irregularity no sensor avoids.
constexpr size_t kDriftWindow = 15;
constexpr double kDriftSigmas = 4.5;
constexpr double kDriftFloorS = 0.0005;

std::string Format(const char* format, double a, double b = 0.0, double c = 0.0) {
  char buffer[256];
  std::snprintf(buffer, sizeof(buffer), format, a, b, c);
  return buffer;
}

// Least squares of t = start + slot · period over the frames with use[i].
bool FitLine(const std::vector<double>& t, const std::vector<long long>& slots,
             const std::vector<bool>& use, ClockFit* fit) {
  double n = 0, sx = 0, sy = 0;
  for (size_t i = 0; i < t.size(); ++i) {
    if (!use[i]) continue;
    n += 1;
    sx += static_cast<double>(slots[i]);
    sy += t[i];
  }
  if (n < 3) return false;
  const double mx = sx / n, my = sy / n;
  double sxx = 0, sxy = 0;
  for (size_t i = 0; i < t.size(); ++i) {
    if (!use[i]) continue;
    const double dx = static_cast<double>(slots[i]) - mx;
    sxx += dx * dx;
    sxy += dx * (t[i] - my);
  }
  if (!(sxx > 0)) return false;
  fit->period_s = sxy / sxx;
  fit->start_s = my - fit->period_s * mx;
  // Var(start) = 1/n + mx²/sxx, Cov = −mx/sxx, Var(period) = 1/sxx (per unit variance).
  fit->c00 = 1.0 / n + mx * mx / sxx;
  fit->c01 = -mx / sxx;
  fit->c11 = 1.0 / sxx;
  return true;
}

}  // namespace

double ClockFit::MeanInstantStd(long long first, long long last) const {
  if (!regular) return 0.0;
  const double m = 0.5 * static_cast<double>(first + last);
  return noise_s * std::sqrt(std::max(0.0, c00 + 2.0 * m * c01 + m * m * c11));
}

ClockFit FitRegularClock(const std::vector<double>& t) {
  ClockFit fit;
  const size_t n = t.size();
  if (n < kMinStamps) {
    fit.reason = Format("%.0f frames; a clock fit needs at least 8", static_cast<double>(n));
    return fit;
  }
  std::vector<double> gaps;
  for (size_t i = 1; i < n; ++i) gaps.push_back(t[i] - t[i - 1]);
  const double period = Quantile(gaps, 0.5);
  if (!(period > 0)) {
    fit.reason = "the median gap between stamps is not positive";
    return fit;
  }
  // Slots: each gap rounded to a whole number of periods (a dropped frame leaves two). A
  // gap half-way between two is either one stamp's noise (3 ms of it puts one gap in a
  // few thousand 15 ms off the period; the slots are re-read from the robust line below,
  // and a slot rounded the wrong way leaves a step the drift test refuses) or, when many
  // are, no grid at all: refused beyond kMaxOffGridGaps of them.
  fit.slots.assign(n, 0);
  size_t off_grid = 0, first_off = 0;
  for (size_t i = 1; i < n; ++i) {
    const double ratio = gaps[i - 1] / period;
    const double whole = std::max(1.0, std::round(ratio));
    if (std::abs(ratio - whole) > kSlotTolerance && off_grid++ == 0) first_off = i;
    fit.slots[i] = fit.slots[i - 1] + static_cast<long long>(whole);
  }
  if (off_grid > 1 &&
      static_cast<double>(off_grid) > kMaxOffGridGaps * static_cast<double>(n - 1)) {
    fit.reason = Format("%.0f of %.0f gaps are no whole number of frame periods (%.2f ms)",
                        static_cast<double>(off_grid), static_cast<double>(n - 1), period * 1e3);
    fit.reason += Format(", the first at frame %.0f: %.2f ms", static_cast<double>(first_off),
                         gaps[first_off - 1] * 1e3);
    fit.slots.clear();
    return fit;
  }
  // Robust line: least squares, then again without the stamps beyond 5σ of it, the slots
  // re-read from the line each time (a noisy gap may have rounded the wrong way). σ is
  // the stamps' own noise, from consecutive residuals' differences, which a step or a
  // change of rate leaves alone (the drift test below looks for those).
  std::vector<bool> use(n, true);
  std::vector<double> residuals(n);
  for (int round = 0; round < 3; ++round) {
    if (!FitLine(t, fit.slots, use, &fit) || !(fit.period_s > 0)) {
      fit.reason = "too few stamps agree on a frame grid";
      return fit;
    }
    if (round > 0) {
      for (size_t i = 1; i < n; ++i) {
        const long long slot = std::llround((t[i] - fit.start_s) / fit.period_s);
        fit.slots[i] = std::max(fit.slots[i - 1] + 1, slot);
      }
      FitLine(t, fit.slots, use, &fit);
    }
    std::vector<double> differences;
    for (size_t i = 0; i < n; ++i) {
      residuals[i] = t[i] - (fit.start_s + fit.period_s * static_cast<double>(fit.slots[i]));
      if (i > 0) differences.push_back(std::abs(residuals[i] - residuals[i - 1]));
    }
    fit.noise_s = std::max(1e-6, 1.4826 * Quantile(differences, 0.5) / std::sqrt(2.0));
    fit.outliers = 0;
    for (size_t i = 0; i < n; ++i) {
      use[i] = std::abs(residuals[i]) <= 5.0 * fit.noise_s + kDriftFloorS;
      fit.outliers += !use[i];
    }
  }
  // Drift: the median residual of any kDriftWindow consecutive frames stays within what
  // their noise allows (a rate change bends the residuals into a V, a jump into a step; a
  // lone late stamp moves no median).
  if (n >= kDriftWindow) {
    // A jump the line half absorbs (it tilts to meet both sides) still shows as a step
    // between the windows either side of it.
    const double step_allowed =
        kDriftSigmas * 1.25 * fit.noise_s * std::sqrt(2.0 / static_cast<double>(kDriftWindow)) +
        kDriftFloorS;
    double largest = 0.0;
    size_t at = 0;
    for (size_t i = kDriftWindow; i + kDriftWindow <= n; ++i) {
      const double before = Quantile(
          std::vector<double>(residuals.begin() + i - kDriftWindow, residuals.begin() + i), 0.5);
      const double after = Quantile(
          std::vector<double>(residuals.begin() + i, residuals.begin() + i + kDriftWindow), 0.5);
      if (std::abs(after - before) > std::abs(largest)) {
        largest = after - before;
        at = i;
      }
    }
    if (std::abs(largest) > step_allowed) {
      fit.reason = Format("frame %.0f: the stamps drift %.2f ms off one frame grid (a jump)",
                          static_cast<double>(at), largest * 1e3);
      return fit;
    }
    const double allowed =
        kDriftSigmas * 1.25 * fit.noise_s / std::sqrt(static_cast<double>(kDriftWindow)) +
        kDriftFloorS;
    for (size_t i = 0; i + kDriftWindow <= n; ++i) {
      const double median = Quantile(
          std::vector<double>(residuals.begin() + i, residuals.begin() + i + kDriftWindow), 0.5);
      if (std::abs(median) > allowed) {
        fit.reason = Format(
            "frames %.0f-%.0f: the stamps drift %.2f ms off one frame grid (a change of rate "
            "or a jump)",
            static_cast<double>(i), static_cast<double>(i + kDriftWindow - 1), median * 1e3);
        return fit;
      }
    }
  }
  if (fit.noise_s > period / 8) {
    fit.reason = Format(
        "the stamps scatter %.2f ms about a frame grid of %.2f ms (more than an "
        "eighth of a period)",
        fit.noise_s * 1e3, period * 1e3);
    return fit;
  }
  if (fit.outliers > static_cast<int>(n / 10) && fit.outliers > 1) {
    fit.reason =
        Format("%.0f of %.0f stamps lie off the frame grid", fit.outliers, static_cast<double>(n));
    return fit;
  }
  fit.fitted_s.resize(n);
  for (size_t i = 0; i < n; ++i) {
    fit.fitted_s[i] = fit.start_s + fit.period_s * static_cast<double>(fit.slots[i]);
  }
  // The fit must keep the order (it does for any gap ≥ 1 slot and a positive period).
  fit.regular = fit.period_s > 0;
  if (!fit.regular) fit.reason = "the fitted period is not positive";
  return fit;
}

}  // namespace pairdepth
