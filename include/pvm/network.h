// Network: the state of a whole PVM (weights, momenta, per-unit buffers, published vectors) and the
// step that advances it (PVM_SPEC.md §2, §3; DESIGN.md "one-step delay").
//
// Every unit reads at step t only what was published at the end of step t-1 (plus the frame), so a
// step is one parallel loop over units with double-buffered published hidden and readout vectors.
// Each unit's visit is: gather S_t, build the features and context of the next input, train on the
// prediction it made (target S_t), then run the forward pass for step t+1 with the fresh weights —
// its weights are touched once per step. The result never depends on the thread count: each unit's
// arithmetic has a fixed order, reductions run in unit order after the barrier, and initial weights
// come from per-unit random streams seeded by (seed, unit id).
#pragma once
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "pvm/spec.h"
#include "pvm/topology.h"
#include "pvm/unit_math.h"

namespace pvm {

// The rates and factors a step runs with. The schedule (train/schedule.h) and commands change them
// between steps; `frozen` zeroes every rate without losing the scheduled values (§3.6).
struct LearningState {
  std::vector<double> layer_lr;  // predictor learning rate per layer
  double readout_lr = 0.0;
  double lateral_factor = 0.0;   // context_factor_lateral (§2.3)
  double feedback_factor = 0.0;  // context_factor_feedback (feedback, two-back, top)
  bool frozen = false;
  // Experiment 2 priming (§4.3): the predictor never learns (the schedule is not applied either);
  // only the readouts train.
  bool predictor_frozen = false;
  // "Deep dream" (§2.2, console command deep_dream): every unit takes its own last prediction as its
  // signal instead of the frame or the layer below.
  bool deep_dream = false;

  double effective_lr(int layer) const { return frozen || predictor_frozen ? 0.0 : layer_lr.at(layer); }
  double effective_readout_lr() const { return frozen ? 0.0 : readout_lr; }
};

// Per-layer figures of the last step: mean |S_t - Pred_t| over the layer's signal values and the
// same for the persistence baseline "next = current" (mean |S_t - S_{t-1}|).
struct LayerStats {
  std::vector<double> prediction_error;
  std::vector<double> persistence_error;
  // Mean |teaching value − readout| over the layer's heatmap, for steps with teaching maps (else 0).
  std::vector<double> readout_error;
};

// Offsets of one unit's pieces in the network's arenas (floats).
struct UnitLayout {
  // A weight matrix, output-major (see MatrixView): `out` rows of `in` floats, the bias input last.
  struct Mat {
    size_t w = 0;  // offset of W in params
    size_t m = 0;  // offset of the momentum buffer in params
    int in = 0;    // inputs + 1
    int out = 0;
    size_t size() const { return static_cast<size_t>(in) * out; }
  };
  std::vector<Mat> predictor;  // one per predictor layer transition
  std::vector<Mat> readout;
  // This unit's weights are params[param_begin, param_end) and its momenta params[momentum_begin,
  // momentum_end) (the same range for an inference-only network, which has none); see build_layouts.
  size_t param_begin = 0, param_end = 0;
  size_t momentum_begin = 0, momentum_end = 0;
  // state arena
  size_t ring = 0;        // ring of `ring_slots` activation sets (predictor layers, bias slots included)
  size_t ring_stride = 0; // floats per activation set
  std::vector<size_t> act_offset;  // offset of each predictor layer's activations inside a set
  size_t readout_acts = 0;         // readout activations of the latest forward, bias slots included
  std::vector<size_t> readout_act_offset;
  size_t past = 0, integral = 0, pred = 0;  // signal_size each
  size_t norm_min = 0, norm_max = 0;        // H each (normalize_output)
  size_t state_begin = 0, state_end = 0;
  size_t readout_pub = 0;  // offset in the published readout buffer (r*r floats)
  double cost = 0.0;       // relative work, for the thread partition
  // W0 rows of the context: laterals [lateral_rows_begin, lateral_rows_end), then the blocks scaled by
  // the feedback factor up to other_rows_end.
  int lateral_rows_begin = 0, lateral_rows_end = 0, other_rows_end = 0;
};

// How a network is held in memory.
struct NetworkOptions {
  // Weights only, no momentum buffers: half the parameter memory, for tracking and other frozen use.
  // Such a network cannot learn (a step with a non-zero learning rate throws UsageError) and cannot
  // be saved as a snapshot; its forward passes are bit-identical to those of the full network.
  bool inference_only = false;
};

// Throws SpecError (with the sizes and the fix) when `floats` 4-byte values exceed the machine's physical
// memory; the Network constructor checks its arrays with it before allocating any.
void check_fits_in_memory(const ModelSpec& spec, size_t floats, bool inference_only);

class Network {
 public:
  // Builds the topology and initial weights (§2.5, uniform ±1/sqrt(fan-in) from per-unit streams of
  // (seed, unit id)). threads <= 0 means all cores. Throws UnsupportedError for spec options the
  // network does not implement (use_global_backprop, ...).
  Network(const ModelSpec& spec, uint64_t seed, int threads = 0, NetworkOptions options = {});
  ~Network();
  Network(const Network&) = delete;
  Network& operator=(const Network&) = delete;

