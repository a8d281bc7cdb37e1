// Network <-> snapshot file (see network_snapshot.h).
#include "pvm/network_snapshot.h"

#include <cmath>
#include <cstdio>
#include <cstring>

#include <xxhash.h>

#include "pvm/data_fingerprint.h"
#include "pvm/errors.h"

namespace pvm {

std::string hex64(uint64_t v) {
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(v));
  return buf;
}

namespace {

nlohmann::json learning_to_json(const LearningState& l) {
  return {{"layer_lr", l.layer_lr},
          {"readout_lr", l.readout_lr},
          {"lateral_factor", l.lateral_factor},
          {"feedback_factor", l.feedback_factor},
          {"frozen", l.frozen},
          {"predictor_frozen", l.predictor_frozen},
          {"deep_dream", l.deep_dream}};
}

const char* kTensors[] = {"params", "state", "published_hidden", "published_readout"};

std::vector<float>* tensor_target(Network& net, int i) {
  switch (i) {
    case 0: return &net.params();
    case 1: return &net.state();
    case 2: return &net.published_hidden();
    default: return &net.published_readout();
  }
}

// How the params tensor is laid out. Files without the key were written before the output-major
// layout (pvm 0.1 of issue 2); they and the later layouts below the current one are converted on load.
//  * "split-output-major-padded" (current, Network::build_layouts): every weight matrix, then from
//    momentum_offset() (weight_count() rounded up to 16 floats; the gap holds zeros) every momentum
//    buffer in the same order; per unit the matrices in the order a learning visit streams them.
//  * "split-output-major": the same with the momenta right after the weights (no gap).
//  * "output-major": per unit, for each predictor matrix then each readout matrix, W then M (out rows
//    of in floats each).
//  * "input-major" (absent key): as "output-major" with each matrix stored input by input.
constexpr const char* kParamLayout = "split-output-major-padded";
constexpr const char* kSplitParamLayout = "split-output-major";
constexpr const char* kOutputMajorParamLayout = "output-major";
constexpr const char* kLegacyParamLayout = "input-major";
constexpr int64_t kMaxSnapshotStep = int64_t{1} << 62;  // far past any run, far below overflow

// Floats the params tensor of a file in `layout` holds for this network's model.
size_t stored_params_size(const Network& net, const nlohmann::json& layout) {
  const size_t p = net.weight_count();
  return layout == kParamLayout ? (p + 15) / 16 * 16 + p : 2 * p;
}

// Copies a "split-output-major" file's params (weights, then momenta with no gap) into the network.
void import_split_params(Network& net, const float* src) {
  std::vector<float>& p = net.params();
  const size_t n = net.weight_count();
  std::copy(src, src + n, p.begin());
  if (!net.inference_only()) std::copy(src + n, src + 2 * n, p.begin() + static_cast<std::ptrdiff_t>(net.momentum_offset()));
}

// Copies an older layout's params (weights and momenta of every matrix, `src`) into the network in
// its own layout, transposing the matrices of input-major files. An inference-only network takes
// the weights.
void import_old_params(Network& net, const float* src, bool input_major) {
  std::vector<float>& p = net.params();
  size_t s = 0;
  for (const UnitLayout& L : net.layouts())
    for (const auto* mats : {&L.predictor, &L.readout})
      for (const UnitLayout::Mat& m : *mats) {
        const bool has_m = m.m != m.w;
        for (int part = 0; part < 2; ++part, s += m.size()) {
          if (part == 1 && !has_m) continue;
          float* dst = &p[part == 0 ? m.w : m.m];
          const float* from = src + s;
          if (!input_major) {
            std::copy(from, from + m.size(), dst);
          } else {
            for (int i = 0; i < m.in; ++i)
              for (int j = 0; j < m.out; ++j)
                dst[static_cast<size_t>(j) * m.in + i] = from[static_cast<size_t>(i) * m.out + j];
          }
        }
      }
}

}  // namespace

