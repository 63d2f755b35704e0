// Platform-independent random draws. The standard library's distributions
// (std::uniform_int_distribution, std::normal_distribution, std::shuffle)
// differ between implementations; the engines' outputs (std::mt19937_64) and
// these draws do not, so a seed means the same run everywhere. SplitRng
// (splitmix64) is the small source of the a la carte baseline's synthetic
// scenes, decoder tuning's minibatches, the random codes and the decoder's
// initial weights; the tuning job draws from its checkpointed std::mt19937_64
// through the *FromBits functions.
#pragma once

#include <cmath>
#include <cstdint>
#include <numbers>
#include <utility>
#include <vector>

namespace sltune::core::internal {

// Uniform in [0, 1) from 64 random bits (their top 53).
inline double UnitFromBits(std::uint64_t bits) { return static_cast<double>(bits >> 11) * 0x1p-53; }
// Uniform integer in [0, n), n >= 1, from 64 random bits (multiply-shift of the
// top 32; bias < 2^-32 for n < 2^32).
inline int BelowFromBits(std::uint64_t bits, int n) {
  return static_cast<int>(((bits >> 32) * static_cast<std::uint64_t>(n)) >> 32);
}
// Uniform integer in [lo, hi] (lo <= hi) from a 64-bit engine.
template <typename Engine>
int UniformInt(Engine& engine, int lo, int hi) {
  return lo + BelowFromBits(engine(), hi - lo + 1);
}
// Uniform in [lo, hi) from a 64-bit engine.
template <typename Engine>
double UniformReal(Engine& engine, double lo, double hi) {
  return lo + (hi - lo) * UnitFromBits(engine());
}
// Fisher-Yates from the back, one draw per element but the first.
template <typename Engine, typename T>
void Shuffle(std::vector<T>& values, Engine& engine) {
  for (std::size_t i = values.size(); i > 1; --i)
    std::swap(values[i - 1], values[static_cast<std::size_t>(BelowFromBits(engine(), static_cast<int>(i)))]);
}

class SplitRng {
 public:
  explicit SplitRng(std::uint64_t seed) : state_(seed) {}

  std::uint64_t Next() {
    std::uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  std::uint64_t operator()() { return Next(); }  // a 64-bit engine, for the functions above
  // Uniform in [0, 1).
  double Uniform() { return UnitFromBits(Next()); }
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  // Uniform integer in [0, n), n >= 1 (multiply-shift; bias < 2^-32 for n < 2^32).
  int Below(int n) { return BelowFromBits(Next(), n); }
  // Standard normal (Box-Muller, one value per call).
  double Normal() {
    const double u1 = 1.0 - Uniform();  // (0, 1]
    const double u2 = Uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
  }

 private:
  std::uint64_t state_;
};

// A seed derived from a base seed and a stream index, so independent streams
// (training batches, test scenes, noise) never overlap.
inline std::uint64_t DeriveSeed(std::uint64_t seed, std::uint64_t stream) {
  SplitRng r(seed ^ (0xD1B54A32D192ED03ull * (stream + 1)));
  return r.Next();
}

}  // namespace sltune::core::internal
