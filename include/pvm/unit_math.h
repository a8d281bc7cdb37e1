// Unit maths, fast path (float32): activations and the matrix kernels of one MLP layer
// (PVM_SPEC.md §2.4–§2.7), with SIMD implementations chosen at run time.
#pragma once
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "pvm/spec.h"

namespace pvm {

// One weight matrix with its momentum buffer (same shape, same layout). Output-major: `out` rows of
// `in` floats, row j holding the weights from every input (bias last) into output j, so every kernel
// streams long contiguous rows (the forward pass is a dot product per output, the update an axpy).
struct MatrixView {
  float* w = nullptr;
  float* m = nullptr;
  int in = 0;   // inputs + 1 (bias input last)
  int out = 0;  // outputs
  float& at(int input, int output) const { return w[static_cast<size_t>(output) * in + input]; }
};

// §2.4: rational "polynomial" sigmoid y = s / (2(|s|+1)) + 0.5, or logistic y = 1/(1+e^-s).
inline float activate(float s, Activation a) {
  if (a == Activation::kPoly) return s / (2.0f * (std::fabs(s) + 1.0f)) + 0.5f;
  return 1.0f / (1.0f + std::exp(-s));
}

// Derivative expressed through the output y, as the reference computes it. For poly the
// pre-activation s = u / (1 - |u|), u = 2y - 1, is recovered from y (the reference's two branches,
// u / (1 - u) for y >= 0.5 and u / (1 + u) below, give the same bits: 1 + u == 1 - |u| exactly for
// u < 0); |u| >= 1 (y = 1, a bias slot) gives 0. Branch-free: the loops of delta_from_error and
// delta_from_target vectorise (unit_math.cpp is built with -fno-trapping-math, which lets the
// compiler compute both sides of the final select; it changes no result).
inline float activation_derivative(float y, Activation a) {
  if (a == Activation::kLogistic) return y * (1.0f - y);
  const float u = 2.0f * y - 1.0f;
  const float au = std::fabs(u);
  const float s = u / (1.0f - au);
  const float d = std::fabs(s) + 1.0f;
  const float r = 1.0f / (2.0f * d * d);
  return au >= 1.0f ? 0.0f : r;
}

// Inputs [begin, end) that a kernel leaves out: the caller guarantees they contribute nothing (their
// input is 0 now, and for the update also in the training activations with a +0 momentum: context
// blocks whose factor has been 0 since the start, whose weights keep their initial values, §2.3).
struct Skip {
  int begin = 0, end = 0;
};

// Every kernel has a fixed operation order, identical in all implementations (AVX-512 and portable):
// dot products accumulate input i into lane i mod 16 and reduce the 16 lanes in a fixed tree; the
// elementwise parts are the same multiplies and adds (no FMA contraction). So results are bit-identical
// whichever implementation runs (tested) and whatever the thread count.

// acc[j] = sum_i a[i] * W[j][i] (pre-activation; forward_matrix = this + activate_vector).
void preactivate_matrix(const float* a, const MatrixView& W, float* acc, Skip skip = {});
// Memory the caller reads next (up to three ranges, in order), prefetched while a pass streams its
// matrix, spread evenly over the pass (at least a line per step of the kernel; cache hint only:
// results do not depend on it).
struct PrefetchRange {
  struct Span {
    const float* begin = nullptr;
    const float* end = nullptr;
  };
  static constexpr int kSpans = 3;
  Span span[kSpans];
};
void preactivate_matrix(const float* a, const MatrixView& W, float* acc, Skip skip, PrefetchRange also);
// Cache lines (64 bytes) a kernel prefetches per step to cover `r` in `steps` steps (at least 1).
// (Inline: the kernels compute it for every matrix, 0.7 % of a frozen paper_green_ball_192 step as a call.)
inline int prefetch_lines_per_step(const PrefetchRange& r, long steps) {
  long lines = 0;
  for (const auto& s : r.span)
    if (s.end > s.begin) lines += (s.end - s.begin + 15) / 16;
  if (steps <= 0) return 1;
  const long per = (lines + steps - 1) / steps;
  return static_cast<int>(per > 1 ? per : 1);
}

// out[j] = f(sum_i a[i] * W[j][i]) for j < out. `a` has W.in entries (bias included).
void forward_matrix(const float* a, const MatrixView& W, float* out, Activation act, Skip skip = {});

// err[i] = sum_j W[j][i] * delta[j] for i < inputs_needed (<= W.in), summed in the order of j.
void backprop_matrix(const MatrixView& W, const float* delta, float* err, int inputs_needed);

// The momentum update of §2.7: M[j][i] = (eta * delta_j) * a_i + mu * M[j][i]; W += M.
void update_matrix(const MatrixView& W, const float* a, const float* delta, float eta, float mu, Skip skip = {});

// Fused single visit of a matrix: the update above with (a_train, delta), then the forward
// pre-activation acc[j] = sum_i a_new[i] * W_new[j][i] with the freshly updated weights. The same
// numbers as update_matrix followed by preactivate_matrix, touching W and M once.
void update_then_forward_matrix(const MatrixView& W, const float* a_train, const float* delta, float eta,
                                float mu, const float* a_new, float* acc, Skip skip = {}, PrefetchRange also = {});

// Two momentum updates in a row (the reference's intended v1 readout-error backprop applies a second
// update of W0, §2.8), then the forward pre-activation with the final weights. One pass over W.
void update2_then_forward_matrix(const MatrixView& W, const float* a_train, const float* delta1,
                                 const float* delta2, float eta, float mu, const float* a_new, float* acc,
                                 Skip skip = {}, PrefetchRange also = {});

// Backprop through W (old weights) then update W: err[i] = sum_j W_old[j][i]*delta[j] for
// i < inputs_needed, then the momentum update. One pass over W.
void backprop_then_update_matrix(const MatrixView& W, const float* a, const float* delta, float eta, float mu,
                                 float* err, int inputs_needed);

// The kernel implementations: "avx512" (chosen when the CPU has AVX-512: the forward pass in 512-bit
// registers, the updates as "portable"), "avx512-full" (every kernel in 512-bit registers) and
// "portable" (plain C++, vectorised by the compiler for the build's target). All give the same bits.
// PVM_KERNELS=portable|avx512|avx512-full in the environment overrides the choice at start-up;
// set_kernels() changes it (tests and benchmarks).
const char* kernels_name();
// Returns false (and changes nothing) for an unknown name or one the CPU cannot run.
bool set_kernels(const std::string& name);
std::vector<std::string> available_kernels();

// Applies the activation to acc[0..n) in place.
void activate_vector(float* v, int n, Activation act);

// delta[j] = f'(y[j]) * err[j] (activation_derivative), or with `target`: f'(y[j]) * (target[j] - y[j]).
// The same bits as the scalar expressions, in loops the compiler vectorises.
void delta_from_error(const float* y, const float* err, float* delta, int n, Activation act);
void delta_from_target(const float* y, const float* target, float* delta, int n, Activation act);

// True if every one of the n values is finite.
bool all_finite(const float* v, int n);

}  // namespace pvm
