// Deterministic random numbers for the scene generator.
//
// The engine is std::mt19937_64, whose output sequence the C++ standard fixes.
// The distributions (uniform, normal, integers) are implemented here from raw
// 64-bit draws, because std::*_distribution may differ between standard
// libraries: the same seed must give the same scene and the same bytes.
#pragma once

#include <cmath>
#include <cstdint>
#include <random>
#include <utility>
#include <vector>

namespace magist3r::synthetic {

// SplitMix64 finaliser: a good 64-bit mixing function (for hashing lattice
// points in procedural textures and for deriving sub-seeds).
inline std::uint64_t Mix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}
inline std::uint64_t HashCombine(std::uint64_t a, std::uint64_t b) { return Mix64(a ^ Mix64(b)); }
// A hash mapped to [0, 1).
inline double HashToUnit(std::uint64_t h) { return static_cast<double>(h >> 11) * 0x1.0p-53; }

class Rng {
 public:
  explicit Rng(std::uint64_t seed) : engine_(Mix64(seed)) {}

  std::uint64_t Next() { return engine_(); }
  // Uniform in [0, 1).
  double Uniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }
  // Uniform in [a, b).
  double Uniform(double a, double b) { return a + (b - a) * Uniform(); }
  // Uniform integer in [lo, hi] (inclusive); the modulo bias is below 2^-40.
  int UniformInt(int lo, int hi) {
    const std::uint64_t span = static_cast<std::uint64_t>(static_cast<std::int64_t>(hi) - lo) + 1;
    return lo + static_cast<int>(Next() % span);
  }
  bool Bernoulli(double p) { return Uniform() < p; }
  // Standard normal (Box-Muller, two uniform draws per call, no caching).
  double Normal() {
    const double u1 = 1.0 - Uniform();  // (0, 1]
    const double u2 = Uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }
  double Normal(double mean, double stddev) { return mean + stddev * Normal(); }
  // An independent generator for a sub-task (keeps streams stable when one
  // part of the generator changes how many numbers it draws).
  Rng Fork(std::uint64_t stream) { return Rng(HashCombine(Next(), stream)); }

  // Fisher-Yates shuffle with this generator.
  template <typename T>
  void Shuffle(std::vector<T>& v) {
    for (std::size_t i = v.size(); i > 1; --i) {
      const std::size_t j = static_cast<std::size_t>(Next() % i);
      std::swap(v[i - 1], v[j]);
    }
  }

 private:
  std::mt19937_64 engine_;
};

}  // namespace magist3r::synthetic
