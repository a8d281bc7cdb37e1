// ModelSpec parsing: JSON text -> typed spec, with presets, the reference's string values and messages
// that say what to fix (PVM_SPEC.md §8.4, §11, §12; docs/model-spec.md).
#include "pvm/spec.h"
#include "pvm/json_limits.h"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <charconv>
#include <climits>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <sstream>
#include <string_view>
#include <type_traits>
#include <utility>
#include <variant>

#include "pvm/errors.h"

namespace pvm {

using json = nlohmann::json;

namespace {

// ---------------------------------------------------------------------------------------------------
// Enum names (the strings used in spec files).

template <class E>
struct EnumNames;

#define PVM_ENUM_NAMES(E, ...)                                                  \
  template <>                                                                   \
  struct EnumNames<E> {                                                         \
    static constexpr std::array values = std::to_array<std::pair<E, const char*>>({__VA_ARGS__}); \
  };

PVM_ENUM_NAMES(Preset, {Preset::kPaper, "paper"}, {Preset::kReference, "reference"})
PVM_ENUM_NAMES(Activation, {Activation::kPoly, "poly"}, {Activation::kLogistic, "logistic"})
PVM_ENUM_NAMES(ReadoutMode, {ReadoutMode::kMlp, "mlp"}, {ReadoutMode::kSingleLayer, "single_layer"})
PVM_ENUM_NAMES(ScheduleForm, {ScheduleForm::kReference, "reference"}, {ScheduleForm::kPaper, "paper"})
PVM_ENUM_NAMES(ErrorSign, {ErrorSign::kActualMinusPredicted, "actual_minus_predicted"},
               {ErrorSign::kPredictedMinusActual, "predicted_minus_actual"})
PVM_ENUM_NAMES(BoxContour, {BoxContour::kFirst, "first"}, {BoxContour::kLargest, "largest"})
PVM_ENUM_NAMES(UnitType, {UnitType::kSimple, "simple"}, {UnitType::kComplex, "complex"})
PVM_ENUM_NAMES(PerturbMode, {PerturbMode::kPaper, "paper"}, {PerturbMode::kReference, "reference"})
#undef PVM_ENUM_NAMES

template <class E>
const char* enum_name(E e) {
  for (const auto& [v, n] : EnumNames<E>::values) {
    if (v == e) return n;
  }
  return "?";
}

// ---------------------------------------------------------------------------------------------------
// The key table: one row per key, in documentation order (spec_keys()).

using Member = std::variant<std::string ModelSpec::*, int ModelSpec::*, int64_t ModelSpec::*, double ModelSpec::*,
                            bool ModelSpec::*, std::vector<int> ModelSpec::*, Preset ModelSpec::*,
                            Activation ModelSpec::*, ReadoutMode ModelSpec::*, ScheduleForm ModelSpec::*,
                            ErrorSign ModelSpec::*, BoxContour ModelSpec::*, UnitType ModelSpec::*,
                            PerturbMode ModelSpec::*>;

struct KeyInfo {
  const char* key;
  Member member;
};

#define PVM_KEY(field) KeyInfo{#field, &ModelSpec::field}
const std::vector<KeyInfo>& key_table() {
  static const std::vector<KeyInfo> table = {
      PVM_KEY(name), PVM_KEY(description), PVM_KEY(preset),
      // geometry
      PVM_KEY(input_block_size), PVM_KEY(input_channels), PVM_KEY(hidden_block_size), PVM_KEY(layer_shapes),
      PVM_KEY(readout_block_size), PVM_KEY(enable_readout), PVM_KEY(readout_depth), PVM_KEY(lateral_radius),
      PVM_KEY(context_exclude_self), PVM_KEY(fan_in_square_size), PVM_KEY(fan_in_radius),
      PVM_KEY(last_layer_context_to_all), PVM_KEY(send_context_two_layers_back),
      // unit
      PVM_KEY(use_derivative), PVM_KEY(use_integral), PVM_KEY(use_error), PVM_KEY(use_t_minus_2_block),
      PVM_KEY(predict_two_steps), PVM_KEY(use_global_backprop), PVM_KEY(tau), PVM_KEY(momentum),
      PVM_KEY(polynomial), PVM_KEY(activation), PVM_KEY(unit_type), PVM_KEY(feed_context_in_complex_layer),
      PVM_KEY(autoencoder), PVM_KEY(normalize_output), PVM_KEY(bias_free), PVM_KEY(bias_free_readout),
      PVM_KEY(readout_mode), PVM_KEY(backpropagate_readout_error), PVM_KEY(readout_backprop),
      PVM_KEY(error_feature_sign),
      // schedule
      PVM_KEY(schedule), PVM_KEY(initial_learning_rate), PVM_KEY(intermediate_learning_rate),
      PVM_KEY(final_learning_rate), PVM_KEY(delay_each_layer_learning), PVM_KEY(delay_final_learning_rate),
      PVM_KEY(final_learning_rate_at), PVM_KEY(enable_lateral_at), PVM_KEY(enable_feedback_at),
      PVM_KEY(disable_lateral), PVM_KEY(disable_feedback),
      // supervised readout
      PVM_KEY(supervised), PVM_KEY(supervised_rate), PVM_KEY(readout_target_value), PVM_KEY(readout_background),
      PVM_KEY(readout_absent_value),
      // tracker and benchmark
      PVM_KEY(bbox_contour), PVM_KEY(settle_steps), PVM_KEY(center_tracker_size), PVM_KEY(perturbed_gt),
      // QUIRKs
      PVM_KEY(compat_lateral_index_bug), PVM_KEY(compat_top_duplicate), PVM_KEY(compat_uint8_wrap),
      PVM_KEY(compat_first_frame_duplicate), PVM_KEY(compat_supervised_reset),
      // reference bookkeeping
      PVM_KEY(dataset), PVM_KEY(steps), PVM_KEY(reverse), PVM_KEY(stereo), PVM_KEY(only_one_channel),
      PVM_KEY(model_type), PVM_KEY(ex_module), PVM_KEY(version_major), PVM_KEY(version_minor), PVM_KEY(new_name),
      PVM_KEY(save_source_files),
  };
  return table;
}
#undef PVM_KEY

const KeyInfo* find_key(const std::string& key) {
  for (const auto& k : key_table()) {
    if (key == k.key) return &k;
  }
  return nullptr;
}

// ---------------------------------------------------------------------------------------------------
// Helpers for messages.

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<size_t> prev(b.size() + 1), cur(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) prev[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    cur[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t subst = prev[j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1);
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, subst});
    }
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

// The closest candidate, if it is close enough to be a likely typo.
std::optional<std::string> closest(const std::string& word, const std::vector<std::string>& candidates) {
  const std::string w = lower(word);
  size_t best = SIZE_MAX;
  std::string best_name;
  for (const auto& c : candidates) {
    const size_t d = edit_distance(w, lower(c));
    if (d < best) {
      best = d;
      best_name = c;
    }
  }
  const size_t allowed = std::clamp<size_t>(w.size() / 3, 1, 3);
  if (best <= allowed) return best_name;
  return std::nullopt;
}

// A JSON value as it should appear in a message (shortened when long).
std::string show(const json& v) {
  std::string s = v.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  if (s.size() > 60) s = s.substr(0, 57) + "...";
  return s;
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front()))) s.remove_prefix(1);
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.remove_suffix(1);
  return s;
}

