// Double-precision reference of the unit maths and of the three-phase step (see reference.h).
#include "pvm/reference.h"

#include <algorithm>
#include <cmath>

namespace pvm::ref {

double activate(double s, Activation a) {
  if (a == Activation::kPoly) return s / (2.0 * (std::fabs(s) + 1.0)) + 0.5;
  return 1.0 / (1.0 + std::exp(-s));
}

double derivative_from_output(double y, Activation a) {
  if (a == Activation::kLogistic) return y * (1.0 - y);
  const double u = 2.0 * y - 1.0;
  if (u >= 1.0 || u <= -1.0) return 0.0;
  const double s = (y >= 0.5) ? u / (1.0 - u) : u / (1.0 + u);
  const double d = std::fabs(s) + 1.0;
  return 1.0 / (2.0 * d * d);
}

Mlp::Mlp(std::vector<int> l, Activation ac, double b) : layers(std::move(l)), act(ac), bias(b) {
  const size_t K = layers.size() - 1;
  W.resize(K);
  M.resize(K);
  for (size_t k = 0; k < K; ++k) {
    W[k].assign(static_cast<size_t>(layers[k] + 1) * layers[k + 1], 0.0);
    M[k].assign(W[k].size(), 0.0);
  }
  a.resize(layers.size());
  delta.resize(layers.size());
  for (size_t k = 0; k < layers.size(); ++k) {
    a[k].assign(layers[k] + 1, 0.0);
    a[k][layers[k]] = bias;
    delta[k].assign(layers[k] + 1, 0.0);
  }
}

void Mlp::forward(const std::vector<double>& in) {
  for (int i = 0; i < layers[0]; ++i) a[0][i] = in[i];
  for (size_t k = 0; k + 1 < layers.size(); ++k) {
    const int rows = layers[k] + 1, cols = layers[k + 1];
    for (int j = 0; j < cols; ++j) {
      double s = 0.0;
      for (int i = 0; i < rows; ++i) s += a[k][i] * W[k][static_cast<size_t>(i) * cols + j];
      a[k + 1][j] = activate(s, act);
    }
  }
}

void Mlp::train(const std::vector<double>& target, double eta, double mu, const std::vector<double>* extra,
                int extra_layer) {
  const size_t K = layers.size() - 1;
  for (int j = 0; j < layers[K]; ++j) delta[K][j] = derivative_from_output(a[K][j], act) * (target[j] - a[K][j]);
  for (size_t k = K; k-- > 0;) {
    const int rows = layers[k] + 1, cols = layers[k + 1];
    for (int i = 0; i < rows; ++i) {
      double e = 0.0;
      for (int j = 0; j < cols; ++j) e += W[k][static_cast<size_t>(i) * cols + j] * delta[k + 1][j];
      delta[k][i] = derivative_from_output(a[k][i], act) * e;
    }
    if (extra && static_cast<int>(k) == extra_layer)
      for (int i = 0; i < layers[k]; ++i) delta[k][i] += (*extra)[i];
  }
  for (size_t k = 0; k < K; ++k) {
    const int rows = layers[k] + 1, cols = layers[k + 1];
    for (int i = 0; i < rows; ++i)
      for (int j = 0; j < cols; ++j) {
        const size_t idx = static_cast<size_t>(i) * cols + j;
        const double d = eta * a[k][i] * delta[k + 1][j] + mu * M[k][idx];
        M[k][idx] = d;
        W[k][idx] += d;
      }
  }
}

void Mlp::update_first(const std::vector<double>& delta1, double eta, double mu) {
  const int rows = layers[0] + 1, cols = layers[1];
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) {
      const size_t idx = static_cast<size_t>(i) * cols + j;
      const double d = eta * a[0][i] * delta1[j] + mu * M[0][idx];
      M[0][idx] = d;
      W[0][idx] += d;
    }
}

double Mlp::loss(const std::vector<double>& target) const {
  const size_t K = layers.size() - 1;
  double l = 0.0;
  for (int j = 0; j < layers[K]; ++j) l += 0.5 * (target[j] - a[K][j]) * (target[j] - a[K][j]);
  return l;
}

// ---------------------------------------------------------------------------------------------

