// 64-bit FNV-1a of a byte string: a cheap, portable, stable content hash (cache keys, cross-rank
// input checks, seeds derived from names). Not for security.
#pragma once
#include <cstdint>
#include <string>

namespace prix {

// splitmix64 (Steele, Lea & Flood): the one mixing step behind the project's seeded streams (the
// world's Rng, per-sample training noise keys, the report's picture sample). Advances `state` by
// the golden-ratio increment and returns the mixed value; same state, same value everywhere.
inline uint64_t splitmix64_next(uint64_t& state) {
  uint64_t z = (state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}
// The mix of x + increment without keeping the state (a hash of x).
inline uint64_t splitmix64(uint64_t x) { return splitmix64_next(x); }

inline uint64_t fnv1a_64(const std::string& s) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : s) h = (h ^ c) * 1099511628211ull;
  return h;
}

}  // namespace prix
