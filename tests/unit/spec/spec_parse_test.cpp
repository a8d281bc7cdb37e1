// Value forms (numbers vs the reference's strings), presets, derived keys and to_json.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "pvm/errors.h"
#include "pvm/spec.h"

namespace pvm {
namespace {

using json = nlohmann::json;

ModelSpec parse(const std::string& text) { return parse_spec(text, "test.json"); }

TEST(SpecParse, StringsAndNumbersAreEquivalent) {
  const ModelSpec a = parse(R"({"initial_learning_rate": "0.0002", "layer_shapes": ["16", "8"],
      "readout_block_size": ["1", "2"], "enable_readout": ["1", "1"], "tau": "0.9", "settle_steps": "2",
      "steps": "100000", "use_error": "0", "input_block_size": "6"})");
  const ModelSpec b = parse(R"({"initial_learning_rate": 0.0002, "layer_shapes": [16, 8],
      "readout_block_size": [1, 2], "enable_readout": [1, 1], "tau": 0.9, "settle_steps": 2,
      "steps": 1e5, "use_error": false, "input_block_size": 6.0})");
  EXPECT_EQ(a, b);
  EXPECT_DOUBLE_EQ(a.initial_learning_rate, 0.0002);
  EXPECT_EQ(a.layer_shapes, (std::vector<int>{16, 8}));
  EXPECT_EQ(a.steps, 100000);
  EXPECT_FALSE(a.use_error);
}

TEST(SpecParse, ListWrittenAsOneString) {
  const ModelSpec a = parse(R"({"layer_shapes": "[16, 8, 4]", "readout_block_size": "[1,2,4]",
      "enable_readout": " [1, 1, 0] "})");
  EXPECT_EQ(a.layer_shapes, (std::vector<int>{16, 8, 4}));
  EXPECT_EQ(a.readout_block_size, (std::vector<int>{1, 2, 4}));
  EXPECT_EQ(a.enable_readout, (std::vector<int>{1, 1, 0}));
  const ModelSpec b = parse(R"({"layer_shapes": "[\"16\", \"8\", \"4\"]", "readout_block_size": [1, 2, 4],
      "enable_readout": [1, 1, 0]})");
  EXPECT_EQ(b.layer_shapes, a.layer_shapes);
}

TEST(SpecParse, BooleanForms) {
  for (const char* t : {"true", "1", "\"1\"", "\"true\"", "\"True\"", "1.0"}) {
    EXPECT_TRUE(parse(std::string(R"({"reverse": )") + t + "}").reverse) << t;
  }
  for (const char* f : {"false", "0", "\"0\"", "\"false\"", "\"FALSE\"", "0.0"}) {
    EXPECT_FALSE(parse(std::string(R"({"use_error": )") + f + "}").use_error) << f;
  }
}

TEST(SpecParse, IntegerForms) {
  EXPECT_EQ(parse(R"({"steps": "100000"})").steps, 100000);
  EXPECT_EQ(parse(R"({"steps": 1e5})").steps, 100000);
  EXPECT_EQ(parse(R"({"steps": "1e5"})").steps, 100000);
  EXPECT_EQ(parse(R"({"steps": 100000.0})").steps, 100000);
  EXPECT_EQ(parse(R"({"settle_steps": " 3 "})").settle_steps, 3);
}

// Combinations the network cannot run are refused by the spec itself, so that `pvm info` agrees with
// `pvm train` (the paper preset back-propagates the readout error, which only simple one-step units do).
TEST(SpecParse, CombinationsTheNetworkCannotRunAreRefused) {
  for (const char* text : {R"({"unit_type": "complex"})", R"({"predict_two_steps": 1})",
                           R"({"preset": "reference", "predict_two_steps": 1, "autoencoder": 1})"}) {
    try {
      (void)parse(text);
      ADD_FAILURE() << text << " accepted";
    } catch (const pvm::UnsupportedError& e) {
      EXPECT_NE(std::string(e.what()).find("supported"), std::string::npos) << e.what();
    }
  }
  EXPECT_NO_THROW((void)parse(R"({"unit_type": "complex", "backpropagate_readout_error": 0})"));
}

