#pragma once
// What the benchmark programs share: the machine's state beside their figures (load
// average, peak memory) and the median of repeated timings. Header-only, torch-free (the
// matmul reference of the inference benches is bench_matmul.h).

#include <sys/resource.h>

#include <fstream>
#include <string>
#include <utility>
#include <vector>

#include "pairdepth/util/process.h"
#include "pairdepth/util/stats.h"
#include "pairdepth/util/timer.h"

namespace pairdepth::bench {

// The process set-up of a bench or eval program (util/process.h): warnings only, no progress
// bars, `threads` pool workers (0 = all cores), freed memory kept (as `pairdepth` does)
// unless `retain_freed_memory` is false.
inline void InitBenchProcess(int threads, bool retain_freed_memory = true) {
  ProcessOptions process;
  process.log_level = "warn";
  process.quiet = true;
  process.threads = threads;
  process.retain_freed_memory = retain_freed_memory;
  InitProcess(process);
}

// The 1- and 5-minute load averages ("1.02 0.98"): a figure taken on a busy machine says so.
inline std::string LoadAverage() {
  std::ifstream in("/proc/loadavg");
  std::string one, five;
  in >> one >> five;
  return one + " " + five;
}

// The process's peak resident memory, MiB.
inline double PeakRssMiB() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_maxrss / 1024.0;  // Linux reports KiB
}

// The upper median of repeated timings (an element of the sample: a time that was measured).
inline double UpperMedian(std::vector<double> values) { return Quantile(std::move(values), 0.5); }

// The upper median of `reps` timings of fn() after one warm-up call, in seconds.
template <typename Fn>
double MedianSeconds(int reps, Fn&& fn) {
  fn();
  std::vector<double> times;
  for (int i = 0; i < reps; ++i) {
    const SteadyClock::time_point start = SteadyClock::now();
    fn();
    times.push_back(SecondsSince(start));
  }
  return UpperMedian(std::move(times));
}

}  // namespace pairdepth::bench