void save_network(const std::string& path, const Network& net, const nlohmann::json& run) {
  if (net.inference_only())
    throw UsageError("cannot save " + path + ": the network was loaded for inference only (no momenta) — load the "
                     "snapshot for training to continue it");
  nlohmann::json meta;
  meta["kind"] = "pvm-network";
  meta["code_version"] = std::string(PVM_VERSION) + " (" + pvm::git_version() + ")";
  meta["spec"] = net.spec().to_json();
  meta["step"] = net.steps_done();
  meta["seed"] = net.seed();
  meta["primed"] = net.primed();
  meta["context_ever_on"] = {{"lateral", net.lateral_ever_on()}, {"feedback", net.feedback_ever_on()}};
  meta["learning"] = learning_to_json(net.learning());
  meta["state_hash"] = hex64(net.state_hash());
  meta["params_hash"] = hex64(net.params_hash());
  meta["run"] = run;
  meta["param_layout"] = kParamLayout;
  std::vector<TensorView> views;
  Network& mnet = const_cast<Network&>(net);  // read-only use: the views only read
  for (int i = 0; i < 4; ++i) {
    const std::vector<float>* v = tensor_target(mnet, i);
    views.push_back({kTensors[i], DType::kF32, {static_cast<int64_t>(v->size())}, v->data()});
  }
  write_snapshot_file(path, meta, views);
}

// XXH3 over the tensors as stored, in the order of Network::state_hash (which it equals for a full
// network), so the stored hash can be checked whatever form the network is loaded into.
// Tensors placed straight into the network (TensorSink) are hashed there.
static uint64_t stored_state_hash(const SnapshotContents& c, Network& net, int64_t step) {
  XXH3_state_t* st = XXH3_createState();
  XXH3_64bits_reset(st);
  for (int i = 0; i < 4; ++i) {
    const Tensor& t = c.get(kTensors[i]);
    if (t.placed) {
      const std::vector<float>* v = tensor_target(net, i);
      XXH3_64bits_update(st, v->data(), v->size() * sizeof(float));
    } else {
      XXH3_64bits_update(st, t.bytes.data(), t.bytes.size());
    }
  }
  XXH3_64bits_update(st, &step, sizeof(step));
  const uint64_t h = XXH3_64bits_digest(st);
  XXH3_freeState(st);
  return h;
}