TEST(SpecParse, EnumsByName) {
  const ModelSpec s = parse(R"({"activation": "logistic", "readout_mode": "mlp", "schedule": "reference",
      "error_feature_sign": "actual_minus_predicted", "bbox_contour": "first", "unit_type": "complex",
      "perturbed_gt": "reference", "backpropagate_readout_error": 0})");
  EXPECT_EQ(s.activation, Activation::kLogistic);
  EXPECT_EQ(s.readout_mode, ReadoutMode::kMlp);
  EXPECT_EQ(s.schedule, ScheduleForm::kReference);
  EXPECT_EQ(s.error_feature_sign, ErrorSign::kActualMinusPredicted);
  EXPECT_EQ(s.bbox_contour, BoxContour::kFirst);
  EXPECT_EQ(s.unit_type, UnitType::kComplex);
  EXPECT_EQ(s.perturbed_gt, PerturbMode::kReference);
  EXPECT_STREQ(to_string(Preset::kReference), "reference");
  EXPECT_STREQ(to_string(ReadoutMode::kSingleLayer), "single_layer");
  EXPECT_STREQ(to_string(ErrorSign::kPredictedMinusActual), "predicted_minus_actual");
}

TEST(SpecParse, EmptyObjectIsThePaperPreset) {
  ModelSpec s = parse("{}");
  ModelSpec expected;
  expected.source = "test.json";
  expected.name = "test";
  EXPECT_EQ(s, expected);
  EXPECT_EQ(parse_spec("{}").name, "unnamed");
}

TEST(SpecParse, PresetDetection) {
  EXPECT_EQ(parse(R"({"ex_module": "PVM_models.PVM_unit_v1"})").preset, Preset::kReference);
  EXPECT_EQ(parse(R"({"version_major": "1"})").preset, Preset::kReference);
  EXPECT_EQ(parse(R"({"tau": "0.98"})").preset, Preset::kPaper);
  EXPECT_EQ(parse(R"({"preset": "paper", "ex_module": "PVM_models.PVM_unit_v1"})").preset, Preset::kPaper);
}

TEST(SpecParse, ReferencePresetUsesTheOptionDefaults) {
  ModelSpec s = parse(R"({"preset": "reference"})");
  ModelSpec expected = preset_defaults(Preset::kReference);
  expected.source = "test.json";
  expected.name = "test";
  EXPECT_EQ(s, expected);
  EXPECT_DOUBLE_EQ(s.initial_learning_rate, 0.0003);
  EXPECT_DOUBLE_EQ(s.final_learning_rate, 0.0001);
  EXPECT_EQ(s.enable_lateral_at, 900000);
  EXPECT_EQ(s.enable_feedback_at, 900000);
  EXPECT_EQ(s.input_block_size, 5);
  EXPECT_EQ(s.hidden_block_size, 5);
  EXPECT_EQ(s.layer_shapes, (std::vector<int>{4, 3, 2, 1}));
  EXPECT_EQ(s.readout_block_size, (std::vector<int>{1, 1, 2, 4}));
  EXPECT_DOUBLE_EQ(s.lateral_radius, 1.5);
  EXPECT_FALSE(s.polynomial);
  EXPECT_EQ(s.activation, Activation::kPoly);  // QUIRK §2.4
  EXPECT_FALSE(s.supervised);
  EXPECT_DOUBLE_EQ(s.supervised_rate, 0.0002);
  EXPECT_EQ(s.dataset, "short");
  EXPECT_EQ(s.model_type, "small");
  EXPECT_EQ(s.version_major, 0);
}

