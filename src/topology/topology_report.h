// Human- and machine-readable summary of a topology, per layer and in total (`pvm info MODEL.json`).
#pragma once
#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

#include "pvm/spec.h"
#include "pvm/topology.h"

namespace pvm {

// Bytes of state per trainable parameter: float32 weight + float32 momentum buffer.
inline constexpr int64_t kBytesPerParameter = 8;

// 20372477 -> "20,372,477"; negative numbers keep their sign.
std::string with_thousands_separators(int64_t v);

// A text table, one row per layer plus a totals row: layer, grid, units, signal, context blocks,
// context, MLP input (without bias), hidden, prediction outputs, readout patch, predictor params,
// readout params, bytes, forward MAC/step, training MAC/step. Per-unit sizes are shown as min..max
// (one number when all units of the layer agree). Numbers use thousands separators.
// Requires: `topo` was built from `spec`.
std::string format_topology_table(const ModelSpec& spec, const Topology& topo);

// The same facts as JSON with plain numbers:
// {"name", "input_size", "input_channels", "hidden_size", "units",
//  "layers": [{"layer", "grid", "units", "signal": {"min","max"}, "context_blocks": {...}, "context": {...},
//              "mlp_input": {...}, "hidden", "prediction_outputs": {...}, "readout_patch", "readout_heatmap",
//              "predictor_params", "readout_params", "bytes", "forward_macs", "training_macs"}, ...],
//  "totals": {"units", "predictor_params", "readout_params", "params", "bytes", "forward_macs",
//             "training_macs"}}
// "input_size" is the image side in pixels (as Topology::input_size).
nlohmann::json topology_report_json(const ModelSpec& spec, const Topology& topo);

}  // namespace pvm
