#pragma once
// Simulated sensor clocks. A sensor tries to capture a frame every 1/fps seconds of world
// time from start_s to stop_s, drops some, and stamps each kept frame with its own clock:
// timestamp = epoch_s + capture_time + jitter. With the LQ epoch set to the HQ epoch
// plus Δ, simultaneous captures satisfy t_lq = t_hq + Δ (docs/design.md's convention) up to the
// jitter.

#include <cstdint>
#include <random>
#include <vector>

#include "pairdepth/sim/splitmix64.h"

namespace pairdepth {

struct SensorClockOptions {
  double fps = 30.0;               // nominal frame rate
  double start_s = 0.0;            // world time of the first capture attempt
  double stop_s = 30.0;            // no capture after this world time
  double epoch_s = 0.0;            // the sensor clock's reading at world time 0
  double jitter_s = 0.002;         // std. dev. of timestamp noise (not of the capture)
  double drop_probability = 0.01;  // each frame is lost with this probability
  void Check() const;              // throws InputError naming the bad field
};

struct ClockFrame {
  long long index = 0;          // the sensor's frame counter (gaps where frames were dropped)
  double capture_time_s = 0.0;  // world time of the capture
  double timestamp_s = 0.0;     // what the sensor wrote down
};

// The kept frames, in order; timestamps strictly increase (a jitter draw that would
// reorder two frames is clamped 1 µs after the previous one).
std::vector<ClockFrame> SimulateClock(const SensorClockOptions& options, std::mt19937_64* rng);

// A seed derived from `seed` and up to three indices (sequence, stream, frame) by
// chained SplitMix64 (sim/splitmix64.h).
uint64_t DeriveSeed(uint64_t seed, uint64_t a, uint64_t b = 0, uint64_t c = 0);

}  // namespace pairdepth
