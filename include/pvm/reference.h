// Scalar double-precision reference of the unit maths and of the whole step in the reference code's
// three-phase order (PVM_SPEC.md §2, §3). Written for clarity, not speed: the tests check the fast
// float32 path against it (parity), check it against the golden values of §10, and use it for
// finite-difference gradient checks.
#pragma once
#include <cstdint>
#include <utility>
#include <vector>

#include "pvm/spec.h"
#include "pvm/topology.h"

namespace pvm::ref {

double activate(double s, Activation a);
double derivative_from_output(double y, Activation a);

// An MLP as in §2.4: layers (without bias) [n0, n1, ..., nK]; W[k] is (n_k + 1) × n_{k+1} row-major,
// the last row multiplying the bias activation.
struct Mlp {
  std::vector<int> layers;
  std::vector<std::vector<double>> W, M;  // weights and momentum (previous ΔW)
  std::vector<std::vector<double>> a;     // activations per layer, bias slot last
  std::vector<std::vector<double>> delta; // deltas per layer (bias slot included, unused)
  Activation act = Activation::kPoly;
  double bias = 1.0;

  Mlp() = default;
  Mlp(std::vector<int> layers, Activation act, double bias = 1.0);
  double& w(int k, int i, int j) { return W[k][static_cast<size_t>(i) * layers[k + 1] + j]; }
  // a[0] = [in, bias]; a[k+1] = f(a[k] · W[k]) with the bias slot kept.
  void forward(const std::vector<double>& in);
  // §2.7 train2 as coded: e_out = target − y, backprop through every layer (input layer included,
  // with the old weights), then ΔW = η·outer(a_k, δ_{k+1}) + μ·ΔW_prev and W += ΔW for every k.
  // `extra_hidden_delta` (optional) is added to the delta of layer `extra_layer` before it is
  // propagated further down (the merged readout backprop).
  void train(const std::vector<double>& target, double eta, double mu,
             const std::vector<double>* extra_hidden_delta = nullptr, int extra_layer = -1);
  // Only the W0 update with a given delta for layer 1 (the reference's second W0 update, §2.8).
  void update_first(const std::vector<double>& delta1, double eta, double mu);
  // ½‖target − y‖² at the current activations.
  double loss(const std::vector<double>& target) const;
};

// A whole PVM in double, stepped in the reference's order: execute0 (forward, publish) for all units,
// then execute1 (signal, training, features) and execute2 (context) for all units.
class RefNetwork {
 public:
  explicit RefNetwork(const ModelSpec& spec);
  // Where the fast network keeps each matrix: {W offset, M offset} of every unit's predictor
  // matrices then readout matrices, units in order; each matrix output-major (W[j][i] at j*in + i).
  using MatrixOffsets = std::vector<std::pair<size_t, size_t>>;
  // Copies weights and momenta from the fast network's params arena.
  void load_params(const std::vector<float>& params, const MatrixOffsets& where);
  // Weights and momenta in the fast network's arena layout (`size` values, `where` as above).
  std::vector<double> params(const MatrixOffsets& where, size_t size) const;
  // One step. frame: input_size² × channels uint8 HWC. teach: per layer heatmap or nullptr.
  void step(const uint8_t* frame, const std::vector<const float*>* teach = nullptr);

  std::vector<double> layer_lr;
  double readout_lr = 0.0;
  double lateral_factor = 0.0;
  double feedback_factor = 0.0;
  std::vector<double> prediction_error;   // per layer, last step
  std::vector<double> persistence_error;  // per layer, last step
  int64_t steps = 0;

 private:
  struct Unit {
    Mlp pred, readout;
    bool has_readout = false;
    std::vector<double> inputs, context;  // built in execute1 / execute2
    std::vector<double> past, integ, P;   // per signal value
    std::vector<double> norm_min, norm_max;
    std::vector<std::vector<std::vector<double>>> fifo;  // predict_two_steps: saved activations
    std::vector<double> ro;
  };
  ModelSpec spec_;
  Topology topo_;
  std::vector<Unit> units_;
  std::vector<std::vector<double>> pub_;  // published hidden per unit
  std::vector<double> prev_lr_;
};

}  // namespace pvm::ref
