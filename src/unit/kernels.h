// The matrix kernels behind unit_math.h, one table per implementation (internal to pvm_unit).
#pragma once
#include "pvm/unit_math.h"

namespace pvm::kernels {

struct KernelSet {
  const char* name;
  void (*preactivate)(const float* a, const MatrixView& W, float* acc, Skip skip, PrefetchRange also);
  void (*backprop)(const MatrixView& W, const float* delta, float* err, int need);
  void (*update)(const MatrixView& W, const float* a, const float* delta, float eta, float mu, Skip skip);
  void (*update_forward)(const MatrixView& W, const float* a_train, const float* delta, float eta, float mu,
                         const float* a_new, float* acc, Skip skip, PrefetchRange also);
  void (*update2_forward)(const MatrixView& W, const float* a_train, const float* d1, const float* d2, float eta,
                          float mu, const float* a_new, float* acc, Skip skip, PrefetchRange also);
  void (*backprop_update)(const MatrixView& W, const float* a, const float* delta, float eta, float mu, float* err,
                          int need);
};

extern const KernelSet kPortable;
// nullptr when this build has no AVX-512 implementation or the CPU lacks AVX-512F/VL/DQ.
// avx512: AVX-512 forward pass, portable updates (the default where available); avx512_full: every
// kernel in 512-bit registers.
const KernelSet* avx512();
const KernelSet* avx512_full();

// Walks a PrefetchRange a cache line per next(): the kernels call it once per chunk.
class PrefetchCursor {
 public:
  explicit PrefetchCursor(const PrefetchRange& r) : r_(r) { advance(); }
  // Spreads the range over `steps` calls of next(): as many lines per call as that takes (at least one).
  PrefetchCursor(const PrefetchRange& r, long steps) : r_(r), per_(prefetch_lines_per_step(r, steps)) { advance(); }
  void next() {
    for (int i = 0; i < per_; ++i) {
      if (p_ >= e_) return;
      __builtin_prefetch(p_, 0, 3);
      p_ += 16;
      if (p_ >= e_) advance();
    }
  }

 private:
  void advance() {
    while (k_ < PrefetchRange::kSpans && r_.span[k_].begin >= r_.span[k_].end) ++k_;
    if (k_ < PrefetchRange::kSpans) {
      p_ = r_.span[k_].begin;
      e_ = r_.span[k_].end;
      ++k_;
    } else {
      p_ = e_ = nullptr;
    }
  }
  PrefetchRange r_;
  int per_ = 1;
  int k_ = 0;
  const float* p_ = nullptr;
  const float* e_ = nullptr;
};

// The input segments a row is processed in: [0, in) or [0, skip.begin) and [skip.end, in).
struct Segments {
  int n = 0;
  int b[2], e[2];
  Segments(int in, Skip s) {
    if (s.end > s.begin) {
      if (s.begin > 0) b[n] = 0, e[n++] = s.begin;
      if (s.end < in) b[n] = s.end, e[n++] = in;
    } else {
      b[n] = 0, e[n++] = in;
    }
  }
  // 16-float chunks in one row.
  long chunks() const {
    long c = 0;
    for (int g = 0; g < n; ++g) c += (e[g] - b[g] + 15) / 16;
    return c;
  }
};

}  // namespace pvm::kernels
