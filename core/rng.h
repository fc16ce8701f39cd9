// Rng: a seeded, splittable pseudo-random generator; tailsafe has no global RNG.
//
// The generator is xoshiro256++ (Blackman & Vigna 2021), seeded through SplitMix64. Every Rng
// carries a 64-bit stream key; Split(name) derives a child key from the parent's key and the
// name only, so a child stream does not depend on how much the parent has been used, and two
// names (or indices) give statistically independent streams. One master seed is split into one
// stream per consumer ("env/3", "policy", "eval", ...).
#ifndef TAILSAFE_CORE_RNG_H_
#define TAILSAFE_CORE_RNG_H_

#include <cstdint>
#include <string_view>

namespace tailsafe::core {

class Rng {
 public:
  explicit Rng(std::uint64_t seed);

  // Child stream keyed by a name or an index; does not advance this generator.
  Rng Split(std::string_view name) const;
  Rng Split(std::uint64_t index) const;

  // The key that seeded this stream (the master seed for a root Rng's Split chain).
  std::uint64_t key() const { return key_; }

  // The whole generator state, for resumable runs (core/state.h).
  template <typename Archive>
  void State(Archive& a) {
    a(key_, s_[0], s_[1], s_[2], s_[3], cached_normal_, has_cached_normal_);
  }

  std::uint64_t NextU64();
  // Uniform in [0, 1) with 53 random bits.
  double Uniform();
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  // Uniform integer in [0, n), unbiased (Lemire 2019, multiply-and-reject); n > 0.
  std::uint64_t UniformInt(std::uint64_t n);
  // Standard normal by the Marsaglia polar method; the second variate is cached.
  double Normal();
  double Normal(double mean, double stddev) { return mean + stddev * Normal(); }

 private:
  std::uint64_t key_;
  std::uint64_t s_[4];
  double cached_normal_ = 0.0;
  bool has_cached_normal_ = false;
};

}  // namespace tailsafe::core

#endif  // TAILSAFE_CORE_RNG_H_