  const ModelSpec& spec() const { return spec_; }
  const Topology& topology() const { return topo_; }
  uint64_t seed() const { return seed_; }
  bool inference_only() const { return options_.inference_only; }
  int threads() const;
  void set_threads(int threads);
  // The units each worker starts a step with: [begin, end) per worker, contiguous and covering every
  // unit (empty ranges allowed), balanced by cost in set_threads, which replaces any earlier split. A
  // worker done with its own takes units from the back of the others'. The bits never depend on the
  // split or on which worker visits a unit (a visit keeps nothing in its worker from one unit to the
  // next); set_worker_ranges replaces the split (tests give a worker nothing, so that it only takes
  // units) and throws UsageError unless the ranges are such a cover with one range per worker.
  const std::vector<std::pair<int, int>>& worker_ranges() const { return ranges_; }
  void set_worker_ranges(const std::vector<std::pair<int, int>>& ranges);
  // Units taken from the back of another worker's range since the last set_threads (a diagnostic).
  int64_t units_taken_over() const;

  // One step (§3): `frame` is input_size × input_size × input_channels uint8, row-major HWC, BGR.
  // `teach`, if given, holds one teaching heatmap per layer ((b_l r_l)^2 floats, row-major; nullptr
  // for a layer without readout): the readouts train on it when the readout rate is non-zero.
  // Throws NumericError (unit, layer, position, step) if a NaN or Inf appears.
  void step(const uint8_t* frame, const std::vector<const float*>* teach = nullptr);
  // The same step computed in the reference's order (§3.1: execute0 for all units, then execute1,
  // then execute2, unfused kernels). Slow; it exists so that tests can show both orders agree.
  void step_three_phase(const uint8_t* frame, const std::vector<const float*>* teach = nullptr);

  // Where the visits' time goes (a diagnostic: `pvm bench-speed --phases`): wall-clock seconds of
  // each phase of a unit's visit, summed over units and workers since phase timing was switched on.
  // Off by default (then nothing is timed); results never depend on it.
  struct PhaseSeconds {
    double input = 0;        // the signal, its features and the context into the next input vector
    double train_small = 0;  // readout and W1 training (the passes before W0)
    double w0 = 0;           // the W0 pass: fused update and forward, or forward alone
    double after_w0 = 0;     // activations and the forward passes after W0 (W1)
    double publish = 0;      // publishing: hidden, prediction, readout forward, checks
    double visits = 0;       // whole visits (the phases above tile them)
  };
  void set_phase_timing(bool on);  // switching on (and set_threads) starts from zero
  PhaseSeconds phase_seconds() const;

  int64_t steps_done() const { return step_; }
  LearningState& learning() { return learning_; }
  const LearningState& learning() const { return learning_; }
  const LayerStats& last_stats() const { return stats_; }

  // Hidden vector of `unit` published by the latest step (what other units read next step).
  std::span<const float> hidden(int unit) const;
  // The clipped prediction of the unit's next signal (first half with predict_two_steps).
  std::span<const float> prediction(int unit) const;
  // Assembles layer l's readout heatmap ((b_l r_l)^2 floats) from the latest published readouts
  // (`previous` = the ones published one step earlier). Zeros if the layer has no readout.
  void layer_heatmap(int layer, std::vector<float>& out, bool previous = false) const;