TEST(SpecParse, ExplicitKeysOverrideThePreset) {
  const ModelSpec s = parse(R"({"preset": "reference", "compat_lateral_index_bug": 0, "settle_steps": 4,
      "readout_background": 0.5, "activation": "logistic", "readout_backprop": 1,
      "backpropagate_readout_error": 1})");
  EXPECT_FALSE(s.compat_lateral_index_bug);
  EXPECT_TRUE(s.compat_top_duplicate);
  EXPECT_EQ(s.settle_steps, 4);
  EXPECT_DOUBLE_EQ(s.readout_background, 0.5);
  EXPECT_EQ(s.activation, Activation::kLogistic);
  EXPECT_TRUE(s.readout_backprop);
}

TEST(SpecParse, PaperDerivedKeysFollowTheRawKeys) {
  EXPECT_EQ(parse(R"({"polynomial": 0})").activation, Activation::kLogistic);
  EXPECT_EQ(parse(R"({"polynomial": 1})").activation, Activation::kPoly);
  EXPECT_FALSE(parse(R"({"backpropagate_readout_error": 0})").readout_backprop);
  // Only the derived key given: the raw key follows it, so the spec stays consistent.
  const ModelSpec s = parse(R"({"activation": "logistic", "readout_backprop": false})");
  EXPECT_FALSE(s.polynomial);
  EXPECT_FALSE(s.backpropagate_readout_error);
  EXPECT_EQ(parse_spec(s.to_json(), s.source), s);
}

TEST(SpecParse, ReferenceDerivedKeysReproduceTheQuirks) {
  const ModelSpec s = parse(R"({"ex_module": "PVM_models.PVM_unit_v1", "polynomial": "0",
      "backpropagate_readout_error": "1"})");
  EXPECT_EQ(s.activation, Activation::kPoly);
  EXPECT_FALSE(s.readout_backprop);
}

TEST(SpecParse, ReferenceAliasOfBiasFreeReadout) {
  EXPECT_TRUE(parse(R"({"bias_free_additional": "1"})").bias_free_readout);
  EXPECT_FALSE(parse(R"({"bias_free_additional": "0"})").bias_free_readout);
}

TEST(SpecParse, NameAndDescription) {
  const ModelSpec s = parse_spec(R"({"name": "my model", "description": "for a test"})", "dir/x.json");
  EXPECT_EQ(s.name, "my model");
  EXPECT_EQ(s.description, "for a test");
  EXPECT_EQ(parse_spec("{}", "dir/some_model.json").name, "some_model");
}

TEST(SpecParse, ToJsonHasEveryKeyInCanonicalForm) {
  const ModelSpec s = parse(R"({"preset": "reference"})");
  const json j = s.to_json();
  EXPECT_EQ(j.size(), spec_keys().size());
  for (const auto& k : spec_keys()) EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_FALSE(j.contains("source"));
  EXPECT_EQ(j["preset"], "reference");
  EXPECT_EQ(j["activation"], "poly");
  EXPECT_TRUE(j["layer_shapes"].is_array());
  EXPECT_TRUE(j["layer_shapes"][0].is_number_integer());
  EXPECT_TRUE(j["initial_learning_rate"].is_number_float());
  EXPECT_TRUE(j["compat_uint8_wrap"].is_boolean());
  EXPECT_TRUE(j["steps"].is_number_integer());
  EXPECT_EQ(parse_spec(j, s.source), s);
  EXPECT_EQ(parse_spec(j.dump(), s.source), s);
}

TEST(SpecParse, RoundTripOfUnusualValues) {
  const ModelSpec s = parse(R"({"tau": 0.1234567890123, "initial_learning_rate": 3e-17, "steps": 9000000000000,
      "layer_shapes": [5, 5, 3], "readout_block_size": [0, 1, 2], "enable_readout": [0, 1, 1],
      "name": "n\"q", "new_name": "x y"})");
  EXPECT_EQ(parse_spec(s.to_json().dump(), s.source), s);
}

TEST(SpecParse, PresetDefaultsAreValid) {
  EXPECT_NO_THROW(validate(preset_defaults(Preset::kPaper)));
  EXPECT_NO_THROW(validate(preset_defaults(Preset::kReference)));
  EXPECT_EQ(spec_keys().front(), "name");
}

}  // namespace
}  // namespace pvm
