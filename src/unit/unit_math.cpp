// Fast float32 kernels of the unit maths: dispatch to the implementation chosen at start-up
// (kernels_avx512.cpp or kernels_portable.cpp), and the elementwise helpers.
#include "pvm/unit_math.h"

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <cstring>

#include "unit/kernels.h"

namespace pvm {

namespace {

const kernels::KernelSet* initial_kernels() {
  const char* env = std::getenv("PVM_KERNELS");
  if (env && std::string(env) == "portable") return &kernels::kPortable;
  if (env && std::string(env) == "avx512-full" && kernels::avx512_full()) return kernels::avx512_full();
  if (const kernels::KernelSet* k = kernels::avx512()) return k;
  return &kernels::kPortable;
}

std::atomic<const kernels::KernelSet*>& active() {
  static std::atomic<const kernels::KernelSet*> k{initial_kernels()};
  return k;
}

inline const kernels::KernelSet& K() { return *active().load(std::memory_order_relaxed); }

}  // namespace

const char* kernels_name() { return K().name; }

bool set_kernels(const std::string& name) {
  if (name == "portable") {
    active().store(&kernels::kPortable);
    return true;
  }
  if (name == "avx512" && kernels::avx512()) {
    active().store(kernels::avx512());
    return true;
  }
  if (name == "avx512-full" && kernels::avx512_full()) {
    active().store(kernels::avx512_full());
    return true;
  }
  return false;
}

std::vector<std::string> available_kernels() {
  std::vector<std::string> v;
  if (kernels::avx512()) v.push_back("avx512");
  if (kernels::avx512_full()) v.push_back("avx512-full");
  v.push_back("portable");
  return v;
}

void preactivate_matrix(const float* a, const MatrixView& W, float* acc, Skip skip) {
  K().preactivate(a, W, acc, skip, {});
}

void preactivate_matrix(const float* a, const MatrixView& W, float* acc, Skip skip, PrefetchRange also) {
  K().preactivate(a, W, acc, skip, also);
}

void forward_matrix(const float* a, const MatrixView& W, float* out, Activation act, Skip skip) {
  K().preactivate(a, W, out, skip, {});
  activate_vector(out, W.out, act);
}

void backprop_matrix(const MatrixView& W, const float* delta, float* err, int inputs_needed) {
  K().backprop(W, delta, err, inputs_needed);
}

void update_matrix(const MatrixView& W, const float* a, const float* delta, float eta, float mu, Skip skip) {
  K().update(W, a, delta, eta, mu, skip);
}

void update_then_forward_matrix(const MatrixView& W, const float* a_train, const float* delta, float eta, float mu,
                                const float* a_new, float* acc, Skip skip, PrefetchRange also) {
  K().update_forward(W, a_train, delta, eta, mu, a_new, acc, skip, also);
}

void update2_then_forward_matrix(const MatrixView& W, const float* a_train, const float* delta1, const float* delta2,
                                 float eta, float mu, const float* a_new, float* acc, Skip skip,
                                 PrefetchRange also) {
  K().update2_forward(W, a_train, delta1, delta2, eta, mu, a_new, acc, skip, also);
}

void backprop_then_update_matrix(const MatrixView& W, const float* a, const float* delta, float eta, float mu,
                                 float* err, int inputs_needed) {
  K().backprop_update(W, a, delta, eta, mu, err, inputs_needed);
}

void activate_vector(float* v, int n, Activation act) {
  if (act == Activation::kPoly) {
    for (int j = 0; j < n; ++j) v[j] = v[j] / (2.0f * (std::fabs(v[j]) + 1.0f)) + 0.5f;
  } else {
    for (int j = 0; j < n; ++j) v[j] = 1.0f / (1.0f + std::exp(-v[j]));
  }
}

void delta_from_error(const float* __restrict y, const float* __restrict err, float* __restrict delta, int n,
                      Activation act) {
  if (act == Activation::kPoly) {
    for (int j = 0; j < n; ++j) delta[j] = activation_derivative(y[j], Activation::kPoly) * err[j];
  } else {
    for (int j = 0; j < n; ++j) delta[j] = activation_derivative(y[j], Activation::kLogistic) * err[j];
  }
}

void delta_from_target(const float* __restrict y, const float* __restrict target, float* __restrict delta, int n,
                       Activation act) {
  if (act == Activation::kPoly) {
    for (int j = 0; j < n; ++j) delta[j] = activation_derivative(y[j], Activation::kPoly) * (target[j] - y[j]);
  } else {
    for (int j = 0; j < n; ++j) delta[j] = activation_derivative(y[j], Activation::kLogistic) * (target[j] - y[j]);
  }
}

bool all_finite(const float* v, int n) {
  // A float is finite unless its exponent bits are all ones (inf, NaN). No early exit: the loop
  // vectorises, and the vectors are short (a unit's hidden, prediction, readout).
  uint32_t bad = 0;
  for (int j = 0; j < n; ++j) {
    uint32_t b;
    std::memcpy(&b, v + j, sizeof b);
    bad |= static_cast<uint32_t>((b & 0x7f800000u) == 0x7f800000u);
  }
  return bad == 0;
}

}  // namespace pvm
