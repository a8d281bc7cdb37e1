// Every class of spec error: its exception type and a message that names the file, the key, the value
// and the fix.
#include <gtest/gtest.h>

#include <fstream>
#include <functional>

#include "pvm/errors.h"
#include "pvm/spec.h"
#include "test_support.h"

namespace pvm {
namespace {

constexpr const char* kSrc = "model_zoo/x.json";

// The message of the SpecError that parsing `text` throws ("" if none).
std::string error_of(const std::string& text) {
  try {
    parse_spec(text, kSrc);
  } catch (const SpecError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no SpecError for " << text;
  return "";
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

#define EXPECT_HAS(msg, part) EXPECT_TRUE(contains(msg, part)) << "message: " << (msg) << "\nexpected: " << (part)

TEST(SpecErrors, MalformedJsonNamesLineAndColumn) {
  const std::string m = error_of("{\n  \"tau\": 0.98,\n  \"momentum\" 0.5\n}");
  // nlohmann reports the offset of the last character read: the end of the offending token "0.5".
  EXPECT_HAS(m, "model_zoo/x.json:3:16: malformed JSON: ");
  EXPECT_HAS(m, "fix the syntax at that point");
  EXPECT_HAS(error_of("{\"tau\": 0.98,}"), "model_zoo/x.json:1:14: malformed JSON");
  EXPECT_HAS(error_of(""), "model_zoo/x.json:1:1: malformed JSON");
  EXPECT_HAS(error_of("{\"tau\": 0.98\n"), "model_zoo/x.json:2:1: malformed JSON");
}

// Read without building a tree too deep to print (70000 levels overflowed the stack), and a number no
// double holds is named.
TEST(SpecErrors, DeepNestingAndHugeNumbers) {
  const std::string deep = "{\"layer_shapes\": " + std::string(70000, '[') + std::string(70000, ']') + "}";
  EXPECT_HAS(error_of(deep), "model_zoo/x.json: malformed JSON: arrays or objects nested more than 64 levels deep");
  EXPECT_HAS(error_of(R"({"steps": 1e400})"), "model_zoo/x.json: malformed JSON: number overflow parsing '1e400'");
  const std::string shallow = error_of(R"({"layer_shapes": [[[[[[[[[[1]]]]]]]]]]})");  // a type error, not depth
  EXPECT_HAS(shallow, "layer_shapes");
  EXPECT_FALSE(contains(shallow, "nested more than")) << shallow;
}

TEST(SpecErrors, TopLevelMustBeAnObject) {
  const std::string m = error_of("[1, 2]");
  EXPECT_EQ(m.rfind(kSrc, 0), 0u) << m;
  EXPECT_HAS(m, "top level must be a JSON object");
}

TEST(SpecErrors, UnknownKeySuggestsTheClosest) {
  EXPECT_EQ(error_of(R"({"lateral_radus": 2})"),
            "unknown key 'lateral_radus' in model_zoo/x.json — did you mean 'lateral_radius'?");
  EXPECT_HAS(error_of(R"({"Tau": 2})"), "did you mean 'tau'?");
  EXPECT_HAS(error_of(R"({"bias_free_readout": 0, "bias_free_additional": 0})"), "keep only 'bias_free_readout'");
  const std::string far = error_of(R"({"completely_unrelated": 1})");
  EXPECT_HAS(far, "unknown key 'completely_unrelated' in model_zoo/x.json");
  EXPECT_HAS(far, "docs/model-spec.md");
}

TEST(SpecErrors, DuplicateKey) { EXPECT_HAS(error_of(R"({"tau": 0.9, "tau": 0.8})"), "'tau' appears more than once"); }

TEST(SpecErrors, WrongType) {
  const std::string m = error_of(R"({"input_block_size": 2.5})");
  EXPECT_EQ(m.rfind(kSrc, 0), 0u) << m;
  EXPECT_HAS(m, "'input_block_size'");
  EXPECT_HAS(m, "2.5");
  EXPECT_HAS(m, "expected an integer");
  EXPECT_HAS(error_of(R"({"tau": "fast"})"), "got \"fast\", expected a number");
  EXPECT_HAS(error_of(R"({"reverse": "yes"})"), "expected a boolean");
  EXPECT_HAS(error_of(R"({"reverse": 2})"), "expected a boolean");
  EXPECT_HAS(error_of(R"({"dataset": 3})"), "expected a string");
  EXPECT_HAS(error_of(R"({"layer_shapes": 16})"), "expected a list of integers");
  EXPECT_HAS(error_of(R"({"layer_shapes": "16, 8"})"), "expected a list of integers");
  EXPECT_HAS(error_of(R"({"layer_shapes": [16, "eight"]})"), "key 'layer_shapes[1]': got \"eight\"");
  EXPECT_HAS(error_of(R"({"tau": null})"), "got null");
  EXPECT_HAS(error_of(R"({"tau": "nan"})"), "finite number");
  EXPECT_HAS(error_of(R"({"steps": 1e300})"), "expected an integer");
  EXPECT_HAS(error_of(R"({"settle_steps": 3000000000})"), "out of range");
}

TEST(SpecErrors, BadEnumNameSuggests) {
  const std::string m = error_of(R"({"activation": "logistc"})");
  EXPECT_HAS(m, "'activation' = \"logistc\" is not one of 'poly', 'logistic'");
  EXPECT_HAS(m, "did you mean 'logistic'?");
  EXPECT_HAS(error_of(R"({"preset": "papper"})"), "did you mean 'paper'?");
}

TEST(SpecErrors, LayerGridThatDoesNotShrink) {
  const std::string m =
      error_of(R"({"layer_shapes": [4, 8], "readout_block_size": [1, 1], "enable_readout": [1, 1]})");
  EXPECT_EQ(m.rfind(kSrc, 0), 0u) << m;
  EXPECT_HAS(m, "layer_shapes = [4, 8]");
  EXPECT_HAS(m, "must shrink");
  EXPECT_HAS(error_of(R"({"layer_shapes": []})"), "layer_shapes is empty");
  EXPECT_HAS(error_of(R"({"layer_shapes": [0], "readout_block_size": [1], "enable_readout": [1]})"),
             "layer_shapes[0] = 0");
}

TEST(SpecErrors, ReadoutSizesThatDontMatchTheLayerCount) {
  const std::string m = error_of(R"({"layer_shapes": [4, 2, 1], "readout_block_size": [1, 2]})");
  EXPECT_EQ(m.rfind(kSrc, 0), 0u) << m;
  EXPECT_HAS(m, "readout_block_size = [1, 2] has 2 entries but layer_shapes has 3 layers");
  EXPECT_HAS(error_of(R"({"layer_shapes": [4, 2, 1], "readout_block_size": [1, 2, 4]})"),
             "enable_readout = [1, 1, 1, 1, 1, 1] has 6 entries");
  EXPECT_HAS(error_of(R"({"layer_shapes": [2, 1], "readout_block_size": [0, 1], "enable_readout": [1, 1]})"),
             "readout_block_size[0] = 0");
  EXPECT_NO_THROW(parse_spec(R"({"layer_shapes": [2, 1], "readout_block_size": [0, 1], "enable_readout": [0, 1]})"));
  EXPECT_HAS(error_of(R"({"layer_shapes": [2, 1], "readout_block_size": [1, 1], "enable_readout": [2, 1]})"),
             "enable_readout[0] = 2");
}

TEST(SpecErrors, HiddenSizeLargerThanTheSignal) {
  const std::string m = error_of(R"({"input_block_size": 2, "hidden_block_size": 4})");
  EXPECT_EQ(m.rfind(kSrc, 0), 0u) << m;
  EXPECT_HAS(m, "hidden_block_size = 4 gives a hidden size of 16 values, larger than the layer-0 signal of 12");
  EXPECT_HAS(m, "use hidden_block_size <= 3");
  EXPECT_NO_THROW(parse_spec(R"({"input_block_size": 2, "hidden_block_size": 3})"));
  EXPECT_HAS(error_of(R"({"input_block_size": 4, "input_channels": 1, "hidden_block_size": 5})"),
             "hidden size of 25 values, larger than the layer-0 signal of 16");
}

// Sizes whose squares or products would overflow an int (and once passed: hidden_block_size 65536
// squared is 2^32, which an int holds as 0) are rejected with the limit, computed in 64 bits.
TEST(SpecErrors, SizesBeyondTheLimits) {
  EXPECT_HAS(error_of(R"({"hidden_block_size": 65536})"), "hidden size of 4294967296 values, larger than");
  EXPECT_HAS(error_of(R"({"hidden_block_size": 46341})"), "hidden size of 2147488281 values");
  EXPECT_HAS(error_of(R"({"layer_shapes": [1025, 8, 4, 3, 2, 1]})"),
             "layer_shapes[0] = 1025 — a layer grid side can be at most 1024");
  EXPECT_HAS(error_of(R"({"input_block_size": 1025})"), "input_block_size = 1025 — the tile side can be at most 1024");
  EXPECT_HAS(error_of(R"({"input_block_size": 1000, "layer_shapes": [32, 8, 4, 3, 2, 1]})"),
             "input_block_size = 1000 on the 32x32 layer 0 makes a 32000x32000 pixel input — at most 16384x16384");
  EXPECT_NO_THROW(parse_spec(R"({"input_block_size": 1024, "layer_shapes": [16, 8, 4, 3, 2, 1]})"));
  EXPECT_HAS(error_of(R"({"readout_block_size": [1, 2, 4, 6, 8, 1025]})"),
             "readout_block_size[5] = 1025 — a readout patch side can be at most 1024");
  EXPECT_HAS(error_of(R"({"layer_shapes": [1024], "readout_block_size": [17], "enable_readout": [1]})"),
             "gives a 17408x17408 heatmap");
  EXPECT_NO_THROW(
      parse_spec(R"({"layer_shapes": [1024], "readout_block_size": [17], "enable_readout": [0], "input_block_size": 8})"));
  EXPECT_HAS(error_of(R"({"layer_shapes": [4], "readout_block_size": [1], "enable_readout": [1],
                         "fan_in_square_size": 1000000000})"),
             "fan_in_square_size = 1000000000 — the fan-in block side can be at most 1024");
}

TEST(SpecErrors, ImpossibleValues) {
  struct Case {
    const char* json;
    const char* part;
  };
  const Case cases[] = {
      {R"({"input_block_size": 0})", "input_block_size = 0"},
      {R"({"input_channels": 2})", "input_channels = 2 — use 3 (colour) or 1 (grey)"},
      {R"({"fan_in_square_size": 0})", "fan_in_square_size = 0"},
      {R"({"fan_in_square_size": 3})", "fan_in_square_size = 3 is larger than the smallest lower grid"},
      {R"({"fan_in_radius": 0})", "fan_in_radius = 0"},
      {R"({"fan_in_radius": 0.5})", "keeps no cell"},
      {R"({"lateral_radius": -1})", "lateral_radius = -1"},
      {R"({"tau": 1})", "tau = 1"},
      {R"({"momentum": -0.1})", "momentum = -0.1"},
      {R"({"initial_learning_rate": -0.001})", "initial_learning_rate = -0.001"},
      {R"({"supervised_rate": -1})", "supervised_rate = -1"},
      {R"({"delay_each_layer_learning": -5})", "delay_each_layer_learning = -5"},
      {R"({"enable_feedback_at": -1})", "enable_feedback_at = -1"},
      {R"({"settle_steps": 0})", "settle_steps = 0"},
      {R"({"center_tracker_size": 0})", "center_tracker_size = 0"},
      {R"({"center_tracker_size": 1.5})", "center_tracker_size = 1.5"},
      {R"({"readout_background": 2})", "readout_background = 2"},
      {R"({"readout_depth": 0})", "readout_depth = 0"},
      {R"({"version_major": 3})", "version_major = 3"},
      {R"({"polynomial": 0, "activation": "poly"})", "polynomial = 0 but activation = 'poly'"},
      {R"({"backpropagate_readout_error": 1, "readout_backprop": 0})",
       "backpropagate_readout_error = 1 but readout_backprop = 0"},
      {R"({"preset": "reference", "polynomial": 1, "activation": "logistic"})",
       "polynomial = 1 but activation = 'logistic'"},
      {R"({"send_context_two_layers_back": 1, "layer_shapes": [3, 2, 1], "readout_block_size": [1, 1, 1],
          "enable_readout": [1, 1, 1]})",
       "send_context_two_layers_back = 1 needs blocks of 2 x fan_in_square_size = 4"},
  };
  for (const auto& c : cases) {
    const std::string m = error_of(c.json);
    EXPECT_EQ(m.rfind(kSrc, 0), 0u) << m;
    EXPECT_HAS(m, c.part);
    EXPECT_HAS(m, " — ");  // every message carries a fix
  }
}

TEST(SpecErrors, EqualLayerSidesAreAllowed) {
  EXPECT_NO_THROW(parse_spec(R"({"layer_shapes": [4, 4, 2], "readout_block_size": [1, 1, 2],
      "enable_readout": [1, 1, 1]})"));
}

TEST(SpecErrors, UnsupportedOptions) {
  const char* cases[] = {R"({"use_global_backprop": 1})", R"({"readout_depth": "2"})",
                         R"({"unit_type": "complex", "feed_context_in_complex_layer": "1"})"};
  for (const char* c : cases) {
    try {
      parse_spec(c, kSrc);
      ADD_FAILURE() << "no error for " << c;
    } catch (const UnsupportedError& e) {
      EXPECT_EQ(std::string(e.what()).rfind(kSrc, 0), 0u) << e.what();
      EXPECT_HAS(std::string(e.what()), "not supported yet");
    }
  }
  try {
    parse_spec(R"({"readout_depth": 2})", kSrc);
  } catch (const UnsupportedError& e) {
    EXPECT_HAS(std::string(e.what()), "readout_depth > 1 is not supported yet");
  }
}

TEST(SpecErrors, ValidateCatchesProgrammaticSpecs) {
  ModelSpec s;
  s.source = "built.json";
  s.layer_shapes = {4, 2};
  try {
    validate(s);
    FAIL() << "no error";
  } catch (const SpecError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("built.json: readout_block_size", 0), 0u) << e.what();
  }
}

TEST(SpecErrors, MissingFileNamesThePath) {
  const std::string path = test::temp_dir("spec_missing") + "/nope.json";
  try {
    load_spec(path);
    FAIL() << "no error";
  } catch (const SpecError& e) {
    EXPECT_HAS(std::string(e.what()), path);
    EXPECT_HAS(std::string(e.what()), "does not exist");
  }
  EXPECT_THROW(load_spec(test::temp_dir("spec_dir")), SpecError);
}

TEST(SpecErrors, LoadSpecReportsTheFileInParseErrors) {
  const std::string path = test::temp_dir("spec_bad") + "/bad.json";
  std::ofstream(path) << "{\n  \"lateral_radius\": 1,\n  \"tau\": ,\n}\n";
  try {
    load_spec(path);
    FAIL() << "no error";
  } catch (const SpecError& e) {
    EXPECT_HAS(std::string(e.what()), path + ":3:10: malformed JSON");
  }
}

}  // namespace
}  // namespace pvm
