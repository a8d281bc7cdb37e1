// ModelSpec validation: every value and cross-field constraint, with a message that names the file, the
// key, the value and the fix. Code downstream relies on a validated spec without re-checking.
#include <fmt/format.h>
#include <fmt/ranges.h>

#include <cmath>
#include <string>

#include "pvm/errors.h"
#include "pvm/spec.h"

namespace pvm {

namespace {

template <class... Args>
[[noreturn]] void fail(const ModelSpec& s, fmt::format_string<Args...> f, Args&&... args) {
  throw SpecError(s.source + ": " + fmt::format(f, std::forward<Args>(args)...));
}

template <class... Args>
[[noreturn]] void unsupported(const ModelSpec& s, fmt::format_string<Args...> f, Args&&... args) {
  throw UnsupportedError(s.source + ": " + fmt::format(f, std::forward<Args>(args)...));
}

void check_rate(const ModelSpec& s, const char* key, double v) {
  if (!std::isfinite(v) || v < 0) fail(s, "{} = {} — a learning rate must be a finite number >= 0", key, v);
}

void check_step(const ModelSpec& s, const char* key, int64_t v) {
  if (v < 0) fail(s, "{} = {} — a step count must be >= 0", key, v);
}

void check_unit_interval(const ModelSpec& s, const char* key, double v) {
  if (!(v >= 0.0 && v <= 1.0)) fail(s, "{} = {} — a readout teaching value must lie in [0, 1]", key, v);
}

// Upper bounds that keep every size computed from a spec inside an int (a grid, tile, hidden or readout
// side; an image or heatmap side): far beyond any model a machine could hold, far below overflow.
constexpr int kMaxSide = 1024;
constexpr int64_t kMaxImageSide = 16384;

// Number of cells of a b×b block kept by the fan-in radius test (§1.3).
int fan_in_cells(int b, double radius) {
  int n = 0;
  const double c = (b - 1) / 2.0;
  for (int xx = 0; xx < b; ++xx) {
    for (int yy = 0; yy < b; ++yy) {
      if ((xx - c) * (xx - c) + (yy - c) * (yy - c) <= radius * radius) ++n;
    }
  }
  return n;
}

}  // namespace

void validate(const ModelSpec& s) {
  // --- options accepted but not implemented ---
  if (s.readout_depth < 1) {
    fail(s, "readout_depth = {} — the readout needs at least 1 channel; use 1", s.readout_depth);
  }
  if (s.readout_depth > 1) {
    unsupported(s, "readout_depth = {}: readout_depth > 1 is not supported yet — use readout_depth 1",
                s.readout_depth);
  }
  if (s.use_global_backprop) {
    unsupported(s, "use_global_backprop = 1 is not supported yet — set use_global_backprop to 0");
  }
  if (s.feed_context_in_complex_layer) {
    unsupported(s, "feed_context_in_complex_layer = 1 is not supported yet — set feed_context_in_complex_layer to 0");
  }
  // (Network checks these too; here so that `pvm info`, `pvm train` and experiments agree.)
  if (s.predict_two_steps && s.autoencoder)
    unsupported(s, "predict_two_steps together with autoencoder is not supported — choose one");
  if (s.readout_backprop && (s.predict_two_steps || s.unit_type == UnitType::kComplex))
    unsupported(s,
                "readout-error backprop (readout_backprop / backpropagate_readout_error) is only supported for simple "
                "units predicting one step — set backpropagate_readout_error to 0 (the paper preset turns it on)");

  // --- geometry ---
  const auto& ls = s.layer_shapes;
  const int layers = static_cast<int>(ls.size());
  if (ls.empty()) fail(s, "layer_shapes is empty — give the grid side of each layer, e.g. [16, 8, 4, 3, 2, 1]");
  for (int l = 0; l < layers; ++l) {
    if (ls[l] < 1) fail(s, "layer_shapes[{}] = {} — every layer needs a grid side of at least 1", l, ls[l]);
    if (ls[l] > kMaxSide)
      fail(s, "layer_shapes[{}] = {} — a layer grid side can be at most {} units (the paper's largest is 16)", l,
           ls[l], kMaxSide);
  }
  for (int l = 0; l + 1 < layers; ++l) {
    if (ls[l + 1] > ls[l]) {
      fail(s,
           "layer_shapes = [{}]: layer {} ({}x{}) is larger than layer {} ({}x{}) — the layer grid must shrink "
           "(or keep its size) going up; list the sides in decreasing order",
           fmt::join(ls, ", "), l + 1, ls[l + 1], ls[l + 1], l, ls[l], ls[l]);
    }
  }
  if (static_cast<int>(s.readout_block_size.size()) != layers) {
    fail(s,
         "readout_block_size = [{}] has {} entries but layer_shapes has {} layers — the readout sizes must match "
         "the layer count: give one readout patch side per layer",
         fmt::join(s.readout_block_size, ", "), s.readout_block_size.size(), layers);
  }
  if (static_cast<int>(s.enable_readout.size()) != layers) {
    fail(s,
         "enable_readout = [{}] has {} entries but layer_shapes has {} layers — give one 0/1 flag per layer",
         fmt::join(s.enable_readout, ", "), s.enable_readout.size(), layers);
  }
  for (int l = 0; l < layers; ++l) {
    if (s.enable_readout[l] != 0 && s.enable_readout[l] != 1) {
      fail(s, "enable_readout[{}] = {} — each flag must be 0 or 1", l, s.enable_readout[l]);
    }
    if (s.readout_block_size[l] < 0 || (s.enable_readout[l] == 1 && s.readout_block_size[l] < 1)) {
      fail(s,
           "readout_block_size[{}] = {} — a layer with its readout enabled needs a patch side of at least 1 (or set "
           "enable_readout[{}] to 0)",
           l, s.readout_block_size[l], l);
    }
    if (s.readout_block_size[l] > kMaxSide) {
      fail(s, "readout_block_size[{}] = {} — a readout patch side can be at most {} (the paper's largest is 16)", l,
           s.readout_block_size[l], kMaxSide);
    }
    const int64_t heatmap = int64_t{ls[l]} * s.readout_block_size[l];
    if (s.enable_readout[l] == 1 && heatmap > kMaxImageSide) {
      fail(s,
           "readout_block_size[{}] = {} on the {}x{} layer {} gives a {}x{} heatmap — at most {}x{}; use a smaller "
           "patch",
           l, s.readout_block_size[l], ls[l], ls[l], l, heatmap, heatmap, kMaxImageSide, kMaxImageSide);
    }
  }
  if (s.input_block_size < 1) {
    fail(s, "input_block_size = {} — the tile side must be at least 1 pixel", s.input_block_size);
  }
  if (s.input_block_size > kMaxSide) {
    fail(s, "input_block_size = {} — the tile side can be at most {} pixels (the paper uses 5 and 6)",
         s.input_block_size, kMaxSide);
  }
  const int64_t image_side = int64_t{ls[0]} * s.input_block_size;
  if (image_side > kMaxImageSide) {
    fail(s,
         "input_block_size = {} on the {}x{} layer 0 makes a {}x{} pixel input — at most {}x{}; use a smaller tile "
         "or layer 0",
         s.input_block_size, ls[0], ls[0], image_side, image_side, kMaxImageSide, kMaxImageSide);
  }
  if (s.input_channels != 1 && s.input_channels != 3) {
    fail(s, "input_channels = {} — use 3 (colour) or 1 (grey)", s.input_channels);
  }
  if (s.hidden_block_size < 1) {
    fail(s, "hidden_block_size = {} — the hidden side must be at least 1", s.hidden_block_size);
  }
  // In 64 bits: the squares of sides this large do not fit an int.
  const int64_t signal0 = int64_t{s.input_block_size} * s.input_block_size * s.input_channels;
  const int64_t hidden = int64_t{s.hidden_block_size} * s.hidden_block_size;
  if (hidden > signal0) {
    int64_t max_side = static_cast<int64_t>(std::sqrt(static_cast<double>(signal0)));
    while ((max_side + 1) * (max_side + 1) <= signal0) ++max_side;
    while (max_side * max_side > signal0) --max_side;
    fail(s,
         "hidden_block_size = {} gives a hidden size of {} values, larger than the layer-0 signal of {} values "
         "(input_block_size {}^2 x {} channels) — a hidden size larger than the signal cannot compress it; use "
         "hidden_block_size <= {} or a larger input_block_size",
         s.hidden_block_size, hidden, signal0, s.input_block_size, s.input_channels, max_side);
  }
  if (!std::isfinite(s.lateral_radius) || s.lateral_radius < 0) {
    fail(s, "lateral_radius = {} — the lateral radius must be a finite number >= 0 (1 = four neighbours)",
         s.lateral_radius);
  }
  if (s.fan_in_square_size < 1) {
    fail(s, "fan_in_square_size = {} — the fan-in block side must be at least 1", s.fan_in_square_size);
  }
  if (s.fan_in_square_size > kMaxSide) {
    fail(s, "fan_in_square_size = {} — the fan-in block side can be at most {} (2 in every paper model)",
         s.fan_in_square_size, kMaxSide);
  }
  if (layers >= 2 && s.fan_in_square_size > ls[layers - 2]) {
    fail(s,
         "fan_in_square_size = {} is larger than the smallest lower grid (layer {}, {}x{}) — use fan_in_square_size "
         "<= {}",
         s.fan_in_square_size, layers - 2, ls[layers - 2], ls[layers - 2], ls[layers - 2]);
  }
  if (!std::isfinite(s.fan_in_radius) || s.fan_in_radius <= 0) {
    fail(s, "fan_in_radius = {} — the fan-in radius must be a finite number > 0", s.fan_in_radius);
  }
  if (fan_in_cells(s.fan_in_square_size, s.fan_in_radius) == 0) {
    fail(s,
         "fan_in_radius = {} keeps no cell of a {}x{} fan-in block, so upper units would get no signal — use "
         "fan_in_radius >= 0.71 (the reference uses 2)",
         s.fan_in_radius, s.fan_in_square_size, s.fan_in_square_size);
  }
  if (s.send_context_two_layers_back && layers >= 3 && 2 * s.fan_in_square_size > ls[layers - 3]) {
    fail(s,
         "send_context_two_layers_back = 1 needs blocks of 2 x fan_in_square_size = {} but layer {} is only {}x{} — "
         "reduce fan_in_square_size or set send_context_two_layers_back to 0",
         2 * s.fan_in_square_size, layers - 3, ls[layers - 3], ls[layers - 3]);
  }

  // --- unit ---
  if (!(s.tau >= 0.0 && s.tau < 1.0)) {
    fail(s, "tau = {} — the integral constant must lie in [0, 1), e.g. 0.98", s.tau);
  }
  if (!(s.momentum >= 0.0 && s.momentum < 1.0)) {
    fail(s, "momentum = {} — the momentum must lie in [0, 1), e.g. 0.5", s.momentum);
  }
  const Activation from_polynomial = s.polynomial ? Activation::kPoly : Activation::kLogistic;
  if (s.preset == Preset::kPaper && s.activation != from_polynomial) {
    fail(s,
         "polynomial = {:d} but activation = '{}' — in the paper preset activation follows polynomial (1 -> poly, "
         "0 -> logistic); give only one of the two keys or make them agree",
         s.polynomial, to_string(s.activation));
  }
  if (s.preset == Preset::kReference && s.polynomial && s.activation == Activation::kLogistic) {
    fail(s,
         "polynomial = 1 but activation = 'logistic' — polynomial = 1 means the rational sigmoid in the reference "
         "code too; set polynomial to 0 to use the logistic sigmoid");
  }
  if (s.preset == Preset::kPaper && s.readout_backprop != s.backpropagate_readout_error) {
    fail(s,
         "backpropagate_readout_error = {:d} but readout_backprop = {:d} — in the paper preset readout_backprop "
         "follows backpropagate_readout_error; give only one of the two keys or make them agree",
         s.backpropagate_readout_error, s.readout_backprop);
  }

  // --- schedule and readout ---
  check_rate(s, "initial_learning_rate", s.initial_learning_rate);
  check_rate(s, "intermediate_learning_rate", s.intermediate_learning_rate);
  check_rate(s, "final_learning_rate", s.final_learning_rate);
  check_rate(s, "supervised_rate", s.supervised_rate);
  check_step(s, "delay_each_layer_learning", s.delay_each_layer_learning);
  check_step(s, "delay_final_learning_rate", s.delay_final_learning_rate);
  check_step(s, "final_learning_rate_at", s.final_learning_rate_at);
  check_step(s, "enable_lateral_at", s.enable_lateral_at);
  check_step(s, "enable_feedback_at", s.enable_feedback_at);
  check_step(s, "steps", s.steps);
  check_unit_interval(s, "readout_target_value", s.readout_target_value);
  check_unit_interval(s, "readout_background", s.readout_background);
  check_unit_interval(s, "readout_absent_value", s.readout_absent_value);

  // --- tracker and benchmark ---
  if (s.settle_steps < 1) {
    fail(s, "settle_steps = {} — run at least 1 step per frame (the paper uses 4)", s.settle_steps);
  }
  if (!(s.center_tracker_size > 0.0 && s.center_tracker_size <= 1.0)) {
    fail(s, "center_tracker_size = {} — the centre box is a fraction of the image in (0, 1], e.g. 0.1",
         s.center_tracker_size);
  }

  // --- reference bookkeeping ---
  if (s.version_major != 0 && s.version_major != 1) {
    fail(s, "version_major = {} — pvm reads version 1 model files (0 is the reference's option default); use 1",
         s.version_major);
  }
  if (s.version_minor < 0) fail(s, "version_minor = {} — use 0", s.version_minor);
}

}  // namespace pvm