// ---------------------------------------------------------------------------------------------------
// Value readers. Each accepts the JSON form and the reference's string form of its type.

struct Ctx {
  const std::string& source;
  std::string key;  // "layer_shapes" or "layer_shapes[2]" for list elements
};

[[noreturn]] void wrong_type(const Ctx& c, const json& v, const std::string& expected) {
  throw SpecError(fmt::format("{}: wrong type for key '{}': got {}, expected {}", c.source, c.key, show(v), expected));
}

std::optional<double> text_to_double(std::string_view s) {
  s = trim(s);
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty()) return std::nullopt;
  double d = 0;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), d);
  if (r.ec != std::errc() || r.ptr != s.data() + s.size()) return std::nullopt;
  return d;
}

// An integral value from a JSON number or numeric string; nullopt if it is not integral or out of range.
std::optional<int64_t> to_int64(const json& v) {
  if (v.is_number_integer()) {
    if (v.is_number_unsigned() && v.get<uint64_t>() > static_cast<uint64_t>(INT64_MAX)) return std::nullopt;
    return v.get<int64_t>();
  }
  double d = 0;
  if (v.is_number_float()) {
    d = v.get<double>();
  } else if (v.is_string()) {
    std::string_view s = trim(v.get_ref<const std::string&>());
    if (!s.empty() && s.front() == '+') s.remove_prefix(1);
    int64_t i = 0;
    const auto r = std::from_chars(s.data(), s.data() + s.size(), i);
    if (!s.empty() && r.ec == std::errc() && r.ptr == s.data() + s.size()) return i;
    const auto t = text_to_double(s);
    if (!t) return std::nullopt;
    d = *t;
  } else {
    return std::nullopt;
  }
  if (!std::isfinite(d) || std::floor(d) != d || std::fabs(d) >= 9.2e18) return std::nullopt;
  return static_cast<int64_t>(d);
}