  // Raw state for snapshots. The layout is a pure function of the spec (and inference_only: then
  // params holds the weights only, and each Mat's m offset equals its w offset); sizes are checked
  // on import. params = every weight (weight_count() floats), then (from momentum_offset(), after a
  // gap of fewer than 16 zeros) every momentum in the same order.
  std::vector<float>& params() { return params_; }
  size_t weight_count() const { return weight_count_; }
  // Where the momenta start in params (training networks): weight_count() rounded up to a whole number
  // of 64-byte lines, so every M row sits at its W row's offset within a line.
  size_t momentum_offset() const { return momentum_offset_; }
  std::vector<float>& state() { return state_; }
  std::vector<float>& published_hidden() { return pub_hidden_; }
  std::vector<float>& published_readout() { return pub_readout_; }
  const std::vector<float>& params() const { return params_; }
  const std::vector<float>& state() const { return state_; }
  const std::vector<float>& published_hidden() const { return pub_hidden_; }
  const std::vector<float>& published_readout() const { return pub_readout_; }
  void set_steps_done(int64_t n) { step_ = n; }
  bool primed() const { return primed_; }
  void set_primed(bool p) { primed_ = p; }
  // Whether the lateral / feedback factor has been non-zero in any step so far. While it has not,
  // the W0 rows of those context blocks are skipped in training (exactly: see unit_math.h).
  bool lateral_ever_on() const { return lateral_ever_on_; }
  bool feedback_ever_on() const { return feedback_ever_on_; }
  void set_context_ever_on(bool lateral, bool feedback) {
    lateral_ever_on_ = lateral;
    feedback_ever_on_ = feedback;
  }
  const std::vector<UnitLayout>& layouts() const { return layouts_; }

  // 64-bit hash (XXH3) of all learned and dynamic state: params, momenta, unit state, published
  // vectors and the step counter. Equal hashes = bit-identical networks.
  uint64_t state_hash() const;
  // Hash of the weights and momenta only.
  uint64_t params_hash() const;

 private:
  struct Pool;

 public:
  struct Scratch;  // per-worker temporary vectors (defined in network.cpp)

 private:
  void build_layouts();
  void check_can_run() const;
  void init_weights();
  int ring_slots() const { return lag_ + 1; }
  float* slot(const UnitLayout& L, int64_t t) { return &state_[L.ring + static_cast<size_t>(t % ring_slots()) * L.ring_stride]; }
  void prologue();
  float* worker_set(int u, Scratch& s) const;
  // Pieces of a unit's work.
  void gather_signal(int u, const uint8_t* frame, const float* pub_in, float* sig) const;
  void build_next_input(int u, const float* sig, const float* pub_in, float* a_new, Scratch& s);
  // next_unit: the unit this worker visits next (-1: none), whose state is prefetched meanwhile.
  void train_and_forward(int u, const float* sig, const float* teach_patch, float* a_train, float* a_new,
                         bool fused, Scratch& s, int next_unit = -1);
  void forward_unit(int u, float* set);
  void prefetch_records(int u) const;  // cache hints for unit u's bookkeeping (visit)
  void visit(int u, const uint8_t* frame, const std::vector<const float*>* teach, Scratch& s, int next_unit);
  // Worker w's share of a step: its own range from the front, then units from the back of the others'.
  void run_worker(int w, const uint8_t* frame, const std::vector<const float*>* teach);
  void finish_step();
  const float* teach_patch(int u, const std::vector<const float*>* teach, Scratch& s) const;

  ModelSpec spec_;
  Topology topo_;
  uint64_t seed_;
  NetworkOptions options_;
  size_t weight_count_ = 0;
  size_t momentum_offset_ = 0;
  int lag_ = 1;  // 2 with predict_two_steps
  std::vector<UnitLayout> layouts_;
  std::vector<float> params_;
  std::vector<float> state_;
  std::vector<float> pub_hidden_;   // 2 × units × H
  std::vector<float> pub_readout_;  // 2 × sum r^2
  size_t readout_pub_total_ = 0;
  int64_t step_ = 0;
  bool primed_ = false;
  bool lateral_ever_on_ = false, feedback_ever_on_ = false;
  LearningState learning_;
  LayerStats stats_;
  std::vector<double> unit_err_, unit_pers_, unit_rerr_;
  std::vector<uint8_t> unit_bad_;
  std::vector<std::string> unit_bad_what_;
  std::unique_ptr<Pool> pool_;
  std::vector<std::unique_ptr<Scratch>> scratch_;
  std::vector<std::pair<int, int>> ranges_;  // units [begin, end) per worker
  struct Claim;
  std::unique_ptr<Claim[]> claims_;          // per worker: what is left of its range in this step
  bool phase_timing_ = false;
  std::vector<double> prev_lr_;              // three-phase order: rates of the previous step
};

}  // namespace pvm
