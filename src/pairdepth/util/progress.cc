#include "pairdepth/util/progress.h"

#include <spdlog/spdlog.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "pairdepth/util/logging.h"

namespace pairdepth {
namespace {

std::mutex& PrefixMutex() {
  static std::mutex mutex;
  return mutex;
}
std::string& PrefixText() {
  static std::string prefix;
  return prefix;
}

constexpr double kPlainReportInterval_s = 5.0;
constexpr double kTtyReportInterval_s = 0.1;

}  // namespace

std::string FormatDuration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  const long long total = static_cast<long long>(std::llround(seconds));
  char buffer[32];
  if (total >= 3600) {
    std::snprintf(buffer, sizeof(buffer), "%lldh%02lldm", total / 3600, (total / 60) % 60);
  } else if (total >= 60) {
    std::snprintf(buffer, sizeof(buffer), "%lldm%02llds", total / 60, total % 60);
  } else {
    std::snprintf(buffer, sizeof(buffer), "%llds", total);
  }
  return buffer;
}

ProgressBar::ProgressBar(std::string label, size_t total, std::string unit)
    : label_(std::move(label)),
      unit_(std::move(unit)),
      total_(total),
      enabled_(ProgressEnabled()),
      tty_(::isatty(STDERR_FILENO) == 1),
      start_(std::chrono::steady_clock::now()),
      last_report_(start_) {}

ProgressBar::~ProgressBar() { Finish(); }

std::string ProgressBar::FormatLine(const std::string& label, const std::string& unit, size_t done,
                                    size_t total, double elapsed_s, bool with_bar,
                                    double time_limit_s) {
  std::ostringstream out;
  out << label << " ";
  const double rate = elapsed_s > 0 ? done / elapsed_s : 0.0;
  if (total > 0) {
    double fraction = std::min(1.0, static_cast<double>(done) / total);
    // Work that ends at a deadline is as far along as the larger of the two shares.
    if (time_limit_s > 0 && done < total) {
      fraction = std::max(fraction, std::min(1.0, elapsed_s / time_limit_s));
    }
    if (with_bar) {
      const int kWidth = 24;
      const int filled = static_cast<int>(fraction * kWidth);
      out << "[" << std::string(filled, '#') << std::string(kWidth - filled, '.') << "] ";
    }
    char percent[16];
    std::snprintf(percent, sizeof(percent), "%3.0f%%", 100.0 * fraction);
    out << percent << " " << done << "/" << total << " " << unit;
  } else {
    out << done << " " << unit;
  }
  char rate_text[32];
  std::snprintf(rate_text, sizeof(rate_text), "%.1f", rate);
  out << ", " << rate_text << " " << unit << "/s";
  if (total > 0 && done < total) {
    double eta = rate > 0 ? (total - done) / rate : -1.0;
    if (time_limit_s > 0) {
      const double left = std::max(0.0, time_limit_s - elapsed_s);
      eta = eta < 0 ? left : std::min(eta, left);
    }
    out << ", ETA " << FormatDuration(eta);
  } else {
    out << ", " << FormatDuration(elapsed_s);
  }
  return out.str();
}

void ProgressBar::Advance(size_t count) {
  std::lock_guard<std::mutex> lock(mutex_);
  done_ += count;
  if (!enabled_ || finished_) return;
  const auto now = std::chrono::steady_clock::now();
  const double since_last = std::chrono::duration<double>(now - last_report_).count();
  if (since_last >= (tty_ ? kTtyReportInterval_s : kPlainReportInterval_s)) {
    last_report_ = now;
    Report(false);
  }
}

void ProgressBar::SetTimeLimit(double seconds) {
  std::lock_guard<std::mutex> lock(mutex_);
  time_limit_s_ = seconds;
}

void ProgressBar::Finish() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (finished_) return;
  finished_ = true;
  if (enabled_) Report(true);
}

void ProgressBar::Report(bool final) {
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const std::string line =
      ProgressPrefix() + FormatLine(label_, unit_, done_, total_, elapsed, tty_, time_limit_s_);
  if (tty_) {
    std::fprintf(stderr, "\r\033[K%s%s", line.c_str(), final ? "\n" : "");
    std::fflush(stderr);
  } else if (final || elapsed > 0) {
    spdlog::info("{}", line);
  }
}

ScopedProgressPrefix::ScopedProgressPrefix(std::string prefix) {
  std::lock_guard<std::mutex> lock(PrefixMutex());
  previous_ = PrefixText();
  PrefixText() = std::move(prefix);
}

ScopedProgressPrefix::~ScopedProgressPrefix() {
  std::lock_guard<std::mutex> lock(PrefixMutex());
  PrefixText() = previous_;
}

std::string ProgressPrefix() {
  std::lock_guard<std::mutex> lock(PrefixMutex());
  return PrefixText();
}

}  // namespace pairdepth
