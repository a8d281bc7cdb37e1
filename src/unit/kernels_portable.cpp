// Portable kernels: plain loops the compiler vectorises for the build's target. The dot products keep
// 16 lane sums (input i in lane i mod 16) and reduce them in the tree the AVX-512 kernels use, so both
// implementations give the same bits.
#include "unit/kernels.h"

#ifndef PVM_PREFETCH_FLOATS
#define PVM_PREFETCH_FLOATS 1024
#endif

namespace pvm::kernels {
namespace {

struct Lanes {
  float l[16] = {};
  float reduce() {
    for (int k = 0; k < 8; ++k) l[k] = l[k] + l[k + 8];
    for (int k = 0; k < 4; ++k) l[k] = l[k] + l[k + 4];
    for (int k = 0; k < 2; ++k) l[k] = l[k] + l[k + 2];
    return l[0] + l[1];
  }
};

// Calls f(i0, lo, hi) for the 16-aligned chunks of [b, e): elements i0+lo .. i0+hi-1.
template <class F>
inline void chunks(int b, int e, F&& f) {
  for (int i0 = b & ~15; i0 < e; i0 += 16) {
    const int lo = i0 < b ? b - i0 : 0;
    const int hi = e - i0 < 16 ? e - i0 : 16;
    f(i0, lo, hi);
  }
}

// Software prefetch a fixed distance ahead in both streams of an update (one cache line per chunk):
// matrices are a few hundred KiB, too short for the hardware prefetcher to reach full depth on its own.
constexpr int kPrefetchFloats = PVM_PREFETCH_FLOATS;
inline void prefetch_ahead(const float* w, const float* m) {
  if constexpr (kPrefetchFloats > 0) {
    __builtin_prefetch(w + kPrefetchFloats, 1, 0);
    __builtin_prefetch(m + kPrefetchFloats, 1, 0);
  }
}

void preactivate(const float* a, const MatrixView& W, float* acc, Skip skip, PrefetchRange also) {
  const Segments seg(W.in, skip);
  PrefetchCursor pf(also, 4L * W.out);  // spread over the rows, four calls per row
  for (int j = 0; j < W.out; ++j) {
    const float* __restrict w = W.w + static_cast<size_t>(j) * W.in;
    Lanes s;
    for (int g = 0; g < seg.n; ++g)
      chunks(seg.b[g], seg.e[g], [&](int i0, int lo, int hi) {
        for (int k = lo; k < hi; ++k) s.l[k] += a[i0 + k] * w[i0 + k];
      });
    for (int q = 0; q < 4; ++q) pf.next();
    acc[j] = s.reduce();
  }
}

void backprop(const MatrixView& W, const float* delta, float* err, int need) {
  for (int i = 0; i < need; ++i) err[i] = 0.0f;
  for (int j = 0; j < W.out; ++j) {
    const float* __restrict w = W.w + static_cast<size_t>(j) * W.in;
    const float dj = delta[j];
    for (int i = 0; i < need; ++i) err[i] = err[i] + w[i] * dj;
  }
}

void update(const MatrixView& W, const float* a, const float* delta, float eta, float mu, Skip skip) {
  const Segments seg(W.in, skip);
  for (int j = 0; j < W.out; ++j) {
    float* __restrict w = W.w + static_cast<size_t>(j) * W.in;
    float* __restrict m = W.m + static_cast<size_t>(j) * W.in;
    const float g = eta * delta[j];
    for (int s = 0; s < seg.n; ++s)
      for (int i = seg.b[s]; i < seg.e[s]; ++i) {
        if ((i & 15) == 0) prefetch_ahead(w + i, m + i);
        const float d = g * a[i] + mu * m[i];
        m[i] = d;
        w[i] = w[i] + d;
      }
  }
}

void update_forward(const MatrixView& W, const float* a_train, const float* delta, float eta, float mu,
                    const float* a_new, float* acc, Skip skip, PrefetchRange also) {
  PrefetchCursor pf(also);  // four lines per row
  const Segments seg(W.in, skip);
  for (int j = 0; j < W.out; ++j) {
    float* __restrict w = W.w + static_cast<size_t>(j) * W.in;
    float* __restrict m = W.m + static_cast<size_t>(j) * W.in;
    const float g = eta * delta[j];
    Lanes s;
    for (int q = 0; q < seg.n; ++q)
      chunks(seg.b[q], seg.e[q], [&](int i0, int lo, int hi) {
        prefetch_ahead(w + i0, m + i0);
        for (int k = lo; k < hi; ++k) {
          const int i = i0 + k;
          const float d = g * a_train[i] + mu * m[i];
          m[i] = d;
          const float nw = w[i] + d;
          w[i] = nw;
          s.l[k] += a_new[i] * nw;
        }
      });
    for (int q = 0; q < 4; ++q) pf.next();
    acc[j] = s.reduce();
  }
}

void update2_forward(const MatrixView& W, const float* a_train, const float* d1, const float* d2, float eta, float mu,
                     const float* a_new, float* acc, Skip skip, PrefetchRange also) {
  PrefetchCursor pf(also);  // four lines per row
  const Segments seg(W.in, skip);
  for (int j = 0; j < W.out; ++j) {
    float* __restrict w = W.w + static_cast<size_t>(j) * W.in;
    float* __restrict m = W.m + static_cast<size_t>(j) * W.in;
    const float g1 = eta * d1[j], g2 = eta * d2[j];
    Lanes s;
    for (int q = 0; q < seg.n; ++q)
      chunks(seg.b[q], seg.e[q], [&](int i0, int lo, int hi) {
        prefetch_ahead(w + i0, m + i0);
        for (int k = lo; k < hi; ++k) {
          const int i = i0 + k;
          const float u1 = g1 * a_train[i] + mu * m[i];
          const float w1 = w[i] + u1;
          const float u2 = g2 * a_train[i] + mu * u1;
          m[i] = u2;
          const float nw = w1 + u2;
          w[i] = nw;
          s.l[k] += a_new[i] * nw;
        }
      });
    for (int q = 0; q < 4; ++q) pf.next();
    acc[j] = s.reduce();
  }
}

void backprop_update(const MatrixView& W, const float* a, const float* delta, float eta, float mu, float* err,
                     int need) {
  for (int i = 0; i < need; ++i) err[i] = 0.0f;
  for (int j = 0; j < W.out; ++j) {
    float* __restrict w = W.w + static_cast<size_t>(j) * W.in;
    float* __restrict m = W.m + static_cast<size_t>(j) * W.in;
    const float dj = delta[j];
    const float g = eta * dj;
    for (int i = 0; i < need; ++i) err[i] = err[i] + w[i] * dj;
    for (int i = 0; i < W.in; i += 16) prefetch_ahead(w + i, m + i);
    for (int i = 0; i < W.in; ++i) {
      const float d = g * a[i] + mu * m[i];
      m[i] = d;
      w[i] = w[i] + d;
    }
  }
}

}  // namespace

const KernelSet kPortable = {"portable", preactivate, backprop, update, update_forward, update2_forward,
                             backprop_update};

}  // namespace pvm::kernels
