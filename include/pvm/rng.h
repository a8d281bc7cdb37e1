// Per-unit random streams: SplitMix64 seeded from (seed, unit id), so initial weights do not depend on
// the thread count or on the order units are built in.
#pragma once
#include <cstdint>

namespace pvm {

class UnitRng {
 public:
  UnitRng(uint64_t seed, uint64_t stream) : s_(mix(seed * 0x9E3779B97F4A7C15ull ^ mix(stream + 0x632BE59BD9B4E019ull))) {}
  uint64_t next() {
    uint64_t z = (s_ += 0x9E3779B97F4A7C15ull);
    return mix(z);
  }
  // Uniform in [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>(next() >> 11) * (1.0 / 9007199254740992.0); }

 private:
  static uint64_t mix(uint64_t z) {
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  uint64_t s_;
};

}  // namespace pvm
