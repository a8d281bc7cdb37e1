// Unit maths, fast path (float32): activations and the matrix kernels of one MLP layer
// (PVM_SPEC.md §2.4–§2.7). Weight matrices are row-major with rows = inputs including the bias row
// and cols = outputs, so forward, backprop and the rank-1 update all stream rows contiguously.
#pragma once
#include <cmath>
#include <cstdint>

#include "pvm/spec.h"

namespace pvm {

// One weight matrix with its momentum buffer (same shape, same layout).
struct MatrixView {
  float* w = nullptr;
  float* m = nullptr;
  int rows = 0;  // inputs + 1 (bias row last)
  int cols = 0;  // outputs
};

// §2.4: rational "polynomial" sigmoid y = s / (2(|s|+1)) + 0.5, or logistic y = 1/(1+e^-s).
inline float activate(float s, Activation a) {
  if (a == Activation::kPoly) return s / (2.0f * (std::fabs(s) + 1.0f)) + 0.5f;
  return 1.0f / (1.0f + std::exp(-s));
}

// Derivative expressed through the output y, as the reference computes it. For poly the
// pre-activation is recovered from y; y = 1 (a bias slot) gives 0.
inline float activation_derivative(float y, Activation a) {
  if (a == Activation::kLogistic) return y * (1.0f - y);
  float u = 2.0f * y - 1.0f;
  if (u >= 1.0f || u <= -1.0f) return 0.0f;
  float s = (y >= 0.5f) ? u / (1.0f - u) : u / (1.0f + u);
  float d = std::fabs(s) + 1.0f;
  return 1.0f / (2.0f * d * d);
}

// out[j] = f(sum_i a[i] * W[i][j]) for j < cols. `a` has W.rows entries (bias included).
void forward_matrix(const float* a, const MatrixView& W, float* out, Activation act);

// acc[j] = sum_i a[i] * W[i][j] (pre-activation; forward_matrix = this + activate_vector).
void preactivate_matrix(const float* a, const MatrixView& W, float* acc);

// err[i] = sum_j W[i][j] * delta[j] for i < rows_needed (rows_needed <= W.rows).
void backprop_matrix(const MatrixView& W, const float* delta, float* err, int rows_needed);

// The momentum update of §2.7, row by row: M = eta * a_i * delta + mu * M; W += M.
void update_matrix(const MatrixView& W, const float* a, const float* delta, float eta, float mu);

// Fused single visit of a matrix: the update above with (a_train, delta), then the forward
// pre-activation acc[j] = sum_i a_new[i] * W_new[i][j] with the freshly updated weights. Computes the
// same numbers as update_matrix followed by forward_matrix (same operation order), touching W once.
// Rows [skip_begin, skip_end) are left untouched: the caller guarantees that there a_train = a_new = 0
// and the momentum is +0, where the update provably changes nothing (context blocks whose factor has
// been 0 since the start; their weights keep their initial values, §2.3).
void update_then_forward_matrix(const MatrixView& W, const float* a_train, const float* delta, float eta,
                                float mu, const float* a_new, float* acc, int skip_begin = 0, int skip_end = 0);

// Two momentum updates in a row (the reference's intended v1 readout-error backprop applies a second
// update of W0, §2.8), then the forward pre-activation with the final weights. One pass over W.
void update2_then_forward_matrix(const MatrixView& W, const float* a_train, const float* delta1,
                                 const float* delta2, float eta, float mu, const float* a_new, float* acc,
                                 int skip_begin = 0, int skip_end = 0);

// Backprop through W (old weights) then update W: err[i] = sum_j W_old[i][j]*delta[j] for
// i < rows_needed, then the momentum update. One pass over W.
void backprop_then_update_matrix(const MatrixView& W, const float* a, const float* delta, float eta, float mu,
                                 float* err, int rows_needed);

// Applies the activation to acc[0..n) in place.
void activate_vector(float* v, int n, Activation act);

// True if every one of the n values is finite.
bool all_finite(const float* v, int n);

}  // namespace pvm
