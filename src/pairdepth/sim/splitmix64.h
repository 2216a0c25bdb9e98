#pragma once
// splitmix64 (Steele, Lea, Flood 2014, "Fast splittable pseudorandom number generators"):
// the simulator's seeds (DeriveSeed) and the streams of its scene, textures and sensor
// noise. Our own arithmetic, the same numbers on every platform and standard library (the
// std:: distributions are implementation-defined; the take's std::mt19937_64 streams are
// read through sim/distributions.h for the same reason), so a seed gives byte-identical
// recordings everywhere.

#include <cstdint>

namespace pairdepth {

// The generator's increment: 2^64 / φ, odd.
inline constexpr uint64_t kSplitMix64Gamma = 0x9E3779B97F4A7C15ull;

// splitmix64's output function: a bijective 64-bit mixer.
inline constexpr uint64_t SplitMix64Mix(uint64_t z) {
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// One step from state x: the first output of a stream seeded with x. Derives independent,
// reproducible seeds (per sequence, stream, frame).
inline constexpr uint64_t SplitMix64(uint64_t x) { return SplitMix64Mix(x + kSplitMix64Gamma); }

// The stream: each Next() advances the state by the gamma and mixes it.
class SplitMix64Stream {
 public:
  explicit SplitMix64Stream(uint64_t seed) : state_(seed) {}
  uint64_t Next() { return SplitMix64Mix(state_ += kSplitMix64Gamma); }
  // Uniform in [0, 1), 53 bits.
  double Uniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }

 private:
  uint64_t state_;
};

}  // namespace pairdepth