constexpr const char* kIntExpected = "an integer (e.g. 5 or \"5\")";

int64_t read_int64(const Ctx& c, const json& v) {
  const auto i = to_int64(v);
  if (!i) wrong_type(c, v, kIntExpected);
  return *i;
}

int read_int(const Ctx& c, const json& v) {
  const int64_t i = read_int64(c, v);
  if (i < INT_MIN || i > INT_MAX) {
    throw SpecError(fmt::format("{}: key '{}' = {} is out of range — use a value between {} and {}", c.source,
                                c.key, show(v), INT_MIN, INT_MAX));
  }
  return static_cast<int>(i);
}

double read_double(const Ctx& c, const json& v) {
  constexpr const char* expected = "a number (e.g. 0.0002 or \"0.0002\")";
  std::optional<double> d;
  if (v.is_number()) {
    d = v.get<double>();
  } else if (v.is_string()) {
    d = text_to_double(v.get_ref<const std::string&>());
  }
  if (!d) wrong_type(c, v, expected);
  if (!std::isfinite(*d)) wrong_type(c, v, std::string("a finite number: ") + expected);
  return *d;
}

bool read_bool(const Ctx& c, const json& v) {
  constexpr const char* expected = "a boolean (true/false, 0/1, \"0\"/\"1\" or \"true\"/\"false\")";
  if (v.is_boolean()) return v.get<bool>();
  if (v.is_number()) {
    const double d = v.get<double>();
    if (d == 0.0) return false;
    if (d == 1.0) return true;
  } else if (v.is_string()) {
    const std::string s = lower(std::string(trim(v.get_ref<const std::string&>())));
    if (s == "0" || s == "false") return false;
    if (s == "1" || s == "true") return true;
  }
  wrong_type(c, v, expected);
}

std::string read_string(const Ctx& c, const json& v) {
  if (!v.is_string()) wrong_type(c, v, "a string (e.g. \"green_ball\")");
  return v.get<std::string>();
}

std::vector<int> read_int_list(const Ctx& c, const json& v) {
  constexpr const char* expected = "a list of integers (e.g. [16, 8], [\"16\", \"8\"] or \"[16, 8]\")";
  const json* arr = &v;
  json parsed;
  if (v.is_string()) {
    // The reference sometimes writes a list as one string: "[16, 8, 4]".
    const std::string_view s = trim(v.get_ref<const std::string&>());
    if (s.empty() || s.front() != '[') wrong_type(c, v, expected);
    parsed = json::parse(s.begin(), s.end(), nullptr, /*allow_exceptions=*/false);
    if (!parsed.is_array()) wrong_type(c, v, expected);
    arr = &parsed;
  }
  if (!arr->is_array()) wrong_type(c, v, expected);
  std::vector<int> out;
  for (size_t i = 0; i < arr->size(); ++i) {
    const Ctx ec{c.source, fmt::format("{}[{}]", c.key, i)};
    const json& e = (*arr)[i];
    if (!to_int64(e)) wrong_type(ec, e, kIntExpected);
    out.push_back(read_int(ec, e));
  }
  return out;
}

