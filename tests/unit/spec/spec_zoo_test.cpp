// Every model-zoo file loads, the reference files carry the §8.4 values and the reference QUIRK
// defaults, the paper files the §12 preset, and every spec survives to_json -> parse_spec.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "pvm/spec.h"
#include "test_support.h"

namespace pvm {
namespace {

const std::vector<std::string> kZoo = {
    "paper_green_ball",        "paper_green_ball_192",     "paper_stop_sign",
    "paper_face",              "paper_experiment2",
    "reference_experiment1_green_ball", "reference_experiment1_stop_sign",
    "reference_experiment1_face",       "reference_experiment2",
    "reference_classic_medium",         "reference_very_deep",
    "tiny",                    "small",
};

std::string zoo(const std::string& name) { return test::source_path("model_zoo/" + name + ".json"); }

TEST(SpecZoo, EveryFileLoadsAndRoundTrips) {
  for (const auto& name : kZoo) {
    SCOPED_TRACE(name);
    const ModelSpec s = load_spec(zoo(name));
    EXPECT_EQ(s.name, name);
    EXPECT_EQ(s.source, zoo(name));
    const ModelSpec back = parse_spec(s.to_json().dump(2), s.source);
    EXPECT_EQ(back, s);
    const ModelSpec back_json = parse_spec(s.to_json(), s.source);
    EXPECT_EQ(back_json, s);
  }
}

TEST(SpecZoo, NoFileInTheZooIsUntested) {
  size_t files = 0;
  for (const auto& e : std::filesystem::directory_iterator(test::source_path("model_zoo"))) {
    if (e.path().extension() != ".json") continue;
    ++files;
    EXPECT_NE(std::find(kZoo.begin(), kZoo.end(), e.path().stem().string()), kZoo.end()) << e.path();
  }
  EXPECT_EQ(files, kZoo.size());
}

TEST(SpecZoo, ReferenceGreenBallHasTheTableValues) {
  const ModelSpec s = load_spec(zoo("reference_experiment1_green_ball"));
  EXPECT_EQ(s.preset, Preset::kReference);  // detected by ex_module / version_major
  EXPECT_DOUBLE_EQ(s.initial_learning_rate, 0.0002);
  EXPECT_DOUBLE_EQ(s.final_learning_rate, 0.00001);
  EXPECT_EQ(s.delay_each_layer_learning, 100000);
  EXPECT_EQ(s.delay_final_learning_rate, 100000);
  EXPECT_EQ(s.enable_lateral_at, 700000);
  EXPECT_EQ(s.enable_feedback_at, 900000);
  EXPECT_FALSE(s.disable_lateral);
  EXPECT_FALSE(s.disable_feedback);
  EXPECT_EQ(s.input_block_size, 5);
  EXPECT_EQ(s.input_channels, 3);
  EXPECT_EQ(s.hidden_block_size, 7);
  EXPECT_EQ(s.layer_shapes, (std::vector<int>{16, 8, 4, 3, 2, 1}));
  EXPECT_EQ(s.readout_block_size, (std::vector<int>{1, 2, 4, 6, 8, 16}));
  EXPECT_EQ(s.enable_readout, (std::vector<int>{1, 1, 1, 1, 1, 1}));
  EXPECT_EQ(s.readout_depth, 1);
  EXPECT_DOUBLE_EQ(s.lateral_radius, 2.0);
  EXPECT_FALSE(s.context_exclude_self);
  EXPECT_EQ(s.fan_in_square_size, 2);
  EXPECT_DOUBLE_EQ(s.fan_in_radius, 2.0);
  EXPECT_TRUE(s.last_layer_context_to_all);
  EXPECT_FALSE(s.send_context_two_layers_back);
  EXPECT_TRUE(s.use_derivative && s.use_integral && s.use_error);
  EXPECT_FALSE(s.use_t_minus_2_block || s.predict_two_steps || s.use_global_backprop);
  EXPECT_DOUBLE_EQ(s.tau, 0.98);
  EXPECT_DOUBLE_EQ(s.momentum, 0.5);
  EXPECT_TRUE(s.polynomial);
  EXPECT_EQ(s.unit_type, UnitType::kSimple);
  EXPECT_FALSE(s.feed_context_in_complex_layer || s.autoencoder || s.normalize_output);
  EXPECT_TRUE(s.backpropagate_readout_error);
  EXPECT_FALSE(s.bias_free || s.bias_free_readout);
  EXPECT_TRUE(s.supervised);
  EXPECT_DOUBLE_EQ(s.supervised_rate, 0.00001);
  EXPECT_EQ(s.dataset, "green_ball");
  EXPECT_EQ(s.steps, 100000000);
  EXPECT_FALSE(s.reverse || s.stereo || s.only_one_channel || s.save_source_files);
  EXPECT_EQ(s.model_type, "small2");
  EXPECT_EQ(s.ex_module, "PVM_models.PVM_unit_v1");
  EXPECT_EQ(s.version_major, 1);
  EXPECT_EQ(s.version_minor, 0);
  EXPECT_EQ(s.new_name, "");
  EXPECT_EQ(s.input_size(), 80);
  EXPECT_EQ(s.hidden_size(), 49);
  EXPECT_EQ(s.layer_count(), 6);
}

TEST(SpecZoo, ReferenceGreenBallHasTheQuirkDefaults) {
  const ModelSpec s = load_spec(zoo("reference_experiment1_green_ball"));
  EXPECT_EQ(s.activation, Activation::kPoly);
  EXPECT_EQ(s.readout_mode, ReadoutMode::kMlp);
  EXPECT_FALSE(s.readout_backprop);  // QUIRK §2.8, although backpropagate_readout_error = 1
  EXPECT_EQ(s.error_feature_sign, ErrorSign::kActualMinusPredicted);
  EXPECT_EQ(s.schedule, ScheduleForm::kReference);
  EXPECT_DOUBLE_EQ(s.readout_target_value, 1.0);
  EXPECT_DOUBLE_EQ(s.readout_background, 0.4);
  EXPECT_DOUBLE_EQ(s.readout_absent_value, 0.4);
  EXPECT_EQ(s.bbox_contour, BoxContour::kFirst);
  EXPECT_EQ(s.settle_steps, 1);
  EXPECT_DOUBLE_EQ(s.center_tracker_size, 0.2);
  EXPECT_EQ(s.perturbed_gt, PerturbMode::kReference);
  EXPECT_TRUE(s.compat_lateral_index_bug);
  EXPECT_TRUE(s.compat_top_duplicate);
  EXPECT_TRUE(s.compat_uint8_wrap);
  EXPECT_TRUE(s.compat_first_frame_duplicate);
}

TEST(SpecZoo, ReferenceSiblingsDifferOnlyWhereTheSpecSays) {
  const ModelSpec gb = load_spec(zoo("reference_experiment1_green_ball"));
  auto same_but = [&](const std::string& name, auto change) {
    ModelSpec expected = gb;
    change(expected);
    ModelSpec got = load_spec(zoo(name));
    expected.source = got.source;
    expected.name = got.name;
    EXPECT_EQ(got, expected) << name;
  };
  same_but("reference_experiment1_stop_sign", [](ModelSpec& s) { s.dataset = "stop_sign"; });
  same_but("reference_experiment1_face", [](ModelSpec& s) { s.dataset = "face"; });
  same_but("reference_experiment2", [](ModelSpec& s) {
    s.supervised = false;
    s.backpropagate_readout_error = false;
    s.dataset = "non_spec";
  });
  same_but("reference_classic_medium", [](ModelSpec& s) { s.dataset = "all"; });
}

TEST(SpecZoo, ReferenceVeryDeep) {
  const ModelSpec s = load_spec(zoo("reference_very_deep"));
  EXPECT_EQ(s.layer_shapes, (std::vector<int>{16, 12, 8, 8, 6, 4, 4, 4, 2, 1}));
  EXPECT_EQ(s.readout_block_size.size(), 10u);
  EXPECT_TRUE(s.use_t_minus_2_block && s.predict_two_steps && s.normalize_output && s.send_context_two_layers_back);
  EXPECT_FALSE(s.use_derivative || s.use_integral || s.use_error);
  EXPECT_DOUBLE_EQ(s.initial_learning_rate, 0.002);
  EXPECT_DOUBLE_EQ(s.final_learning_rate, 0.00005);
}

TEST(SpecZoo, ReferenceFilesAreWrittenAsTheReferenceWritesThem) {
  for (const auto& name : kZoo) {
    if (name.rfind("reference_", 0) != 0) continue;
    SCOPED_TRACE(name);
    std::ifstream in(zoo(name));
    const auto j = nlohmann::json::parse(in);
    EXPECT_FALSE(j.contains("preset"));
    for (const auto& [key, value] : j.items()) {
      if (value.is_array()) {
        for (const auto& e : value) EXPECT_TRUE(e.is_string()) << key;
      } else {
        EXPECT_TRUE(value.is_string()) << key;
      }
    }
  }
}

TEST(SpecZoo, PaperGreenBallFollowsSection12) {
  const ModelSpec s = load_spec(zoo("paper_green_ball"));
  EXPECT_EQ(s.preset, Preset::kPaper);
  EXPECT_EQ(s.input_block_size, 6);
  EXPECT_EQ(s.input_size(), 96);
  EXPECT_EQ(s.hidden_size(), 49);
  EXPECT_EQ(s.layer_shapes, (std::vector<int>{16, 8, 4, 3, 2, 1}));
  EXPECT_EQ(s.readout_block_size, (std::vector<int>{1, 2, 4, 6, 8, 16}));
  EXPECT_DOUBLE_EQ(s.lateral_radius, 1.0);
  EXPECT_FALSE(s.context_exclude_self);
  EXPECT_EQ(s.activation, Activation::kPoly);
  EXPECT_EQ(s.readout_mode, ReadoutMode::kSingleLayer);
  EXPECT_TRUE(s.readout_backprop);
  EXPECT_EQ(s.error_feature_sign, ErrorSign::kPredictedMinusActual);
  EXPECT_EQ(s.schedule, ScheduleForm::kPaper);
  EXPECT_DOUBLE_EQ(s.initial_learning_rate, 0.0002);
  EXPECT_DOUBLE_EQ(s.intermediate_learning_rate, 0.00005);
  EXPECT_DOUBLE_EQ(s.final_learning_rate, 0.00001);
  EXPECT_EQ(s.final_learning_rate_at, 1500000);
  EXPECT_EQ(s.enable_lateral_at, 700000);
  EXPECT_EQ(s.enable_feedback_at, 900000);
  EXPECT_TRUE(s.supervised);
  EXPECT_DOUBLE_EQ(s.supervised_rate, 0.00001);
  EXPECT_DOUBLE_EQ(s.readout_target_value, 1.0);
  EXPECT_DOUBLE_EQ(s.readout_background, 0.5);
  EXPECT_DOUBLE_EQ(s.readout_absent_value, 0.5);
  EXPECT_EQ(s.bbox_contour, BoxContour::kLargest);
  EXPECT_EQ(s.settle_steps, 4);
  EXPECT_DOUBLE_EQ(s.center_tracker_size, 0.1);
  EXPECT_EQ(s.perturbed_gt, PerturbMode::kPaper);
  EXPECT_FALSE(s.compat_lateral_index_bug || s.compat_top_duplicate || s.compat_uint8_wrap ||
               s.compat_first_frame_duplicate);
  EXPECT_EQ(s.dataset, "green_ball");
  EXPECT_FALSE(s.description.empty());
  EXPECT_EQ(load_spec(zoo("paper_stop_sign")).dataset, "stop_sign");
  EXPECT_EQ(load_spec(zoo("paper_face")).dataset, "face");
}

TEST(SpecZoo, PaperExperiment2) {
  const ModelSpec s = load_spec(zoo("paper_experiment2"));
  EXPECT_FALSE(s.supervised);
  EXPECT_FALSE(s.backpropagate_readout_error);
  EXPECT_FALSE(s.readout_backprop);
  EXPECT_EQ(s.dataset, "non_spec");
}

TEST(SpecZoo, TinyIsTiny) {
  const ModelSpec s = load_spec(zoo("tiny"));
  EXPECT_EQ(s.preset, Preset::kPaper);
  EXPECT_EQ(s.layer_shapes, (std::vector<int>{2, 1}));
  EXPECT_EQ(s.input_block_size, 4);
  EXPECT_EQ(s.hidden_block_size, 3);
  EXPECT_EQ(s.readout_block_size, (std::vector<int>{2, 4}));
  EXPECT_DOUBLE_EQ(s.lateral_radius, 1.0);
}

TEST(SpecZoo, DocumentationNamesEveryKey) {
  std::ifstream in(test::source_path("docs/model-spec.md"));
  ASSERT_TRUE(in) << "docs/model-spec.md is missing";
  std::stringstream text;
  text << in.rdbuf();
  for (const auto& key : spec_keys()) EXPECT_NE(text.str().find("`" + key + "`"), std::string::npos) << key;
}

}  // namespace
}  // namespace pvm
