// Finite-difference gradient checks (double) of every trainable matrix: the update with momentum 0
// must equal -eta * dL/dW for L = ½‖target − output‖², including the merged readout backprop.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "pvm/reference.h"

namespace pvm {
namespace {

void randomize(ref::Mlp& m, std::mt19937_64& rng, double scale) {
  std::uniform_real_distribution<double> u(-scale, scale);
  for (auto& W : m.W)
    for (double& v : W) v = u(rng);
}

// Checks every weight of every matrix of `m` on input x and target t.
void check_mlp(ref::Mlp m, const std::vector<double>& x, const std::vector<double>& t) {
  const double eta = 1e-3;
  ref::Mlp trained = m;
  trained.forward(x);
  trained.train(t, eta, 0.0);
  for (size_t k = 0; k < m.W.size(); ++k) {
    for (size_t idx = 0; idx < m.W[k].size(); ++idx) {
      const double eps = 1e-6;
      ref::Mlp p = m, q = m;
      p.W[k][idx] += eps;
      q.W[k][idx] -= eps;
      p.forward(x);
      q.forward(x);
      const double numeric = (p.loss(t) - q.loss(t)) / (2 * eps);
      const double analytic = -(trained.W[k][idx] - m.W[k][idx]) / eta;
      ASSERT_NEAR(analytic, numeric, 1e-6 + 1e-4 * std::fabs(numeric)) << "matrix " << k << " index " << idx;
    }
  }
}

TEST(GradientCheck, SimplePredictorPoly) {
  std::mt19937_64 rng(1);
  ref::Mlp m({7, 5, 4}, Activation::kPoly);
  randomize(m, rng, 0.8);
  check_mlp(m, {0.1, 0.9, 0.3, 0.5, 0.2, 0.7, 0.4}, {0.2, 0.8, 0.5, 0.1});
}

TEST(GradientCheck, SimplePredictorLogistic) {
  std::mt19937_64 rng(2);
  ref::Mlp m({6, 4, 3}, Activation::kLogistic);
  randomize(m, rng, 0.8);
  check_mlp(m, {0.1, 0.9, 0.3, 0.5, 0.2, 0.7}, {0.2, 0.8, 0.5});
}

TEST(GradientCheck, ComplexPredictor) {
  std::mt19937_64 rng(3);
  ref::Mlp m({6, 8, 4, 5}, Activation::kPoly);
  randomize(m, rng, 0.7);
  check_mlp(m, {0.4, 0.6, 0.1, 0.9, 0.3, 0.5}, {0.3, 0.7, 0.5, 0.2, 0.9});
}

TEST(GradientCheck, ReadoutMlpAndSingleLayer) {
  std::mt19937_64 rng(4);
  ref::Mlp r3({4, 8, 9}, Activation::kPoly);
  randomize(r3, rng, 0.7);
  check_mlp(r3, {0.6, 0.4, 0.55, 0.3}, std::vector<double>(9, 0.4));
  ref::Mlp r1({4, 9}, Activation::kPoly);
  randomize(r1, rng, 0.7);
  check_mlp(r1, {0.6, 0.4, 0.55, 0.3}, {1, 1, 0.5, 0.5, 1, 0.5, 0.5, 0.5, 0.5});
}

// Merged readout backprop (paper Table 1): with equal rates, the W0 update is the gradient of the
// sum of the prediction loss and the readout loss through the shared hidden layer.
TEST(GradientCheck, MergedReadoutBackpropIntoW0) {
  std::mt19937_64 rng(5);
  ref::Mlp p({5, 4, 3}, Activation::kPoly);
  ref::Mlp r({4, 6}, Activation::kPoly);
  randomize(p, rng, 0.8);
  randomize(r, rng, 0.8);
  const std::vector<double> x = {0.2, 0.8, 0.4, 0.6, 0.1}, tp = {0.3, 0.6, 0.9}, tr = {1, 1, 0.5, 0.5, 0.5, 1};
  const double eta = 1e-3;
  auto total_loss = [&](ref::Mlp pp) {
    pp.forward(x);
    ref::Mlp rr = r;
    rr.forward(std::vector<double>(pp.a[1].begin(), pp.a[1].begin() + 4));
    return pp.loss(tp) + rr.loss(tr);
  };
  ref::Mlp pt = p, rt = r;
  pt.forward(x);
  rt.forward(std::vector<double>(pt.a[1].begin(), pt.a[1].begin() + 4));
  rt.train(tr, eta, 0.0);
  std::vector<double> rd(rt.delta[0].begin(), rt.delta[0].begin() + 4);
  pt.train(tp, eta, 0.0, &rd, 1);
  for (size_t idx = 0; idx < p.W[0].size(); ++idx) {
    ref::Mlp a = p, b = p;
    a.W[0][idx] += 1e-6;
    b.W[0][idx] -= 1e-6;
    const double numeric = (total_loss(a) - total_loss(b)) / 2e-6;
    const double analytic = -(pt.W[0][idx] - p.W[0][idx]) / eta;
    ASSERT_NEAR(analytic, numeric, 1e-6 + 1e-4 * std::fabs(numeric)) << idx;
  }
}

}  // namespace
}  // namespace pvm