template <class E>
E read_enum(const Ctx& c, const json& v) {
  std::vector<std::string> names;
  for (const auto& [e, n] : EnumNames<E>::values) names.emplace_back(n);
  std::string list;
  for (const auto& n : names) list += (list.empty() ? "'" : ", '") + n + "'";
  if (!v.is_string()) wrong_type(c, v, "one of " + list);
  const std::string s = lower(std::string(trim(v.get_ref<const std::string&>())));
  for (const auto& [e, n] : EnumNames<E>::values) {
    if (s == n) return e;
  }
  std::string msg = fmt::format("{}: key '{}' = {} is not one of {}", c.source, c.key, show(v), list);
  if (auto near = closest(s, names)) msg += fmt::format(" — did you mean '{}'?", *near);
  throw SpecError(msg);
}

void read_value(ModelSpec& spec, const KeyInfo& k, const json& v, const std::string& source) {
  const Ctx c{source, k.key};
  std::visit(
      [&](auto member) {
        using T = std::remove_reference_t<decltype(spec.*member)>;
        if constexpr (std::is_same_v<T, std::string>) {
          spec.*member = read_string(c, v);
        } else if constexpr (std::is_same_v<T, int>) {
          spec.*member = read_int(c, v);
        } else if constexpr (std::is_same_v<T, int64_t>) {
          spec.*member = read_int64(c, v);
        } else if constexpr (std::is_same_v<T, double>) {
          spec.*member = read_double(c, v);
        } else if constexpr (std::is_same_v<T, bool>) {
          spec.*member = read_bool(c, v);
        } else if constexpr (std::is_same_v<T, std::vector<int>>) {
          spec.*member = read_int_list(c, v);
        } else {
          spec.*member = read_enum<T>(c, v);
        }
      },
      k.member);
}

json write_value(const ModelSpec& spec, const KeyInfo& k) {
  return std::visit(
      [&](auto member) -> json {
        using T = std::remove_reference_t<decltype(spec.*member)>;
        if constexpr (std::is_enum_v<T>) {
          return enum_name(spec.*member);
        } else {
          return spec.*member;
        }
      },
      k.member);
}

[[noreturn]] void unknown_key(const std::string& key, const std::string& source) {
  std::string msg = fmt::format("unknown key '{}' in {}", key, source);
  if (auto near = closest(key, spec_keys())) {
    msg += fmt::format(" — did you mean '{}'?", *near);
  } else {
    msg += " — the accepted keys are listed in docs/model-spec.md";
  }
  throw SpecError(msg);
}

std::string stem_of(const std::string& source) {
  if (source.empty() || source.front() == '<') return "unnamed";
  return std::filesystem::path(source).stem().string();
}

}  // namespace

// -----------------------------------------------------------------------------------------------------

const char* to_string(Preset p) { return enum_name(p); }
const char* to_string(Activation a) { return enum_name(a); }
const char* to_string(ReadoutMode m) { return enum_name(m); }
const char* to_string(ScheduleForm f) { return enum_name(f); }
const char* to_string(ErrorSign s) { return enum_name(s); }
const char* to_string(BoxContour b) { return enum_name(b); }
const char* to_string(UnitType u) { return enum_name(u); }
const char* to_string(PerturbMode p) { return enum_name(p); }

const std::vector<std::string>& spec_keys() {
  static const std::vector<std::string> keys = [] {
    std::vector<std::string> k;
    for (const auto& info : key_table()) k.emplace_back(info.key);
    return k;
  }();
  return keys;
}

