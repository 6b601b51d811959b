#pragma once
// Hashing for determinism: the same inputs give the same bits on every run, thread count and
// machine (sampling seeds, hashed keys). Not for security.
#include <cstdint>

namespace cellrad {

/// splitmix64's finaliser (Steele, Lea & Flood 2014): a bijection of 64-bit words whose output
/// bits each depend on every input bit.
[[nodiscard]] constexpr std::uint64_t mix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

/// A uniform double in [0, 1) from a splitmix64 stream: advances `state`, 53 random bits.
[[nodiscard]] inline double unit_interval(std::uint64_t& state) {
  state = mix64(state);
  return static_cast<double>(state >> 11) * 0x1.0p-53;
}

}  // namespace cellrad
