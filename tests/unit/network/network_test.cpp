// Network step: parity of the fast float path with the double reference, equivalence of the
// single-visit order with the three-phase order, bit-identity across thread counts, per-unit seeds,
// NaN reporting.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "pvm/errors.h"
#include "pvm/network.h"
#include "pvm/reference.h"

namespace pvm {
namespace {

ModelSpec small_spec() {
  ModelSpec s;  // paper preset defaults
  s.source = "test";
  s.input_block_size = 3;
  s.hidden_block_size = 3;
  s.layer_shapes = {4, 2, 1};
  s.readout_block_size = {1, 2, 4};
  s.enable_readout = {1, 1, 1};
  return s;
}

std::vector<uint8_t> random_frame(const ModelSpec& s, std::mt19937& rng) {
  std::vector<uint8_t> f(static_cast<size_t>(s.input_size()) * s.input_size() * s.input_channels);
  for (auto& v : f) v = static_cast<uint8_t>(rng() & 255);
  return f;
}

// A moving bright square on a dark background: frames that a predictor can learn.
std::vector<uint8_t> moving_frame(const ModelSpec& s, int t) {
  const int n = s.input_size(), ch = s.input_channels;
  std::vector<uint8_t> f(static_cast<size_t>(n) * n * ch, 30);
  const int x0 = (t * 2) % n, y0 = (t * 3) % n;
  for (int r = 0; r < n / 3; ++r)
    for (int c = 0; c < n / 3; ++c)
      for (int k = 0; k < ch; ++k) f[((static_cast<size_t>((y0 + r) % n) * n) + (x0 + c) % n) * ch + k] = 220 - 40 * k;
  return f;
}

void set_rates(Network& net, ref::RefNetwork* r, double lr, double rlr, double lat, double fb) {
  auto& L = net.learning();
  for (auto& v : L.layer_lr) v = lr;
  L.readout_lr = rlr;
  L.lateral_factor = lat;
  L.feedback_factor = fb;
  if (r) {
    for (auto& v : r->layer_lr) v = lr;
    r->readout_lr = rlr;
    r->lateral_factor = lat;
    r->feedback_factor = fb;
  }
}

std::vector<std::vector<float>> teach_maps(const Network& net, int t) {
  std::vector<std::vector<float>> maps;
  for (const auto& L : net.topology().layers) {
    std::vector<float> m(static_cast<size_t>(L.heatmap_side) * L.heatmap_side, 0.5f);
    for (size_t i = 0; i < m.size(); ++i)
      if ((i + t) % 5 == 0) m[i] = 1.0f;
    maps.push_back(m);
  }
  return maps;
}

double rel_diff(const std::vector<float>& f, const std::vector<double>& d) {
  double num = 0, den = 0;
  for (size_t i = 0; i < f.size(); ++i) {
    num += (f[i] - d[i]) * (f[i] - d[i]);
    den += d[i] * d[i];
  }
  return std::sqrt(num / std::max(den, 1e-300));
}

// Where the network keeps each matrix, in the reference's order (units; predictor then readout).
ref::RefNetwork::MatrixOffsets matrix_offsets(const Network& net) {
  ref::RefNetwork::MatrixOffsets out;
  for (const UnitLayout& L : net.layouts())
    for (const auto* mats : {&L.predictor, &L.readout})
      for (const UnitLayout::Mat& m : *mats) out.emplace_back(m.w, m.m);
  return out;
}

void expect_parity(ModelSpec s, bool teach, int steps = 25) {
  Network net(s, 7, 1);
  ref::RefNetwork r(s);
  r.load_params(net.params(), matrix_offsets(net));
  set_rates(net, &r, 0.02, teach ? 0.05 : 0.0, 1.0, 1.0);
  for (int t = 0; t < steps; ++t) {
    auto f = moving_frame(s, t);
    auto maps = teach_maps(net, t);
    std::vector<const float*> ptrs;
    for (auto& m : maps) ptrs.push_back(m.data());
    net.step(f.data(), teach ? &ptrs : nullptr);
    r.step(f.data(), teach ? &ptrs : nullptr);
    for (size_t l = 0; l < r.prediction_error.size(); ++l) {
      ASSERT_NEAR(net.last_stats().prediction_error[l], r.prediction_error[l],
                  1e-5 * std::max(1.0, r.prediction_error[l]))
          << "step " << t << " layer " << l;
    }
  }
  const double d = rel_diff(net.params(), r.params(matrix_offsets(net), net.params().size()));
  EXPECT_LT(d, 1e-5) << "fast vs reference relative difference of all weights and momenta";
  // The weights must actually have moved, or the comparison proves nothing.
  Network fresh(s, 7, 1);
  double moved = rel_diff(fresh.params(), std::vector<double>(net.params().begin(), net.params().end()));
  EXPECT_GT(moved, 1e-4);
}

TEST(Parity, PaperPresetPredictorOnly) { expect_parity(small_spec(), false); }

TEST(Parity, PaperPresetWithMergedReadoutBackprop) { expect_parity(small_spec(), true); }

TEST(Parity, ReferenceStyleMlpReadoutQuirks) {
  ModelSpec s = small_spec();
  s.preset = Preset::kReference;
  s.readout_mode = ReadoutMode::kMlp;
  s.readout_backprop = false;
  s.error_feature_sign = ErrorSign::kActualMinusPredicted;
  s.lateral_radius = 2.0;
  s.compat_lateral_index_bug = true;
  s.compat_top_duplicate = true;
  expect_parity(s, true);
}

TEST(Parity, IntendedV1ReadoutBackpropSecondUpdate) {
  ModelSpec s = small_spec();
  s.readout_mode = ReadoutMode::kMlp;
  s.readout_backprop = true;
  expect_parity(s, true);
}

TEST(Parity, LogisticBiasFree) {
  ModelSpec s = small_spec();
  s.activation = Activation::kLogistic;
  s.bias_free = true;
  expect_parity(s, false);
}

TEST(Parity, ComplexUnitNormalizeTMinus2) {
  ModelSpec s = small_spec();
  s.unit_type = UnitType::kComplex;
  s.readout_backprop = false;
  s.normalize_output = true;
  s.use_t_minus_2_block = true;
  s.use_derivative = false;
  expect_parity(s, true);
}

TEST(Parity, PredictTwoSteps) {
  ModelSpec s = small_spec();
  s.predict_two_steps = true;
  s.readout_backprop = false;
  s.send_context_two_layers_back = true;
  expect_parity(s, false);
}

TEST(Parity, Autoencoder) {
  ModelSpec s = small_spec();
  s.autoencoder = true;
  expect_parity(s, false);
}

// DESIGN.md: the single-visit order computes exactly what the three-phase order computes.
TEST(StepOrder, SingleVisitEqualsThreePhaseBitForBit) {
  for (int variant = 0; variant < 5; ++variant) {
    ModelSpec s = small_spec();
    if (variant == 1) {
      s.readout_mode = ReadoutMode::kMlp;
      s.normalize_output = true;
    }
    if (variant == 2) {
      s.predict_two_steps = true;
      s.readout_backprop = false;
    }
    // Variants 3 and 4: the context starts off and turns on later (lateral first, or feedback
    // first), so the fast path skips the still-silent context rows of W0 and must still agree.
    const double f0 = variant >= 3 ? 0.0 : 1.0;
    Network a(s, 3, 2), b(s, 3, 1);
    set_rates(a, nullptr, 0.01, 0.02, f0, f0);
    set_rates(b, nullptr, 0.01, 0.02, f0, f0);
    for (int t = 0; t < 30; ++t) {
      if (t == 10) {  // a schedule-like change between steps
        a.learning().layer_lr[1] = 0.0;
        b.learning().layer_lr[1] = 0.0;
      }
      if (variant >= 3 && t == (variant == 3 ? 8 : 17)) {
        a.learning().lateral_factor = b.learning().lateral_factor = 1.0;
      }
      if (variant >= 3 && t == (variant == 3 ? 17 : 8)) {
        a.learning().feedback_factor = b.learning().feedback_factor = 1.0;
      }
      auto f = moving_frame(s, t);
      auto maps = teach_maps(a, t);
      std::vector<const float*> ptrs;
      for (auto& m : maps) ptrs.push_back(m.data());
      a.step(f.data(), &ptrs);
      b.step_three_phase(f.data(), &ptrs);
      ASSERT_EQ(a.params_hash(), b.params_hash()) << "variant " << variant << " step " << t;
      for (size_t l = 0; l < a.last_stats().prediction_error.size(); ++l)
        ASSERT_EQ(a.last_stats().prediction_error[l], b.last_stats().prediction_error[l]);
    }
  }
}

// §3.3: h_l(t) depends on F_{t-1-l}: a change in frame 5 reaches layer l's hidden after step 5+l.
TEST(StepOrder, OneStepDelayPerLayer) {
  ModelSpec s = small_spec();
  s.last_layer_context_to_all = false;
  Network a(s, 3, 1), b(s, 3, 1);
  set_rates(a, nullptr, 0.0, 0.0, 0.0, 0.0);
  set_rates(b, nullptr, 0.0, 0.0, 0.0, 0.0);
  const auto& topo = a.topology();
  std::vector<int> first_diff(topo.layers.size(), -1);
  for (int t = 0; t < 10; ++t) {
    auto f = moving_frame(s, t);
    auto g = f;
    if (t == 5) g[0] ^= 0xFF;  // only frame 5 differs
    a.step(f.data());
    b.step(g.data());
    // After step t the published hidden is h(t+1).
    for (size_t l = 0; l < topo.layers.size(); ++l) {
      const auto& L = topo.layers[l];
      bool differ = false;
      for (int u = L.first_unit; u < L.first_unit + L.unit_count; ++u) {
        auto ha = a.hidden(u), hb = b.hidden(u);
        for (size_t j = 0; j < ha.size(); ++j) differ |= ha[j] != hb[j];
      }
      if (differ && first_diff[l] < 0) first_diff[l] = t + 1;
    }
  }
  // h_l(t) depends on F_{t-1-l}: frame 5 reaches h_0(6), h_1(7), h_2(8).
  for (size_t l = 0; l < topo.layers.size(); ++l) EXPECT_EQ(first_diff[l], 6 + static_cast<int>(l)) << l;
}

TEST(Determinism, SameResultForAnyThreadCount) {
  ModelSpec s = small_spec();
  s.layer_shapes = {8, 4, 2, 1};
  s.readout_block_size = {1, 2, 4, 8};
  s.enable_readout = {1, 1, 1, 1};
  uint64_t hashes[3];
  for (int threads = 1; threads <= 3; ++threads) {
    Network net(s, 11, threads);
    set_rates(net, nullptr, 0.01, 0.01, 1.0, 1.0);
    std::mt19937 rng(5);
    for (int t = 0; t < 40; ++t) {
      auto f = random_frame(s, rng);
      auto maps = teach_maps(net, t);
      std::vector<const float*> ptrs;
      for (auto& m : maps) ptrs.push_back(m.data());
      net.step(f.data(), &ptrs);
    }
    hashes[threads - 1] = net.state_hash();
  }
  EXPECT_EQ(hashes[0], hashes[1]);
  EXPECT_EQ(hashes[0], hashes[2]);
}

// A worker done with its own range takes units from the back of the others'. Splits that leave a worker
// nothing (so it only takes units) or almost everything give the same bits as one thread, learning with
// readouts and then frozen, and units are taken.
TEST(Determinism, UnitsTakenAcrossWorkersGiveTheSameBits) {
  ModelSpec s = small_spec();
  s.layer_shapes = {8, 4, 2, 1};
  s.readout_block_size = {1, 2, 4, 8};
  s.enable_readout = {1, 1, 1, 1};
  const int n = build_topology(s).units.size();
  const std::vector<std::vector<std::pair<int, int>>> splits = {
      {{0, 0}, {0, n}}, {{0, n - 1}, {n - 1, n}}, {{0, 0}, {0, 1}, {1, n}}, {{0, n - 2}, {n - 2, n}, {n, n}}};
  auto run = [&](const std::vector<std::pair<int, int>>* split, int64_t* taken) {
    Network net(s, 11, split ? static_cast<int>(split->size()) : 1);
    if (split) net.set_worker_ranges(*split);
    std::mt19937 rng(5);
    std::vector<uint64_t> hashes;
    for (int t = 0; t < 60; ++t) {
      const bool learn = t < 40;
      set_rates(net, nullptr, learn ? 0.01 : 0.0, learn ? 0.01 : 0.0, 1.0, 1.0);
      auto f = random_frame(s, rng);
      auto maps = teach_maps(net, t);
      std::vector<const float*> ptrs;
      for (auto& m : maps) ptrs.push_back(m.data());
      net.step(f.data(), &ptrs);
      if (t % 10 == 9) hashes.push_back(net.state_hash());
    }
    if (taken) *taken = net.units_taken_over();
    return hashes;
  };
  const std::vector<uint64_t> one = run(nullptr, nullptr);
  for (const auto& split : splits) {
    int64_t taken = 0;
    EXPECT_EQ(run(&split, &taken), one) << split.size() << " workers, first range ends at " << split[0].second;
    EXPECT_GT(taken, 0) << split.size() << " workers, first range ends at " << split[0].second;
  }
}

TEST(Determinism, WorkerRangesMustCoverEveryUnitOnce) {
  ModelSpec s = small_spec();
  Network net(s, 11, 2);
  const int n = static_cast<int>(net.layouts().size());
  ASSERT_EQ(net.worker_ranges().size(), 2u);
  EXPECT_EQ(net.worker_ranges().front().first, 0);
  EXPECT_EQ(net.worker_ranges().back().second, n);
  EXPECT_THROW(net.set_worker_ranges({{0, n}}), UsageError);                      // one range for two workers
  EXPECT_THROW(net.set_worker_ranges({{0, 2}, {3, n}}), UsageError);              // a gap
  EXPECT_THROW(net.set_worker_ranges({{0, 2}, {2, n - 1}}), UsageError);          // not every unit
  EXPECT_THROW(net.set_worker_ranges({{0, 3}, {2, n}}), UsageError);              // an overlap
  EXPECT_THROW(net.set_worker_ranges({{0, 3}, {3, 4}, {4, n}}), UsageError);      // three ranges
  EXPECT_THROW(net.set_worker_ranges({{0, 3}, {3, 1}}), UsageError);              // a range backwards
  net.set_worker_ranges({{0, 1}, {1, n}});
  EXPECT_EQ(net.worker_ranges()[0].second, 1);
}

// Phase timing is a diagnostic: the same bits with it on, nothing timed while off, and with it on the
// phases add up to the visits' time.
TEST(Determinism, PhaseTimingChangesNothing) {
  ModelSpec s = small_spec();
  uint64_t hashes[2];
  for (int timed = 0; timed < 2; ++timed) {
    Network net(s, 11, 2);
    net.set_phase_timing(timed == 1);
    std::mt19937 rng(5);
    for (int t = 0; t < 30; ++t) {
      set_rates(net, nullptr, t < 20 ? 0.01 : 0.0, 0.0, 1.0, 1.0);  // learning, then frozen
      auto f = random_frame(s, rng);
      net.step(f.data());
    }
    hashes[timed] = net.state_hash();
    const Network::PhaseSeconds p = net.phase_seconds();
    if (timed == 0) {
      EXPECT_EQ(p.visits, 0.0);
      EXPECT_EQ(p.w0, 0.0);
    } else {
      EXPECT_GT(p.visits, 0.0);
      EXPECT_GT(p.w0, 0.0);
      EXPECT_GT(p.input, 0.0);
      EXPECT_GT(p.train_small, 0.0);
      EXPECT_NEAR(p.input + p.train_small + p.w0 + p.after_w0 + p.publish, p.visits, 1e-9 + 1e-9 * p.visits);
      net.set_phase_timing(true);  // starts from zero
      EXPECT_EQ(net.phase_seconds().visits, 0.0);
    }
  }
  EXPECT_EQ(hashes[0], hashes[1]);
}

TEST(Determinism, InitialWeightsDependOnSeedNotThreads) {
  ModelSpec s = small_spec();
  Network a(s, 42, 1), b(s, 42, 3), c(s, 43, 1);
  EXPECT_EQ(a.params_hash(), b.params_hash());
  EXPECT_NE(a.params_hash(), c.params_hash());
  // §2.5: uniform in ±1/sqrt(fan-in); momentum zero.
  const auto& L = a.layouts()[5].predictor[0];
  const double bound = 1.0 / std::sqrt(static_cast<double>(L.in - 1));
  double maxabs = 0;
  for (int i = 0; i < static_cast<int>(L.size()); ++i) {
    maxabs = std::max(maxabs, std::fabs(static_cast<double>(a.params()[L.w + i])));
    EXPECT_EQ(a.params()[L.m + i], 0.0f);
  }
  EXPECT_LE(maxabs, bound);
  EXPECT_GT(maxabs, 0.8 * bound);
}

TEST(Learning, PredictionErrorFallsBelowPersistenceOnLearnableVideo) {
  ModelSpec s = small_spec();
  Network net(s, 1, 1);
  set_rates(net, nullptr, 0.5, 0.0, 0.0, 0.0);
  double early = 0, late = 0, pers = 0;
  for (int t = 0; t < 4000; ++t) {
    auto f = moving_frame(s, t % 12);
    net.step(f.data());
    if (t >= 10 && t < 110) early += net.last_stats().prediction_error[0] / 100;
    if (t >= 3500) {
      late += net.last_stats().prediction_error[0] / 500;
      pers += net.last_stats().persistence_error[0] / 500;
    }
  }
  EXPECT_LT(late, 0.6 * early);
  EXPECT_LT(late, 0.6 * pers) << "the learned predictor must beat 'next = current'";
}

// Deep dream (§2.2): every unit's signal is its own last prediction, so the frame no longer matters,
// and the single-visit and three-phase orders still agree.
TEST(StepOrder, DeepDreamIgnoresTheFrame) {
  ModelSpec s = small_spec();
  Network a(s, 4, 1), b(s, 4, 2), c(s, 4, 1);
  std::mt19937 rng(5);
  for (int t = 0; t < 6; ++t) {
    auto f = random_frame(s, rng);
    for (Network* n : {&a, &b, &c}) {
      set_rates(*n, nullptr, 0.01, 0.0, 1.0, 1.0);
      if (n == &c) n->step_three_phase(f.data());
      else n->step(f.data());
    }
  }
  EXPECT_EQ(a.params_hash(), c.params_hash());  // (the orders hold different forward buffers between steps)
  for (Network* n : {&a, &b, &c}) n->learning().deep_dream = true;
  for (int t = 0; t < 4; ++t) {
    auto f1 = random_frame(s, rng), f2 = random_frame(s, rng);
    a.step(f1.data());
    b.step(f2.data());
    c.step_three_phase(f2.data());
  }
  EXPECT_EQ(a.state_hash(), b.state_hash());
  EXPECT_EQ(a.params_hash(), c.params_hash());
  for (size_t l = 0; l < a.last_stats().prediction_error.size(); ++l)
    EXPECT_EQ(a.last_stats().prediction_error[l], c.last_stats().prediction_error[l]);
  // Off again: the frame counts.
  auto f1 = random_frame(s, rng), f2 = random_frame(s, rng);
  a.learning().deep_dream = false;
  b.learning().deep_dream = false;
  a.step(f1.data());
  b.step(f2.data());
  EXPECT_NE(a.state_hash(), b.state_hash());
}

TEST(Numerics, NaNIsReportedWithUnitAndStep) {
  ModelSpec s = small_spec();
  Network net(s, 1, 2);
  set_rates(net, nullptr, 0.01, 0.0, 1.0, 1.0);
  std::mt19937 rng(1);
  auto f = random_frame(s, rng);
  net.step(f.data());
  net.step(f.data());
  const auto& L = net.layouts()[9].predictor[0];
  net.params()[L.w + 3] = std::nanf("");
  try {
    net.step(f.data());
    net.step(f.data());
    FAIL() << "expected NumericError";
  } catch (const NumericError& e) {
    std::string m = e.what();
    EXPECT_NE(m.find("unit 9 "), std::string::npos) << m;
    EXPECT_NE(m.find("at step"), std::string::npos) << m;
  }
}

TEST(Options, UnsupportedOptionsAreExplicitErrors) {
  ModelSpec s = small_spec();
  s.use_global_backprop = true;
  EXPECT_THROW(Network(s, 1, 1), UnsupportedError);
  s = small_spec();
  s.feed_context_in_complex_layer = true;
  EXPECT_THROW(Network(s, 1, 1), UnsupportedError);
}

}  // namespace
}  // namespace pvm

