// The `pvm info` table and JSON: golden green-ball totals appear, per-layer rows add up to the totals.
#include <gtest/gtest.h>

#include "pvm/topology.h"
#include "topology/topology_report.h"

namespace pvm {
namespace {

ModelSpec green_ball() {
  ModelSpec s;
  s.name = "green_ball";
  s.preset = Preset::kReference;
  s.input_block_size = 5;
  s.lateral_radius = 2;
  s.readout_mode = ReadoutMode::kMlp;
  s.readout_backprop = false;
  s.compat_top_duplicate = true;
  return s;
}

TEST(ThousandsSeparators, Formats) {
  EXPECT_EQ(with_thousands_separators(0), "0");
  EXPECT_EQ(with_thousands_separators(999), "999");
  EXPECT_EQ(with_thousands_separators(1000), "1,000");
  EXPECT_EQ(with_thousands_separators(20372477), "20,372,477");
  EXPECT_EQ(with_thousands_separators(-1873796), "-1,873,796");
  EXPECT_EQ(with_thousands_separators(INT64_MIN), "-9,223,372,036,854,775,808");
}

TEST(TopologyTable, GreenBallTotals) {
  const ModelSpec s = green_ball();
  const std::string text = format_topology_table(s, build_topology(s));
  EXPECT_NE(text.find("20,372,477"), std::string::npos) << text;
  EXPECT_NE(text.find("1,873,796"), std::string::npos) << text;
  EXPECT_NE(text.find("22,246,273"), std::string::npos) << text;  // forward MAC and total parameters
  EXPECT_NE(text.find("350"), std::string::npos) << text;
  EXPECT_NE(text.find("177,970,184"), std::string::npos) << text;  // 22,246,273 × 8 bytes
  EXPECT_NE(text.find("692..1,035"), std::string::npos) << text;   // L0 MLP input range
  EXPECT_NE(text.find("6x6"), std::string::npos) << text;          // L3 readout patch
  EXPECT_NE(text.find("16x16"), std::string::npos) << text;
  EXPECT_NE(text.find("green_ball"), std::string::npos) << text;
}

TEST(TopologyJson, GreenBallFields) {
  const ModelSpec s = green_ball();
  const Topology t = build_topology(s);
  const nlohmann::json j = topology_report_json(s, t);
  EXPECT_EQ(j["units"], 350);
  EXPECT_EQ(j["input_size"], 80);
  EXPECT_EQ(j["hidden_size"], 49);
  EXPECT_EQ(j["totals"]["predictor_params"], 20372477);
  EXPECT_EQ(j["totals"]["readout_params"], 1873796);
  EXPECT_EQ(j["totals"]["params"], 22246273);
  EXPECT_EQ(j["totals"]["bytes"], int64_t{22246273} * 8);
  EXPECT_EQ(j["totals"]["forward_macs"], 22246273);
  EXPECT_EQ(j["totals"]["training_macs"], t.training_macs());
  ASSERT_EQ(j["layers"].size(), 6u);
  const nlohmann::json& l0 = j["layers"][0];
  EXPECT_EQ(l0["grid"], 16);
  EXPECT_EQ(l0["units"], 256);
  EXPECT_EQ(l0["signal"]["min"], 75);
  EXPECT_EQ(l0["signal"]["max"], 75);
  EXPECT_EQ(l0["context_blocks"]["min"], 8);
  EXPECT_EQ(l0["context_blocks"]["max"], 15);
  EXPECT_EQ(l0["context"]["min"], 392);
  EXPECT_EQ(l0["context"]["max"], 735);
  EXPECT_EQ(l0["mlp_input"]["min"], 692);
  EXPECT_EQ(l0["mlp_input"]["max"], 1035);
  EXPECT_EQ(l0["hidden"], 49);
  EXPECT_EQ(l0["prediction_outputs"]["max"], 75);
  EXPECT_EQ(l0["readout_patch"], 1);
  EXPECT_EQ(j["layers"][3]["readout_heatmap"], 18);
  EXPECT_EQ(l0["predictor_params"], 12236868 + 960000);
  EXPECT_EQ(l0["readout_params"], 1254400 + 25344);
  int64_t sum_fwd = 0, sum_train = 0;
  for (const auto& l : j["layers"]) {
    sum_fwd += l["forward_macs"].get<int64_t>();
    sum_train += l["training_macs"].get<int64_t>();
  }
  EXPECT_EQ(sum_fwd, 22246273);
  EXPECT_EQ(sum_train, t.training_macs());
}

}  // namespace
}  // namespace pvm
