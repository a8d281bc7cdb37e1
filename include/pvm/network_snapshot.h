// Saving and loading a whole Network (plus the trainer's run state) in the snapshot container format
// (snapshot_file.h): weights, momentum buffers, every per-unit buffer, the published vectors, the
// step, learning rates, context factors and freeze state — everything needed to continue bit-exactly.
#pragma once
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "pvm/network.h"
#include "pvm/snapshot_file.h"

namespace pvm {

// Writes `net` atomically to `path`. `run` is stored as metadata["run"] (the trainer keeps the frame
// stream position and data list there). Throws SnapshotError.
void save_network(const std::string& path, const Network& net, const nlohmann::json& run = nlohmann::json::object());

struct LoadedNetwork {
  std::unique_ptr<Network> net;
  nlohmann::json meta;  // the whole metadata object
  nlohmann::json run;   // metadata["run"]
};

// Loads a snapshot written by save_network. Throws SnapshotError if the file is not a valid snapshot,
// or if its tensors do not fit the model its metadata describes ("wrong model"). With
// options.inference_only the momenta are not kept (for tracking: half the memory).
LoadedNetwork load_network(const std::string& path, int threads = 0, NetworkOptions options = {});

// Metadata and a hash of the learned state, for `pvm info SNAP`.
nlohmann::json snapshot_summary(const std::string& path);

std::string hex64(uint64_t v);

}  // namespace pvm