namespace pvm {
namespace {

// Every model of the zoo builds and runs (a few steps with every layer learning and all context on).
TEST(Zoo, EveryModelBuildsAndSteps) {
  for (const char* name : {"tiny", "small", "paper_green_ball", "paper_stop_sign", "paper_face", "paper_experiment2",
                           "reference_experiment1_green_ball", "reference_experiment1_stop_sign",
                           "reference_experiment1_face", "reference_experiment2", "reference_classic_medium",
                           "reference_very_deep"}) {
    ModelSpec s = load_spec(std::string(PVM_SOURCE_DIR) + "/model_zoo/" + name + ".json");
    Network net(s, 1, 2);
    set_rates(net, nullptr, 1e-4, 1e-4, 1.0, 1.0);
    std::mt19937 rng(2);
    for (int t = 0; t < 3; ++t) {
      auto f = random_frame(s, rng);
      auto maps = teach_maps(net, t);
      std::vector<const float*> ptrs;
      for (auto& m : maps) ptrs.push_back(m.data());
      net.step(f.data(), &ptrs);
    }
    EXPECT_EQ(net.steps_done(), 3) << name;
    EXPECT_GT(net.last_stats().prediction_error[0], 0.0) << name;
  }
}

// A model larger than the machine's memory (1.7 T parameters here) fails when the network is built,
// before any of it is allocated, with its size — not at the out-of-memory killer.
TEST(Network, ModelLargerThanMemoryIsASpecError) {
  ModelSpec s = small_spec();
  s.source = "huge.json";
  s.layer_shapes = {64, 32, 16, 8, 4, 2, 1};
  s.readout_block_size = {1, 1, 1, 1, 1, 1, 1};
  s.enable_readout = {1, 1, 1, 1, 1, 1, 1};
  s.input_block_size = 40;
  s.hidden_block_size = 60;
  s.lateral_radius = 2;
  for (bool inference_only : {false, true}) {
    try {
      NetworkOptions o;
      o.inference_only = inference_only;
      Network net(s, 1, 1, o);
      ADD_FAILURE() << "no error";
    } catch (const SpecError& e) {
      const std::string m = e.what();
      EXPECT_EQ(m.rfind("huge.json: the model needs ", 0), 0u) << m;
      EXPECT_NE(m.find(inference_only ? "GB for its weights and state" : "GB for its weights, momenta and state"),
                std::string::npos)
          << m;
      EXPECT_NE(m.find("GB of memory — choose a smaller model (pvm info huge.json"), std::string::npos) << m;
    }
  }
}

}  // namespace
}  // namespace pvm
