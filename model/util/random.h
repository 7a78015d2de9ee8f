// A small deterministic random generator (splitmix64). Unlike the standard
// distributions its streams are the same on every platform and library
// version, which keeps synthetic data and training reproducible.
#ifndef DTFCN_MODEL_UTIL_RANDOM_H_
#define DTFCN_MODEL_UTIL_RANDOM_H_

#include <cmath>
#include <cstdint>
#include <numbers>
#include <utility>
#include <vector>

namespace dtfcn {

class Rng {
 public:
  explicit Rng(uint64_t seed) : state_(seed) {}
  // A generator for one (seed, a, b, c) tuple, independent of call order.
  static Rng For(uint64_t seed, uint64_t a, uint64_t b = 0, uint64_t c = 0) {
    Rng mix(seed ^ 0x6a09e667f3bcc908ull);
    uint64_t s = mix.Next();
    for (uint64_t v : {a, b, c}) {
      s ^= v + 0x9e3779b97f4a7c15ull + (s << 6) + (s >> 2);
      s = Rng(s).Next();
    }
    return Rng(s);
  }

  uint64_t Next() {
    uint64_t z = (state_ += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }
  double Uniform(double lo, double hi) {
    return lo + (hi - lo) * static_cast<double>(Next() >> 11) * 0x1.0p-53;
  }
  // Uniform integer in [lo, hi] (inclusive).
  int UniformInt(int lo, int hi) {
    return lo + static_cast<int>(Next() % static_cast<uint64_t>(hi - lo + 1));
  }
  bool Chance(double p) { return Uniform(0, 1) < p; }
  double Normal() {
    const double u1 = Uniform(1e-12, 1.0);
    const double u2 = Uniform(0.0, 1.0);
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2 * std::numbers::pi * u2);
  }
  template <typename T>
  void Shuffle(std::vector<T>& v) {
    for (size_t i = v.size(); i > 1; --i) std::swap(v[i - 1], v[Next() % i]);
  }

 private:
  uint64_t state_;
};

}  // namespace dtfcn

#endif  // DTFCN_MODEL_UTIL_RANDOM_H_