ModelSpec preset_defaults(Preset p) {
  ModelSpec s;  // the paper preset is the struct's initialisers
  if (p == Preset::kPaper) return s;
  s.preset = Preset::kReference;
  // §8.4 `option_default` column (PVM_options.py).
  s.initial_learning_rate = 0.0003;
  s.final_learning_rate = 0.0001;
  s.delay_each_layer_learning = 100000;
  s.delay_final_learning_rate = 100000;
  s.enable_lateral_at = 900000;
  s.enable_feedback_at = 900000;
  s.disable_lateral = false;
  s.disable_feedback = false;
  s.input_block_size = 5;
  s.input_channels = 3;
  s.hidden_block_size = 5;
  s.layer_shapes = {4, 3, 2, 1};
  s.readout_block_size = {1, 1, 2, 4};
  s.enable_readout = {1, 1, 1, 1};
  s.readout_depth = 1;
  s.lateral_radius = 1.5;
  s.context_exclude_self = false;
  s.fan_in_square_size = 2;
  s.fan_in_radius = 2.0;
  s.last_layer_context_to_all = true;
  s.send_context_two_layers_back = false;
  s.use_derivative = s.use_integral = s.use_error = true;
  s.use_t_minus_2_block = s.predict_two_steps = s.use_global_backprop = false;
  s.tau = 0.98;
  s.momentum = 0.5;
  s.polynomial = false;
  s.unit_type = UnitType::kSimple;
  s.feed_context_in_complex_layer = s.autoencoder = s.normalize_output = false;
  s.backpropagate_readout_error = false;
  s.bias_free = s.bias_free_readout = false;
  s.supervised = false;
  s.supervised_rate = 0.0002;
  s.dataset = "short";
  s.steps = 100000000;
  s.reverse = s.stereo = s.only_one_channel = false;
  s.model_type = "small";
  s.ex_module = "PVM_models.PVM_unit_v1";
  s.version_major = 0;
  s.version_minor = 0;
  s.new_name = "";
  s.save_source_files = false;
  // Behaviour of the reference code (§11), QUIRKs included.
  s.activation = Activation::kPoly;  // QUIRK §2.4: key presence turns poly on
  s.readout_mode = ReadoutMode::kMlp;
  s.readout_backprop = false;  // QUIRK §2.8
  s.error_feature_sign = ErrorSign::kActualMinusPredicted;
  s.schedule = ScheduleForm::kReference;
  s.readout_target_value = 1.0;
  s.readout_background = 0.4;
  s.readout_absent_value = 0.4;
  s.bbox_contour = BoxContour::kFirst;
  s.settle_steps = 1;
  s.center_tracker_size = 0.2;
  s.perturbed_gt = PerturbMode::kReference;
  s.compat_lateral_index_bug = true;
  s.compat_top_duplicate = true;
  s.compat_uint8_wrap = true;
  s.compat_first_frame_duplicate = true;
  s.compat_supervised_reset = true;
  return s;
}

json ModelSpec::to_json() const {
  json j = json::object();
  for (const auto& k : key_table()) j[k.key] = write_value(*this, k);
  return j;
}

