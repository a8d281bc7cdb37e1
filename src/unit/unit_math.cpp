// Fast float32 kernels of the unit maths. Plain loops over contiguous rows; the compiler vectorizes
// the inner loops. The operation order inside each kernel is fixed, so results never depend on threads.
#include "pvm/unit_math.h"

namespace pvm {

void preactivate_matrix(const float* a, const MatrixView& W, float* acc) {
  const int cols = W.cols;
  for (int j = 0; j < cols; ++j) acc[j] = 0.0f;
  for (int i = 0; i < W.rows; ++i) {
    const float ai = a[i];
    if (ai == 0.0f) continue;  // exact: adds nothing (a zero input row contributes +0)
    const float* __restrict row = W.w + static_cast<size_t>(i) * cols;
    for (int j = 0; j < cols; ++j) acc[j] += ai * row[j];
  }
}

void forward_matrix(const float* a, const MatrixView& W, float* out, Activation act) {
  preactivate_matrix(a, W, out);
  activate_vector(out, W.cols, act);
}

void backprop_matrix(const MatrixView& W, const float* delta, float* err, int rows_needed) {
  const int cols = W.cols;
  for (int i = 0; i < rows_needed; ++i) {
    const float* __restrict row = W.w + static_cast<size_t>(i) * cols;
    float s = 0.0f;
    for (int j = 0; j < cols; ++j) s += row[j] * delta[j];
    err[i] = s;
  }
}

void update_matrix(const MatrixView& W, const float* a, const float* delta, float eta, float mu) {
  const int cols = W.cols;
  for (int i = 0; i < W.rows; ++i) {
    const float g = eta * a[i];
    float* __restrict w = W.w + static_cast<size_t>(i) * cols;
    float* __restrict m = W.m + static_cast<size_t>(i) * cols;
    for (int j = 0; j < cols; ++j) {
      const float d = g * delta[j] + mu * m[j];
      m[j] = d;
      w[j] += d;
    }
  }
}

void update_then_forward_matrix(const MatrixView& W, const float* a_train, const float* delta, float eta,
                                float mu, const float* a_new, float* acc, int skip_begin, int skip_end) {
  const int cols = W.cols;
  for (int j = 0; j < cols; ++j) acc[j] = 0.0f;
  for (int i = 0; i < W.rows; ++i) {
    if (i == skip_begin && skip_end > skip_begin) {
      i = skip_end - 1;
      continue;
    }
    const float g = eta * a_train[i];
    const float an = a_new[i];
    float* __restrict w = W.w + static_cast<size_t>(i) * cols;
    float* __restrict m = W.m + static_cast<size_t>(i) * cols;
    if (an == 0.0f) {
      for (int j = 0; j < cols; ++j) {
        const float d = g * delta[j] + mu * m[j];
        m[j] = d;
        w[j] += d;
      }
    } else {
      for (int j = 0; j < cols; ++j) {
        const float d = g * delta[j] + mu * m[j];
        m[j] = d;
        const float nw = w[j] + d;
        w[j] = nw;
        acc[j] += an * nw;
      }
    }
  }
}

void update2_then_forward_matrix(const MatrixView& W, const float* a_train, const float* delta1,
                                 const float* delta2, float eta, float mu, const float* a_new, float* acc,
                                 int skip_begin, int skip_end) {
  const int cols = W.cols;
  for (int j = 0; j < cols; ++j) acc[j] = 0.0f;
  for (int i = 0; i < W.rows; ++i) {
    if (i == skip_begin && skip_end > skip_begin) {
      i = skip_end - 1;
      continue;
    }
    const float g = eta * a_train[i];
    const float an = a_new[i];
    float* __restrict w = W.w + static_cast<size_t>(i) * cols;
    float* __restrict m = W.m + static_cast<size_t>(i) * cols;
    for (int j = 0; j < cols; ++j) {
      const float d1 = g * delta1[j] + mu * m[j];
      const float w1 = w[j] + d1;
      const float d2 = g * delta2[j] + mu * d1;
      m[j] = d2;
      const float nw = w1 + d2;
      w[j] = nw;
      if (an != 0.0f) acc[j] += an * nw;
    }
  }
}

void backprop_then_update_matrix(const MatrixView& W, const float* a, const float* delta, float eta, float mu,
                                 float* err, int rows_needed) {
  const int cols = W.cols;
  for (int i = 0; i < W.rows; ++i) {
    float* __restrict w = W.w + static_cast<size_t>(i) * cols;
    float* __restrict m = W.m + static_cast<size_t>(i) * cols;
    if (i < rows_needed) {
      float s = 0.0f;
      for (int j = 0; j < cols; ++j) s += w[j] * delta[j];
      err[i] = s;
    }
    const float g = eta * a[i];
    for (int j = 0; j < cols; ++j) {
      const float d = g * delta[j] + mu * m[j];
      m[j] = d;
      w[j] += d;
    }
  }
}

void activate_vector(float* v, int n, Activation act) {
  if (act == Activation::kPoly) {
    for (int j = 0; j < n; ++j) v[j] = v[j] / (2.0f * (std::fabs(v[j]) + 1.0f)) + 0.5f;
  } else {
    for (int j = 0; j < n; ++j) v[j] = 1.0f / (1.0f + std::exp(-v[j]));
  }
}

bool all_finite(const float* v, int n) {
  for (int j = 0; j < n; ++j) {
    if (!std::isfinite(v[j])) return false;
  }
  return true;
}

}  // namespace pvm
