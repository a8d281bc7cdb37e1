// Teaching heatmaps: the golden facts of PVM_SPEC.md §10 "Teaching heatmap", both presets.
#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "pvm/teaching.h"

namespace pvm {
namespace {

ModelSpec reference_gb() {
  ModelSpec s;
  s.preset = Preset::kReference;
  s.input_block_size = 5;
  s.readout_mode = ReadoutMode::kMlp;
  s.readout_background = 0.4;
  s.readout_absent_value = 0.4;
  return s;
}

TEST(Teaching, ReferenceGoldenMaps) {
  ModelSpec s = reference_gb();
  Topology t = build_topology(s);
  auto maps = teaching_maps(s, t, 160, 160, Box{40, 40, 39, 39});
  ASSERT_EQ(maps.size(), 6u);
  ASSERT_EQ(maps[0].size(), 256u);
  for (int r = 0; r < 16; ++r)
    for (int c = 0; c < 16; ++c) {
      const bool in = r >= 4 && r < 8 && c >= 4 && c < 8;
      EXPECT_FLOAT_EQ(maps[0][r * 16 + c], in ? 1.0f : 0.4f) << r << "," << c;
    }
  // The 18×18 layer: row 5 of the bilinear mask is [0,0,0,0,127,255,255,255,241,14,0,...].
  ASSERT_EQ(maps[3].size(), 18u * 18u);
  const int row5[] = {0, 0, 0, 0, 127, 255, 255, 255, 241, 14, 0, 0, 0, 0, 0, 0, 0, 0};
  for (int c = 0; c < 18; ++c) EXPECT_NEAR(maps[3][5 * 18 + c], 0.4f + 0.6f * row5[c] / 255.0f, 1e-6) << c;
}

TEST(Teaching, AbsentTargetBothPresets) {
  ModelSpec r = reference_gb();
  Topology tr = build_topology(r);
  for (auto& m : teaching_maps(r, tr, 160, 120, std::nullopt))
    for (float v : m) EXPECT_FLOAT_EQ(v, 0.4f);
  ModelSpec p;  // paper: 0.5 everywhere when absent, 1.0 / 0.5 when present
  Topology tp = build_topology(p);
  for (auto& m : teaching_maps(p, tp, 160, 120, std::nullopt))
    for (float v : m) EXPECT_FLOAT_EQ(v, 0.5f);
  auto maps = teaching_maps(p, tp, 160, 160, Box{40, 40, 39, 39});
  EXPECT_FLOAT_EQ(maps[0][5 * 16 + 5], 1.0f);
  EXPECT_FLOAT_EQ(maps[0][0], 0.5f);
}

}  // namespace
}  // namespace pvm
