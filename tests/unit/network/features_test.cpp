// The signal features of a unit's next input: the one-pass path gives the same bits as the
// block-by-block path for every length, block split and feature set, and both give the spec's values.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include "network/features.h"

namespace pvm::features {
namespace {

struct Data {
  std::vector<float> sig, past, integ, pred, a_new, old_past;
  explicit Data(int n, unsigned seed) : sig(n), past(n), integ(n), pred(n), a_new(5 * n + 1, -7.0f), old_past(n) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> d(0.0f, 1.0f);
    for (int i = 0; i < n; ++i) sig[i] = d(rng), past[i] = d(rng), integ[i] = d(rng), pred[i] = d(rng);
  }
  Unit unit(const int* blocks, int nblocks) {
    return Unit{sig.data(), past.data(), integ.data(), pred.data(), a_new.data(), old_past.data(),
                static_cast<int>(sig.size()), blocks, nblocks};
  }
};

bool same_bits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

TEST(Features, OnePassGivesTheBitsOfTheBlockByBlockPath) {
  // Signals of one block, and of several (a layer above 0 reads one hidden vector per signal unit).
  const std::vector<std::vector<int>> splits = {{1},  {5},  {7},      {8},          {9},       {16},
                                                {49}, {100}, {108},   {109},        {300},     {49, 49},
                                                {8, 8}, {3, 9, 4}, {49, 49, 49, 49}, {100, 100}, {1, 1, 1}};
  for (const std::vector<int>& blocks : splits) {
    int n = 0;
    for (int b : blocks) n += b;
    for (int flags = 0; flags < 32; ++flags) {
      Options o;
      o.derivative = flags & 1;
      o.integral = flags & 2;
      o.error = flags & 4;
      o.t_minus_2 = flags & 8;
      o.predicted_minus_actual = flags & 16;
      o.tau = (flags % 3 == 0) ? 0.5f : 0.3f;
      Data a(n, 11 + n), b(n, 11 + n);
      double ea = 0, pa = 0, eb = 0, pb = 0;
      const int nb = static_cast<int>(blocks.size());
      const int ka = by_block(o, a.unit(blocks.data(), nb), ea, pa);
      const int kb = one_pass(o, b.unit(blocks.data(), nb), eb, pb);
      SCOPED_TRACE(testing::Message() << "n " << n << " blocks " << nb << " flags " << flags);
      EXPECT_EQ(ka, kb);
      EXPECT_EQ(ka, n * (1 + o.derivative + o.integral + o.error + o.t_minus_2));
      EXPECT_TRUE(same_bits(a.a_new, b.a_new));  // also: nothing written past k (the rest stays -7)
      EXPECT_TRUE(same_bits(a.past, b.past));
      EXPECT_TRUE(same_bits(a.integ, b.integ));
      EXPECT_TRUE(same_bits(a.old_past, b.old_past));
      EXPECT_EQ(std::memcmp(&ea, &eb, sizeof ea), 0) << ea << " vs " << eb;
      EXPECT_EQ(std::memcmp(&pa, &pb, sizeof pa), 0) << pa << " vs " << pb;
      for (size_t i = ka; i < a.a_new.size(); ++i) EXPECT_EQ(b.a_new[i], -7.0f);
    }
  }
}

// The values themselves (§2.2), for a two-block signal (a layer above 0) and a one-block one.
TEST(Features, BothPathsGiveTheSpecsFeaturesStatisticsAndUpdate) {
  const int n = 13;
  Options o;  // S, derivative, integral, error (predicted - actual), tau 0.5
  o.tau = 0.25f;
  for (int path = 0; path < 4; ++path) {
    Data d(n, 5);
    const Data before = d;
    const int blocks2[2] = {6, 7};
    double err = 0, pers = 0;
    int k;
    const bool two = path % 2 == 0;
    if (path == 0) k = by_block(o, d.unit(blocks2, 2), err, pers);
    else if (path == 1) k = by_block(o, d.unit(&n, 1), err, pers);
    else if (path == 2) k = one_pass(o, d.unit(blocks2, 2), err, pers);
    else k = one_pass(o, d.unit(&n, 1), err, pers);
    ASSERT_EQ(k, 4 * n);
    double e = 0, p = 0;
    int base = 0, off = 0;
    for (int b = 0; b < (two ? 2 : 1); ++b) {
      const int m = two ? blocks2[b] : n;
      for (int i = 0; i < m; ++i) {
        const int j = off + i;
        const float S = before.sig[j];
        EXPECT_EQ(d.a_new[base + i], S);
        EXPECT_EQ(d.a_new[base + m + i], 0.5f * (S - before.past[j]) + 0.5f);
        EXPECT_EQ(d.a_new[base + 2 * m + i], 0.25f * before.integ[j] + 0.75f * S);
        EXPECT_EQ(d.a_new[base + 3 * m + i], 0.5f * (before.pred[j] - S) + 0.5f);
        EXPECT_EQ(d.old_past[j], before.past[j]);
        EXPECT_EQ(d.past[j], S);
        EXPECT_EQ(d.integ[j], 0.25f * before.integ[j] + 0.75f * S);
      }
      base += 4 * m;
      off += m;
    }
    for (int j = 0; j < n; ++j) {
      e += std::fabs(static_cast<double>(before.sig[j]) - before.pred[j]);
      p += std::fabs(static_cast<double>(before.sig[j]) - before.past[j]);
    }
    EXPECT_NEAR(err, e, 1e-12);
    EXPECT_NEAR(pers, p, 1e-12);
  }
}

}  // namespace
}  // namespace pvm::features
