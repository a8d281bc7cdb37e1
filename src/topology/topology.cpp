// Topology builder (PVM_SPEC.md §1): which units feed which, in the reference's construction order, and
// every vector and weight-matrix size that follows from it.
#include "pvm/topology.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "pvm/errors.h"

namespace pvm {

namespace {

// Python's int() on a float truncates toward zero; so does the C++ conversion.
int truncate_to_int(double v) { return static_cast<int>(v); }

int64_t mlp_params(const std::vector<int>& layers) {
  int64_t n = 0;
  for (size_t k = 0; k + 1 < layers.size(); ++k) {
    n += static_cast<int64_t>(layers[k] + 1) * layers[k + 1];
  }
  return n;
}

// Weights of every matrix except the first (whose input-side error is never used).
int64_t mlp_params_after_first(const std::vector<int>& layers) {
  int64_t n = 0;
  for (size_t k = 1; k + 1 < layers.size(); ++k) {
    n += static_cast<int64_t>(layers[k] + 1) * layers[k + 1];
  }
  return n;
}

void check_geometry(const ModelSpec& spec) {
  const std::string where = fmt::format("model spec {}", spec.source);
  if (spec.layer_shapes.empty()) {
    throw SpecError(fmt::format("{}: layer_shapes is empty; give at least one layer side, e.g. [16, 8, 4]", where));
  }
  for (size_t l = 0; l < spec.layer_shapes.size(); ++l) {
    if (spec.layer_shapes[l] <= 0) {
      throw SpecError(fmt::format("{}: layer_shapes[{}] = {} must be a positive grid side", where, l,
                                  spec.layer_shapes[l]));
    }
  }
  if (spec.input_block_size <= 0 || spec.input_channels <= 0 || spec.hidden_block_size <= 0) {
    throw SpecError(fmt::format("{}: input_block_size ({}), input_channels ({}) and hidden_block_size ({}) must be "
                                "positive",
                                where, spec.input_block_size, spec.input_channels, spec.hidden_block_size));
  }
  if (spec.fan_in_square_size <= 0) {
    throw SpecError(fmt::format("{}: fan_in_square_size = {} must be positive (2 in every paper config)", where,
                                spec.fan_in_square_size));
  }
  if (spec.readout_block_size.size() < spec.layer_shapes.size() ||
      spec.enable_readout.size() < spec.layer_shapes.size()) {
    throw SpecError(fmt::format("{}: readout_block_size ({} entries) and enable_readout ({} entries) need one entry "
                                "per layer of layer_shapes ({} layers)",
                                where, spec.readout_block_size.size(), spec.enable_readout.size(),
                                spec.layer_shapes.size()));
  }
}

// An upper bound of the connections build_topology would make (lateral and top-to-all context, fan-in
// signal and feedback, two-back context), checked before any is made: a radius or a layer far too large
// would otherwise take hours and all the memory before failing.
constexpr double kMaxConnections = 268435456.0;  // 2^28

void check_connection_count(const ModelSpec& spec) {
  const auto& ls = spec.layer_shapes;
  const size_t L = ls.size();
  const double f = spec.fan_in_square_size;
  double lateral = 0, fan_in = 0, two_back = 0, top = 0;
  for (size_t l = 0; l < L; ++l) {
    const double n = ls[l], units = n * n;
    const double reach = std::min(spec.lateral_radius, n);
    lateral += units * std::min(units, (2 * std::floor(reach) + 1) * (2 * std::floor(reach) + 1));
    if (l >= 1) fan_in += 2 * units * f * f;
    if (l >= 2 && spec.send_context_two_layers_back) two_back += units * 4 * f * f;
  }
  if (spec.last_layer_context_to_all && L >= 2) {
    double below = 0;
    for (size_t l = 0; l + 1 < L; ++l) below += static_cast<double>(ls[l]) * ls[l];
    top = below * ls[L - 1] * ls[L - 1];
  }
  const double total = lateral + fan_in + two_back + top;
  if (total <= kMaxConnections) return;
  std::string cause;
  if (lateral >= std::max({fan_in, two_back, top}))
    cause = fmt::format("lateral_radius = {} on layers of up to {}x{} units", spec.lateral_radius,
                        *std::max_element(ls.begin(), ls.end()), *std::max_element(ls.begin(), ls.end()));
  else if (top >= std::max(fan_in, two_back))
    cause = fmt::format("last_layer_context_to_all with a {}x{} top layer", ls[L - 1], ls[L - 1]);
  else
    cause = fmt::format("fan_in_square_size = {} on layers of up to {}x{} units", spec.fan_in_square_size,
                        *std::max_element(ls.begin() + 1, ls.end()), *std::max_element(ls.begin() + 1, ls.end()));
  throw SpecError(fmt::format("model spec {}: {} would connect its units about {:.3g} times, more than pvm builds "
                              "({:.3g}; no machine could hold such a model) — use a smaller radius, block or layer",
                              spec.source, cause, total, kMaxConnections));
}

// Appends the lateral context of every unit of layer l (§1.4), honouring compat_lateral_index_bug.
void gather_surround(const ModelSpec& spec, Topology& topo, int l) {
  const LayerTopology& layer = topo.layers[l];
  const bool bug = spec.compat_lateral_index_bug && l >= 1;
  for (int i = 0; i < layer.unit_count; ++i) {
    UnitTopology& u = topo.units[layer.first_unit + i];
    for (const auto& [sx, sy] :
         get_surround(u.row, u.col, layer.side, layer.side, spec.lateral_radius, spec.context_exclude_self)) {
      // QUIRK §1.4: the reference forgets the layer's base offset, so the source is a layer-0 unit.
      const int local = sx * layer.side + sy;
      u.context.push_back({bug ? local : layer.first_unit + local, ContextKind::kLateral});
    }
  }
}

// Signal of layer l from layer l-1 along the fan-in, and the feedback context it sends back (§1.3, §1.5).
void connect_forward_and_back(const ModelSpec& spec, Topology& topo, int l) {
  const LayerTopology& lower = topo.layers[l - 1];
  const LayerTopology& upper = topo.layers[l];
  for (int i = 0; i < upper.unit_count; ++i) {
    UnitTopology& dest = topo.units[upper.first_unit + i];
    for (const auto& [sx, sy] : get_fan_in(dest.row, dest.col, lower.side, lower.side, upper.side, upper.side,
                                           spec.fan_in_square_size, spec.fan_in_square_size, spec.fan_in_radius)) {
      const int src = lower.first_unit + sx * lower.side + sy;
      dest.signal_units.push_back(src);
      dest.signal_block_sizes.push_back(topo.hidden_size);
      topo.units[src].context.push_back({dest.id, ContextKind::kFeedback});
    }
  }
}

// §1.7: every unit of layer l sends its output as context to units of l-2 (doubled fan-in block and radius).
void connect_back(const ModelSpec& spec, Topology& topo, int l) {
  const LayerTopology& lower = topo.layers[l - 2];
  const LayerTopology& upper = topo.layers[l];
  const int block = 2 * spec.fan_in_square_size;
  for (int i = 0; i < upper.unit_count; ++i) {
    const UnitTopology& dest = topo.units[upper.first_unit + i];
    for (const auto& [sx, sy] : get_fan_in(dest.row, dest.col, lower.side, lower.side, upper.side, upper.side, block,
                                           block, 2.0 * spec.fan_in_radius)) {
      topo.units[lower.first_unit + sx * lower.side + sy].context.push_back({dest.id, ContextKind::kTwoBack});
    }
  }
}

// §1.6: every unit below the top layer reads every top-layer unit. Without compat_top_duplicate a top unit
// already among the unit's context sources (feedback, or two-back) is not added again (as PVM_cuda does).
void connect_top_to_all(const ModelSpec& spec, Topology& topo) {
  const LayerTopology& top = topo.layers.back();
  for (int id = 0; id < top.first_unit; ++id) {
    UnitTopology& u = topo.units[id];
    for (int t = top.first_unit; t < top.first_unit + top.unit_count; ++t) {
      bool present = false;
      for (const ContextSource& c : u.context) present = present || c.unit == t;
      if (present && !spec.compat_top_duplicate) continue;
      u.context.push_back({t, ContextKind::kTop});
    }
  }
}

constexpr int64_t kMaxUnitInputs = int64_t{1} << 28;

void compute_sizes(const ModelSpec& spec, Topology& topo) {
  const int h = topo.hidden_size;
  const int features = 1 + spec.use_derivative + spec.use_integral + spec.use_error + spec.use_t_minus_2_block;
  for (UnitTopology& u : topo.units) {
    int64_t signal64 = 0;
    for (int s : u.signal_block_sizes) signal64 += s;
    const int64_t context64 = static_cast<int64_t>(u.context.size()) * h;
    const int64_t input64 = features * signal64 + context64;  // outputs: the signal, or twice it
    if (input64 > kMaxUnitInputs || 2 * signal64 > kMaxUnitInputs) {
      throw SpecError(fmt::format(
          "model spec {}: a unit of layer {} would read {} inputs ({} signal values, {} context blocks of {}), more "
          "than pvm builds ({}; its weights alone would take {:.3g} GB) — use a smaller hidden_block_size, "
          "fan_in_square_size or lateral_radius",
          spec.source, u.layer, input64, signal64, u.context.size(), h, kMaxUnitInputs,
          4.0 * static_cast<double>(input64) * h / 1e9));
    }
    u.signal_size = static_cast<int>(signal64);
    u.context_size = static_cast<int>(context64);
    u.features_per_block = features;
    u.input_size = static_cast<int>(input64);
    u.output_size = u.signal_size * (spec.predict_two_steps ? 2 : 1);
    if (spec.unit_type == UnitType::kComplex) {
      u.predictor_layers = {u.input_size, 2 * h, h, u.output_size};
      u.hidden_layer_index = 2;
    } else {
      u.predictor_layers = {u.input_size, h, u.output_size};
      u.hidden_layer_index = 1;
    }
    const int r = spec.enable_readout[u.layer] ? spec.readout_block_size[u.layer] : 0;
    if (r > 0) {
      u.readout_side = r;
      u.readout_row = u.row * r;
      u.readout_col = u.col * r;
      if (spec.readout_mode == ReadoutMode::kMlp) {
        u.readout_layers = {h, 2 * h, r * r};
      } else {
        u.readout_layers = {h, r * r};
      }
    }
  }
}

}  // namespace

const char* to_string(ContextKind k) {
  switch (k) {
    case ContextKind::kLateral: return "lateral";
    case ContextKind::kFeedback: return "feedback";
    case ContextKind::kTwoBack: return "two_back";
    case ContextKind::kTop: return "top";
  }
  return "?";
}

std::vector<GridPos> get_surround(int x, int y, int dim_x, int dim_y, double radius, bool exclude_self) {
  std::vector<GridPos> out;
  // A radius past the grid reaches no more units than the grid's side does (and would overflow an int).
  const int side = std::max(dim_x, dim_y);
  const int reach = radius >= side ? side : truncate_to_int(radius);
  const double r2 = radius * radius;
  for (int dx = -reach; dx <= reach; ++dx) {
    for (int dy = -reach; dy <= reach; ++dy) {
      if (dx * dx + dy * dy > r2) continue;
      const int nx = x + dx;
      const int ny = y + dy;
      if (nx < 0 || nx >= dim_x || ny < 0 || ny >= dim_y) continue;
      if (exclude_self && dx == 0 && dy == 0) continue;
      out.emplace_back(nx, ny);
    }
  }
  return out;
}

std::vector<GridPos> get_fan_in(int x, int y, int lx, int ly, int ux, int uy, int bx, int by, double radius) {
  // The step f is a float division, as in the reference (Python 2 with a float literal in the formula).
  const double fx = ux > 1 ? static_cast<double>((lx - 1) - (bx - 1)) / (ux - 1) : 0.0;
  const double fy = uy > 1 ? static_cast<double>((ly - 1) - (by - 1)) / (uy - 1) : 0.0;
  const double cx = (bx - 1) / 2.0;
  const double cy = (by - 1) / 2.0;
  const double r2 = radius * radius;
  // volatile keeps f*x and the + xx as two roundings, as in Python, instead of one fused multiply-add
  // that -march=x86-64-v3 would allow; a different rounding could move int() across an integer.
  volatile double px = fx * x;
  volatile double py = fy * y;
  std::vector<GridPos> out;
  for (int xx = 0; xx < bx; ++xx) {
    for (int yy = 0; yy < by; ++yy) {
      const double ddx = xx - cx;
      const double ddy = yy - cy;
      if (ddx * ddx + ddy * ddy > r2) continue;
      const int sx = ux > 1 ? truncate_to_int(px + xx) : truncate_to_int((lx - bx) / 2.0 + xx);
      const int sy = uy > 1 ? truncate_to_int(py + yy) : truncate_to_int((ly - by) / 2.0 + yy);
      out.emplace_back(sx, sy);
    }
  }
  return out;
}

int64_t UnitTopology::predictor_params() const { return mlp_params(predictor_layers); }
int64_t UnitTopology::readout_params() const { return mlp_params(readout_layers); }
int64_t UnitTopology::forward_macs() const { return predictor_params() + readout_params(); }

int64_t UnitTopology::training_macs(bool readout_backprop) const {
  int64_t backprop = mlp_params_after_first(predictor_layers);
  // The readout's input error is only wanted when it flows into the predictor's hidden delta (§2.8).
  backprop += readout_backprop ? readout_params() : mlp_params_after_first(readout_layers);
  return backprop + 2 * forward_macs();
}

const UnitTopology& Topology::unit(int layer, int row, int col) const {
  if (layer < 0 || layer >= static_cast<int>(layers.size())) {
    throw std::out_of_range(fmt::format("topology has no layer {} ({} layers)", layer, layers.size()));
  }
  const LayerTopology& lt = layers[layer];
  if (row < 0 || row >= lt.side || col < 0 || col >= lt.side) {
    throw std::out_of_range(
        fmt::format("layer {} is {}x{}: it has no unit ({}, {})", layer, lt.side, lt.side, row, col));
  }
  return units[lt.first_unit + row * lt.side + col];
}

int64_t Topology::predictor_params() const {
  int64_t n = 0;
  for (const UnitTopology& u : units) n += u.predictor_params();
  return n;
}

int64_t Topology::readout_params() const {
  int64_t n = 0;
  for (const UnitTopology& u : units) n += u.readout_params();
  return n;
}

int64_t Topology::forward_macs() const {
  int64_t n = 0;
  for (const UnitTopology& u : units) n += u.forward_macs();
  return n;
}

int64_t Topology::training_macs() const {
  int64_t n = 0;
  for (const UnitTopology& u : units) n += u.training_macs(readout_backprop);
  return n;
}

Topology build_topology(const ModelSpec& spec) {
  check_geometry(spec);
  check_connection_count(spec);
  Topology topo;
  topo.input_size = spec.input_size();
  topo.input_channels = spec.input_channels;
  topo.hidden_size = spec.hidden_size();
  topo.readout_backprop = spec.readout_backprop;

  const int layer_count = spec.layer_count();
  int base = 0;
  for (int l = 0; l < layer_count; ++l) {
    LayerTopology lt;
    lt.side = spec.layer_shapes[l];
    lt.first_unit = base;
    lt.unit_count = lt.side * lt.side;
    const int r = spec.enable_readout[l] ? spec.readout_block_size[l] : 0;
    lt.readout_side = r > 0 ? r : 0;
    lt.heatmap_side = lt.side * lt.readout_side;
    topo.layers.push_back(lt);
    for (int i = 0; i < lt.unit_count; ++i) {
      UnitTopology u;
      u.id = base + i;
      u.layer = l;
      u.row = i / lt.side;
      u.col = i % lt.side;
      topo.units.push_back(std::move(u));
    }
    base += lt.unit_count;
  }

  // Layer 0 reads image tiles.
  const int b = spec.input_block_size;
  for (int i = 0; i < topo.layers[0].unit_count; ++i) {
    UnitTopology& u = topo.units[i];
    u.tile_row = u.row * b;
    u.tile_col = u.col * b;
    u.signal_block_sizes = {b * b * spec.input_channels};
  }

  // §1.8: the order of these calls is the order of the context blocks in each unit's MLP input.
  gather_surround(spec, topo, 0);
  for (int l = 1; l < layer_count; ++l) {
    connect_forward_and_back(spec, topo, l);
    gather_surround(spec, topo, l);
    if (spec.send_context_two_layers_back && l >= 2) connect_back(spec, topo, l);
  }
  if (spec.last_layer_context_to_all) connect_top_to_all(spec, topo);

  compute_sizes(spec, topo);
  return topo;
}

}  // namespace pvm
