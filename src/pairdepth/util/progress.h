#pragma once
// Progress reporting for long work. On a terminal: a bar redrawn in place with count, rate
// and ETA. Not on a terminal (CI, a log file): one plain log line every few seconds.
// Silent when ProgressEnabled() is false (--quiet). Thread-safe: Advance() may be called
// from a parallel loop.

#include <chrono>
#include <cstddef>
#include <mutex>
#include <string>

namespace pairdepth {

class ProgressBar {
 public:
  // `total` items of `unit` (e.g. "frames"); total == 0 means unknown.
  ProgressBar(std::string label, size_t total, std::string unit = "items");
  ~ProgressBar();  // Calls Finish().

  void Advance(size_t count = 1);
  // Prints the final line (total time and mean rate). Idempotent.
  void Finish();
  // Work that stops at a deadline (a time-limited training run): the ETA shown is never
  // later than `seconds` after the bar's start. 0 = no deadline.
  void SetTimeLimit(double seconds);

  // Formats the line shown for `done` items after `elapsed_s` seconds (exposed for tests).
  // `time_limit_s` > 0 caps the ETA at the time left until then.
  static std::string FormatLine(const std::string& label, const std::string& unit, size_t done,
                                size_t total, double elapsed_s, bool with_bar,
                                double time_limit_s = 0.0);

 private:
  void Report(bool final);

  std::string label_;
  std::string unit_;
  size_t total_ = 0;
  size_t done_ = 0;
  double time_limit_s_ = 0.0;
  bool enabled_ = true;
  bool tty_ = false;
  bool finished_ = false;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_report_;
  std::mutex mutex_;
};

// One display across the stages of a multi-stage run (pairdepth demo): while an object is
// alive, every progress line and bar is prefixed with its text (e.g. "[3/6 train] "), so
// the inner bars of each stage read as parts of the whole. Nested scopes restore the
// previous prefix.
class ScopedProgressPrefix {
 public:
  explicit ScopedProgressPrefix(std::string prefix);
  ~ScopedProgressPrefix();
  ScopedProgressPrefix(const ScopedProgressPrefix&) = delete;
  ScopedProgressPrefix& operator=(const ScopedProgressPrefix&) = delete;

 private:
  std::string previous_;
};

// The prefix now in force ("" outside any ScopedProgressPrefix).
std::string ProgressPrefix();

// A duration as a person reads it: "42s", "3m05s", "2h14m" ("?" when negative or not finite).
std::string FormatDuration(double seconds);

}  // namespace pairdepth
