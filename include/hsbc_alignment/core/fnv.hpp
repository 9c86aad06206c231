#pragma once
// 64-bit FNV-1a: fingerprints (task_fingerprint) and checkpoint checksums. Any change of a single byte changes
// the hash (every step is a bijection of the state), so a flipped byte is always detected.
#include <cstddef>
#include <cstdint>
#include <string>

namespace hsbc {

struct Fnv {
  uint64_t h = 1469598103934665603ull;
  void bytes(const void* p, size_t n) {
    const auto* c = static_cast<const unsigned char*>(p);
    for (size_t i = 0; i < n; ++i) h = (h ^ c[i]) * 1099511628211ull;
  }
  void str(const std::string& s) {
    const uint64_t n = s.size();
    bytes(&n, sizeof n);
    bytes(s.data(), s.size());
  }
  template <class T>
  void pod(const T& v) {
    bytes(&v, sizeof v);
  }
};

}  // namespace hsbc