RefNetwork::RefNetwork(const ModelSpec& spec) : spec_(spec), topo_(build_topology(spec)) {
  const int H = topo_.hidden_size;
  layer_lr.assign(topo_.layers.size(), 0.0);
  prediction_error.assign(topo_.layers.size(), 0.0);
  persistence_error.assign(topo_.layers.size(), 0.0);
  units_.resize(topo_.units.size());
  pub_.assign(topo_.units.size(), std::vector<double>(H, 0.0));
  const bool paper_rbias_free = spec.bias_free_readout && spec.preset == Preset::kPaper;
  for (size_t u = 0; u < units_.size(); ++u) {
    const UnitTopology& ut = topo_.units[u];
    Unit& U = units_[u];
    U.pred = Mlp(ut.predictor_layers, spec.activation, spec.bias_free ? 0.0 : 1.0);
    U.has_readout = !ut.readout_layers.empty();
    if (U.has_readout) U.readout = Mlp(ut.readout_layers, spec.activation, paper_rbias_free ? 0.0 : 1.0);
    U.inputs.assign(ut.features_per_block * ut.signal_size, 0.0);
    U.context.assign(ut.context_size, 0.0);
    U.past.assign(ut.signal_size, 0.0);
    U.integ.assign(ut.signal_size, 0.0);
    U.P.assign(ut.signal_size, 0.0);
    U.norm_min.assign(H, 0.0);
    U.norm_max.assign(H, 1.0);
  }
}

// The fast network's arena holds each matrix output-major (W[j][i] at j*in + i) while the reference
// keeps the input-major form of the spec (W[i][j] at i*out + j); the two functions below transpose.
void RefNetwork::load_params(const std::vector<float>& params, const MatrixOffsets& where) {
  size_t q = 0;
  auto take = [&](Mlp& m) {
    for (size_t k = 0; k < m.W.size(); ++k, ++q) {
      const size_t in = static_cast<size_t>(m.layers[k]) + 1, out = static_cast<size_t>(m.layers[k + 1]);
      const auto [w, mo] = where.at(q);
      for (size_t i = 0; i < in; ++i)
        for (size_t j = 0; j < out; ++j) {
          m.W[k][i * out + j] = params.at(w + j * in + i);
          m.M[k][i * out + j] = params.at(mo + j * in + i);
        }
    }
  };
  for (Unit& U : units_) {
    take(U.pred);
    if (U.has_readout) take(U.readout);
  }
}

std::vector<double> RefNetwork::params(const MatrixOffsets& where, size_t size) const {
  std::vector<double> out(size, 0.0);
  size_t q = 0;
  auto put = [&](const Mlp& m) {
    for (size_t k = 0; k < m.W.size(); ++k, ++q) {
      const size_t in = static_cast<size_t>(m.layers[k]) + 1, n = static_cast<size_t>(m.layers[k + 1]);
      const auto [w, mo] = where.at(q);
      for (size_t j = 0; j < n; ++j)
        for (size_t i = 0; i < in; ++i) {
          out.at(w + j * in + i) = m.W[k][i * n + j];
          out.at(mo + j * in + i) = m.M[k][i * n + j];
        }
    }
  };
  for (const Unit& U : units_) {
    put(U.pred);
    if (U.has_readout) put(U.readout);
  }
  return out;
}

