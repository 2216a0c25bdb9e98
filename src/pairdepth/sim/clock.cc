#include "pairdepth/sim/clock.h"

#include <cmath>

#include "pairdepth/sim/distributions.h"
#include "pairdepth/util/check.h"

namespace pairdepth {

void SensorClockOptions::Check() const {
  if (!(std::isfinite(fps) && fps > 0 && fps <= 10000)) {
    THROW_INPUT_ERROR << "clock: fps must be in (0, 10000], got " << fps;
  }
  if (!std::isfinite(start_s) || !std::isfinite(stop_s) || !(stop_s > start_s)) {
    THROW_INPUT_ERROR << "clock: stop_s (" << stop_s << ") must be after start_s (" << start_s
                      << ")";
  }
  if (!std::isfinite(epoch_s)) THROW_INPUT_ERROR << "clock: epoch_s must be finite";
  if (!(std::isfinite(jitter_s) && jitter_s >= 0 && jitter_s < 0.25 / fps)) {
    THROW_INPUT_ERROR << "clock: jitter_s must be in [0, a quarter frame), got " << jitter_s;
  }
  if (!(drop_probability >= 0 && drop_probability < 1)) {
    THROW_INPUT_ERROR << "clock: drop_probability must be in [0, 1), got " << drop_probability;
  }
}

uint64_t DeriveSeed(uint64_t seed, uint64_t a, uint64_t b, uint64_t c) {
  return SplitMix64(SplitMix64(SplitMix64(SplitMix64(seed) ^ a) ^ b) ^ c);
}

std::vector<ClockFrame> SimulateClock(const SensorClockOptions& options, std::mt19937_64* rng) {
  options.Check();
  // One normal generator for the whole clock: it keeps the second number of each pair.
  NormalDistribution jitter(0.0, 1.0);
  std::vector<ClockFrame> frames;
  const double period = 1.0 / options.fps;
  for (long long k = 0;; ++k) {
    const double capture = options.start_s + k * period;
    if (capture > options.stop_s) break;
    // Draw both numbers for every frame so that the drop pattern and the jitter of the
    // kept frames do not depend on each other.
    const double noise = options.jitter_s * jitter.Draw(rng);
    const bool dropped = UniformReal(rng, 0.0, 1.0) < options.drop_probability;
    if (dropped) continue;
    ClockFrame frame;
    frame.index = k;
    frame.capture_time_s = capture;
    frame.timestamp_s = options.epoch_s + capture + noise;
    if (!frames.empty() && frame.timestamp_s <= frames.back().timestamp_s) {
      frame.timestamp_s = frames.back().timestamp_s + 1e-6;
    }
    frames.push_back(frame);
  }
  return frames;
}

}  // namespace pairdepth
