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
  void next() {
    if (p_ >= e_) return;
    __builtin_prefetch(p_, 0, 3);
    p_ += 16;
    if (p_ >= e_) advance();
  }

 private:
  void advance() {
    while (k_ < 3 && r_.span[k_].begin >= r_.span[k_].end) ++k_;
    if (k_ < 3) {
      p_ = r_.span[k_].begin;
      e_ = r_.span[k_].end;
      ++k_;
    } else {
      p_ = e_ = nullptr;
    }
  }
  PrefetchRange r_;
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
};

}  // namespace pvm::kernels
