#pragma once
// The simulator's draws from a 64-bit engine (std::mt19937_64): uniform and normal
// numbers by the project's own arithmetic.
//
// Why: the standard fully specifies std::mt19937_64's output, but not the algorithms of
// std::uniform_real_distribution, std::normal_distribution or std::generate_canonical;
// libstdc++, libc++ and Microsoft's library turn the same engine output into different
// numbers. The simulator used them, so a seed gave different takes with different standard
// libraries. The functions here are exactly what libstdc++ (GCC 12, bits/random.h and
// bits/random.tcc) computes for a 64-bit engine, so the takes of every seed stayed
// byte-identical on the platform they were made on (Debian, GCC, libstdc++) and are now
// the same with any standard library. sim/distributions_test.cc pins the first values of a
// seed and, under libstdc++, compares them with the std:: versions.
//
// (The scene and the sensor noise draw from splitmix64 streams instead:
// sim/splitmix64.h, sim/scene_internal.h's Rng, sim/noise.cc's row generators.)

#include <cmath>
#include <cstdint>
#include <limits>
#include <type_traits>

namespace pairdepth {

// A double uniform in [0, 1) from ONE draw of a 64-bit engine (min() 0, max() 2^64 - 1,
// such as std::mt19937_64): the draw converted to double (rounded to nearest) and divided
// by 2^64; a draw that rounds up to 2^64 gives the largest double below 1.
// = libstdc++'s std::generate_canonical<double, 53>(*rng).
template <typename Engine>
double UniformCanonical(Engine* rng) {
  static_assert(std::is_same<typename Engine::result_type, uint64_t>::value && Engine::min() == 0 &&
                    Engine::max() == std::numeric_limits<uint64_t>::max(),
                "UniformCanonical needs an engine with the full 64-bit range");
  const double u = static_cast<double>((*rng)()) * 0x1.0p-64;
  return u < 1.0 ? u : std::nextafter(1.0, 0.0);
}

// A double uniform in [lo, hi) (for lo < hi) from one draw: u (hi - lo) + lo with
// u = UniformCanonical(rng).
// = libstdc++'s std::uniform_real_distribution<double>(lo, hi)(*rng).
template <typename Engine>
double UniformReal(Engine* rng, double lo, double hi) {
  return UniformCanonical(rng) * (hi - lo) + lo;
}

// Normal numbers by Marsaglia's polar method: points (x, y) uniform in the square
// [-1, 1)^2 until one falls inside the unit circle (and is not its centre); the point
// gives two independent normal numbers, y m and x m with m = sqrt(-2 ln r² / r²). The
// first call returns y m and keeps x m, the next call returns x m without drawing.
// = libstdc++'s std::normal_distribution<double>(mean, stddev): an instance carries the
// kept number as the std:: object does, so where code made one std:: object per loop or
// per lambda call, it makes one NormalDistribution there too.
class NormalDistribution {
 public:
  explicit NormalDistribution(double mean = 0.0, double stddev = 1.0)
      : mean_(mean), stddev_(stddev) {}

  template <typename Engine>
  double Draw(Engine* rng) {
    double standard;
    if (saved_available_) {
      saved_available_ = false;
      standard = saved_;
    } else {
      double x, y, r2;
      do {
        x = 2.0 * UniformCanonical(rng) - 1.0;
        y = 2.0 * UniformCanonical(rng) - 1.0;
        r2 = x * x + y * y;
      } while (r2 > 1.0 || r2 == 0.0);
      const double mult = std::sqrt(-2.0 * std::log(r2) / r2);
      saved_ = x * mult;
      saved_available_ = true;
      standard = y * mult;
    }
    return standard * stddev_ + mean_;
  }

 private:
  double mean_, stddev_;
  double saved_ = 0.0;            // the second number of the last accepted point
  bool saved_available_ = false;  // whether saved_ is still to be returned
};

}  // namespace pairdepth
