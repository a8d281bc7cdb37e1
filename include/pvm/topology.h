// Topology: a pure function ModelSpec -> units with their signal and context sources and all sizes
// (PVM_SPEC.md §1). Nothing here allocates weights; the network builds its state from this.
#pragma once
#include <cstdint>
#include <utility>
#include <vector>

#include "pvm/spec.h"

namespace pvm {

using GridPos = std::pair<int, int>;  // (row, col)

// §1.4: lateral neighbourhood of (x, y) in a dim_x × dim_y grid, in the reference's order
// (dx outer, dy inner; Euclidean disk of radius r).
std::vector<GridPos> get_surround(int x, int y, int dim_x, int dim_y, double radius, bool exclude_self);

// §1.3: lower-layer units feeding upper unit (x, y). Lower grid lx × ly, upper ux × uy, block bx × by.
std::vector<GridPos> get_fan_in(int x, int y, int lx, int ly, int ux, int uy, int bx, int by, double radius);

enum class ContextKind : uint8_t { kLateral, kFeedback, kTwoBack, kTop };
const char* to_string(ContextKind k);

struct ContextSource {
  int unit;          // global index of the unit whose hidden vector is read
  ContextKind kind;  // decides the factor: lateral -> context_factor_lateral, others -> feedback factor
};

struct UnitTopology {
  int id = 0;     // global index: base[layer] + row * side + col
  int layer = 0;
  int row = 0;
  int col = 0;
  // Signal: layer 0 reads the image tile rows [tile_row, tile_row + input_block_size), cols likewise,
  // all channels, flattened (row, col, channel). Layers >= 1 read the hidden vectors of signal_units
  // in fan-in order.
  int tile_row = 0;
  int tile_col = 0;
  std::vector<int> signal_units;
  std::vector<int> signal_block_sizes;  // size of each signal block (tile size or H)
  int signal_size = 0;                  // sum of signal_block_sizes
  std::vector<ContextSource> context;   // §1.8 order: laterals, feedback, two-back, top
  int context_size = 0;                 // context.size() * H
  int features_per_block = 4;           // 1 + D + I + E + t-2 block
  int input_size = 0;                   // features_per_block * signal_size + context_size (no bias)
  int output_size = 0;                  // signal_size (x2 with predict_two_steps)
  // Layer sizes of the predictor MLP without bias slots: [input, H, output] or complex [input, 2H, H, output].
  std::vector<int> predictor_layers;
  int hidden_layer_index = 1;  // which predictor layer is the published hidden vector
  // Readout: patch side r (r*r outputs), its origin in the layer heatmap, and its MLP layer sizes
  // without bias ([H, 2H, r^2] or [H, r^2]); empty when this layer's readout is disabled.
  int readout_side = 0;
  int readout_row = 0;
  int readout_col = 0;
  std::vector<int> readout_layers;

  int64_t predictor_params() const;  // sum over k of (layers[k] + 1) * layers[k+1]
  int64_t readout_params() const;
  // Per-unit share of Topology::forward_macs() / training_macs() (same definitions).
  int64_t forward_macs() const;
  int64_t training_macs(bool readout_backprop) const;
};

struct LayerTopology {
  int side = 0;        // grid side b_l
  int first_unit = 0;  // base[l]
  int unit_count = 0;  // b_l^2
  int readout_side = 0;   // per-unit patch side r_l (0 if disabled)
  int heatmap_side = 0;   // b_l * r_l
};

struct Topology {
  int input_size = 0;  // image side in pixels
  int input_channels = 3;
  int hidden_size = 0;
  bool readout_backprop = false;  // spec.readout_backprop: readout error reaches the predictor (§2.8)
  std::vector<LayerTopology> layers;
  std::vector<UnitTopology> units;  // indexed by global id

  // Unit at (layer, row, col). Throws std::out_of_range if there is none.
  const UnitTopology& unit(int layer, int row, int col) const;

  int64_t predictor_params() const;
  int64_t readout_params() const;
  // Forward multiply-adds per step: every weight once (predictor + readout).
  int64_t forward_macs() const;
  // Training multiply-adds per step as this implementation computes them: the error backpropagated
  // through every weight matrix except the first of each MLP (its input-layer error is never used,
  // §1.10), plus 2 per weight for the momentum update (eta*a*delta + mu*dW). Forward MACs not included.
  // With readout_backprop the readout's first matrix is backpropagated too (its input error is the
  // predictor's hidden error); that error is added to the predictor's hidden delta before the single W0
  // update, so W0 is updated once per step (not a second time as in the reference's intended v1 path).
  int64_t training_macs() const;
};

// Builds the topology. Requires a validated spec. Pure: the same spec gives the same topology.
// Throws SpecError for a spec whose geometry cannot be built (empty or non-positive layer_shapes,
// readout vectors shorter than layer_shapes, non-positive block sizes).
Topology build_topology(const ModelSpec& spec);

}  // namespace pvm