void RefNetwork::step(const uint8_t* frame, const std::vector<const float*>* teach) {
  const int H = topo_.hidden_size;
  const size_t nu = units_.size();
  const bool two = spec_.predict_two_steps;
  const double mu = spec_.momentum;
  if (prev_lr_.empty()) prev_lr_ = layer_lr;

  // execute0: forward from the inputs and context built in the previous step; publish.
  for (size_t u = 0; u < nu; ++u) {
    const UnitTopology& ut = topo_.units[u];
    Unit& U = units_[u];
    std::vector<double> in = U.inputs;
    in.insert(in.end(), U.context.begin(), U.context.end());
    U.pred.forward(in);
    if (two) U.fifo.push_back(U.pred.a);
    const std::vector<double>& h = U.pred.a[ut.hidden_layer_index];
    const std::vector<double>& y = U.pred.a.back();
    if (spec_.normalize_output) {
      if (prev_lr_[ut.layer] != 0.0)
        for (int j = 0; j < H; ++j) {
          U.norm_min[j] = std::min(h[j], U.norm_min[j]) + 1e-6;
          U.norm_max[j] = std::max(h[j], U.norm_max[j]) - 1e-6;
        }
      for (int j = 0; j < H; ++j) pub_[u][j] = (h[j] - U.norm_min[j]) / (U.norm_max[j] - U.norm_min[j]);
    } else {
      for (int j = 0; j < H; ++j) pub_[u][j] = h[j];
    }
    for (int i = 0; i < ut.signal_size; ++i) U.P[i] = std::clamp(y[i], 0.0, 1.0);
    if (U.has_readout) {
      U.readout.forward(std::vector<double>(h.begin(), h.begin() + H));
      U.ro = U.readout.a.back();
    }
  }

  // execute1: signal, training, features; execute2: context. Both only read what execute0 published.
  std::vector<double> err_sum(topo_.layers.size(), 0.0), pers_sum(topo_.layers.size(), 0.0);
  std::vector<long> count(topo_.layers.size(), 0);
  for (size_t u = 0; u < nu; ++u) {
    const UnitTopology& ut = topo_.units[u];
    Unit& U = units_[u];
    std::vector<double> S;
    if (ut.layer == 0) {
      const int b = spec_.input_block_size, ch = topo_.input_channels, side = topo_.input_size;
      for (int r = 0; r < b; ++r)
        for (int c = 0; c < b; ++c)
          for (int k = 0; k < ch; ++k)
            S.push_back(frame[(static_cast<size_t>(ut.tile_row + r) * side + ut.tile_col + c) * ch + k] / 255.0);
    } else {
      for (int src : ut.signal_units) S.insert(S.end(), pub_[src].begin(), pub_[src].end());
    }
    for (int i = 0; i < ut.signal_size; ++i) {
      err_sum[ut.layer] += std::fabs(S[i] - U.P[i]);
      pers_sum[ut.layer] += std::fabs(S[i] - U.past[i]);
    }
    count[ut.layer] += ut.signal_size;

    const double lr = layer_lr[ut.layer];
    // Readout first: its input-layer delta is what the predictor receives (§2.8).
    std::vector<double> rdelta;
    bool have_rdelta = false;
    if (U.has_readout && teach && (*teach)[ut.layer] && readout_lr != 0.0) {
      const int r = ut.readout_side, side = topo_.layers[ut.layer].heatmap_side;
      std::vector<double> t;
      for (int i = 0; i < r; ++i)
        for (int j = 0; j < r; ++j)
          t.push_back((*teach)[ut.layer][(ut.readout_row + i) * side + ut.readout_col + j]);
      U.readout.train(t, readout_lr, mu);
      if (spec_.readout_backprop && lr != 0.0) {
        rdelta.assign(U.readout.delta[0].begin(), U.readout.delta[0].begin() + H);
        have_rdelta = true;
      }
    }
    if (lr != 0.0) {
      std::vector<double> target;
      if (two) {
        target = U.past;
        target.insert(target.end(), S.begin(), S.end());
      } else if (spec_.autoencoder) {
        target = U.past;
      } else {
        target = S;
      }
      bool can = true;
      std::vector<std::vector<double>> current;
      if (two) {
        if (U.fifo.size() < 2) {
          can = false;
        } else {
          current = U.pred.a;
          U.pred.a = U.fifo.front();
        }
      }
      if (can) {
        const bool merged = have_rdelta && spec_.readout_mode == ReadoutMode::kSingleLayer;
        U.pred.train(target, lr, mu, merged ? &rdelta : nullptr, ut.hidden_layer_index);
        if (have_rdelta && spec_.readout_mode == ReadoutMode::kMlp) U.pred.update_first(rdelta, lr, mu);
        if (two) U.pred.a = current;
      }
    }
    if (two && U.fifo.size() >= 2) U.fifo.erase(U.fifo.begin());

    // Features of S_t (§2.2).
    const bool paper_sign = spec_.error_feature_sign == ErrorSign::kPredictedMinusActual;
    const double tau = spec_.tau;
    std::vector<double> x;
    int off = 0;
    for (int n : ut.signal_block_sizes) {
      for (int i = 0; i < n; ++i) x.push_back(S[off + i]);
      if (spec_.use_derivative)
        for (int i = 0; i < n; ++i) x.push_back(0.5 * (S[off + i] - U.past[off + i]) + 0.5);
      if (spec_.use_integral)
        for (int i = 0; i < n; ++i) x.push_back(tau * U.integ[off + i] + (1.0 - tau) * S[off + i]);
      if (spec_.use_error)
        for (int i = 0; i < n; ++i)
          x.push_back(0.5 * (paper_sign ? U.P[off + i] - S[off + i] : S[off + i] - U.P[off + i]) + 0.5);
      if (spec_.use_t_minus_2_block)
        for (int i = 0; i < n; ++i) x.push_back(U.past[off + i]);
      off += n;
    }
    for (int i = 0; i < ut.signal_size; ++i) {
      U.integ[i] = tau * U.integ[i] + (1.0 - tau) * S[i];
      U.past[i] = S[i];
    }
    U.inputs = x;
    // execute2
    int k = 0;
    for (const ContextSource& c : ut.context) {
      const double f = c.kind == ContextKind::kLateral ? lateral_factor : feedback_factor;
      for (int j = 0; j < H; ++j) U.context[k++] = f * pub_[c.unit][j];
    }
  }
  for (size_t l = 0; l < topo_.layers.size(); ++l) {
    prediction_error[l] = count[l] ? err_sum[l] / count[l] : 0.0;
    persistence_error[l] = count[l] ? pers_sum[l] / count[l] : 0.0;
  }
  prev_lr_ = layer_lr;
  ++steps;
}

}  // namespace pvm::ref