ModelSpec parse_spec(const json& j, const std::string& source) {
  if (!j.is_object()) {
    throw SpecError(fmt::format("{}: the top level must be a JSON object {{\"key\": value, ...}}, got {} — wrap the "
                                "keys in {{ }}",
                                source, j.type_name()));
  }
  // The reference also accepts its internal name of bias_free_readout (§8.3); read it as that key.
  constexpr const char* kAlias = "bias_free_additional";
  if (j.contains(kAlias)) {
    if (j.contains("bias_free_readout")) {
      throw SpecError(fmt::format("{}: both 'bias_free_readout' and its reference alias '{}' are given — keep only "
                                  "'bias_free_readout'",
                                  source, kAlias));
    }
    json renamed = j;
    renamed["bias_free_readout"] = renamed[kAlias];
    renamed.erase(kAlias);
    return parse_spec(renamed, source);
  }
  for (const auto& [key, value] : j.items()) {
    if (!find_key(key)) unknown_key(key, source);
  }
  const auto given = [&](const char* key) { return j.contains(key); };

  Preset preset = Preset::kPaper;
  if (given("preset")) {
    preset = read_enum<Preset>(Ctx{source, "preset"}, j.at("preset"));
  } else if (given("ex_module") || given("version_major")) {
    preset = Preset::kReference;
  }
  ModelSpec spec = preset_defaults(preset);
  for (const auto& k : key_table()) {
    if (given(k.key)) read_value(spec, k, j.at(k.key), source);
  }

  // Derived keys (docs/model-spec.md "Derived keys").
  if (preset == Preset::kPaper) {
    if (given("activation") && !given("polynomial")) spec.polynomial = spec.activation == Activation::kPoly;
    if (!given("activation")) spec.activation = spec.polynomial ? Activation::kPoly : Activation::kLogistic;
    if (given("readout_backprop") && !given("backpropagate_readout_error")) {
      spec.backpropagate_readout_error = spec.readout_backprop;
    }
    if (!given("readout_backprop")) spec.readout_backprop = spec.backpropagate_readout_error;
  } else {
    if (!given("activation")) spec.activation = Activation::kPoly;
    if (!given("readout_backprop")) spec.readout_backprop = false;
  }
  if (!given("name")) spec.name = stem_of(source);
  spec.source = source;
  validate(spec);
  return spec;
}

ModelSpec parse_spec(const std::string& json_text, const std::string& source) {
  std::string duplicate;
  std::set<std::string> top_keys;
  // Depth-1 key events are exactly the keys of a top-level object.
  const json::parser_callback_t on_event = [&](int depth, json::parse_event_t event, json& parsed) {
    check_json_depth(depth, event);
    if (event == json::parse_event_t::key && depth == 1 && duplicate.empty() && parsed.is_string()) {
      if (!top_keys.insert(parsed.get<std::string>()).second) duplicate = parsed.get<std::string>();
    }
    return true;
  };
  json j;
  try {
    j = json::parse(json_text, on_event);
  } catch (const json::parse_error& e) {
    // e.byte is the 1-based offset of the last character read, i.e. where parsing failed.
    const size_t at = std::min(e.byte > 0 ? e.byte - 1 : 0, json_text.size());
    const size_t line = 1 + static_cast<size_t>(std::count(json_text.begin(), json_text.begin() + at, '\n'));
    size_t line_start = 0;  // index of the first character of the failing line
    if (at > 0) {
      if (const size_t nl = json_text.find_last_of('\n', at - 1); nl != std::string::npos) line_start = nl + 1;
    }
    const size_t column = at - line_start + 1;
    std::string what = e.what();
    if (const auto p = what.find(": "); p != std::string::npos) what = what.substr(p + 2);
    throw SpecError(fmt::format("{}:{}:{}: malformed JSON: {} — fix the syntax at that point", source, line, column,
                                what));
  } catch (const json::exception& e) {
    // A number out of range (1e400), or nesting too deep: no position to give.
    std::string what = e.what();
    if (const auto p = what.find("] "); p != std::string::npos) what = what.substr(p + 2);
    throw SpecError(fmt::format("{}: malformed JSON: {} — fix that value", source, what));
  }
  if (!duplicate.empty()) {
    throw SpecError(fmt::format("{}: key '{}' appears more than once — keep only one of them", source, duplicate));
  }
  return parse_spec(j, source);
}

ModelSpec parse_spec(const char* json_text, const std::string& source) {
  return parse_spec(std::string(json_text ? json_text : ""), source);
}

ModelSpec load_spec(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    const char* why = std::filesystem::exists(path, ec) ? "is not a regular file" : "does not exist";
    throw SpecError(fmt::format("{}: cannot read the model spec: the file {} — check the path (the model zoo is in "
                                "model_zoo/)",
                                path, why));
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw SpecError(fmt::format("{}: cannot open the model spec file — check its permissions", path));
  std::ostringstream text;
  text << in.rdbuf();
  return parse_spec(text.str(), path);
}

}  // namespace pvm
