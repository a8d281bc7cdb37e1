// Per-layer size and cost table of a topology (text and JSON), for `pvm info`.
#include "topology/topology_report.h"

#include <fmt/format.h>

#include <algorithm>
#include <limits>
#include <vector>

namespace pvm {

namespace {

struct Range {
  int64_t min = std::numeric_limits<int64_t>::max();
  int64_t max = std::numeric_limits<int64_t>::min();
  void add(int64_t v) {
    min = std::min(min, v);
    max = std::max(max, v);
  }
  bool empty() const { return min > max; }
};

struct LayerSummary {
  int layer = 0;
  int side = 0;
  int units = 0;
  Range signal, context_blocks, context, mlp_input, prediction_outputs;
  int hidden = 0;
  int readout_patch = 0;
  int readout_heatmap = 0;
  int64_t predictor_params = 0, readout_params = 0, forward_macs = 0, training_macs = 0;
};

std::vector<LayerSummary> summarize(const Topology& topo) {
  std::vector<LayerSummary> out;
  for (size_t l = 0; l < topo.layers.size(); ++l) {
    const LayerTopology& lt = topo.layers[l];
    LayerSummary s;
    s.layer = static_cast<int>(l);
    s.side = lt.side;
    s.units = lt.unit_count;
    s.hidden = topo.hidden_size;
    s.readout_patch = lt.readout_side;
    s.readout_heatmap = lt.heatmap_side;
    for (int i = lt.first_unit; i < lt.first_unit + lt.unit_count; ++i) {
      const UnitTopology& u = topo.units[i];
      s.signal.add(u.signal_size);
      s.context_blocks.add(static_cast<int64_t>(u.context.size()));
      s.context.add(u.context_size);
      s.mlp_input.add(u.input_size);
      s.prediction_outputs.add(u.output_size);
      s.predictor_params += u.predictor_params();
      s.readout_params += u.readout_params();
      s.forward_macs += u.forward_macs();
      s.training_macs += u.training_macs(topo.readout_backprop);
    }
    out.push_back(s);
  }
  return out;
}

std::string range_text(const Range& r) {
  if (r.empty()) return "-";
  if (r.min == r.max) return with_thousands_separators(r.min);
  return with_thousands_separators(r.min) + ".." + with_thousands_separators(r.max);
}

nlohmann::json range_json(const Range& r) {
  if (r.empty()) return {{"min", 0}, {"max", 0}};
  return {{"min", r.min}, {"max", r.max}};
}

}  // namespace

std::string with_thousands_separators(int64_t v) {
  // Work on the magnitude as unsigned so that INT64_MIN does not overflow.
  uint64_t mag = v < 0 ? 0 - static_cast<uint64_t>(v) : static_cast<uint64_t>(v);
  std::string digits = std::to_string(mag);
  std::string out;
  const size_t n = digits.size();
  for (size_t i = 0; i < n; ++i) {
    if (i > 0 && (n - i) % 3 == 0) out.push_back(',');
    out.push_back(digits[i]);
  }
  return v < 0 ? "-" + out : out;
}

std::string format_topology_table(const ModelSpec& spec, const Topology& topo) {
  const std::vector<std::string> header = {"layer",  "grid",        "units",         "signal",
                                           "ctx blocks", "context", "MLP input",     "hidden",
                                           "pred out", "readout",   "pred params",   "readout params",
                                           "bytes",  "fwd MAC/step", "train MAC/step"};
  std::vector<std::vector<std::string>> rows;
  const std::vector<LayerSummary> layers = summarize(topo);
  int64_t units = 0, pred = 0, ro = 0, fwd = 0, train = 0;
  for (const LayerSummary& s : layers) {
    const int64_t params = s.predictor_params + s.readout_params;
    rows.push_back({std::to_string(s.layer), fmt::format("{}x{}", s.side, s.side), with_thousands_separators(s.units),
                    range_text(s.signal), range_text(s.context_blocks), range_text(s.context),
                    range_text(s.mlp_input), std::to_string(s.hidden), range_text(s.prediction_outputs),
                    s.readout_patch > 0 ? fmt::format("{}x{}", s.readout_patch, s.readout_patch) : "-",
                    with_thousands_separators(s.predictor_params), with_thousands_separators(s.readout_params),
                    with_thousands_separators(params * kBytesPerParameter), with_thousands_separators(s.forward_macs),
                    with_thousands_separators(s.training_macs)});
    units += s.units;
    pred += s.predictor_params;
    ro += s.readout_params;
    fwd += s.forward_macs;
    train += s.training_macs;
  }
  rows.push_back({"total", "", with_thousands_separators(units), "", "", "", "", "", "", "",
                  with_thousands_separators(pred), with_thousands_separators(ro),
                  with_thousands_separators((pred + ro) * kBytesPerParameter), with_thousands_separators(fwd),
                  with_thousands_separators(train)});

  std::vector<size_t> width(header.size());
  for (size_t c = 0; c < header.size(); ++c) {
    width[c] = header[c].size();
    for (const auto& row : rows) width[c] = std::max(width[c], row[c].size());
  }
  auto emit = [&](const std::vector<std::string>& row, std::string& out) {
    for (size_t c = 0; c < row.size(); ++c) {
      if (c > 0) out += "  ";
      // Text columns (layer, grid) left-aligned, numbers right-aligned.
      out += c < 2 ? fmt::format("{:<{}}", row[c], width[c]) : fmt::format("{:>{}}", row[c], width[c]);
    }
    while (!out.empty() && out.back() == ' ') out.pop_back();
    out += '\n';
  };

  std::string out = fmt::format("model {}: {}x{}x{} input, hidden {} per unit, {} units, {} trainable parameters\n",
                                spec.name.empty() ? spec.source : spec.name, topo.input_size, topo.input_size,
                                topo.input_channels, topo.hidden_size, with_thousands_separators(units),
                                with_thousands_separators(pred + ro));
  emit(header, out);
  size_t line = 0;
  for (size_t c = 0; c < width.size(); ++c) line += width[c] + (c > 0 ? 2 : 0);
  const std::string rule(line, '-');
  out += rule + '\n';
  for (size_t r = 0; r + 1 < rows.size(); ++r) emit(rows[r], out);
  out += rule + '\n';
  emit(rows.back(), out);
  out += fmt::format("bytes = {} per parameter (float32 weight + momentum); MLP input excludes the bias; "
                     "training MAC excludes the forward pass\n",
                     kBytesPerParameter);
  return out;
}

nlohmann::json topology_report_json(const ModelSpec& spec, const Topology& topo) {
  nlohmann::json layers = nlohmann::json::array();
  int64_t units = 0, pred = 0, ro = 0, fwd = 0, train = 0;
  for (const LayerSummary& s : summarize(topo)) {
    const int64_t params = s.predictor_params + s.readout_params;
    layers.push_back({{"layer", s.layer},
                      {"grid", s.side},
                      {"units", s.units},
                      {"signal", range_json(s.signal)},
                      {"context_blocks", range_json(s.context_blocks)},
                      {"context", range_json(s.context)},
                      {"mlp_input", range_json(s.mlp_input)},
                      {"hidden", s.hidden},
                      {"prediction_outputs", range_json(s.prediction_outputs)},
                      {"readout_patch", s.readout_patch},
                      {"readout_heatmap", s.readout_heatmap},
                      {"predictor_params", s.predictor_params},
                      {"readout_params", s.readout_params},
                      {"bytes", params * kBytesPerParameter},
                      {"forward_macs", s.forward_macs},
                      {"training_macs", s.training_macs}});
    units += s.units;
    pred += s.predictor_params;
    ro += s.readout_params;
    fwd += s.forward_macs;
    train += s.training_macs;
  }
  return {{"name", spec.name},
          {"input_size", topo.input_size},
          {"input_channels", topo.input_channels},
          {"hidden_size", topo.hidden_size},
          {"units", units},
          {"layers", layers},
          {"totals",
           {{"units", units},
            {"predictor_params", pred},
            {"readout_params", ro},
            {"params", pred + ro},
            {"bytes", (pred + ro) * kBytesPerParameter},
            {"forward_macs", fwd},
            {"training_macs", train}}}};
}

}  // namespace pvm
