// A seeded random stream for scene generation: SplitMix64 (pvm/rng.h) with the few draws a scene needs,
// so a scene is a pure function of its seed on every platform (no std:: distributions).
#pragma once
#include <cmath>
#include <cstdint>

#include "pvm/rng.h"

namespace pvm::sim {

class SceneRng {
 public:
  SceneRng(uint64_t seed, uint64_t stream) : r_(seed, stream) {}
  double uniform() { return r_.uniform(); }
  double uniform(double a, double b) { return a + (b - a) * r_.uniform(); }
  // Integer in [a, b].
  int integer(int a, int b) { return a + static_cast<int>(r_.next() % static_cast<uint64_t>(b - a + 1)); }
  bool chance(double p) { return r_.uniform() < p; }
  double normal() {
    const double u1 = 1.0 - r_.uniform(), u2 = r_.uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }

 private:
  UnitRng r_;
};

}  // namespace pvm::sim
