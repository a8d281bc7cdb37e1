// Golden facts of PVM_SPEC.md §1 and §10 for get_surround, get_fan_in and build_topology, plus the
// paper preset (header defaults) with its numbers derived by hand.
#include <gtest/gtest.h>

#include <map>
#include <string>
#include <vector>

#include "pvm/errors.h"
#include "pvm/topology.h"

namespace pvm {
namespace {

using Cells = std::vector<GridPos>;

Cells block(int r0, int r1, int c0, int c1) {  // inclusive bounds, row-major
  Cells out;
  for (int r = r0; r <= r1; ++r)
    for (int c = c0; c <= c1; ++c) out.emplace_back(r, c);
  return out;
}

// experiment1_green_ball.json as the reference preset reads it (§1.9, §12); fields set directly so that
// these tests do not depend on the spec parser.
ModelSpec green_ball(bool lateral_bug) {
  ModelSpec s;
  s.preset = Preset::kReference;
  s.input_block_size = 5;
  s.input_channels = 3;
  s.hidden_block_size = 7;
  s.layer_shapes = {16, 8, 4, 3, 2, 1};
  s.readout_block_size = {1, 2, 4, 6, 8, 16};
  s.enable_readout = {1, 1, 1, 1, 1, 1};
  s.lateral_radius = 2;
  s.context_exclude_self = false;
  s.fan_in_square_size = 2;
  s.fan_in_radius = 2;
  s.last_layer_context_to_all = true;
  s.send_context_two_layers_back = false;
  s.use_derivative = s.use_integral = s.use_error = true;
  s.use_t_minus_2_block = false;
  s.predict_two_steps = false;
  s.readout_mode = ReadoutMode::kMlp;
  s.readout_backprop = false;
  s.compat_top_duplicate = true;
  s.compat_lateral_index_bug = lateral_bug;
  return s;
}

std::vector<int> ctx_units(const UnitTopology& u) {
  std::vector<int> out;
  for (const ContextSource& c : u.context) out.push_back(c.unit);
  return out;
}

std::vector<ContextKind> ctx_kinds(const UnitTopology& u) {
  std::vector<ContextKind> out;
  for (const ContextSource& c : u.context) out.push_back(c.kind);
  return out;
}

std::map<int, int> block_histogram(const Topology& t, int layer) {
  std::map<int, int> h;
  const LayerTopology& lt = t.layers[layer];
  for (int i = lt.first_unit; i < lt.first_unit + lt.unit_count; ++i) ++h[static_cast<int>(t.units[i].context.size())];
  return h;
}

int64_t sum_matrix(const Topology& t, int layer, bool readout, int k) {
  int64_t n = 0;
  for (const UnitTopology& u : t.units) {
    if (u.layer != layer) continue;
    const std::vector<int>& v = readout ? u.readout_layers : u.predictor_layers;
    n += static_cast<int64_t>(v[k] + 1) * v[k + 1];
  }
  return n;
}

// --- §10 Surround (10×10 grid, centre (5,5)) ---

TEST(Surround, Radius1IncludingSelf) {
  EXPECT_EQ(get_surround(5, 5, 10, 10, 1, false), (Cells{{4, 5}, {5, 4}, {5, 5}, {5, 6}, {6, 5}}));
}

TEST(Surround, Radius1ExcludingSelf) {
  EXPECT_EQ(get_surround(5, 5, 10, 10, 1, true), (Cells{{4, 5}, {5, 4}, {5, 6}, {6, 5}}));
}

TEST(Surround, Radius1p5IsThe3x3BlockRowMajor) {
  EXPECT_EQ(get_surround(5, 5, 10, 10, 1.5, false), block(4, 6, 4, 6));
  Cells excl = block(4, 6, 4, 6);
  excl.erase(excl.begin() + 4);
  EXPECT_EQ(get_surround(5, 5, 10, 10, 1.5, true), excl);
}

TEST(Surround, Radius2Has13CellsIncludingSelf) {
  const Cells expect{{3, 5}, {4, 4}, {4, 5}, {4, 6}, {5, 3}, {5, 4}, {5, 5},
                     {5, 6}, {5, 7}, {6, 4}, {6, 5}, {6, 6}, {7, 5}};
  EXPECT_EQ(get_surround(5, 5, 10, 10, 2, false), expect);
  Cells excl = expect;
  excl.erase(excl.begin() + 6);
  EXPECT_EQ(get_surround(5, 5, 10, 10, 2, true), excl);
  EXPECT_EQ(excl.size(), 12u);
}

TEST(Surround, CornerRadius2) {
  EXPECT_EQ(get_surround(0, 0, 10, 10, 2, false), (Cells{{0, 0}, {0, 1}, {0, 2}, {1, 0}, {1, 1}, {2, 0}}));
}

TEST(Surround, TinyGrids) {
  EXPECT_EQ(get_surround(0, 0, 1, 1, 2, false), (Cells{{0, 0}}));
  EXPECT_EQ(get_surround(0, 0, 2, 2, 2, false), block(0, 1, 0, 1));
  Cells others = block(0, 2, 0, 2);
  others.erase(others.begin() + 4);
  EXPECT_EQ(get_surround(1, 1, 3, 3, 2, true), others);
}

// --- §10 Fan-in ---

TEST(FanIn, Block2From16To8) {
  const Cells expect{{8, 8}, {8, 9}, {9, 8}, {9, 9}};
  EXPECT_EQ(get_fan_in(4, 4, 16, 16, 8, 8, 2, 2, 2), expect);
  EXPECT_EQ(get_fan_in(4, 4, 16, 16, 8, 8, 2, 2, 1), expect);
}

TEST(FanIn, Block3RadiusTest) {
  EXPECT_EQ(get_fan_in(4, 4, 16, 16, 8, 8, 3, 3, 2), block(7, 9, 7, 9));
  EXPECT_EQ(get_fan_in(4, 4, 16, 16, 8, 8, 3, 3, 1), (Cells{{7, 8}, {8, 7}, {8, 8}, {8, 9}, {9, 8}}));
}

TEST(FanIn, LastUpperUnit) {
  EXPECT_EQ(get_fan_in(7, 7, 16, 16, 8, 8, 2, 2, 2), block(14, 15, 14, 15));
  EXPECT_EQ(get_fan_in(7, 7, 20, 20, 8, 8, 2, 2, 2), block(18, 19, 18, 19));
  EXPECT_EQ(get_fan_in(7, 7, 24, 24, 8, 8, 3, 3, 2), block(21, 23, 21, 23));
}

TEST(FanIn, SingleUpperUnitTakesCentredBlock) {
  EXPECT_EQ(get_fan_in(0, 0, 5, 5, 1, 1, 3, 3, 2), block(1, 3, 1, 3));
  EXPECT_EQ(get_fan_in(0, 0, 2, 2, 1, 1, 2, 2, 2), block(0, 1, 0, 1));
  EXPECT_EQ(get_fan_in(0, 0, 3, 3, 1, 1, 2, 2, 2), block(0, 1, 0, 1));  // off-centre toward 0
  EXPECT_EQ(get_fan_in(0, 0, 4, 4, 1, 1, 2, 2, 2), block(1, 2, 1, 2));
}

TEST(FanIn, SameSizeGridRadius1) {
  EXPECT_EQ(get_fan_in(5, 5, 10, 10, 10, 10, 3, 3, 1), (Cells{{3, 4}, {4, 3}, {4, 4}, {4, 5}, {5, 4}}));
}

TEST(FanIn, OverlappingBlocks) {
  EXPECT_EQ(get_fan_in(0, 0, 4, 4, 3, 3, 2, 2, 2), block(0, 1, 0, 1));
  EXPECT_EQ(get_fan_in(2, 2, 4, 4, 3, 3, 2, 2, 2), block(2, 3, 2, 3));
  EXPECT_EQ(get_fan_in(1, 1, 3, 3, 2, 2, 2, 2, 2), block(1, 2, 1, 2));
}

TEST(FanIn, FirstRowSourcesNonIntegerStep) {
  std::vector<int> rows16, rows12;
  for (int x = 0; x < 12; ++x) rows16.push_back(get_fan_in(x, 0, 16, 16, 12, 12, 2, 2, 2)[0].first);
  for (int x = 0; x < 8; ++x) rows12.push_back(get_fan_in(x, 0, 12, 12, 8, 8, 2, 2, 2)[0].first);
  EXPECT_EQ(rows16, (std::vector<int>{0, 1, 2, 3, 5, 6, 7, 8, 10, 11, 12, 14}));
  EXPECT_EQ(rows12, (std::vector<int>{0, 1, 2, 4, 5, 7, 8, 10}));
}

// --- §1 / §10 green-ball topology ---

class GreenBall : public ::testing::TestWithParam<bool> {
 protected:
  Topology t = build_topology(green_ball(GetParam()));
};

TEST_P(GreenBall, UnitsAndBases) {
  EXPECT_EQ(t.units.size(), 350u);
  std::vector<int> bases;
  for (const LayerTopology& l : t.layers) bases.push_back(l.first_unit);
  EXPECT_EQ(bases, (std::vector<int>{0, 256, 320, 336, 345, 349}));
  for (size_t i = 0; i < t.units.size(); ++i) {
    const UnitTopology& u = t.units[i];
    EXPECT_EQ(u.id, static_cast<int>(i));
    EXPECT_EQ(u.id, t.layers[u.layer].first_unit + u.row * t.layers[u.layer].side + u.col);
  }
  EXPECT_EQ(t.input_size, 80);
  EXPECT_EQ(t.hidden_size, 49);
}

TEST_P(GreenBall, PredictorParameters) { EXPECT_EQ(t.predictor_params(), 20372477); }
TEST_P(GreenBall, ReadoutParameters) { EXPECT_EQ(t.readout_params(), 1873796); }
TEST_P(GreenBall, ForwardMacs) { EXPECT_EQ(t.forward_macs(), 22246273); }

TEST_P(GreenBall, TrainingMacs) {
  // W1 + R1 backprop (2,039,996, §1.10) + 2 per weight for the update (2 × 22,246,273).
  EXPECT_EQ(t.training_macs(), 2039996 + 2 * 22246273);
}

TEST_P(GreenBall, LayerZeroW0Sum) { EXPECT_EQ(sum_matrix(t, 0, false, 0), 12236868); }

TEST_P(GreenBall, PerLayerMatrixTable) {
  // §1.10: W0, W1, R0, R1 per layer.
  const int64_t expect[6][4] = {{12236868, 960000, 1254400, 25344}, {4392164, 627200, 313600, 25344},
                                {1057224, 156800, 78400, 25344},    {552671, 88200, 44100, 32076},
                                {211484, 39200, 19600, 25344},      {40866, 9800, 4900, 25344}};
  for (int l = 0; l < 6; ++l) {
    EXPECT_EQ(sum_matrix(t, l, false, 0), expect[l][0]) << "W0 layer " << l;
    EXPECT_EQ(sum_matrix(t, l, false, 1), expect[l][1]) << "W1 layer " << l;
    EXPECT_EQ(sum_matrix(t, l, true, 0), expect[l][2]) << "R0 layer " << l;
    EXPECT_EQ(sum_matrix(t, l, true, 1), expect[l][3]) << "R1 layer " << l;
  }
}

TEST_P(GreenBall, ContextBlockHistograms) {
  EXPECT_EQ(block_histogram(t, 0), (std::map<int, int>{{8, 4}, {10, 8}, {11, 48}, {13, 4}, {14, 48}, {15, 144}}));
  EXPECT_EQ(block_histogram(t, 1), (std::map<int, int>{{8, 4}, {10, 8}, {11, 16}, {13, 4}, {14, 16}, {15, 16}}));
  EXPECT_EQ(block_histogram(t, 2), (std::map<int, int>{{8, 4}, {11, 8}, {16, 4}}));
  EXPECT_EQ(block_histogram(t, 3), (std::map<int, int>{{8, 4}, {10, 4}, {14, 1}}));
  EXPECT_EQ(block_histogram(t, 4), (std::map<int, int>{{6, 4}}));
  EXPECT_EQ(block_histogram(t, 5), (std::map<int, int>{{1, 1}}));
}

TEST_P(GreenBall, LayerZeroContextKindTotals) {
  std::map<ContextKind, int> kinds;
  for (int i = 0; i < 256; ++i)
    for (const ContextSource& c : t.units[i].context) ++kinds[c.kind];
  EXPECT_EQ(kinds[ContextKind::kLateral], 3012);
  EXPECT_EQ(kinds[ContextKind::kFeedback], 256);
  EXPECT_EQ(kinds[ContextKind::kTop], 256);
  EXPECT_EQ(kinds[ContextKind::kTwoBack], 0);
}

TEST_P(GreenBall, VectorSizeRangesPerLayer) {
  // §1.9 table: signal, MLP input min..max, prediction outputs, readout patch, heatmap side.
  struct Row {
    int signal, in_min, in_max, out, r, heatmap;
  };
  const Row rows[6] = {{75, 692, 1035, 75, 1, 16},    {196, 1176, 1519, 196, 2, 16}, {196, 1176, 1568, 196, 4, 16},
                       {196, 1176, 1470, 196, 6, 18}, {196, 1078, 1078, 196, 8, 16}, {196, 833, 833, 196, 16, 16}};
  for (int l = 0; l < 6; ++l) {
    int in_min = 1 << 30, in_max = 0;
    const LayerTopology& lt = t.layers[l];
    for (int i = lt.first_unit; i < lt.first_unit + lt.unit_count; ++i) {
      const UnitTopology& u = t.units[i];
      EXPECT_EQ(u.signal_size, rows[l].signal);
      EXPECT_EQ(u.output_size, rows[l].out);
      EXPECT_EQ(u.features_per_block, 4);
      EXPECT_EQ(u.context_size, static_cast<int>(u.context.size()) * 49);
      EXPECT_EQ(u.predictor_layers, (std::vector<int>{u.input_size, 49, u.output_size}));
      EXPECT_EQ(u.hidden_layer_index, 1);
      EXPECT_EQ(u.readout_layers, (std::vector<int>{49, 98, rows[l].r * rows[l].r}));
      EXPECT_EQ(u.readout_row, u.row * rows[l].r);
      EXPECT_EQ(u.readout_col, u.col * rows[l].r);
      in_min = std::min(in_min, u.input_size);
      in_max = std::max(in_max, u.input_size);
    }
    EXPECT_EQ(in_min, rows[l].in_min) << "layer " << l;
    EXPECT_EQ(in_max, rows[l].in_max) << "layer " << l;
    EXPECT_EQ(lt.readout_side, rows[l].r);
    EXPECT_EQ(lt.heatmap_side, rows[l].heatmap);
  }
}

TEST_P(GreenBall, SignalWiring) {
  const UnitTopology& l0 = t.unit(0, 3, 4);
  EXPECT_EQ(l0.tile_row, 15);
  EXPECT_EQ(l0.tile_col, 20);
  EXPECT_TRUE(l0.signal_units.empty());
  EXPECT_EQ(l0.signal_block_sizes, (std::vector<int>{75}));
  // L1 (2,3) reads L0 rows 4-5, cols 6-7 in fan-in order.
  const UnitTopology& l1 = t.unit(1, 2, 3);
  EXPECT_EQ(l1.signal_units, (std::vector<int>{4 * 16 + 6, 4 * 16 + 7, 5 * 16 + 6, 5 * 16 + 7}));
  EXPECT_EQ(l1.signal_block_sizes, (std::vector<int>{49, 49, 49, 49}));
  // Top reads the whole 2×2 layer.
  EXPECT_EQ(t.units[349].signal_units, (std::vector<int>{345, 346, 347, 348}));
}

TEST_P(GreenBall, LayerZeroCorner) {
  const UnitTopology& u = t.unit(0, 0, 0);
  EXPECT_EQ(ctx_units(u), (std::vector<int>{0, 1, 2, 16, 17, 32, 256, 349}));
  EXPECT_EQ(ctx_kinds(u), (std::vector<ContextKind>{ContextKind::kLateral, ContextKind::kLateral,
                                                    ContextKind::kLateral, ContextKind::kLateral,
                                                    ContextKind::kLateral, ContextKind::kLateral,
                                                    ContextKind::kFeedback, ContextKind::kTop}));
  EXPECT_EQ(u.input_size, 300 + 392);
  EXPECT_EQ(u.predictor_layers.front(), 692);
}

TEST_P(GreenBall, LayerZeroInterior) {
  const UnitTopology& u = t.unit(0, 5, 5);
  std::vector<int> expect;
  for (const auto& [r, c] : get_surround(5, 5, 16, 16, 2, false)) expect.push_back(r * 16 + c);
  ASSERT_EQ(expect.size(), 13u);
  expect.push_back(256 + 2 * 8 + 2);  // L1 (2,2)
  expect.push_back(349);
  EXPECT_EQ(ctx_units(u), expect);
  EXPECT_EQ(u.input_size, 1035);
}

TEST_P(GreenBall, LayerTwoCentre) {
  const UnitTopology& u = t.unit(2, 1, 1);
  ASSERT_EQ(u.context.size(), 16u);
  for (int i = 0; i < 11; ++i) EXPECT_EQ(u.context[i].kind, ContextKind::kLateral);
  const std::vector<int> all = ctx_units(u);
  const std::vector<int> rest(all.begin() + 11, all.end());
  EXPECT_EQ(rest, (std::vector<int>{336, 337, 339, 340, 349}));  // L3 (0,0),(0,1),(1,0),(1,1); top
  EXPECT_EQ(u.context[15].kind, ContextKind::kTop);
  EXPECT_EQ(u.input_size, 784 + 784);
}

TEST_P(GreenBall, LayerFourHasTopTwice) {
  const UnitTopology& u = t.unit(4, 0, 0);
  const std::vector<int> lateral = GetParam() ? std::vector<int>{0, 1, 2, 3} : std::vector<int>{345, 346, 347, 348};
  std::vector<int> expect = lateral;
  expect.push_back(349);
  expect.push_back(349);
  EXPECT_EQ(ctx_units(u), expect);
  EXPECT_EQ(u.context[4].kind, ContextKind::kFeedback);
  EXPECT_EQ(u.context[5].kind, ContextKind::kTop);
  EXPECT_EQ(u.input_size, 1078);
}

TEST_P(GreenBall, TopHasOnlyItsSelfLateral) {
  const UnitTopology& top = t.units[349];
  ASSERT_EQ(top.context.size(), 1u);
  EXPECT_EQ(top.context[0].kind, ContextKind::kLateral);
  EXPECT_EQ(top.context[0].unit, GetParam() ? 0 : 349);
  EXPECT_EQ(top.input_size, 833);
}

TEST_P(GreenBall, LateralSourcesFollowTheBugSetting) {
  const UnitTopology& u = t.unit(1, 0, 0);
  std::vector<int> lat;
  for (const ContextSource& c : u.context)
    if (c.kind == ContextKind::kLateral) lat.push_back(c.unit);
  if (GetParam()) {
    // §10: L0 (0,0),(0,1),(0,2),(0,8),(0,9),(1,0).
    EXPECT_EQ(lat, (std::vector<int>{0, 1, 2, 8, 9, 16}));
  } else {
    EXPECT_EQ(lat, (std::vector<int>{256, 257, 258, 264, 265, 272}));
  }
  // Layer 0 is unaffected by the bug.
  EXPECT_EQ(ctx_units(t.unit(0, 0, 0))[5], 32);
}

INSTANTIATE_TEST_SUITE_P(LateralBug, GreenBall, ::testing::Values(false, true),
                         [](const auto& info) { return info.param ? "WithBug" : "Fixed"; });

TEST(GreenBallVariants, SingleLayerReadout) {
  ModelSpec s = green_ball(false);
  s.readout_mode = ReadoutMode::kSingleLayer;
  const Topology t = build_topology(s);
  EXPECT_EQ(t.readout_params(), 80200);
  EXPECT_EQ(t.predictor_params() + t.readout_params(), 20452677);
  EXPECT_EQ(t.unit(3, 0, 0).readout_layers, (std::vector<int>{49, 36}));
}

TEST(GreenBallVariants, NoDuplicateTopDropsOneBlockOnTheTwoByTwoLayer) {
  ModelSpec s = green_ball(false);
  s.compat_top_duplicate = false;
  const Topology t = build_topology(s);
  EXPECT_EQ(block_histogram(t, 4), (std::map<int, int>{{5, 4}}));
  EXPECT_EQ(ctx_units(t.unit(4, 1, 1)), (std::vector<int>{345, 346, 347, 348, 349}));
  // One 49-value block fewer on each of the 4 units: 49 W0 rows × 49 columns each.
  EXPECT_EQ(t.predictor_params(), 20372477 - 4 * 49 * 49);
}

TEST(GreenBallVariants, ReadoutDisabledOnALayer) {
  ModelSpec s = green_ball(false);
  s.enable_readout = {1, 1, 1, 0, 1, 1};
  const Topology t = build_topology(s);
  EXPECT_TRUE(t.unit(3, 1, 1).readout_layers.empty());
  EXPECT_EQ(t.layers[3].readout_side, 0);
  EXPECT_EQ(t.readout_params(), 1873796 - 44100 - 32076);
}

TEST(GreenBallVariants, TwoLayersBackComesAfterFeedbackBeforeTop) {
  ModelSpec s = green_ball(false);
  s.send_context_two_layers_back = true;
  const Topology t = build_topology(s);
  // L2 (0,0) reaches L0 through a 4×4 block, radius 4: f = (15-3)/3 = 4, rows/cols 0..3.
  const UnitTopology& u = t.unit(0, 1, 1);
  const std::vector<ContextKind> kinds = ctx_kinds(u);
  ASSERT_EQ(kinds.size(), 13u - 2u + 1 + 1 + 1);  // (1,1) has 11 laterals at r=2
  EXPECT_EQ(kinds[11], ContextKind::kFeedback);
  EXPECT_EQ(kinds[12], ContextKind::kTwoBack);
  EXPECT_EQ(u.context[12].unit, 320);
  EXPECT_EQ(kinds[13], ContextKind::kTop);
  // Each L0 unit of the 16×16 grid is in exactly one 4×4 block of the 4×4 layer.
  int two_back = 0;
  for (const UnitTopology& v : t.units)
    for (const ContextSource& c : v.context) two_back += c.kind == ContextKind::kTwoBack;
  // L2->L0: 16 units × 16 sources; L3->L1: f=(7-3)/2=2 → 9 × 16; L4->L2: U=2, f=(3-3)/1=0 → 4 × 16;
  // L5->L3: U=1, centred block of 4 in a side of 3 → rows int(-0.5+xx) = 0,0,1,2 → 16 (with repeats).
  EXPECT_EQ(two_back, 16 * 16 + 9 * 16 + 4 * 16 + 16);
}

TEST(GreenBallVariants, ComplexUnitAndOptionalFeatures) {
  ModelSpec s = green_ball(false);
  s.unit_type = UnitType::kComplex;
  s.use_t_minus_2_block = true;
  s.predict_two_steps = true;
  const Topology t = build_topology(s);
  const UnitTopology& u = t.unit(0, 0, 0);
  EXPECT_EQ(u.features_per_block, 5);
  EXPECT_EQ(u.input_size, 5 * 75 + 8 * 49);
  EXPECT_EQ(u.output_size, 150);
  EXPECT_EQ(u.predictor_layers, (std::vector<int>{5 * 75 + 8 * 49, 98, 49, 150}));
  EXPECT_EQ(u.hidden_layer_index, 2);
  EXPECT_EQ(u.predictor_params(), int64_t{768} * 98 + 99 * 49 + 50 * 150);
}

TEST(GreenBallVariants, ReadoutBackpropAddsTheReadoutFirstMatrix) {
  ModelSpec s = green_ball(false);
  s.readout_backprop = true;
  const Topology t = build_topology(s);
  // R0 total is 1,715,000 (§1.10).
  EXPECT_EQ(t.training_macs(), 2039996 + 1715000 + 2 * 22246273);
}

TEST(GreenBallVariants, GreyInputAndDisabledTopContext) {
  ModelSpec s = green_ball(false);
  s.input_channels = 1;
  s.last_layer_context_to_all = false;
  const Topology t = build_topology(s);
  const UnitTopology& u = t.unit(0, 0, 0);
  EXPECT_EQ(u.signal_size, 25);
  EXPECT_EQ(ctx_units(u), (std::vector<int>{0, 1, 2, 16, 17, 32, 256}));
  EXPECT_EQ(t.input_channels, 1);
}

TEST(BuildTopology, RejectsBrokenGeometry) {
  ModelSpec s;
  s.layer_shapes = {};
  EXPECT_THROW(build_topology(s), SpecError);
  s = ModelSpec{};
  s.layer_shapes = {4, 0};
  EXPECT_THROW(build_topology(s), SpecError);
  s = ModelSpec{};
  s.readout_block_size = {1, 2};
  EXPECT_THROW(build_topology(s), SpecError);
}

std::string topology_error(const ModelSpec& s) {
  try {
    build_topology(s);
  } catch (const SpecError& e) {
    return e.what();
  }
  return "";
}

// A radius past the grid reaches what the grid's side reaches: the same context, built in no time (the
// loop over the radius's reach once ran 4e18 times for lateral_radius = 1e9, and the int overflowed).
TEST(BuildTopology, RadiusPastTheGridIsTheWholeGrid) {
  EXPECT_EQ(get_surround(3, 4, 10, 10, 1e9, false), get_surround(3, 4, 10, 10, 15.0, false));
  EXPECT_EQ(get_surround(3, 4, 10, 10, 1e9, false).size(), 100u);
  EXPECT_EQ(get_surround(0, 0, 1, 1, 1e300, true).size(), 0u);
  ModelSpec far = green_ball(false), side = green_ball(false);
  far.lateral_radius = 1e9;
  side.lateral_radius = 16 * 1.5;  // beyond the 16x16 layer's diagonal
  const Topology a = build_topology(far), b = build_topology(side);
  ASSERT_EQ(a.units.size(), b.units.size());
  for (size_t u = 0; u < a.units.size(); ++u) ASSERT_EQ(ctx_units(a.units[u]), ctx_units(b.units[u])) << u;
  int lateral = 0;
  for (ContextKind k : ctx_kinds(a.unit(0, 0, 0))) lateral += k == ContextKind::kLateral ? 1 : 0;
  EXPECT_EQ(lateral, 256);  // the whole 16x16 layer, itself included
}

// Specs whose connections or unit sizes no machine could hold fail before anything is built, naming the
// key that makes them so.
TEST(BuildTopology, RejectsModelsTooLargeToBuild) {
  ModelSpec s = green_ball(false);
  s.layer_shapes = {1024};
  s.readout_block_size = {1};
  s.enable_readout = {1};
  s.lateral_radius = 100;
  std::string m = topology_error(s);
  EXPECT_NE(m.find("lateral_radius = 100 on layers of up to 1024x1024 units"), std::string::npos) << m;
  EXPECT_NE(m.find("4.24e+10"), std::string::npos) << m;

  s = green_ball(false);
  s.layer_shapes = {1000, 1000};
  s.readout_block_size = {1, 1};
  s.enable_readout = {1, 1};
  s.lateral_radius = 1;
  m = topology_error(s);
  EXPECT_NE(m.find("last_layer_context_to_all with a 1000x1000 top layer"), std::string::npos) << m;
  s.last_layer_context_to_all = false;
  s.fan_in_square_size = 1000;
  m = topology_error(s);
  EXPECT_NE(m.find("fan_in_square_size = 1000"), std::string::npos) << m;

  // Few connections, but each unit of a 32x32 layer would read a thousand hidden vectors of 785k values.
  s = green_ball(false);
  s.layer_shapes = {32};
  s.readout_block_size = {1};
  s.enable_readout = {1};
  s.input_block_size = 512;
  s.hidden_block_size = 886;
  s.lateral_radius = 100;
  m = topology_error(s);
  EXPECT_NE(m.find("a unit of layer 0 would read"), std::string::npos) << m;
  EXPECT_NE(m.find("1024 context blocks of 784996"), std::string::npos) << m;
}

TEST(BuildTopology, UnitLookupChecksBounds) {
  const Topology t = build_topology(ModelSpec{});
  EXPECT_EQ(t.unit(5, 0, 0).id, 349);
  EXPECT_THROW(t.unit(6, 0, 0), std::out_of_range);
  EXPECT_THROW(t.unit(0, 16, 0), std::out_of_range);
}

TEST(BuildTopology, Pure) {
  const Topology a = build_topology(green_ball(false));
  const Topology b = build_topology(green_ball(false));
  ASSERT_EQ(a.units.size(), b.units.size());
  for (size_t i = 0; i < a.units.size(); ++i) {
    EXPECT_EQ(ctx_units(a.units[i]), ctx_units(b.units[i]));
    EXPECT_EQ(a.units[i].signal_units, b.units[i].signal_units);
  }
}

TEST(ContextKindNames, AreStable) {
  EXPECT_STREQ(to_string(ContextKind::kLateral), "lateral");
  EXPECT_STREQ(to_string(ContextKind::kFeedback), "feedback");
  EXPECT_STREQ(to_string(ContextKind::kTwoBack), "two_back");
  EXPECT_STREQ(to_string(ContextKind::kTop), "top");
}

// --- §12 paper preset = the ModelSpec defaults ---
//
// Hand derivation (H = 49, 6×6×3 tiles = 108 values, 4 features per block, radius-1 laterals incl. self:
// corner 3, edge 4, interior 5; every unit below the top gets 1 top block unless it already has it):
//  L0 16×16: feedback 1 → blocks corner 3+1+1 = 5 (4 units), edge 6 (56), interior 7 (196): 1728 blocks.
//    W0 = 49·(256·(432+1) + 1728·49) = 49·195,520 = 9,580,480.   W1 = 256·50·108 = 1,382,400.
//  L1 8×8 (signal 4·49 = 196, 784 features): corner 5 (4), edge 6 (24), interior 7 (36): 416 blocks.
//    W0 = 49·(64·785 + 416·49) = 49·70,624 = 3,460,576.
//  L2 4×4, feedback from the overlapping 4→3 fan-in: corner 3+1+1 = 5 (4), edge 4+2+1 = 7 (8),
//    centre 5+4+1 = 10 (4): 116 blocks. W0 = 49·(16·785 + 116·49) = 49·18,244 = 893,956.
//  L3 3×3, 3→2 overlap: corner 5 (4), edge 7 (4), centre 10 (1): 58 blocks. W0 = 49·9,907 = 485,443.
//  L4 2×2: 3 laterals + the top through feedback, no duplicate top: 4 blocks each.
//    W0 = 49·(4·785 + 16·49) = 49·3,924 = 192,276.
//  L5: self lateral only. W0 = 49·(785 + 49) = 40,866.
//  W0 sum = 14,653,597; W1 for L1..L5 = 94·50·196 = 921,200, W1 sum = 2,303,600; predictor = 16,957,197.
//  Single-layer readout 50·r² per unit: 12,800 per layer except L3 9·50·36 = 16,200: 80,200.
//  Forward = 17,037,397. Training (readout_backprop on): W1 2,303,600 + readout 80,200 + 2·17,037,397
//  = 36,458,594.

class PaperPreset : public ::testing::Test {
 protected:
  ModelSpec spec;  // defaults
  Topology t = build_topology(spec);
};

TEST_F(PaperPreset, InputTiling) {
  EXPECT_EQ(t.input_size, 96);
  const UnitTopology& u = t.unit(0, 15, 15);
  EXPECT_EQ(u.tile_row, 90);
  EXPECT_EQ(u.tile_col, 90);
  EXPECT_EQ(u.signal_size, 108);
}

TEST_F(PaperPreset, LayerZeroInteriorUnit) {
  const UnitTopology& u = t.unit(0, 5, 5);
  const int id = 5 * 16 + 5;
  EXPECT_EQ(ctx_units(u), (std::vector<int>{id - 16, id - 1, id, id + 1, id + 16, 256 + 2 * 8 + 2, 349}));
  EXPECT_EQ(ctx_kinds(u), (std::vector<ContextKind>{ContextKind::kLateral, ContextKind::kLateral,
                                                    ContextKind::kLateral, ContextKind::kLateral,
                                                    ContextKind::kLateral, ContextKind::kFeedback,
                                                    ContextKind::kTop}));
  EXPECT_EQ(u.input_size, 432 + 7 * 49);
  EXPECT_EQ(u.readout_layers, (std::vector<int>{49, 1}));
}

TEST_F(PaperPreset, LayerZeroCorner) {
  EXPECT_EQ(ctx_units(t.unit(0, 0, 0)), (std::vector<int>{0, 1, 16, 256, 349}));
  EXPECT_EQ(t.unit(0, 0, 0).input_size, 432 + 5 * 49);
}

TEST_F(PaperPreset, TwoByTwoLayerGetsTheTopOnce) {
  EXPECT_EQ(ctx_units(t.unit(4, 0, 0)), (std::vector<int>{345, 346, 347, 349}));
  EXPECT_EQ(t.unit(4, 0, 0).context[3].kind, ContextKind::kFeedback);
  EXPECT_EQ(ctx_units(t.unit(4, 1, 1)), (std::vector<int>{346, 347, 348, 349}));
  EXPECT_EQ(t.unit(4, 1, 1).input_size, 784 + 4 * 49);
  EXPECT_EQ(ctx_units(t.units[349]), (std::vector<int>{349}));
}

TEST_F(PaperPreset, Histograms) {
  EXPECT_EQ(block_histogram(t, 0), (std::map<int, int>{{5, 4}, {6, 56}, {7, 196}}));
  EXPECT_EQ(block_histogram(t, 1), (std::map<int, int>{{5, 4}, {6, 24}, {7, 36}}));
  EXPECT_EQ(block_histogram(t, 2), (std::map<int, int>{{5, 4}, {7, 8}, {10, 4}}));
  EXPECT_EQ(block_histogram(t, 3), (std::map<int, int>{{5, 4}, {7, 4}, {10, 1}}));
  EXPECT_EQ(block_histogram(t, 4), (std::map<int, int>{{4, 4}}));
  EXPECT_EQ(block_histogram(t, 5), (std::map<int, int>{{1, 1}}));
}

TEST_F(PaperPreset, PerLayerW0) {
  const int64_t w0[6] = {9580480, 3460576, 893956, 485443, 192276, 40866};
  for (int l = 0; l < 6; ++l) EXPECT_EQ(sum_matrix(t, l, false, 0), w0[l]) << "layer " << l;
}

TEST_F(PaperPreset, Totals) {
  EXPECT_EQ(t.predictor_params(), 16957197);
  EXPECT_EQ(t.readout_params(), 80200);
  EXPECT_EQ(t.forward_macs(), 17037397);
  EXPECT_EQ(t.training_macs(), 36458594);
}

}  // namespace
}  // namespace pvm
