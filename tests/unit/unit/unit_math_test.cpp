// Golden values of PVM_SPEC.md §10 (activation, one- and two-step train2, features) on the fast float
// kernels and on the double reference.
#include <gtest/gtest.h>

#include <cfloat>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

#include "pvm/reference.h"
#include "pvm/unit_math.h"

namespace pvm {
namespace {

TEST(Activation, PolyGoldenValues) {
  EXPECT_FLOAT_EQ(activate(0.0f, Activation::kPoly), 0.5f);
  EXPECT_FLOAT_EQ(activate(1.0f, Activation::kPoly), 0.75f);
  EXPECT_FLOAT_EQ(activate(-1.0f, Activation::kPoly), 0.25f);
  EXPECT_FLOAT_EQ(activate(3.0f, Activation::kPoly), 0.875f);
  EXPECT_DOUBLE_EQ(ref::activate(3.0, Activation::kPoly), 0.875);
}

TEST(Activation, PolyDerivativeFromOutput) {
  const float ys[] = {0.5f, 0.75f, 0.25f, 0.875f, 1.0f};
  const float ds[] = {0.5f, 0.125f, 0.125f, 0.03125f, 0.0f};
  for (int i = 0; i < 5; ++i) {
    EXPECT_NEAR(activation_derivative(ys[i], Activation::kPoly), ds[i], 1e-7) << ys[i];
    EXPECT_NEAR(ref::derivative_from_output(ys[i], Activation::kPoly), ds[i], 1e-12) << ys[i];
  }
}

// The branch-free poly derivative gives the bits of the reference's two-branch form for every float
// of [0, 1] (every 7th bit pattern, both ends, the bias value 1), outside it, and for NaN.
TEST(Activation, PolyDerivativeIsTheTwoBranchFormBitForBit) {
  auto two_branch = [](float y) {
    float u = 2.0f * y - 1.0f;
    if (u >= 1.0f || u <= -1.0f) return 0.0f;
    float s = (y >= 0.5f) ? u / (1.0f - u) : u / (1.0f + u);
    float d = std::fabs(s) + 1.0f;
    return 1.0f / (2.0f * d * d);
  };
  auto same = [](float a, float b) { return std::memcmp(&a, &b, sizeof a) == 0; };
  const uint32_t one = 0x3f800000u;
  size_t n = 0;
  for (uint32_t bits = 0; bits <= one; bits += (bits + 7 > one && bits != one) ? one - bits : 7) {
    float y;
    std::memcpy(&y, &bits, sizeof y);
    ASSERT_TRUE(same(activation_derivative(y, Activation::kPoly), two_branch(y))) << y;
    ++n;
    if (bits == one) break;
  }
  EXPECT_GT(n, 100000000u);
  for (float y : {-0.0f, 0.5f, 0.49999997f, 0.50000006f, 1.0000001f, 2.0f, -1.0f, -3.0e-8f})
    EXPECT_TRUE(same(activation_derivative(y, Activation::kPoly), two_branch(y))) << y;
  EXPECT_TRUE(std::isnan(activation_derivative(std::nanf(""), Activation::kPoly)));
}

TEST(Activation, LogisticZeroWeightsGiveHalf) {
  ref::Mlp m({3, 4, 2}, Activation::kLogistic);
  m.forward({0.3, -2.0, 7.0});
  for (int j = 0; j < 2; ++j) EXPECT_DOUBLE_EQ(m.a[2][j], 0.5);
  std::vector<float> w(4 * 2, 0.0f), mm(8, 0.0f), a = {0.3f, -2.0f, 7.0f, 1.0f}, out(2);
  forward_matrix(a.data(), MatrixView{w.data(), mm.data(), 4, 2}, out.data(), Activation::kLogistic);
  EXPECT_FLOAT_EQ(out[0], 0.5f);
  EXPECT_NEAR(activation_derivative(0.5f, Activation::kLogistic), 0.25f, 1e-7);
}

// §10 "One train2 step with the poly activation".
struct Golden {
  // Output-major: W0 row j = the weights of (x1, x2, bias) into hidden j.
  std::vector<float> W0 = {0.1f, 0.3f, 0.0f, -0.2f, 0.4f, 0.1f};  // 2 outputs × 3 inputs (x1, x2, bias)
  std::vector<float> W1 = {0.5f, -0.5f, 0.2f};                    // 1 output × 3 inputs (h1, h2, bias)
  std::vector<float> M0 = std::vector<float>(6, 0.0f), M1 = std::vector<float>(3, 0.0f);
  float a0[3] = {1.0f, 0.5f, 1.0f};
  float h[3] = {0, 0, 1.0f};
  float y[1] = {0};
  // One train2 step with the fast kernels, in the reference's order.
  void step() {
    MatrixView V0{W0.data(), M0.data(), 3, 2}, V1{W1.data(), M1.data(), 3, 1};
    forward_matrix(a0, V0, h, Activation::kPoly);
    forward_matrix(h, V1, y, Activation::kPoly);
    float d_out = activation_derivative(y[0], Activation::kPoly) * (1.0f - y[0]);
    float err[2];
    backprop_then_update_matrix(V1, h, &d_out, 0.1f, 0.5f, err, 2);
    float dh[2] = {activation_derivative(h[0], Activation::kPoly) * err[0],
                   activation_derivative(h[1], Activation::kPoly) * err[1]};
    last_d_out = d_out;
    last_dh[0] = dh[0];
    last_dh[1] = dh[1];
    update_matrix(V0, a0, dh, 0.1f, 0.5f);
  }
  float last_d_out = 0, last_dh[2] = {0, 0};
};

TEST(Train2, GoldenOneStepFast) {
  Golden g;
  g.step();
  EXPECT_NEAR(g.h[0], 0.6, 1e-6);
  EXPECT_NEAR(g.h[1], 0.5454545, 1e-6);
  EXPECT_NEAR(g.y[0], 0.5925926, 1e-6);
  EXPECT_NEAR(g.last_d_out, 0.1352436, 1e-6);
  EXPECT_NEAR(g.last_dh[0], 0.0216390, 1e-6);
  EXPECT_NEAR(g.last_dh[1], -0.0279429, 1e-6);
  const double w1[] = {0.5081146, -0.4926231, 0.2135244};
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(g.W1[i], w1[i], 1e-6);
  const double w0[] = {0.1021639, 0.3010820, 0.0021639, -0.2027943, 0.3986029, 0.0972057};
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(g.W0[i], w0[i], 1e-6) << i;
}

TEST(Train2, GoldenTwoStepsFastWithMomentum) {
  Golden g;
  g.step();
  g.step();
  EXPECT_NEAR(g.y[0], 0.6005641, 1e-6);
  const double w1[] = {0.5198393, -0.4820156, 0.2330325};
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(g.W1[i], w1[i], 1e-6);
}

TEST(Train2, GoldenReference) {
  ref::Mlp m({2, 2, 1}, Activation::kPoly);
  m.W[0] = {0.1, -0.2, 0.3, 0.4, 0.0, 0.1};
  m.W[1] = {0.5, -0.5, 0.2};
  m.forward({1.0, 0.5});
  EXPECT_NEAR(m.a[2][0], 0.5925926, 1e-7);
  m.train({1.0}, 0.1, 0.5);
  EXPECT_NEAR(m.delta[2][0], 0.1352436, 1e-7);
  EXPECT_NEAR(m.delta[1][0], 0.0216390, 1e-7);
  EXPECT_NEAR(m.delta[1][1], -0.0279429, 1e-7);
  EXPECT_NEAR(m.W[1][0], 0.5081146, 1e-7);
  EXPECT_NEAR(m.W[0][3], 0.3986029, 1e-7);
  m.forward({1.0, 0.5});
  m.train({1.0}, 0.1, 0.5);
  EXPECT_NEAR(m.a[2][0], 0.6005641, 1e-7);
  EXPECT_NEAR(m.W[1][0], 0.5198393, 1e-7);
  EXPECT_NEAR(m.W[1][1], -0.4820156, 1e-7);
  EXPECT_NEAR(m.W[1][2], 0.2330325, 1e-7);
}

TEST(Kernels, FusedEqualsUnfusedBitForBit) {
  const int rows = 37, cols = 13;
  std::vector<float> w(rows * cols), m(rows * cols), a(rows), an(rows), d(cols), d2(cols);
  uint32_t x = 12345;
  auto rnd = [&] {
    x = x * 1664525u + 1013904223u;
    return static_cast<float>(x >> 8) / 16777216.0f - 0.5f;
  };
  for (auto& v : w) v = rnd();
  for (auto& v : m) v = rnd() * 0.01f;
  for (auto& v : a) v = rnd();
  for (auto& v : an) v = rnd();
  an[3] = 0.0f;
  for (auto& v : d) v = rnd();
  for (auto& v : d2) v = rnd();
  std::vector<float> w2 = w, m2 = m, acc1(cols), acc2(cols);
  update_then_forward_matrix(MatrixView{w.data(), m.data(), rows, cols}, a.data(), d.data(), 0.01f, 0.5f, an.data(),
                             acc1.data());
  update_matrix(MatrixView{w2.data(), m2.data(), rows, cols}, a.data(), d.data(), 0.01f, 0.5f);
  preactivate_matrix(an.data(), MatrixView{w2.data(), m2.data(), rows, cols}, acc2.data());
  EXPECT_EQ(w, w2);
  EXPECT_EQ(m, m2);
  EXPECT_EQ(acc1, acc2);
  // Two updates fused.
  std::vector<float> w3 = w, m3 = m, w4 = w, m4 = m;
  update2_then_forward_matrix(MatrixView{w3.data(), m3.data(), rows, cols}, a.data(), d.data(), d2.data(), 0.01f, 0.5f,
                              an.data(), acc1.data());
  update_matrix(MatrixView{w4.data(), m4.data(), rows, cols}, a.data(), d.data(), 0.01f, 0.5f);
  update_matrix(MatrixView{w4.data(), m4.data(), rows, cols}, a.data(), d2.data(), 0.01f, 0.5f);
  preactivate_matrix(an.data(), MatrixView{w4.data(), m4.data(), rows, cols}, acc2.data());
  EXPECT_EQ(w3, w4);
  EXPECT_EQ(m3, m4);
  EXPECT_EQ(acc1, acc2);
}

TEST(Kernels, NonFiniteDetected) {
  float v[4] = {0.1f, 0.2f, 0.3f, 0.4f};
  EXPECT_TRUE(all_finite(v, 4));
  v[2] = std::nanf("");
  EXPECT_FALSE(all_finite(v, 4));
  v[2] = INFINITY;
  EXPECT_FALSE(all_finite(v, 4));
}

TEST(Kernels, NonFiniteDetectedAtEveryPositionOfLongVectors) {
  // all_finite runs branch-free over the whole vector (it vectorises): every position of vectors longer
  // than a register, each kind of non-finite value, and the extremes of the finite ones.
  const float bad[] = {std::nanf(""), -std::nanf(""), INFINITY, -INFINITY};
  const float edge[] = {FLT_MAX, -FLT_MAX, FLT_MIN, FLT_TRUE_MIN, -0.0f};
  for (int n : {1, 7, 16, 49, 75, 196}) {
    std::vector<float> v(static_cast<size_t>(n), 0.5f);
    EXPECT_TRUE(all_finite(v.data(), n));
    EXPECT_TRUE(all_finite(v.data(), 0));
    for (int i = 0; i < n; ++i) {
      for (float b : bad) {
        v[i] = b;
        EXPECT_FALSE(all_finite(v.data(), n)) << "n " << n << " at " << i;
        EXPECT_EQ(all_finite(v.data(), i), true) << "the bad value is past the first " << i;
      }
      for (float e : edge) {
        v[i] = e;
        EXPECT_TRUE(all_finite(v.data(), n)) << "n " << n << " at " << i << ": " << e;
      }
      v[i] = 0.5f;
    }
  }
}

}  // namespace
}  // namespace pvm
