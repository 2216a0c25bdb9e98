#pragma once
// Elapsed time, the one home for it (SecondsSince was written four times and inline ~10).

#include <chrono>
#include <ctime>

namespace pairdepth {

using SteadyClock = std::chrono::steady_clock;

// Wall seconds since `start`.
inline double SecondsSince(SteadyClock::time_point start) {
  return std::chrono::duration<double>(SteadyClock::now() - start).count();
}

// Wall and process CPU time (all threads) since construction: CPU / wall is the number of
// cores a stage kept busy.
struct StageTimer {
  SteadyClock::time_point wall = SteadyClock::now();
  std::clock_t cpu = std::clock();
  double WallSeconds() const { return SecondsSince(wall); }
  double CpuSeconds() const { return static_cast<double>(std::clock() - cpu) / CLOCKS_PER_SEC; }
};

}  // namespace pairdepth
