// ModelSpec: the typed, validated form of a model-zoo JSON file (PVM_SPEC.md §8.4, §11, §12).
//
// A spec is data, not code: every behaviour that differs between the paper and the reference code is a
// named field here. `preset` chooses the defaults of those fields; any key given in the file wins.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

namespace pvm {

// `git describe` of the source tree the library was built from ("unknown" outside git).
const char* git_version();

enum class Preset { kPaper, kReference };
enum class Activation { kPoly, kLogistic };
// kMlp: v1 readout 49->98->r^2 (reference). kSingleLayer: M = f(W_m [H,1]) (paper Table 1).
enum class ReadoutMode { kMlp, kSingleLayer };
enum class ScheduleForm { kReference, kPaper };
enum class ErrorSign { kActualMinusPredicted, kPredictedMinusActual };
enum class BoxContour { kFirst, kLargest };
enum class UnitType { kSimple, kComplex };
enum class PerturbMode { kPaper, kReference };

// Contract: a ModelSpec returned by parse_spec() satisfies every check of validate(); code downstream
// (topology, network) may rely on it without re-checking.
struct ModelSpec {
  std::string source = "<memory>";  // file the spec came from, used in messages
  std::string name;                 // file stem unless "name" is given
  std::string description;          // free text ("description" key); no effect
  Preset preset = Preset::kPaper;

  // --- geometry (§1) ---
  int input_block_size = 6;  // tile side in pixels; input image side = input_block_size * layer_shapes[0]
  int input_channels = 3;    // 3 = colour (BGR, as OpenCV decodes), 1 = grey
  int hidden_block_size = 7; // hidden size H = hidden_block_size^2
  std::vector<int> layer_shapes = {16, 8, 4, 3, 2, 1};
  std::vector<int> readout_block_size = {1, 2, 4, 6, 8, 16};
  std::vector<int> enable_readout = {1, 1, 1, 1, 1, 1};
  int readout_depth = 1;
  double lateral_radius = 1.0;
  bool context_exclude_self = false;
  int fan_in_square_size = 2;
  double fan_in_radius = 2.0;
  bool last_layer_context_to_all = true;
  bool send_context_two_layers_back = false;

  // --- unit (§2) ---
  bool use_derivative = true;
  bool use_integral = true;
  bool use_error = true;
  bool use_t_minus_2_block = false;
  bool predict_two_steps = false;
  bool use_global_backprop = false;
  double tau = 0.98;
  double momentum = 0.5;
  bool polynomial = true;  // the raw reference key
  Activation activation = Activation::kPoly;  // effective activation (reference: always poly, QUIRK §2.4)
  UnitType unit_type = UnitType::kSimple;
  bool feed_context_in_complex_layer = false;
  bool autoencoder = false;
  bool normalize_output = false;
  bool bias_free = false;
  bool bias_free_readout = false;  // reference: no effect (QUIRK §2.4); paper preset: honoured
  ReadoutMode readout_mode = ReadoutMode::kSingleLayer;
  bool backpropagate_readout_error = true;  // the raw key
  // Effective: readout error reaches the predictor (reference v1: never, QUIRK §2.8).
  bool readout_backprop = true;
  ErrorSign error_feature_sign = ErrorSign::kPredictedMinusActual;

  // --- schedule (§4, §12) ---
  ScheduleForm schedule = ScheduleForm::kPaper;
  double initial_learning_rate = 0.0002;
  double intermediate_learning_rate = 0.00005;  // paper form only
  double final_learning_rate = 0.00001;
  int64_t delay_each_layer_learning = 100000;
  int64_t delay_final_learning_rate = 100000;   // reference: -> final; paper: -> intermediate
  int64_t final_learning_rate_at = 1500000;     // paper form: all layers -> final at this N
  int64_t enable_lateral_at = 700000;
  int64_t enable_feedback_at = 900000;
  bool disable_lateral = false;
  bool disable_feedback = false;

  // --- supervised readout (§5) ---
  bool supervised = true;
  double supervised_rate = 0.00001;
  double readout_target_value = 1.0;     // teaching value on the target's pixels
  double readout_background = 0.5;       // teaching value elsewhere (reference 0.4)
  double readout_absent_value = 0.5;     // teaching value everywhere when no target (reference 0.4)

