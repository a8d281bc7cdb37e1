// Teaching heatmaps for the supervised readout (PVM_SPEC.md §5.1): a box at native resolution → one
// target map per layer, (b_l r_l)² values, row-major.
#pragma once
#include <vector>

#include "pvm/box.h"
#include "pvm/spec.h"
#include "pvm/topology.h"

namespace pvm {

// Layer maps for a frame of native size native_w × native_h with target `box` (nullopt = absent):
// mask 255 inside the box (x..x+w, y..y+h inclusive), cubic to the layer-0 heatmap size, bilinear to
// each layer's size, then background + (target − background)·mask/255; absent → readout_absent_value
// everywhere. Layers without readout get an empty vector.
std::vector<std::vector<float>> teaching_maps(const ModelSpec& spec, const Topology& topo, int native_w, int native_h,
                                              const MaybeBox& box);

}  // namespace pvm
