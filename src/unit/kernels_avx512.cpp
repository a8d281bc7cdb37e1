// AVX-512 kernels (compiled for AVX-512F/VL/DQ whatever the build's target, chosen at run time when
// the CPU has them). Rows are processed in 16-float chunks aligned to the row's input index, with
// masked loads and stores at segment edges, so input i always lands in lane i mod 16: the same sums,
// in the same order, as the portable kernels.
#if defined(__x86_64__) && defined(__GNUC__)
#pragma GCC target("avx512f,avx512vl,avx512dq,avx2,fma,bmi2")
// GCC 12 warns about the deliberately undefined lanes inside its own extract/shuffle intrinsics
// (GCC bug 105593); nothing in this file reads an undefined value.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <immintrin.h>
#define PVM_HAVE_AVX512 1
#endif

#include <cstdint>

#include "unit/kernels.h"

namespace pvm::kernels {

#if PVM_HAVE_AVX512
namespace {

// The fixed reduction tree of a row's 16 lane sums: lanes k and k + 8, then k and k + 4 of those, then k
// and k + 2, then 0 and 1. Rotating the lanes (lane l holding what lane (l + r) mod 16 would) rotates
// each level's partial sums the same way and only swaps the operands of some additions, which commute
// bit for bit, so the result is the same: the kernels that work in a row's memory frame (input i in
// lane (i + off) mod 16) reduce their lane sums as they are.
inline float reduce16(__m512 v) {
  // Lanes k and k+8 (the shuffle brings the upper 256 bits down; no undefined-value intrinsics).
  const __m256 hi = _mm512_castps512_ps256(_mm512_shuffle_f32x4(v, v, _MM_SHUFFLE(3, 2, 3, 2)));
  const __m256 s8 = _mm256_add_ps(_mm512_castps512_ps256(v), hi);
  const __m128 s4 = _mm_add_ps(_mm256_castps256_ps128(s8), _mm256_extractf128_ps(s8, 1));
  const __m128 s2 = _mm_add_ps(s4, _mm_movehl_ps(s4, s4));
  const __m128 s1 = _mm_add_ss(s2, _mm_shuffle_ps(s2, s2, 1));
  return _mm_cvtss_f32(s1);
}

// The lane sums of sixteen rows reduced together: for each row the same additions, with the same
// operands in the same order, as reduce16 (lanes k and k + 8, then k and k + 4 of those, then k and
// k + 2, then 0 and 1), two rows at a time in one register; returns row r's sum in lane r.
inline __m512 reduce16x16(const __m512* A) {
  __m512 B[8], C[4], D[2];
#pragma GCC unroll 8
  for (int p = 0; p < 8; ++p)  // lanes 0-7: row 2p's s8, lanes 8-15: row 2p + 1's
    B[p] = _mm512_add_ps(_mm512_shuffle_f32x4(A[2 * p], A[2 * p + 1], _MM_SHUFFLE(1, 0, 1, 0)),
                         _mm512_shuffle_f32x4(A[2 * p], A[2 * p + 1], _MM_SHUFFLE(3, 2, 3, 2)));
#pragma GCC unroll 4
  for (int m = 0; m < 4; ++m)  // 128-bit lane q: row 4m + q's s4
    C[m] = _mm512_add_ps(_mm512_shuffle_f32x4(B[2 * m], B[2 * m + 1], _MM_SHUFFLE(2, 0, 2, 0)),
                         _mm512_shuffle_f32x4(B[2 * m], B[2 * m + 1], _MM_SHUFFLE(3, 1, 3, 1)));
#pragma GCC unroll 2
  for (int h = 0; h < 2; ++h)  // 128-bit lane q: row 8h + q's s2, then row 8h + 4 + q's
    D[h] = _mm512_add_ps(_mm512_shuffle_ps(C[2 * h], C[2 * h + 1], _MM_SHUFFLE(1, 0, 1, 0)),
                         _mm512_shuffle_ps(C[2 * h], C[2 * h + 1], _MM_SHUFFLE(3, 2, 3, 2)));
  // Lane 4q + t: row 4t + q's sum.
  const __m512 E = _mm512_add_ps(_mm512_shuffle_ps(D[0], D[1], _MM_SHUFFLE(2, 0, 2, 0)),
                                 _mm512_shuffle_ps(D[0], D[1], _MM_SHUFFLE(3, 1, 3, 1)));
  return _mm512_permutexvar_ps(_mm512_setr_epi32(0, 4, 8, 12, 1, 5, 9, 13, 2, 6, 10, 14, 3, 7, 11, 15), E);
}

inline __mmask16 lane_mask(int lo, int hi) {
  return static_cast<__mmask16>(((1u << hi) - 1u) & ~((1u << lo) - 1u));
}

// The lines of a row's memory frame that hold positions [lo, hi) (a segment of the row's inputs, shifted
// by the row's offset within its first line): edge(p, mask) for a first or last line the segment only
// partly covers, whole(p) for the others, every4() after each run of four whole lines.
template <class Edge, class Whole, class Every4>
inline void frame_lines(int lo, int hi, Edge&& edge, Whole&& whole, Every4&& every4) {
  int p = lo & ~15;
  if (p < lo || hi - p < 16) {
    edge(p, lane_mask(lo - p, hi - p < 16 ? hi - p : 16));
    p += 16;
  }
  for (; p + 64 <= hi; p += 64) {
    whole(p);
    whole(p + 16);
    whole(p + 32);
    whole(p + 48);
    every4();
  }
  for (; p + 16 <= hi; p += 16) whole(p);
  if (p < hi) edge(p, lane_mask(0, hi - p));
}

// Loads and stores of a chunk: plain for full chunks (kFull), masked at segment edges.
template <bool kFull>
inline __m512 ld(const float* p, __mmask16 k) {
  if constexpr (kFull) return _mm512_loadu_ps(p);
  else return _mm512_maskz_loadu_ps(k, p);
}
template <bool kFull>
inline void st(float* p, __mmask16 k, __m512 v) {
  if constexpr (kFull) _mm512_storeu_ps(p, v);
  else _mm512_mask_storeu_ps(p, k, v);
}

// f.operator()<kFull>(i0, mask) over the 16-aligned chunks of [b, e).
template <class F>
inline void chunks(int b, int e, F&& f) {
  if (b >= e) return;
  int i0 = b & ~15;
  if (i0 < b || e - i0 < 16) {
    f.template operator()<false>(i0, lane_mask(b - i0, e - i0 < 16 ? e - i0 : 16));
    i0 += 16;
  }
  for (; i0 + 16 <= e; i0 += 16) f.template operator()<true>(i0, static_cast<__mmask16>(0xFFFF));
  if (i0 < e) f.template operator()<false>(i0, lane_mask(0, e - i0));
}

// The forward pass with unaligned loads, used for short rows (W1 and the readouts: 50-101 inputs),
// which come from cache: what bounds them is the instructions per row, and four rows at a time spent a
// third of theirs on the horizontal sums. Sixteen rows at a time share each input chunk's load and
// reduce their lane sums together (reduce16x16: two shuffles and an add per row instead of nine
// instructions). From L2, 98 x 50 and 75 x 50 matrices: x1.3-1.5 the four-row loop; frozen steps
// x1.01-1.04, learning x1.01-1.04 (alternated in one process, docs/performance.md). The rows that
// remain (out mod 16) go four at a time (four independent accumulation chains), then one at a time.
// Each row's own sums are exactly those of the one-row loop. While a group of rows is read, the next
// group (the rows that follow it) is prefetched in memory order, a line per row per chunk: one group
// ahead. (Prefetching 4 KB ahead in each row instead, as the update streams do, mostly fetched rows of
// the current group again when the long rows of W0 took this kernel: 52 % -> 60 % of the read stream
// with the group prefetch.)
template <int kIn>
void preactivate_unaligned_t(const float* a, const MatrixView& W, float* acc, Skip skip, PrefetchRange also) {
  const Segments seg = kIn ? Segments(kIn, Skip{}) : Segments(W.in, skip);
  const size_t in = static_cast<size_t>(kIn ? kIn : W.in);
  const int n16 = W.out / 16;
  // spread over the chunks of the 16- and 4-row groups
  PrefetchCursor pf(also, (n16 + (W.out - 16 * n16) / 4) * seg.chunks());
  int j = 0;
  for (; j < 16 * n16; j += 16) {
    const float* w = W.w + static_cast<size_t>(j) * in;
    const float* next = w + 16 * in;  // past the last group: the data that follows the matrix
    __m512 s[16];
#pragma GCC unroll 16
    for (int r = 0; r < 16; ++r) s[r] = _mm512_setzero_ps();
    for (int g = 0; g < seg.n; ++g)
      chunks(seg.b[g], seg.e[g], [&]<bool F>(int i0, __mmask16 k) {
        const __m512 x = ld<F>(a + i0, k);
        pf.next();
        const float* p = next + 16 * static_cast<size_t>(i0);
#pragma GCC unroll 16
        for (int r = 0; r < 16; ++r) _mm_prefetch(reinterpret_cast<const char*>(p + 16 * r), _MM_HINT_T0);
#pragma GCC unroll 16
        for (int r = 0; r < 16; ++r) s[r] = _mm512_add_ps(s[r], _mm512_mul_ps(x, ld<F>(w + r * in + i0, k)));
      });
    _mm512_storeu_ps(acc + j, reduce16x16(s));
  }
  for (; j + 4 <= W.out; j += 4) {
    const float* w = W.w + static_cast<size_t>(j) * in;
    const float* next = w + 4 * in;  // past the last group: the data that follows the matrix
    __m512 s0 = _mm512_setzero_ps(), s1 = s0, s2 = s0, s3 = s0;
    for (int g = 0; g < seg.n; ++g)
      chunks(seg.b[g], seg.e[g], [&]<bool F>(int i0, __mmask16 k) {
        const __m512 x = ld<F>(a + i0, k);
        pf.next();
        // The next group of four rows, in memory order: 4 lines per chunk of this group.
        const float* p = next + 4 * static_cast<size_t>(i0);
        _mm_prefetch(reinterpret_cast<const char*>(p), _MM_HINT_T0);
        _mm_prefetch(reinterpret_cast<const char*>(p + 16), _MM_HINT_T0);
        _mm_prefetch(reinterpret_cast<const char*>(p + 32), _MM_HINT_T0);
        _mm_prefetch(reinterpret_cast<const char*>(p + 48), _MM_HINT_T0);
        s0 = _mm512_add_ps(s0, _mm512_mul_ps(x, ld<F>(w + i0, k)));
        s1 = _mm512_add_ps(s1, _mm512_mul_ps(x, ld<F>(w + in + i0, k)));
        s2 = _mm512_add_ps(s2, _mm512_mul_ps(x, ld<F>(w + 2 * in + i0, k)));
        s3 = _mm512_add_ps(s3, _mm512_mul_ps(x, ld<F>(w + 3 * in + i0, k)));
      });
    acc[j] = reduce16(s0);
    acc[j + 1] = reduce16(s1);
    acc[j + 2] = reduce16(s2);
    acc[j + 3] = reduce16(s3);
  }
  for (; j < W.out; ++j) {
    const float* w = W.w + static_cast<size_t>(j) * in;
    __m512 s = _mm512_setzero_ps();
    for (int g = 0; g < seg.n; ++g)
      chunks(seg.b[g], seg.e[g], [&]<bool F>(int i0, __mmask16 k) {
        s = _mm512_add_ps(s, _mm512_mul_ps(ld<F>(a + i0, k), ld<F>(w + i0, k)));
      });
    acc[j] = reduce16(s);
  }
}

// The row lengths of the zoo's short matrices (W1 and the readouts: H + 1 and 2H + 1 inputs for H = 25,
// 49, 100) get their own compiled copy of the kernel: with the row length a constant, each of the 16
// rows' loads is one base register plus a fixed displacement, where a run-time length needs 16 row
// pointers, more than there are registers (they were kept in vector registers and on the stack, and
// moved back for each load), and the chunk loop unrolls. Same operations in the same order, so the
// same bits. From L2: 75 x 50 and 98 x 50 matrices x1.15-1.19, 196 x 50 x1.11, 99 and 101 inputs
// x1.03-1.09; frozen steps x1.01-1.07 paper_green_ball, x1.02-1.04 reference, x0.98-1.01 hidden 10,
// x1.04 at 2 threads; learning x1.00-1.02 (alternated in one process).
void preactivate_unaligned(const float* a, const MatrixView& W, float* acc, Skip skip, PrefetchRange also) {
  if (skip.end <= skip.begin) {
    switch (W.in) {
      case 26: return preactivate_unaligned_t<26>(a, W, acc, skip, also);
      case 50: return preactivate_unaligned_t<50>(a, W, acc, skip, also);
      case 51: return preactivate_unaligned_t<51>(a, W, acc, skip, also);
      case 99: return preactivate_unaligned_t<99>(a, W, acc, skip, also);
      case 101: return preactivate_unaligned_t<101>(a, W, acc, skip, also);
      case 201: return preactivate_unaligned_t<201>(a, W, acc, skip, also);
      default: break;
    }
  }
  preactivate_unaligned_t<0>(a, W, acc, skip, also);
}

// The forward pass of long rows (W0: 677-2,600 inputs in the zoo), streamed from memory, one row at a
// time in the row's own memory frame. Rows start at any float offset, so a 16-float chunk of a row
// (inputs i0 .. i0 + 15) mostly straddles two 64-byte lines, and on Zen 5 such split loads cost a
// quarter of a read stream from memory (a sum over 200 MB shifted by one float: 63 % of the aligned
// one's GB/s). Here every line of the row is loaded whole and aligned, and the inputs are loaded at
// the row's offset instead (from L1, where a split load is cheap), so input i sits in lane
// (i + off) mod 16: each lane adds the same products in the same order as the unaligned kernel's lane
// i mod 16, and the reduction tree gives the same bits for the rotated lanes (reduce16). The row is one forward stream through memory, and a line 4 KB
// ahead of it is prefetched with each line read (the stream runs on across rows and into whatever
// follows the matrix). The caller's PrefetchRange (W1 and the readout, the next unit's state) goes in
// bursts at the end of each row, of at most 16 lines (more bursts, spread over the row, when there
// is more): against a line or more per four lines read, frozen x1.01-1.04 paper_green_ball and
// reference, x1.04-1.05 at 2 threads, x0.99 hidden 10 (alternated in one process; one burst of all of
// a row's share at its end: x1.01-1.06, x1.07-1.13 at 2 threads, but x0.98-0.99 and x0.94 hidden 10).
// Frozen steps, 1 thread, alternated in one process against the kernel that came before it (four rows
// at a time, each chunk assembled from two aligned lines with a two-source permute, the next group of
// rows prefetched): paper_green_ball x1.09-1.14, reference x1.04-1.05, hidden 10 x1.05, 2 threads
// x1.11; 2 KB ahead x1.03-1.06, 8 KB x1.00-1.09. The stream's prefetch is non-temporal (NTA): the
// weights are read once a step, and with T0 they pushed out of the caches what the visit reads
// around its W0 pass (published vectors of the context, the unit's state, bookkeeping). Frozen
// paper_green_ball_192 x1.033 (its input phase 545 -> 485 ns, publish 170 -> 151 ns, W0 pass 4.86 ->
// 4.76 us a visit), x1.029 at 2 threads, inference-only x1.017, hidden 10 x1.055, reference x1.027,
// paper_green_ball x0.99-1.00 (alternated in one process, medians of 20-24 pairs); NTA 2 KB or 8 KB
// ahead: x1.00 and x0.97 against 4 KB. (Without any stream prefetch: x0.91, W0 pass +25 %: in a step the
// hardware prefetcher does not carry this stream, though alone, 49-row matrices back to back, the
// kernel reads at 0.6-0.9 of the sum stream without it and 0.9-1.09 with it.)
constexpr int kFrameAheadFloats = 1024;

void preactivate_frame(const float* a, const MatrixView& W, float* acc, Skip skip, PrefetchRange also) {
  const Segments seg(W.in, skip);
  const int bursts = (prefetch_lines_per_step(also, W.out) + 15) / 16;  // per row
  const long gap = std::max(1L, seg.chunks() / 4 / bursts);  // runs of four whole lines between bursts
  PrefetchCursor pf(also, static_cast<long>(W.out) * bursts);
  const int in = W.in;
  for (int j = 0; j < W.out; ++j) {
    long until = gap;
    int done = 0;
    const float* w = W.w + static_cast<size_t>(j) * in;
    const int off = static_cast<int>((reinterpret_cast<uintptr_t>(w) >> 2) & 15);
    const float* wb = w - off;  // the line holding the row's first weight
    const float* ab = a - off;  // inputs at the row's offset: ab[p] pairs with wb[p]
    __m512 s = _mm512_setzero_ps();
    // A line at frame position p under mask k: only lanes inside the row's segment are loaded.
    auto masked = [&](int p, __mmask16 k) {
      s = _mm512_add_ps(s, _mm512_mul_ps(_mm512_maskz_loadu_ps(k, ab + p), _mm512_maskz_load_ps(k, wb + p)));
    };
    auto whole = [&](int p) {
      _mm_prefetch(reinterpret_cast<const char*>(wb + p + kFrameAheadFloats), _MM_HINT_NTA);
      s = _mm512_add_ps(s, _mm512_mul_ps(_mm512_loadu_ps(ab + p), _mm512_load_ps(wb + p)));
    };
    auto every4 = [&] {
      if (--until == 0) {
        until = gap;
        if (done < bursts - 1) pf.next(), ++done;
      }
    };
    for (int g = 0; g < seg.n; ++g) frame_lines(seg.b[g] + off, seg.e[g] + off, masked, whole, every4);
    for (; done < bursts; ++done) pf.next();
    acc[j] = reduce16(s);  // the lane sums in frame order: see reduce16
  }
}

// Rows this long or longer take the frame kernel. In the step the long rows are W0's, streamed from
// memory; the short ones (W1, readouts: 50-101 inputs) come from cache, prefetched during the W0 pass,
// where the sixteen-row kernel's shared input loads and reductions pay more than whole lines (a
// short-row kernel in the rows' frame with masked lines was 0.38-0.40x the unaligned one from L2).
constexpr int kFrameMinInputs = 256;

void preactivate(const float* a, const MatrixView& W, float* acc, Skip skip, PrefetchRange also) {
  if (W.in >= kFrameMinInputs) preactivate_frame(a, W, acc, skip, also);
  else preactivate_unaligned(a, W, acc, skip, also);
}

// The fused updates in the rows' own memory frame, for a W row and an M row at the same offset within
// their cache lines (the arena keeps them so: Network::build_layouts): each line of both is read and
// written whole, with aligned 256-bit halves, and the inputs are loaded at the row's offset (from
// L1), so input i sits in lane (i + off) mod 16 of every vector. Each lane sum adds the same products
// in the same order as the portable kernel's lane i mod 16, and the reduction tree gives the same bits
// for the rotated lanes (reduce16).
template <class Op>
inline void update_forward_frame(const MatrixView& W, const float* a_train, const float* a_new, float* acc,
                                 Skip skip, PrefetchRange also, Op&& op) {
  PrefetchCursor pf(also);  // four lines per row
  const Segments seg(W.in, skip);
  const int in = W.in;
  for (int j = 0; j < W.out; ++j) {
    float* w = W.w + static_cast<size_t>(j) * in;
    const int off = static_cast<int>((reinterpret_cast<uintptr_t>(w) >> 2) & 15);
    float* wb = w - off;
    float* mb = W.m + static_cast<size_t>(j) * in - off;
    const float* ab = a_train - off;
    const float* nb = a_new - off;
    op.row(j);
    __m256 s0 = _mm256_setzero_ps(), s1 = s0;
    // Half a line at position q (0 or 8 within the line at p) under mask k (full: all eight).
    auto half = [&]<bool kFull>(int q, __mmask8 k, __m256& sum) {
      __m256 wv, mv, av, nv;
      if constexpr (kFull) {
        wv = _mm256_load_ps(wb + q), mv = _mm256_load_ps(mb + q);
        av = _mm256_loadu_ps(ab + q), nv = _mm256_loadu_ps(nb + q);
      } else {
        wv = _mm256_maskz_load_ps(k, wb + q), mv = _mm256_maskz_load_ps(k, mb + q);
        av = _mm256_maskz_loadu_ps(k, ab + q), nv = _mm256_maskz_loadu_ps(k, nb + q);
      }
      __m256 nw, nm;
      op(av, wv, mv, nw, nm);
      if constexpr (kFull) {
        _mm256_store_ps(mb + q, nm);
        _mm256_store_ps(wb + q, nw);
      } else {
        _mm256_mask_store_ps(mb + q, k, nm);
        _mm256_mask_store_ps(wb + q, k, nw);
      }
      sum = _mm256_add_ps(sum, _mm256_mul_ps(nv, nw));
    };
    auto line = [&](int p, __mmask16 k) {
      half.template operator()<false>(p, static_cast<__mmask8>(k), s0);
      half.template operator()<false>(p + 8, static_cast<__mmask8>(k >> 8), s1);
    };
    auto whole = [&](int p) {
      __builtin_prefetch(wb + p + 1024, 1, 0);
      __builtin_prefetch(mb + p + 1024, 1, 0);
      half.template operator()<true>(p, 0xFF, s0);
      half.template operator()<true>(p + 8, 0xFF, s1);
    };
    for (int g = 0; g < seg.n; ++g) frame_lines(seg.b[g] + off, seg.e[g] + off, line, whole, [] {});
    for (int q = 0; q < 4; ++q) pf.next();
    acc[j] = reduce16(_mm512_insertf32x8(_mm512_castps256_ps512(s0), s1, 1));  // frame order: see reduce16
  }
}

void update_forward_f(const MatrixView& W, const float* a_train, const float* delta, float eta, float mu,
                      const float* a_new, float* acc, Skip skip, PrefetchRange also) {
  struct Op {
    const float* delta;
    float eta;
    __m256 vmu, g;
    void row(int j) { g = _mm256_set1_ps(eta * delta[j]); }
    void operator()(__m256 a, __m256 w, __m256 m, __m256& nw, __m256& nm) const {
      nm = _mm256_add_ps(_mm256_mul_ps(g, a), _mm256_mul_ps(vmu, m));
      nw = _mm256_add_ps(w, nm);
    }
  } op{delta, eta, _mm256_set1_ps(mu), _mm256_setzero_ps()};
  update_forward_frame(W, a_train, a_new, acc, skip, also, op);
}

void update2_forward_f(const MatrixView& W, const float* a_train, const float* d1, const float* d2, float eta,
                       float mu, const float* a_new, float* acc, Skip skip, PrefetchRange also) {
  struct Op {
    const float *d1, *d2;
    float eta;
    __m256 vmu, g1, g2;
    void row(int j) {
      g1 = _mm256_set1_ps(eta * d1[j]);
      g2 = _mm256_set1_ps(eta * d2[j]);
    }
    void operator()(__m256 a, __m256 w, __m256 m, __m256& nw, __m256& nm) const {
      const __m256 u1 = _mm256_add_ps(_mm256_mul_ps(g1, a), _mm256_mul_ps(vmu, m));
      const __m256 w1 = _mm256_add_ps(w, u1);
      nm = _mm256_add_ps(_mm256_mul_ps(g2, a), _mm256_mul_ps(vmu, u1));
      nw = _mm256_add_ps(w1, nm);
    }
  } op{d1, d2, eta, _mm256_set1_ps(mu), _mm256_setzero_ps(), _mm256_setzero_ps()};
  update_forward_frame(W, a_train, a_new, acc, skip, also, op);
}

// W and M rows at the same offset within their cache lines (the network's arena always; a caller's
// own matrices maybe not): the frame kernels, otherwise the portable ones.
inline bool same_line_offset(const MatrixView& W) {
  return ((reinterpret_cast<uintptr_t>(W.w) ^ reinterpret_cast<uintptr_t>(W.m)) & 63) == 0;
}

void update_forward_sel(const MatrixView& W, const float* a_train, const float* delta, float eta, float mu,
                        const float* a_new, float* acc, Skip skip, PrefetchRange also) {
  if (same_line_offset(W)) update_forward_f(W, a_train, delta, eta, mu, a_new, acc, skip, also);
  else kPortable.update_forward(W, a_train, delta, eta, mu, a_new, acc, skip, also);
}
void update2_forward_sel(const MatrixView& W, const float* a_train, const float* d1, const float* d2, float eta,
                         float mu, const float* a_new, float* acc, Skip skip, PrefetchRange also) {
  if (same_line_offset(W)) update2_forward_f(W, a_train, d1, d2, eta, mu, a_new, acc, skip, also);
  else kPortable.update2_forward(W, a_train, d1, d2, eta, mu, a_new, acc, skip, also);
}

void backprop(const MatrixView& W, const float* delta, float* err, int need) {
  for (int i = 0; i < need; ++i) err[i] = 0.0f;
  for (int j = 0; j < W.out; ++j) {
    const float* w = W.w + static_cast<size_t>(j) * W.in;
    const __m512 dj = _mm512_set1_ps(delta[j]);
    chunks(0, need, [&]<bool F>(int i0, __mmask16 k) {
      const __m512 e = _mm512_add_ps(ld<F>(err + i0, k),
                                     _mm512_mul_ps(ld<F>(w + i0, k), dj));
      st<F>(err + i0, k, e);
    });
  }
}

void update(const MatrixView& W, const float* a, const float* delta, float eta, float mu, Skip skip) {
  const Segments seg(W.in, skip);
  const __m512 vmu = _mm512_set1_ps(mu);
  for (int j = 0; j < W.out; ++j) {
    float* w = W.w + static_cast<size_t>(j) * W.in;
    float* m = W.m + static_cast<size_t>(j) * W.in;
    const __m512 g = _mm512_set1_ps(eta * delta[j]);
    for (int q = 0; q < seg.n; ++q)
      chunks(seg.b[q], seg.e[q], [&]<bool F>(int i0, __mmask16 k) {
        const __m512 d = _mm512_add_ps(_mm512_mul_ps(g, ld<F>(a + i0, k)),
                                       _mm512_mul_ps(vmu, ld<F>(m + i0, k)));
        st<F>(m + i0, k, d);
        st<F>(w + i0, k, _mm512_add_ps(ld<F>(w + i0, k), d));
      });
  }
}

void update_forward(const MatrixView& W, const float* a_train, const float* delta, float eta, float mu,
                    const float* a_new, float* acc, Skip skip, PrefetchRange also) {
  PrefetchCursor pf(also);  // four lines per row
  const Segments seg(W.in, skip);
  const __m512 vmu = _mm512_set1_ps(mu);
  for (int j = 0; j < W.out; ++j) {
    float* w = W.w + static_cast<size_t>(j) * W.in;
    float* m = W.m + static_cast<size_t>(j) * W.in;
    const __m512 g = _mm512_set1_ps(eta * delta[j]);
    __m512 s = _mm512_setzero_ps();
    for (int q = 0; q < seg.n; ++q)
      chunks(seg.b[q], seg.e[q], [&]<bool F>(int i0, __mmask16 k) {
        const __m512 d = _mm512_add_ps(_mm512_mul_ps(g, ld<F>(a_train + i0, k)),
                                       _mm512_mul_ps(vmu, ld<F>(m + i0, k)));
        const __m512 nw = _mm512_add_ps(ld<F>(w + i0, k), d);
        st<F>(m + i0, k, d);
        st<F>(w + i0, k, nw);
        s = _mm512_add_ps(s, _mm512_mul_ps(ld<F>(a_new + i0, k), nw));
      });
    for (int q = 0; q < 4; ++q) pf.next();
    acc[j] = reduce16(s);
  }
}

void update2_forward(const MatrixView& W, const float* a_train, const float* d1, const float* d2, float eta, float mu,
                     const float* a_new, float* acc, Skip skip, PrefetchRange also) {
  PrefetchCursor pf(also);  // four lines per row
  const Segments seg(W.in, skip);
  const __m512 vmu = _mm512_set1_ps(mu);
  for (int j = 0; j < W.out; ++j) {
    float* w = W.w + static_cast<size_t>(j) * W.in;
    float* m = W.m + static_cast<size_t>(j) * W.in;
    const __m512 g1 = _mm512_set1_ps(eta * d1[j]), g2 = _mm512_set1_ps(eta * d2[j]);
    __m512 s = _mm512_setzero_ps();
    for (int q = 0; q < seg.n; ++q)
      chunks(seg.b[q], seg.e[q], [&]<bool F>(int i0, __mmask16 k) {
        const __m512 a = ld<F>(a_train + i0, k);
        const __m512 u1 = _mm512_add_ps(_mm512_mul_ps(g1, a), _mm512_mul_ps(vmu, ld<F>(m + i0, k)));
        const __m512 w1 = _mm512_add_ps(ld<F>(w + i0, k), u1);
        const __m512 u2 = _mm512_add_ps(_mm512_mul_ps(g2, a), _mm512_mul_ps(vmu, u1));
        const __m512 nw = _mm512_add_ps(w1, u2);
        st<F>(m + i0, k, u2);
        st<F>(w + i0, k, nw);
        s = _mm512_add_ps(s, _mm512_mul_ps(ld<F>(a_new + i0, k), nw));
      });
    for (int q = 0; q < 4; ++q) pf.next();
    acc[j] = reduce16(s);
  }
}

void backprop_update(const MatrixView& W, const float* a, const float* delta, float eta, float mu, float* err,
                     int need) {
  for (int i = 0; i < need; ++i) err[i] = 0.0f;
  const __m512 vmu = _mm512_set1_ps(mu);
  for (int j = 0; j < W.out; ++j) {
    float* w = W.w + static_cast<size_t>(j) * W.in;
    float* m = W.m + static_cast<size_t>(j) * W.in;
    const __m512 dj = _mm512_set1_ps(delta[j]);
    const __m512 g = _mm512_set1_ps(eta * delta[j]);
    chunks(0, W.in, [&]<bool F>(int i0, __mmask16 k) {
      const __m512 wo = ld<F>(w + i0, k);
      if (F && i0 + 16 <= need) {
        _mm512_storeu_ps(err + i0, _mm512_add_ps(_mm512_loadu_ps(err + i0), _mm512_mul_ps(wo, dj)));
      } else if (i0 < need) {
        const __mmask16 ke = k & lane_mask(0, need - i0 < 16 ? need - i0 : 16);
        _mm512_mask_storeu_ps(err + i0, ke, _mm512_add_ps(_mm512_maskz_loadu_ps(ke, err + i0), _mm512_mul_ps(wo, dj)));
      }
      const __m512 d = _mm512_add_ps(_mm512_mul_ps(g, ld<F>(a + i0, k)),
                                     _mm512_mul_ps(vmu, ld<F>(m + i0, k)));
      st<F>(m + i0, k, d);
      st<F>(w + i0, k, _mm512_add_ps(wo, d));
    });
  }
}

// The default set ("avx512"): the forward pass in 512-bit registers (long rows read in whole lines),
// the fused W0 updates in the rows' memory frame with aligned 256-bit halves, the other updates
// portable (vectorised by the compiler with 256-bit registers). Rows start at any float offset, so
// most 512-bit accesses of a row straddle two cache lines: the plain 512-bit fused update streamed
// 34 GB/s against 47 GB/s for the 256-bit one (bench_step BM_Kernel), and an update reading and
// writing whole lines with 512-bit registers and permutes was 0.84-0.87x the portable kernel in the
// step on some minutes of the host and 1.2-1.3x on others; the frame kernel was 0.997-1.22x (the
// same runs, alternated in one process). "avx512-full" keeps the plain zmm update kernels, tested bit
// for bit against the portable ones, for CPUs where they pay.
const KernelSet kAvx512Full = {"avx512-full", preactivate, backprop, update, update_forward, update2_forward,
                               backprop_update};
const KernelSet kAvx512 = {"avx512",
                           preactivate,
                           kPortable.backprop,
                           kPortable.update,
                           update_forward_sel,
                           update2_forward_sel,
                           kPortable.backprop_update};

bool cpu_ok() {
  static const bool ok = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
                         __builtin_cpu_supports("avx512dq");
  return ok;
}

}  // namespace

const KernelSet* avx512() { return cpu_ok() ? &kAvx512 : nullptr; }
const KernelSet* avx512_full() { return cpu_ok() ? &kAvx512Full : nullptr; }
#else
const KernelSet* avx512() { return nullptr; }
const KernelSet* avx512_full() { return nullptr; }
#endif

}  // namespace pvm::kernels
