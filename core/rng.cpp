#include "core/rng.h"

#include <cmath>

#include "core/check.h"

namespace tailsafe::core {
namespace {

// SplitMix64 (Steele, Lea & Flood 2014): the recommended seeder for xoshiro.
std::uint64_t SplitMix64(std::uint64_t& state) {
  std::uint64_t z = (state += 0x9e3779b97f4a7c15ULL);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

std::uint64_t Rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

// FNV-1a 64-bit hash of a stream name.
std::uint64_t HashName(std::string_view name) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (unsigned char c : name) {
    h ^= c;
    h *= 0x100000001b3ULL;
  }
  return h;
}

// Mixes a parent key with a child label into a new key (two SplitMix64 rounds, so keys that
// differ in one bit give unrelated children).
std::uint64_t ChildKey(std::uint64_t parent, std::uint64_t label) {
  std::uint64_t state = parent ^ 0x6a09e667f3bcc909ULL;
  const std::uint64_t a = SplitMix64(state);
  state = a ^ label;
  return SplitMix64(state);
}

}  // namespace

Rng::Rng(std::uint64_t seed) : key_(seed) {
  std::uint64_t state = seed;
  for (auto& word : s_) word = SplitMix64(state);
}

Rng Rng::Split(std::string_view name) const { return Rng(ChildKey(key_, HashName(name))); }

Rng Rng::Split(std::uint64_t index) const {
  // Offset so that Split(0) and Split("") differ.
  return Rng(ChildKey(key_, index * 0xd1b54a32d192ed03ULL + 0x8bb84b93962eacc9ULL));
}

std::uint64_t Rng::NextU64() {
  // xoshiro256++ 1.0.
  const std::uint64_t result = Rotl(s_[0] + s_[3], 23) + s_[0];
  const std::uint64_t t = s_[1] << 17;
  s_[2] ^= s_[0];
  s_[3] ^= s_[1];
  s_[1] ^= s_[2];
  s_[0] ^= s_[3];
  s_[2] ^= t;
  s_[3] = Rotl(s_[3], 45);
  return result;
}

double Rng::Uniform() { return static_cast<double>(NextU64() >> 11) * 0x1.0p-53; }

std::uint64_t Rng::UniformInt(std::uint64_t n) {
  TS_CHECK(n > 0) << "UniformInt needs n > 0";
  __uint128_t m = static_cast<__uint128_t>(NextU64()) * n;
  auto low = static_cast<std::uint64_t>(m);
  if (low < n) {
    const std::uint64_t threshold = -n % n;
    while (low < threshold) {
      m = static_cast<__uint128_t>(NextU64()) * n;
      low = static_cast<std::uint64_t>(m);
    }
  }
  return static_cast<std::uint64_t>(m >> 64);
}

double Rng::Normal() {
  if (has_cached_normal_) {
    has_cached_normal_ = false;
    return cached_normal_;
  }
  double u, v, s;
  do {
    u = 2.0 * Uniform() - 1.0;
    v = 2.0 * Uniform() - 1.0;
    s = u * u + v * v;
  } while (s >= 1.0 || s == 0.0);
  const double factor = std::sqrt(-2.0 * std::log(s) / s);
  cached_normal_ = v * factor;
  has_cached_normal_ = true;
  return u * factor;
}

}  // namespace tailsafe::core
