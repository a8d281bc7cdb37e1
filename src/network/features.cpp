#include "network/features.h"

#include <cmath>
#include <cstring>

namespace pvm::features {

namespace {
typedef float v4f __attribute__((vector_size(16)));
typedef float v8f __attribute__((vector_size(32)));
typedef double v4d __attribute__((vector_size(32)));
typedef long long v4l __attribute__((vector_size(32)));

inline v4d absolute(v4d v) {
  const v4l magnitude = {0x7fffffffffffffffLL, 0x7fffffffffffffffLL, 0x7fffffffffffffffLL, 0x7fffffffffffffffLL};
  return reinterpret_cast<v4d>(reinterpret_cast<v4l>(v) & magnitude);
}
inline v4d load4d(const float* q) {
  v4f v;
  std::memcpy(&v, q, sizeof v);
  return __builtin_convertvector(v, v4d);
}
inline v8f load8(const float* q) {
  v8f v;
  std::memcpy(&v, q, sizeof v);
  return v;
}
inline void store8(float* q, v8f v) { std::memcpy(q, &v, sizeof v); }
inline v4d low4d(v8f v) { return __builtin_convertvector(__builtin_shufflevector(v, v, 0, 1, 2, 3), v4d); }
inline v4d high4d(v8f v) { return __builtin_convertvector(__builtin_shufflevector(v, v, 4, 5, 6, 7), v4d); }

// The layer statistics' sums (see Unit). One running sum per statistic was a chain of dependent double
// additions, 2 % of a frozen visit of paper_green_ball_192 (docs/performance.md); the figures are
// diagnostics (logs, dashboard), so only their last bits changed, the same for every thread count.
void stat_sums(const float* sig, const float* pred, const float* past, int n, double& err, double& pers) {
  v4d e0 = {0, 0, 0, 0}, e1 = e0, p0 = e0, p1 = e0;
  int i = 0;
  for (; i + 8 <= n; i += 8) {
    const v4d s0 = load4d(sig + i), s1 = load4d(sig + i + 4);
    e0 += absolute(s0 - load4d(pred + i));
    e1 += absolute(s1 - load4d(pred + i + 4));
    p0 += absolute(s0 - load4d(past + i));
    p1 += absolute(s1 - load4d(past + i + 4));
  }
  const v4d e = e0 + e1, p = p0 + p1;
  err = (e[0] + e[1]) + (e[2] + e[3]);
  pers = (p[0] + p[1]) + (p[2] + p[3]);
  for (; i < n; ++i) {
    err += std::fabs(static_cast<double>(sig[i]) - pred[i]);
    pers += std::fabs(static_cast<double>(sig[i]) - past[i]);
  }
}
}  // namespace

int by_block(const Options& o, const Unit& u, double& err, double& pers) {
  const float tau = o.tau;
  float* a_new = u.a_new;
  const float* past = u.past;
  const float* integ = u.integral;
  const float* pred = u.pred;
  int k = 0, off = 0;
  for (int b = 0; b < u.blocks; ++b) {
    const int n = u.block_size[b];
    const float* S = u.sig + off;
    for (int i = 0; i < n; ++i) a_new[k + i] = S[i];
    k += n;
    if (o.derivative) {
      for (int i = 0; i < n; ++i) a_new[k + i] = 0.5f * (S[i] - past[off + i]) + 0.5f;
      k += n;
    }
    if (o.integral) {
      for (int i = 0; i < n; ++i) a_new[k + i] = tau * integ[off + i] + (1.0f - tau) * S[i];
      k += n;
    }
    if (o.error) {
      for (int i = 0; i < n; ++i) {
        const float d = o.predicted_minus_actual ? pred[off + i] - S[i] : S[i] - pred[off + i];
        a_new[k + i] = 0.5f * d + 0.5f;
      }
      k += n;
    }
    if (o.t_minus_2) {
      for (int i = 0; i < n; ++i) a_new[k + i] = past[off + i];
      k += n;
    }
    off += n;
  }
  stat_sums(u.sig, pred, past, u.n, err, pers);
  float* __restrict old_past = u.old_past;
  float* __restrict pa = u.past;
  float* __restrict in = u.integral;
  const float* __restrict sig = u.sig;
  for (int i = 0; i < u.n; ++i) {
    old_past[i] = pa[i];
    in[i] = tau * in[i] + (1.0f - tau) * sig[i];
    pa[i] = sig[i];
  }
  return k;
}

// Eight values at a time: the features and the update are the same expressions as by_block's (no
// contraction: -ffp-contract=off), the statistics' partial sums take values i .. i + 3 and i + 4 ..
// i + 7 as stat_sums does, and the remainder goes in order after the tree, so every bit is the same.
// A signal of several blocks (layers above 0: one block per signal unit) has its statistics summed
// first (stat_sums reads past before the update writes it), then one pass per block. Against by_block
// (frozen, 1 thread, alternated in one process, medians of 16-24 pairs): one-block signals
// paper_green_ball_192 x1.009-1.015 (the input phase about 50 ns shorter a visit), several blocks
// x1.001 paper_green_ball_192, x1.011 paper_green_ball.
namespace {
struct Sums {
  v4d e0 = {0, 0, 0, 0}, e1 = e0, p0 = e0, p1 = e0;
};

// Block [off, off + n) of the signal; its features start at a_new. With sums (a one-block signal), the
// statistics too, err and pers set.
template <bool kStats>
void block_pass(const Options& o, const Unit& u, int off, int n, float* __restrict a, double* err, double* pers) {
  const float tau = o.tau, omt = 1.0f - tau;
  const bool pma = o.predicted_minus_actual;
  const float* __restrict sig = u.sig + off;
  float* __restrict past = u.past + off;
  float* __restrict integ = u.integral + off;
  const float* __restrict pred = u.pred + off;
  float* __restrict old_past = u.old_past + off;
  int k = n;
  float* __restrict fd = nullptr;
  float* __restrict fi = nullptr;
  float* __restrict fe = nullptr;
  float* __restrict ft = nullptr;
  if (o.derivative) fd = a + k, k += n;
  if (o.integral) fi = a + k, k += n;
  if (o.error) fe = a + k, k += n;
  if (o.t_minus_2) ft = a + k, k += n;
  Sums m;
  int i = 0;
  for (; i + 8 <= n; i += 8) {
    const v8f S = load8(sig + i), P = load8(past + i), I = load8(integ + i), R = load8(pred + i);
    const v8f In = tau * I + omt * S;
    store8(a + i, S);
    if (fd) store8(fd + i, 0.5f * (S - P) + 0.5f);
    if (fi) store8(fi + i, In);
    if (fe) store8(fe + i, 0.5f * (pma ? R - S : S - R) + 0.5f);
    if (ft) store8(ft + i, P);
    if constexpr (kStats) {
      const v4d sl = low4d(S), sh = high4d(S);
      m.e0 += absolute(sl - low4d(R));
      m.e1 += absolute(sh - high4d(R));
      m.p0 += absolute(sl - low4d(P));
      m.p1 += absolute(sh - high4d(P));
    }
    store8(old_past + i, P);
    store8(integ + i, In);
    store8(past + i, S);
  }
  if constexpr (kStats) {
    const v4d e = m.e0 + m.e1, p = m.p0 + m.p1;
    *err = (e[0] + e[1]) + (e[2] + e[3]);
    *pers = (p[0] + p[1]) + (p[2] + p[3]);
  }
  for (; i < n; ++i) {
    const float S = sig[i], P = past[i], I = integ[i], R = pred[i];
    const float In = tau * I + omt * S;
    a[i] = S;
    if (fd) fd[i] = 0.5f * (S - P) + 0.5f;
    if (fi) fi[i] = In;
    if (fe) fe[i] = 0.5f * (pma ? R - S : S - R) + 0.5f;
    if (ft) ft[i] = P;
    if constexpr (kStats) {
      *err += std::fabs(static_cast<double>(S) - R);
      *pers += std::fabs(static_cast<double>(S) - P);
    }
    old_past[i] = P;
    integ[i] = In;
    past[i] = S;
  }
}
}  // namespace

int one_pass(const Options& o, const Unit& u, double& err, double& pers) {
  const int per = 1 + o.derivative + o.integral + o.error + o.t_minus_2;
  if (u.blocks == 1) {
    block_pass<true>(o, u, 0, u.n, u.a_new, &err, &pers);
    return per * u.n;
  }
  stat_sums(u.sig, u.pred, u.past, u.n, err, pers);
  int k = 0, off = 0;
  for (int b = 0; b < u.blocks; ++b) {
    block_pass<false>(o, u, off, u.block_size[b], u.a_new + k, nullptr, nullptr);
    k += per * u.block_size[b];
    off += u.block_size[b];
  }
  return k;
}

}  // namespace pvm::features