  // --- tracker and benchmark (§5.3, §6) ---
  BoxContour bbox_contour = BoxContour::kLargest;
  int settle_steps = 4;
  double center_tracker_size = 0.1;
  PerturbMode perturbed_gt = PerturbMode::kPaper;

  // --- reference QUIRKs (§11) ---
  bool compat_lateral_index_bug = false;
  bool compat_top_duplicate = false;
  bool compat_uint8_wrap = false;
  bool compat_first_frame_duplicate = false;
  // Supervised training restarts the labeled stream at frame 0 after every snapshot (§3.4).
  bool compat_supervised_reset = false;

  // --- reference keys kept for round-tripping (no effect on the maths) ---
  std::string dataset = "short";
  int64_t steps = 100000000;
  bool reverse = false;
  bool stereo = false;
  bool only_one_channel = false;
  std::string model_type = "small";
  std::string ex_module = "PVM_models.PVM_unit_v1";
  int version_major = 1;
  int version_minor = 0;
  std::string new_name;
  bool save_source_files = false;

  // Derived sizes.
  int input_size() const { return input_block_size * layer_shapes.at(0); }
  int hidden_size() const { return hidden_block_size * hidden_block_size; }
  int layer_count() const { return static_cast<int>(layer_shapes.size()); }

  // Canonical JSON with every key of spec_keys() (numbers as numbers, booleans as true/false, enums as
  // their names, `preset` included; `source` is not a key). parse_spec(to_json(), source) gives back an
  // equal spec.
  nlohmann::json to_json() const;

  bool operator==(const ModelSpec&) const = default;  // every field, `source` included
};

// The defaults a preset gives to every key not in the file (kPaper: the initialisers above; kReference:
// the reference's option defaults of §8.4 plus every QUIRK on). `source` is "<memory>", `name` empty.
ModelSpec preset_defaults(Preset p);
// Every key a spec file may contain ("name", "description", "preset", then the fields above in this
// order); to_json() has exactly these keys. docs/model-spec.md documents each one.
const std::vector<std::string>& spec_keys();

// Parses a spec from JSON text. `source` names the file in messages.
// Accepts every key of §8.4 and every option of this struct, values as JSON numbers/bools/arrays or as
// the reference's strings ("0.0002", ["16","8"], "1").
// Throws SpecError: malformed JSON (with line and column), unknown key (with "did you mean"), wrong
// type, impossible value (names the key, the value and the fix); UnsupportedError for an option that is
// accepted but not implemented (e.g. use_global_backprop=1).
// Preset choice: the "preset" key; without it "reference" if the file has `ex_module` or `version_major`
// (the reference's own files), else "paper". Keys given in the file override the preset's defaults.
// Derived keys, unless given: paper: activation = polynomial ? poly : logistic and readout_backprop =
// backpropagate_readout_error (and the other way round when only the derived key is given);
// reference: activation = poly (QUIRK §2.4), readout_backprop = false (QUIRK §2.8).
ModelSpec parse_spec(const std::string& json_text, const std::string& source = "<memory>");
ModelSpec parse_spec(const nlohmann::json& j, const std::string& source = "<memory>");
// Text overload for literals (a const char* would otherwise be ambiguous between the two above).
ModelSpec parse_spec(const char* json_text, const std::string& source = "<memory>");
// Reads and parses a file. Throws SpecError naming the path if it cannot be read.
ModelSpec load_spec(const std::string& path);
// Checks every value and cross-field constraint; throws SpecError (message starts with spec.source and
// names the key, the value and the fix), UnsupportedError for use_global_backprop, readout_depth > 1 and
// feed_context_in_complex_layer. parse_spec() calls it. layer_shapes may stay the same size going up
// (the reference's very_deep has 8, 8 and 4, 4, 4) but never grow.
void validate(const ModelSpec& spec);

const char* to_string(Preset p);
const char* to_string(Activation a);
const char* to_string(ReadoutMode m);
const char* to_string(ScheduleForm f);
const char* to_string(ErrorSign s);
const char* to_string(BoxContour b);
const char* to_string(UnitType u);
const char* to_string(PerturbMode p);

}  // namespace pvm