LoadedNetwork load_network(const std::string& path, int threads, NetworkOptions options) {
  // The network is built from the metadata before the tensors are read, so that they are read straight
  // into it: no second copy of the model in memory. (Not for inference-only loads, which keep the
  // weights of the params tensor only.) Whatever goes wrong here is re-detected after the checksum.
  std::unique_ptr<Network> early;
  TensorSink sink;
  if (!options.inference_only) {
    sink.on_meta = [&](const nlohmann::json& meta) {
      try {
        early = std::make_unique<Network>(parse_spec(meta.at("spec"), path), meta.at("seed").get<uint64_t>(),
                                          threads, options);
      } catch (...) {
        early.reset();
      }
    };
    sink.place = [&](const std::string& name, uint64_t nbytes) -> void* {
      if (!early) return nullptr;
      for (int i = 0; i < 4; ++i) {
        std::vector<float>* v = tensor_target(*early, i);
        if (name == kTensors[i] && nbytes == v->size() * sizeof(float)) return v->data();
      }
      return nullptr;
    };
  }
  SnapshotContents c = read_snapshot_file(path, sink);
  const nlohmann::json& m = c.meta;
  auto bad = [&](const std::string& why) {
    return SnapshotError(path + ": " + why + " — the file is damaged or was not written by `pvm train`; use another snapshot");
  };
  if (!m.is_object() || m.value("kind", "") != "pvm-network" || !m.contains("spec") || !m.contains("step"))
    throw bad("the metadata does not describe a pvm network");
  // Whole numbers in range, named as the file has them (a 1e30 step was shown as its conversion).
  const auto text = [](const nlohmann::json& v) {
    return v.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  };
  if (!m["step"].is_number_integer() ||
      (m["step"].is_number_unsigned() && m["step"].get<uint64_t>() > static_cast<uint64_t>(kMaxSnapshotStep)))
    throw bad("step = " + text(m["step"]) + " is out of range");
  if (!m.contains("seed") || !m["seed"].is_number_unsigned())
    throw bad("seed = " + (m.contains("seed") ? text(m["seed"]) : std::string("(none)")) +
              " is not a whole number >= 0");
  ModelSpec spec;
  try {
    spec = parse_spec(m["spec"], path + " (embedded model spec)");
  } catch (const SpecError& e) {
    throw SnapshotError(std::string(e.what()));
  }
  // Older params layouts are converted once the tensors are verified (below).
  const nlohmann::json layout = m.value("param_layout", nlohmann::json(kLegacyParamLayout));
  if (layout != kParamLayout && layout != kSplitParamLayout && layout != kOutputMajorParamLayout &&
      layout != kLegacyParamLayout) {
    throw SnapshotError(path + ": unknown param_layout " + layout.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + " (this pvm reads '" + kParamLayout +
                        "', '" + kSplitParamLayout + "', '" + kOutputMajorParamLayout + "' and '" + kLegacyParamLayout +
                        "') — the snapshot was written by a newer pvm; upgrade pvm");
  }
  bool old_layout = layout != kParamLayout;
  std::vector<float> old_params;   // a copy of an older layout's params read straight into the network
  const float* old_src = nullptr;  // an older layout's params, converted after the checks
  LoadedNetwork out;
  try {
    // The metadata is verified now; the early network was built from exactly it.
    out.net = early ? std::move(early) : std::make_unique<Network>(spec, m.at("seed").get<uint64_t>(), threads, options);
    Network& net = *out.net;
    // A split file whose weight count is a whole number of lines has no gap: it is the current layout.
    if (layout == kSplitParamLayout && net.momentum_offset() == net.weight_count()) old_layout = false;
    for (int i = 0; i < 4; ++i) {
      const Tensor& t = c.get(kTensors[i]);
      std::vector<float>* dst = tensor_target(net, i);
      if (t.placed) {
        if (t.dtype != DType::kF32) throw bad(std::string("tensor '") + kTensors[i] + "' is not float32");
        if (i == 0 && old_layout) {  // converted in place below (older files only)
          old_params = *dst;
          old_src = old_params.data();
        }
        continue;  // read straight into the network, size checked when it was placed
      }
      // The file always holds weights and momenta; an inference-only network takes the weights.
      const size_t need = i == 0 ? stored_params_size(net, layout) : dst->size();
      if (t.dtype != DType::kF32) throw bad(std::string("tensor '") + kTensors[i] + "' is not float32");
      if (t.element_count() != static_cast<int64_t>(need)) {
        throw SnapshotError(path + ": tensor '" + kTensors[i] + "' has " + std::to_string(t.element_count()) +
                            " values but the model in its metadata needs " + std::to_string(need) +
                            " (wrong model) — the snapshot does not match its own spec; use another snapshot");
      }
      if (i == 0 && old_layout) {
        old_src = t.f32();  // c outlives the conversion below
      } else if (i == 0 && options.inference_only) {
        std::memcpy(dst->data(), t.bytes.data(), dst->size() * sizeof(float));  // the weights come first
      } else {
        std::memcpy(dst->data(), t.bytes.data(), t.bytes.size());
      }
    }
    // The step indexes ring slots and schedules: a negative or absurd one (a damaged or hand-edited file)
    // would corrupt memory.
    const int64_t step = m.at("step").get<int64_t>();
    if (step < 0 || step > kMaxSnapshotStep) throw bad("step = " + std::to_string(step) + " is out of range");
    net.set_steps_done(step);
    net.set_primed(m.value("primed", true));
    // Absent (older writers): assume the context has been on, which never skips a row.
    const nlohmann::json ce = m.value("context_ever_on", nlohmann::json::object());
    net.set_context_ever_on(ce.value("lateral", true), ce.value("feedback", true));
    const auto& l = m.at("learning");
    LearningState ls;
    ls.layer_lr = l.at("layer_lr").get<std::vector<double>>();
    ls.readout_lr = l.at("readout_lr").get<double>();
    ls.lateral_factor = l.at("lateral_factor").get<double>();
    ls.feedback_factor = l.at("feedback_factor").get<double>();
    ls.frozen = l.at("frozen").get<bool>();
    ls.predictor_frozen = l.value("predictor_frozen", false);
    ls.deep_dream = l.value("deep_dream", false);
    if (ls.layer_lr.size() != net.topology().layers.size()) throw bad("learning rates do not match the layer count");
    for (double r : ls.layer_lr)
      if (!std::isfinite(r) || r < 0) throw bad("a layer learning rate is negative or not a finite number");
    if (!std::isfinite(ls.readout_lr) || ls.readout_lr < 0) throw bad("the readout learning rate is negative or not finite");
    if (!std::isfinite(ls.lateral_factor) || !std::isfinite(ls.feedback_factor))
      throw bad("a context factor is not a finite number");
    net.learning() = ls;
  } catch (const nlohmann::json::exception& e) {
    throw bad(std::string("malformed metadata (") + e.what() + ")");
  }
  if (m.contains("state_hash") && m["state_hash"].is_string() &&
      m["state_hash"] != hex64(stored_state_hash(c, *out.net, out.net->steps_done())))
    throw bad("the state hash in the metadata does not match the tensors");
  if (old_layout && layout == kSplitParamLayout) import_split_params(*out.net, old_src);
  else if (old_layout) import_old_params(*out.net, old_src, layout == kLegacyParamLayout);
  // Weights that are not finite (a run that diverged and was saved, a hand-made file) would fail only
  // at the first step, blamed on the learning rates.
  {
    const std::vector<float>& p = *tensor_target(*out.net, 0);
    size_t bad_at = p.size();
    for (size_t i = 0; i < p.size() && bad_at == p.size(); i += 4096) {
      const size_t e = std::min(p.size(), i + 4096);
      bool ok = true;
      for (size_t k = i; k < e; ++k) ok &= std::isfinite(p[k]);
      if (!ok)
        for (size_t k = i; k < e && bad_at == p.size(); ++k)
          if (!std::isfinite(p[k])) bad_at = k;
    }
    if (bad_at != p.size())
      throw SnapshotError(path + ": its weights hold a non-finite value (NaN or infinity, parameter " +
                          std::to_string(bad_at) +
                          ") — the run it was saved from diverged, or the file was edited; use an earlier snapshot");
  }
  out.meta = m;
  out.run = m.value("run", nlohmann::json::object());
  // What `pvm train --resume` reads of the run: the data list and where in it training was.
  const nlohmann::json& run = out.run;
  if (!run.is_object()) throw bad("its 'run' section is not an object");
  if (run.contains("data")) {
    bool ok = run["data"].is_array();
    for (const auto& d : run["data"]) ok = ok && d.is_string();
    if (!ok) throw bad("run.data is not a list of paths");
  }
  if (run.contains("frames_delivered") &&
      (!run["frames_delivered"].is_number_integer() || run["frames_delivered"].get<int64_t>() < 0))
    throw bad("run.frames_delivered is not a frame count");
  if (run.contains("repeat_next_frame") && !run["repeat_next_frame"].is_boolean())
    throw bad("run.repeat_next_frame is not true or false");
  if (run.contains("data_hex")) {
    bool ok = run["data_hex"].is_array() && run.contains("data") && run["data"].size() == run["data_hex"].size();
    for (const auto& d : run["data_hex"]) {
      ok = ok && d.is_string() && d.get<std::string>().size() % 2 == 0;
      if (ok)
        for (char c : d.get<std::string>()) ok = ok && ((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'));
    }
    if (!ok) throw bad("run.data_hex is not a list of hex-encoded paths, one for each of run.data");
  }
  if (run.contains("supervised") && !run["supervised"].is_boolean())
    throw bad("run.supervised is not true or false");
  if (run.contains("readout_trained") && !run["readout_trained"].is_boolean())
    throw bad("run.readout_trained is not true or false");
  if (run.contains("data_fingerprint") && !is_data_fingerprint(run["data_fingerprint"]))
    throw bad("run.data_fingerprint is not a data fingerprint");
  return out;
}

nlohmann::json snapshot_summary(const std::string& path) {
  LoadedNetwork ln = load_network(path, 1);
  nlohmann::json j;
  j["path"] = path;
  j["code_version"] = ln.meta.value("code_version", "");
  j["model"] = ln.net->spec().name;
  j["preset"] = to_string(ln.net->spec().preset);
  j["step"] = ln.net->steps_done();
  j["seed"] = ln.net->seed();
  j["learning"] = ln.meta["learning"];
  j["state_hash"] = hex64(ln.net->state_hash());
  j["params_hash"] = hex64(ln.net->params_hash());
  j["units"] = ln.net->topology().units.size();
  j["predictor_params"] = ln.net->topology().predictor_params();
  j["readout_params"] = ln.net->topology().readout_params();
  j["run"] = ln.run;
  j["spec"] = ln.meta["spec"];
  return j;
}

}  // namespace pvm
