// 64-bit FNV-1a of a byte string: a cheap, portable, stable content hash (cache keys, cross-rank
// input checks, seeds derived from names). Not for security.
#pragma once
#include <cstdint>
#include <string>

namespace prix {

inline uint64_t fnv1a_64(const std::string& s) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : s) h = (h ^ c) * 1099511628211ull;
  return h;
}

}  // namespace prix
