// Network state and the step: single-visit order (the fast path) and the reference's three-phase
// order (for the equivalence test). See network.h for the contract.
#include "pvm/network.h"

#include <fmt/format.h>
#include <sched.h>
#include <unistd.h>
#include <xxhash.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <condition_variable>
#include <mutex>
#include <sstream>
#include <thread>
#include <utility>

#include "network/features.h"
#include "pvm/errors.h"
#include "pvm/rng.h"

namespace pvm {

// ---------------------------------------------------------------------------------------------
// Thread pool: a fixed set of workers (each starts a step with a contiguous, cost-balanced range of
// units and then takes units from the back of the others': Network::run_worker).
// run() executes fn(worker) on every worker (the caller is worker 0) and returns after all finish.
//
// Hand-offs spin briefly before they sleep: a worker waits for the next step by polling the
// generation for up to kSpinMicroseconds, and the caller waits for the last worker the same way,
// before either blocks on its condition variable. A blocked hand-off (futex wake plus the scheduler)
// took about 38 us per step on the 2-vCPU development VM against 5 us spinning (a 500 us task handed
// back and forth), and a step of paper_green_ball at 2 threads is about 1 ms (docs/performance.md).
// A waiter whose spin ran out (the caller decodes video between steps, or another process holds the
// CPUs) does not spin for its next kRestAfterTimeout hand-offs, so a busy host loses at most a short
// spin in every 16; the spin also yields the CPU every few microseconds. No spinning with more
// workers than CPUs. Spinning changes only when a worker starts, not what a visit computes.
struct Network::Pool {
  static constexpr int kSpinMicroseconds = 100;
  static constexpr int kRestAfterTimeout = 15;
  explicit Pool(int n) : n_(n), spin_(n <= available_cpus()) {
    for (int w = 1; w < n_; ++w) threads_.emplace_back([this, w] { loop(w); });
  }
  ~Pool() {
    {
      std::lock_guard<std::mutex> lk(mu_);
      quit_ = true;
      generation_.fetch_add(1, std::memory_order_release);
    }
    cv_.notify_all();
    for (auto& t : threads_) t.join();
  }
  // A plain function pointer and context (no std::function): nothing is allocated per step.
  using Task = void (*)(void* ctx, int worker);
  void run(Task fn, void* ctx) {
    if (n_ == 1) {
      fn(ctx, 0);
      return;
    }
    {
      std::lock_guard<std::mutex> lk(mu_);
      fn_ = fn;
      ctx_ = ctx;
      pending_.store(n_ - 1, std::memory_order_relaxed);
      generation_.fetch_add(1, std::memory_order_release);
    }
    cv_.notify_all();  // no system call while no worker sleeps
    std::exception_ptr mine;
    try {
      fn(ctx, 0);
    } catch (...) {
      mine = std::current_exception();
    }
    if (!spin_until(caller_rest_, [this] { return pending_.load(std::memory_order_acquire) == 0; })) {
      std::unique_lock<std::mutex> lk(mu_);
      done_cv_.wait(lk, [this] { return pending_.load(std::memory_order_acquire) == 0; });
    }
    std::exception_ptr theirs;
    {
      std::lock_guard<std::mutex> lk(mu_);
      fn_ = nullptr;
      theirs = std::exchange(error_, nullptr);  // cleared even when the caller's own error wins
    }
    if (mine) std::rethrow_exception(mine);
    if (theirs) std::rethrow_exception(theirs);
  }
  int size() const { return n_; }

 private:
  static int available_cpus() {
#if defined(__linux__)
    cpu_set_t set;
    if (sched_getaffinity(0, sizeof set, &set) == 0) return CPU_COUNT(&set);
#endif
    const unsigned hc = std::thread::hardware_concurrency();
    return hc == 0 ? 1 : static_cast<int>(hc);
  }
  static void cpu_relax() {
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#elif defined(__aarch64__)
    asm volatile("yield");
#endif
  }
  // Polls done() for up to kSpinMicroseconds, unless spinning is off or this waiter's `rest` says to
  // skip it (after a spin that ran out); true once done() holds.
  template <class Done>
  bool spin_until(int& rest, Done done) const {
    if (!spin_ || rest > 0) {
      rest = std::max(0, rest - 1);
      return done();
    }
    const auto until = std::chrono::steady_clock::now() + std::chrono::microseconds(kSpinMicroseconds);
    for (;;) {
      for (int i = 0; i < 64; ++i) {
        if (done()) return true;
        cpu_relax();
      }
      if (std::chrono::steady_clock::now() >= until) {
        if (done()) return true;
        rest = kRestAfterTimeout;
        return false;
      }
      std::this_thread::yield();  // another thread that needs this CPU gets it
    }
  }
  void loop(int w) {
    uint64_t seen = 0;
    int rest = 0;
    for (;;) {
      Task fn;
      void* ctx;
      spin_until(rest, [&] { return generation_.load(std::memory_order_acquire) != seen; });
      {
        std::unique_lock<std::mutex> lk(mu_);
        cv_.wait(lk, [&] { return generation_.load(std::memory_order_relaxed) != seen; });
        seen = generation_.load(std::memory_order_relaxed);
        if (quit_) return;
        fn = fn_;
        ctx = ctx_;
      }
      try {
        fn(ctx, w);
      } catch (...) {
        std::lock_guard<std::mutex> lk(mu_);
        if (!error_) error_ = std::current_exception();
      }
      if (pending_.fetch_sub(1, std::memory_order_acq_rel) == 1) {
        // The caller checks pending_ under the mutex before it sleeps: taking the mutex here means it
        // is either not yet checking or already waiting, so the notification is not lost.
        { std::lock_guard<std::mutex> lk(mu_); }
        done_cv_.notify_one();
      }
    }
  }
  int n_;
  bool spin_;
  int caller_rest_ = 0;  // the caller's hand-offs left without spinning
  std::vector<std::thread> threads_;
  std::mutex mu_;
  std::condition_variable cv_, done_cv_;
  Task fn_ = nullptr;
  void* ctx_ = nullptr;
  std::atomic<uint64_t> generation_{0};
  std::atomic<int> pending_{0};
  bool quit_ = false;
  std::exception_ptr error_;
};

// What is left of a worker's range in the current step, [next, end), packed in one word so that its
// owner taking units from the front and another worker taking them from the back agree through one
// compare-and-swap each; a cache line of its own.
struct alignas(64) Network::Claim {
  std::atomic<uint64_t> word{0};
  static uint64_t pack(int next, int end) {
    return (static_cast<uint64_t>(static_cast<uint32_t>(next)) << 32) | static_cast<uint32_t>(end);
  }
  static int next(uint64_t w) { return static_cast<int>(w >> 32); }
  static int end(uint64_t w) { return static_cast<int>(w & 0xffffffffu); }
};

// Per-worker scratch vectors, sized for the largest unit; never reallocated during steps.
struct Network::Scratch {
  std::vector<float> sig, old_past, target, err, teach, readout_hidden_delta, acc;
  std::vector<float> set;  // an inference-only network's activation set (worker_set)
  std::vector<std::vector<float>> delta;   // predictor deltas per layer
  std::vector<std::vector<float>> rdelta;  // readout deltas per layer
  // Phase timing (set_phase_timing): this worker's sums, and the W0 pass's bounds in the current visit.
  PhaseSeconds phases;
  std::chrono::steady_clock::time_point w0_begin, w0_end;
  int64_t taken_over = 0;  // units this worker took from the back of another's range
};

namespace {

int resolve_threads(int threads) {
  if (threads > 0) return threads;
  unsigned hc = std::thread::hardware_concurrency();
  return hc == 0 ? 1 : static_cast<int>(hc);
}

float clip01(float v) { return v < 0.0f ? 0.0f : (v > 1.0f ? 1.0f : v); }

}  // namespace

static void size_scratch(const Topology& topo, std::vector<std::unique_ptr<Network::Scratch>>& out, int n);

// ---------------------------------------------------------------------------------------------

Network::Network(const ModelSpec& spec, uint64_t seed, int threads, NetworkOptions options)
    : spec_(spec), topo_(build_topology(spec)), seed_(seed), options_(options) {
  const std::string& src = spec.source;
  if (spec.use_global_backprop)
    throw UnsupportedError(src + ": use_global_backprop = 1 is not supported yet — set it to 0");
  if (spec.feed_context_in_complex_layer)
    throw UnsupportedError(src + ": feed_context_in_complex_layer = 1 is not supported yet — set it to 0");
  if (spec.readout_depth != 1)
    throw UnsupportedError(src + ": readout_depth > 1 is not supported yet — set it to 1");
  if (spec.predict_two_steps && spec.autoencoder)
    throw UnsupportedError(src + ": predict_two_steps together with autoencoder is not supported — choose one");
  if (spec.readout_backprop && (spec.predict_two_steps || spec.unit_type == UnitType::kComplex))
    throw UnsupportedError(src +
                           ": readout-error backprop (readout_backprop / backpropagate_readout_error) is only "
                           "supported for simple units predicting one step — set it to 0");
  lag_ = spec.predict_two_steps ? 2 : 1;
  learning_.layer_lr.assign(topo_.layers.size(), 0.0);
  stats_.prediction_error.assign(topo_.layers.size(), 0.0);
  stats_.persistence_error.assign(topo_.layers.size(), 0.0);
  stats_.readout_error.assign(topo_.layers.size(), 0.0);
  build_layouts();
  init_weights();
  set_threads(threads);
}

Network::~Network() = default;

int Network::threads() const { return pool_ ? pool_->size() : 1; }

void Network::set_threads(int threads) {
  int n = std::min<int>(resolve_threads(threads), static_cast<int>(topo_.units.size()));
  n = std::max(n, 1);
  pool_ = std::make_unique<Pool>(n);
  size_scratch(topo_, scratch_, n);
  size_t set = 0;
  for (const UnitLayout& L : layouts_) set = std::max(set, L.ring_stride);
  for (auto& sc : scratch_) sc->set.assign(options_.inference_only ? set : 0, 0.0f);
  // Cost-balanced contiguous ranges of units per worker, where each starts a step (run_worker).
  ranges_.clear();
  double total = 0.0;
  for (const auto& L : layouts_) total += L.cost;
  int begin = 0;
  double acc = 0.0;
  const int nunits = static_cast<int>(layouts_.size());
  for (int w = 0; w < n; ++w) {
    const double goal = total * (w + 1) / n;
    int end = begin;
    while (end < nunits && (w == n - 1 || acc + layouts_[end].cost * 0.5 <= goal)) acc += layouts_[end++].cost;
    ranges_.emplace_back(begin, end);
    begin = end;
  }
  claims_ = std::make_unique<Claim[]>(n);
}

void Network::set_worker_ranges(const std::vector<std::pair<int, int>>& ranges) {
  const int nunits = static_cast<int>(layouts_.size());
  bool ok = static_cast<int>(ranges.size()) == threads();
  int at = 0;
  for (const auto& [b, e] : ranges) {
    ok = ok && b == at && e >= b;
    at = e;
  }
  if (!ok || at != nunits)
    throw UsageError(fmt::format("worker ranges must be {} contiguous [begin, end) ranges covering units 0 to {}",
                                 threads(), nunits));
  ranges_ = ranges;
}

int64_t Network::units_taken_over() const {
  int64_t n = 0;
  for (const auto& s : scratch_) n += s->taken_over;
  return n;
}

// A model whose arrays exceed the machine's memory fails here, before any is allocated, with its size,
// rather than after minutes of paging or at the kernel's out-of-memory killer.
void check_fits_in_memory(const ModelSpec& spec, size_t floats, bool inference_only) {
  const long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGE_SIZE);
  if (pages <= 0 || page <= 0) return;
  const double have = static_cast<double>(pages) * static_cast<double>(page);
  const double need = 4.0 * static_cast<double>(floats);
  if (need <= have) return;
  throw SpecError(fmt::format("{}: the model needs {:.1f} GB for its {} and state, more than this machine's {:.1f} GB "
                              "of memory — choose a smaller model (pvm info {} shows its size layer by layer)",
                              spec.source, need / 1e9, inference_only ? "weights" : "weights, momenta", have / 1e9,
                              spec.source));
}

void Network::build_layouts() {
  const int H = topo_.hidden_size;
  const size_t nunits = topo_.units.size();
  layouts_.resize(nunits);
  // The params arena: every weight matrix of every unit, then (unless inference-only) every momentum
  // buffer in the same order, so M = W + momentum_offset (weight_count rounded up to 16 floats). Units follow each other in index order (a
  // worker's range is contiguous), and a unit's matrices are in the order a learning visit first
  // streams them: readout last-to-first, predictor last-to-first, W0 last. The weight and momentum
  // streams of a worker thus run forward through memory without gaps, unit after unit, and the
  // software prefetch a fixed distance ahead always lands on the next data the step needs.
  size_t p = 0, s = 0, r = 0;
  for (size_t u = 0; u < nunits; ++u) {
    const UnitTopology& ut = topo_.units[u];
    UnitLayout& L = layouts_[u];
    L.param_begin = p;
    auto make_mats = [&](const std::vector<int>& layers, std::vector<UnitLayout::Mat>& mats) {
      for (size_t k = 0; k + 1 < layers.size(); ++k) {
        UnitLayout::Mat m;
        m.in = layers[k] + 1;
        m.out = layers[k + 1];
        mats.push_back(m);
      }
    };
    make_mats(ut.predictor_layers, L.predictor);
    make_mats(ut.readout_layers, L.readout);
    for (size_t k = L.readout.size(); k-- > 0;) {
      L.readout[k].w = p;
      p += L.readout[k].size();
    }
    for (size_t k = L.predictor.size(); k-- > 0;) {
      L.predictor[k].w = p;
      p += L.predictor[k].size();
    }
    L.param_end = p;
    L.state_begin = s;
    L.ring = s;
    L.ring_stride = 0;
    for (int n : ut.predictor_layers) {
      L.act_offset.push_back(L.ring_stride);
      L.ring_stride += static_cast<size_t>(n) + 1;
    }
    s += L.ring_stride * static_cast<size_t>(ring_slots());
    L.readout_acts = s;
    size_t ro = 0;
    for (int n : ut.readout_layers) {
      L.readout_act_offset.push_back(ro);
      ro += static_cast<size_t>(n) + 1;
    }
    s += ro;
    L.past = s;
    s += ut.signal_size;
    L.integral = s;
    s += ut.signal_size;
    L.pred = s;
    s += ut.signal_size;
    L.norm_min = s;
    s += H;
    L.norm_max = s;
    s += H;
    L.state_end = s;
    L.readout_pub = r;
    r += static_cast<size_t>(ut.readout_side) * ut.readout_side;
    const int H = topo_.hidden_size;
    L.lateral_rows_begin = ut.features_per_block * ut.signal_size;
    int lat = 0;
    for (const ContextSource& c : ut.context) lat += c.kind == ContextKind::kLateral ? 1 : 0;
    L.lateral_rows_end = L.lateral_rows_begin + lat * H;
    L.other_rows_end = L.lateral_rows_begin + static_cast<int>(ut.context.size()) * H;
  }
  weight_count_ = p;
  // Momenta start a whole number of cache lines after the weights, so every matrix's M rows sit at the
  // same offset within their lines as its W rows (the fused update kernels read and write both a
  // line at a time). The gap (fewer than 16 floats) stays 0.
  const size_t mom_offset = (p + 15) / 16 * 16;
  momentum_offset_ = mom_offset;
  for (UnitLayout& L : layouts_) {
    for (auto* mats : {&L.predictor, &L.readout})
      for (UnitLayout::Mat& m : *mats) m.m = options_.inference_only ? m.w : m.w + mom_offset;
    L.momentum_begin = options_.inference_only ? L.param_begin : L.param_begin + mom_offset;
    L.momentum_end = options_.inference_only ? L.param_end : L.param_end + mom_offset;
    L.cost = 4.0 * static_cast<double>(L.ring_stride) +
             static_cast<double>(L.param_end - L.param_begin) * (options_.inference_only ? 1.0 : 2.0);
  }
  if (!options_.inference_only) p = mom_offset + p;
  check_fits_in_memory(spec_, p + s + 2 * nunits * static_cast<size_t>(H) + 2 * r, options_.inference_only);
  params_.assign(p, 0.0f);
  state_.assign(s, 0.0f);
  readout_pub_total_ = r;
  pub_hidden_.assign(2 * nunits * static_cast<size_t>(H), 0.0f);
  pub_readout_.assign(2 * r, 0.0f);
  unit_err_.assign(nunits, 0.0);
  unit_pers_.assign(nunits, 0.0);
  unit_rerr_.assign(nunits, 0.0);
  unit_bad_.assign(nunits, 0);
  unit_bad_what_.assign(nunits, std::string());

  // Constant slots: bias activations (1, or 0 with bias_free), normalisation range [0, 1].
  const float pbias = spec_.bias_free ? 0.0f : 1.0f;
  const float rbias = spec_.bias_free_readout && spec_.preset == Preset::kPaper ? 0.0f : 1.0f;
  for (size_t u = 0; u < nunits; ++u) {
    const UnitTopology& ut = topo_.units[u];
    UnitLayout& L = layouts_[u];
    for (int slot_i = 0; slot_i < ring_slots(); ++slot_i) {
      float* set = &state_[L.ring + slot_i * L.ring_stride];
      for (size_t k = 0; k < ut.predictor_layers.size(); ++k)
        set[L.act_offset[k] + ut.predictor_layers[k]] = pbias;
    }
    for (size_t k = 0; k < ut.readout_layers.size(); ++k)
      state_[L.readout_acts + L.readout_act_offset[k] + ut.readout_layers[k]] = rbias;
    for (int j = 0; j < H; ++j) {
      state_[L.norm_min + j] = 0.0f;
      state_[L.norm_max + j] = 1.0f;
    }
  }
}

void Network::init_weights() {
  for (size_t u = 0; u < layouts_.size(); ++u) {
    UnitRng rng(seed_, static_cast<uint64_t>(u));
    auto init = [&](const std::vector<UnitLayout::Mat>& mats) {
      for (const auto& m : mats) {
        // Drawn input by input (for each input, every output), stored output-major.
        const double scale = 2.0 / std::sqrt(static_cast<double>(std::max(1, m.in - 1)));
        float* w = &params_[m.w];
        for (int i = 0; i < m.in; ++i)
          for (int j = 0; j < m.out; ++j)
            w[static_cast<size_t>(j) * m.in + i] = static_cast<float>((rng.uniform() - 0.5) * scale);
      }
    };
    init(layouts_[u].predictor);
    init(layouts_[u].readout);
  }
}

// ---------------------------------------------------------------------------------------------
// Pieces of a unit's work.

void Network::gather_signal(int u, const uint8_t* frame, const float* pub_in, float* sig) const {
  const UnitTopology& ut = topo_.units[u];
  const int H = topo_.hidden_size;
  if (learning_.deep_dream) {
    const float* pred = &state_[layouts_[u].pred];
    for (int i = 0; i < ut.signal_size; ++i) sig[i] = pred[i];
    return;
  }
  if (ut.layer == 0) {
    const int b = spec_.input_block_size;
    const int ch = topo_.input_channels;
    const int side = topo_.input_size;
    // Row by row, the frame bytes and the signal declared apart (__restrict) so that the conversion
    // vectorises (a uint8_t may alias anything, which kept it scalar): x1.02-1.03 frozen together with
    // the branch-free all_finite.
    const int w = b * ch;
    for (int r = 0; r < b; ++r) {
      const uint8_t* __restrict row = frame + (static_cast<size_t>(ut.tile_row + r) * side + ut.tile_col) * ch;
      float* __restrict out = sig + static_cast<size_t>(r) * w;
      for (int c = 0; c < w; ++c) out[c] = static_cast<float>(row[c]) / 255.0f;
    }
  } else {
    int k = 0;
    for (int src : ut.signal_units) {
      const float* h = pub_in + static_cast<size_t>(src) * H;
      for (int j = 0; j < H; ++j) sig[k++] = h[j];
    }
  }
}

// Features of S_t (§2.2) and the context (§2.3) into the next input vector; updates past and the
// integral; records the layer statistics. Keeps S_{t-1} in s.old_past for the training targets.
void Network::build_next_input(int u, const float* sig, const float* pub_in, float* a_new, Scratch& s) {
  const UnitTopology& ut = topo_.units[u];
  const UnitLayout& L = layouts_[u];
  const int H = topo_.hidden_size;
  float* past = &state_[L.past];
  float* integ = &state_[L.integral];
  const float* pred = &state_[L.pred];
  features::Options o;
  o.derivative = spec_.use_derivative;
  o.integral = spec_.use_integral;
  o.error = spec_.use_error;
  o.t_minus_2 = spec_.use_t_minus_2_block;
  o.predicted_minus_actual = spec_.error_feature_sign == ErrorSign::kPredictedMinusActual;
  o.tau = static_cast<float>(spec_.tau);
  const features::Unit fu{sig, past, integ, pred, a_new, s.old_past.data(), ut.signal_size,
                          ut.signal_block_sizes.data(), static_cast<int>(ut.signal_block_sizes.size())};
  double err = 0.0, pers = 0.0;
  int k = features::one_pass(o, fu, err, pers);
  unit_err_[u] = err;
  unit_pers_[u] = pers;
  const float lat = static_cast<float>(learning_.lateral_factor);
  const float fb = static_cast<float>(learning_.feedback_factor);
  for (const ContextSource& c : ut.context) {
    const float f = c.kind == ContextKind::kLateral ? lat : fb;
    const float* h = pub_in + static_cast<size_t>(c.unit) * H;
    if (f == 0.0f) {
      for (int j = 0; j < H; ++j) a_new[k + j] = 0.0f;
    } else {
      for (int j = 0; j < H; ++j) a_new[k + j] = f * h[j];
    }
    k += H;
  }
  // a_new[k] is the bias slot, constant since construction.
}

const float* Network::teach_patch(int u, const std::vector<const float*>* teach, Scratch& s) const {
  const UnitTopology& ut = topo_.units[u];
  if (!teach || ut.readout_side == 0) return nullptr;
  const float* map = (*teach).at(ut.layer);
  if (!map) return nullptr;
  const int r = ut.readout_side;
  const int side = topo_.layers[ut.layer].heatmap_side;
  for (int i = 0; i < r; ++i)
    for (int j = 0; j < r; ++j) s.teach[i * r + j] = map[(ut.readout_row + i) * side + ut.readout_col + j];
  return s.teach.data();
}

// Forward pass of every predictor layer of an activation set (execute0 without publishing).
void Network::forward_unit(int u, float* set) {
  const UnitLayout& L = layouts_[u];
  for (size_t k = 0; k < L.predictor.size(); ++k) {
    const auto& m = L.predictor[k];
    forward_matrix(set + L.act_offset[k], MatrixView{&params_[m.w], &params_[m.m], m.in, m.out},
                   set + L.act_offset[k + 1], spec_.activation);
  }
}

// How much of the next unit's W0 a frozen visit prefetches during its last forward pass: 8 KiB. (With
// the four-row forward kernel 32 KiB paid most: +4-11 % steps/s against none. The frame kernel
// prefetches 4 KB ahead of its own stream, and against 32 KiB, alternated in one process, 8 KiB gave
// x1.01-1.03 frozen at 1 and 2 threads, 16 KiB x0.99-1.05, none x0.99-1.04, 64 KiB x0.97-0.98.)
constexpr size_t kNextW0PrefetchFloats = 2048;

void Network::train_and_forward(int u, const float* sig, const float* teach, float* a_train, float* a_new,
                                bool fused, Scratch& s, int next_unit) {
  const UnitTopology& ut = topo_.units[u];
  const UnitLayout& L = layouts_[u];
  const Activation act = spec_.activation;
  const int H = topo_.hidden_size;
  const int hi = ut.hidden_layer_index;
  const size_t K = L.predictor.size();
  const float lr = static_cast<float>(learning_.effective_lr(ut.layer));
  const float rlr = static_cast<float>(learning_.effective_readout_lr());
  const float mu = static_cast<float>(spec_.momentum);
  auto view = [&](const UnitLayout::Mat& m) { return MatrixView{&params_[m.w], &params_[m.m], m.in, m.out}; };

  // 1. Readout training on ro(t) against the teaching patch (§2.7, §5.1).
  bool readout_delta = false;
  unit_rerr_[u] = 0.0;
  if (teach && !L.readout.empty()) {
    const int n = ut.readout_layers.back();
    const float* ro = &state_[L.readout_acts] + L.readout_act_offset[L.readout.size()];
    double e = 0.0;
    for (int j = 0; j < n; ++j) e += std::fabs(static_cast<double>(teach[j]) - ro[j]);
    unit_rerr_[u] = e;
  }
  if (teach && rlr != 0.0f && !L.readout.empty()) {
    float* ra = &state_[L.readout_acts];
    const size_t KR = L.readout.size();
    const int nout = ut.readout_layers.back();
    const float* ro = ra + L.readout_act_offset[KR];
    delta_from_target(ro, teach, s.rdelta[KR].data(), nout, act);
    const bool need_input_err = spec_.readout_backprop && lr != 0.0f && a_train;
    for (size_t k = KR; k-- > 0;) {
      const float* a = ra + L.readout_act_offset[k];
      const int rows_needed = (k > 0) ? ut.readout_layers[k] : (need_input_err ? H : 0);
      backprop_then_update_matrix(view(L.readout[k]), a, s.rdelta[k + 1].data(), rlr, mu, s.err.data(),
                                  rows_needed);
      delta_from_error(a, s.err.data(), s.rdelta[k].data(), rows_needed, act);
    }
    if (need_input_err) {
      for (int j = 0; j < H; ++j) s.readout_hidden_delta[j] = s.rdelta[0][j];
      readout_delta = true;
    }
  }

  // 2. Predictor training on the prediction of S_t (target S_t; S_{t-1} for the autoencoder;
  //    [S_{t-1}, S_t] when predicting two steps).
  const bool train = lr != 0.0f && a_train != nullptr;
  const bool merged = readout_delta && spec_.readout_mode == ReadoutMode::kSingleLayer;
  const bool second_update = readout_delta && spec_.readout_mode == ReadoutMode::kMlp;
  if (train) {
    const int nout = ut.output_size;
    const float* y = a_train + L.act_offset[K];
    if (lag_ == 2) {
      for (int i = 0; i < ut.signal_size; ++i) {
        s.target[i] = s.old_past[i];
        s.target[ut.signal_size + i] = sig[i];
      }
    } else if (spec_.autoencoder) {
      for (int i = 0; i < nout; ++i) s.target[i] = s.old_past[i];
    } else {
      for (int i = 0; i < nout; ++i) s.target[i] = sig[i];
    }
    delta_from_target(y, s.target.data(), s.delta[K].data(), nout, act);
    for (size_t k = K - 1; k >= 1; --k) {
      const float* a = a_train + L.act_offset[k];
      const int rows = ut.predictor_layers[k];
      backprop_then_update_matrix(view(L.predictor[k]), a, s.delta[k + 1].data(), lr, mu, s.err.data(), rows);
      delta_from_error(a, s.err.data(), s.delta[k].data(), rows, act);
      if (static_cast<int>(k) == hi && merged)
        for (int j = 0; j < H; ++j) s.delta[k][j] += s.readout_hidden_delta[j];
    }
  }

  // 3. W0: update (if training) and, on the fast path, the forward pre-activation of step t+1.
  if (phase_timing_) s.w0_begin = std::chrono::steady_clock::now();
  MatrixView W0 = view(L.predictor[0]);
  float* h_new = a_new + L.act_offset[1];
  // Context inputs whose factor has been 0 in every step so far (inputs 0 now and before, momentum +0):
  // the update leaves their weights exactly as they are, so they are skipped. A forward pass alone
  // skips every context block whose factor is 0 now (its inputs are 0).
  const bool fb_now = learning_.feedback_factor != 0.0, lat_now = learning_.lateral_factor != 0.0;
  auto context_skip = [&](bool skip_lat, bool skip_fb) {
    if (skip_lat && skip_fb) return Skip{L.lateral_rows_begin, L.other_rows_end};
    if (skip_fb) return Skip{L.lateral_rows_end, L.other_rows_end};
    if (skip_lat) return Skip{L.lateral_rows_begin, L.lateral_rows_end};
    return Skip{};
  };
  const Skip skip_train = context_skip(!lateral_ever_on_ && !lat_now, !feedback_ever_on_ && !fb_now);
  const Skip skip_forward = context_skip(!lat_now, !fb_now);
  if (fused) {
    // Fetched during the W0 pass (cache hints): what the visit reads cold after it. Frozen, the unit's
    // other matrices (before W0 in the arena, read right after it; their short rows left memory
    // idle); learning, the next unit's training activations (its matrices follow in the stream).
    // Both: the state the worker's next unit starts with (input slot, past, integral, prediction).
    PrefetchRange pf;
    if (!train) pf.span[0] = {&params_[L.param_begin], &params_[L.predictor[0].w]};
    if (next_unit >= 0) {
      const UnitLayout& N = layouts_[next_unit];
      const float* in = slot(N, step_ + 1);
      if (train) {
        const float* tr = slot(N, step_ - lag_ + 1);  // train implies step_ - lag_ + 1 >= 0
        pf.span[0] = {tr, tr + N.ring_stride};
      }
      if (!options_.inference_only) pf.span[1] = {in, in + N.act_offset[1]};  // (worker_set: in cache)
      pf.span[2] = {&state_[N.readout_acts], &state_[0] + N.state_end};
    }
    if (train && second_update) {
      update2_then_forward_matrix(W0, a_train, s.delta[1].data(), s.readout_hidden_delta.data(), lr, mu, a_new,
                                  s.acc.data(), skip_train, pf);
    } else if (train) {
      update_then_forward_matrix(W0, a_train, s.delta[1].data(), lr, mu, a_new, s.acc.data(), skip_train, pf);
    } else {
      preactivate_matrix(a_new, W0, s.acc.data(), skip_forward, pf);
    }
    if (phase_timing_) s.w0_end = std::chrono::steady_clock::now();
    const int n1 = ut.predictor_layers[1];
    for (int j = 0; j < n1; ++j) h_new[j] = s.acc[j];
    activate_vector(h_new, n1, act);
    // Frozen, the last forward pass (from cache: its matrix came with W0) would leave memory idle, so it
    // fetches the start of the next unit's W0 (the W0 pass itself prefetches only one group of rows ahead).
    for (size_t k = 1; k < K; ++k) {
      float* out = a_new + L.act_offset[k + 1];
      if (!train && k + 1 == K && next_unit >= 0) {
        const UnitLayout::Mat& n0 = layouts_[next_unit].predictor[0];
        const float* w0 = &params_[n0.w];
        PrefetchRange ahead;
        ahead.span[0] = {w0, w0 + std::min(n0.size(), kNextW0PrefetchFloats)};
        preactivate_matrix(a_new + L.act_offset[k], view(L.predictor[k]), out, Skip{}, ahead);
        activate_vector(out, L.predictor[k].out, act);
      } else {
        forward_matrix(a_new + L.act_offset[k], view(L.predictor[k]), out, act);
      }
    }
  } else if (train) {
    update_matrix(W0, a_train, s.delta[1].data(), lr, mu);
    if (second_update) update_matrix(W0, a_train, s.readout_hidden_delta.data(), lr, mu);
  }
}

// Publishes the outputs of the forward pass held in `set`: hidden (normalised if asked), the clipped
// prediction, and the readout (forward through the readout MLP). Records non-finite values.
static void publish_outputs(const ModelSpec& spec, const Topology& topo, const UnitLayout& L, int u, float* set,
                            std::vector<float>& params, std::vector<float>& state, float* out_hidden,
                            float* out_readout, float lr_for_norm, uint8_t& bad, std::string& bad_what) {
  const UnitTopology& ut = topo.units[u];
  const Activation act = spec.activation;
  const int H = topo.hidden_size;
  const size_t K = L.predictor.size();
  const float* h = set + L.act_offset[ut.hidden_layer_index];
  const float* y = set + L.act_offset[K];
  if (spec.normalize_output) {
    float* mn = &state[L.norm_min];
    float* mx = &state[L.norm_max];
    if (lr_for_norm != 0.0f) {
      for (int j = 0; j < H; ++j) {
        mn[j] = std::min(h[j], mn[j]) + 1e-6f;
        mx[j] = std::max(h[j], mx[j]) - 1e-6f;
      }
    }
    for (int j = 0; j < H; ++j) out_hidden[j] = (h[j] - mn[j]) / (mx[j] - mn[j]);
  } else {
    for (int j = 0; j < H; ++j) out_hidden[j] = h[j];
  }
  float* pred = &state[L.pred];
  for (int i = 0; i < ut.signal_size; ++i) pred[i] = clip01(y[i]);
  if (!L.readout.empty()) {
    float* ra = &state[L.readout_acts];
    for (int j = 0; j < H; ++j) ra[j] = h[j];
    for (size_t k = 0; k < L.readout.size(); ++k) {
      const auto& m = L.readout[k];
      forward_matrix(ra + L.readout_act_offset[k], MatrixView{&params[m.w], &params[m.m], m.in, m.out},
                     ra + L.readout_act_offset[k + 1], act);
    }
    const float* ro = ra + L.readout_act_offset[L.readout.size()];
    const int n = ut.readout_side * ut.readout_side;
    for (int j = 0; j < n; ++j) out_readout[j] = ro[j];
    if (!all_finite(ro, n) && !bad) {
      bad = 1;
      bad_what = "readout output";
    }
  }
  if (!bad && !all_finite(out_hidden, H)) {
    bad = 1;
    bad_what = "hidden vector";
  }
  if (!bad && !all_finite(y, ut.output_size)) {
    bad = 1;
    bad_what = "prediction";
  }
}

// An inference-only network's activation set of the step: the worker's own buffer, which stays in cache
// from one unit to the next, instead of the unit's slot in the state (nothing reads that slot again: such
// a network neither learns nor is saved), with this unit's bias slots set. The slot's lines (4 KB a unit
// for the green-ball models) were read for ownership and written back every step: inference-only steps
// x1.026 paper_green_ball_192, x1.028 paper_green_ball, x1.038 reference (1 thread, alternated in one
// process, medians of 16-20 pairs). The same numbers reach the published vectors, readouts and
// predictions (tested against a full network's frozen steps).
float* Network::worker_set(int u, Scratch& s) const {
  const UnitTopology& ut = topo_.units[u];
  const UnitLayout& L = layouts_[u];
  const float pbias = spec_.bias_free ? 0.0f : 1.0f;
  float* set = s.set.data();
  for (size_t k = 0; k < ut.predictor_layers.size(); ++k) set[L.act_offset[k] + ut.predictor_layers[k]] = pbias;
  return set;
}

// The next unit's layout and topology records (about 200 bytes each, in two vectors of records): a
// visit's first reads of them waited on cache misses, chained (the records hold the addresses of what
// the visit reads next). Prefetched at the start of the visit before, they arrive during its W0 pass:
// frozen paper_green_ball_192 x1.012-1.018, paper_green_ball x1.012 (1 thread, alternated in one
// process, medians of 16-24 pairs); the vectors they point to, prefetched too once the records are in
// cache (before the W0 pass): x0.997-1.002, not done.
void Network::prefetch_records(int u) const {
  auto lines = [](const void* p, size_t bytes) {
    const uintptr_t b = reinterpret_cast<uintptr_t>(p) & ~uintptr_t{63};
    const uintptr_t e = reinterpret_cast<uintptr_t>(p) + bytes;
    for (uintptr_t q = b; q < e; q += 64) __builtin_prefetch(reinterpret_cast<const void*>(q), 0, 3);
  };
  lines(&layouts_[u], sizeof(UnitLayout));
  lines(&topo_.units[u], sizeof(UnitTopology));
}

void Network::visit(int u, const uint8_t* frame, const std::vector<const float*>* teach, Scratch& s, int next_unit) {
  const UnitLayout& L = layouts_[u];
  const int H = topo_.hidden_size;
  const size_t nunits = topo_.units.size();
  const int64_t t = step_;
  const float* pub_in = &pub_hidden_[static_cast<size_t>(t % 2) * nunits * H];
  float* pub_out = &pub_hidden_[static_cast<size_t>((t + 1) % 2) * nunits * H];
  float* rpub_out = &pub_readout_[static_cast<size_t>((t + 1) % 2) * readout_pub_total_];
  using Clock = std::chrono::steady_clock;
  const bool timed = phase_timing_;
  Clock::time_point t0, t1, t2;
  if (timed) t0 = Clock::now();
  if (next_unit >= 0) prefetch_records(next_unit);
  gather_signal(u, frame, pub_in, s.sig.data());
  float* a_new = options_.inference_only ? worker_set(u, s) : slot(L, t + 1);
  build_next_input(u, s.sig.data(), pub_in, a_new, s);
  float* a_train = options_.inference_only ? nullptr : (t - lag_ + 1 >= 0) ? slot(L, t - lag_ + 1) : nullptr;
  if (timed) t1 = Clock::now();
  train_and_forward(u, s.sig.data(), teach_patch(u, teach, s), a_train, a_new, true, s, next_unit);
  if (timed) t2 = Clock::now();
  publish_outputs(spec_, topo_, L, u, a_new, params_, state_, pub_out + static_cast<size_t>(u) * H,
                  rpub_out + L.readout_pub, static_cast<float>(learning_.effective_lr(topo_.units[u].layer)),
                  unit_bad_[u], unit_bad_what_[u]);
  if (timed) {
    const Clock::time_point t3 = Clock::now();
    auto sec = [](Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); };
    PhaseSeconds& p = s.phases;
    p.input += sec(t0, t1);
    p.train_small += sec(t1, s.w0_begin);
    p.w0 += sec(s.w0_begin, s.w0_end);
    p.after_w0 += sec(s.w0_end, t2);
    p.publish += sec(t2, t3);
    p.visits += sec(t0, t3);
  }
}

// Units a worker takes at a time from the back of another's range once its own is done (4 visits of
// paper_green_ball_192 are about 25 us at 2 threads).
constexpr int kStealUnits = 4;

// The starting ranges are balanced by cost, but the two virtual CPUs of this host are not equally fast
// from one step to the next: at 2 threads the first worker to finish waited for the other 285 us a
// step on average (6.5 % of a paper_green_ball_192 step). So a worker done with its range takes units
// from the back of the others' ranges, a few at a time, while their owners go on from the front. Every
// unit is still visited once a step, and a visit's results do not depend on the worker (its scratch
// holds nothing from one visit to the next), so the bits are those of any other split (tested with splits
// that leave a worker nothing or almost everything).
void Network::run_worker(int w, const uint8_t* frame, const std::vector<const float*>* teach) {
  Scratch& s = *scratch_[w];
  const int n = static_cast<int>(ranges_.size());
  // The claims only divide unit indices among the workers (each index is taken by exactly one
  // compare-and-swap); what the visits write is published by the pool's hand-off at the end of the step.
  std::atomic<uint64_t>& mine = claims_[w].word;
  uint64_t c = mine.load(std::memory_order_relaxed);
  for (;;) {
    const int next = Claim::next(c), end = Claim::end(c);
    if (next >= end) break;
    if (!mine.compare_exchange_weak(c, Claim::pack(next + 1, end), std::memory_order_relaxed)) continue;
    visit(next, frame, teach, s, next + 1 < end ? next + 1 : -1);
    c = mine.load(std::memory_order_relaxed);
  }
  for (int k = 1; k < n; ++k) {
    std::atomic<uint64_t>& theirs = claims_[(w + k) % n].word;
    uint64_t t = theirs.load(std::memory_order_relaxed);
    for (;;) {
      const int next = Claim::next(t), end = Claim::end(t);
      if (next >= end) break;
      const int take = std::min(kStealUnits, (end - next + 1) / 2);
      if (!theirs.compare_exchange_weak(t, Claim::pack(next, end - take), std::memory_order_relaxed)) continue;
      for (int u = end - take; u < end; ++u) visit(u, frame, teach, s, u + 1 < end ? u + 1 : -1);
      s.taken_over += take;
      t = theirs.load(std::memory_order_relaxed);
    }
  }
}

void Network::set_phase_timing(bool on) {
  phase_timing_ = on;
  if (on)
    for (auto& s : scratch_) s->phases = PhaseSeconds{};
}

Network::PhaseSeconds Network::phase_seconds() const {
  PhaseSeconds sum;
  for (const auto& s : scratch_) {
    const PhaseSeconds& p = s->phases;
    sum.input += p.input;
    sum.train_small += p.train_small;
    sum.w0 += p.w0;
    sum.after_w0 += p.after_w0;
    sum.publish += p.publish;
    sum.visits += p.visits;
  }
  return sum;
}

// ---------------------------------------------------------------------------------------------

namespace {
struct Sizes {
  int sig = 0, out = 0, layer = 1, rows = 1, r2 = 1, H = 1;
  size_t pl = 0, rl = 0;
};
}  // namespace

static Sizes max_sizes(const Topology& topo) {
  Sizes z;
  z.H = topo.hidden_size;
  for (const auto& ut : topo.units) {
    z.sig = std::max(z.sig, ut.signal_size);
    z.out = std::max(z.out, ut.output_size);
    for (int n : ut.predictor_layers) z.layer = std::max(z.layer, n + 1);
    for (int n : ut.readout_layers) z.layer = std::max(z.layer, n + 1);
    z.r2 = std::max(z.r2, ut.readout_side * ut.readout_side);
    z.pl = std::max(z.pl, ut.predictor_layers.size());
    z.rl = std::max(z.rl, ut.readout_layers.size());
  }
  return z;
}

void Network::prologue() {
  // Forward pass of step 0 from the all-zero input (bias only), as execute0 of the reference's
  // first step computes it.
  const int H = topo_.hidden_size;
  for (size_t u = 0; u < layouts_.size(); ++u) {
    const UnitLayout& L = layouts_[u];
    float* set = slot(L, 0);
    forward_unit(static_cast<int>(u), set);
    publish_outputs(spec_, topo_, L, static_cast<int>(u), set, params_, state_, &pub_hidden_[u * H],
                    &pub_readout_[L.readout_pub], static_cast<float>(learning_.effective_lr(topo_.units[u].layer)),
                    unit_bad_[u], unit_bad_what_[u]);
  }
  primed_ = true;
}

void Network::finish_step() {
  const size_t nl = topo_.layers.size();
  for (size_t l = 0; l < nl; ++l) {
    const LayerTopology& LT = topo_.layers[l];
    double e = 0.0, p = 0.0, r = 0.0;
    long n = 0, nr = 0;
    for (int u = LT.first_unit; u < LT.first_unit + LT.unit_count; ++u) {
      e += unit_err_[u];
      p += unit_pers_[u];
      r += unit_rerr_[u];
      n += topo_.units[u].signal_size;
      nr += static_cast<long>(topo_.units[u].readout_side) * topo_.units[u].readout_side;
    }
    stats_.prediction_error[l] = n ? e / n : 0.0;
    stats_.persistence_error[l] = n ? p / n : 0.0;
    stats_.readout_error[l] = nr ? r / nr : 0.0;
  }
  for (size_t u = 0; u < unit_bad_.size(); ++u) {
    if (unit_bad_[u]) {
      const UnitTopology& ut = topo_.units[u];
      std::ostringstream os;
      os << "non-finite value (NaN or Inf) in the " << unit_bad_what_[u] << " of unit " << u << " (layer "
         << ut.layer << ", row " << ut.row << ", col " << ut.col << ") at step " << step_
         << " — the learning rates are probably too high for this model; lower them or check the input";
      unit_bad_[u] = 0;
      throw NumericError(os.str());
    }
  }
}

static void size_scratch(const Topology& topo, std::vector<std::unique_ptr<Network::Scratch>>& out, int n) {
  const Sizes z = max_sizes(topo);
  out.clear();
  for (int i = 0; i < n; ++i) {
    auto s = std::make_unique<Network::Scratch>();
    s->sig.assign(z.sig, 0.0f);
    s->old_past.assign(z.sig, 0.0f);
    s->target.assign(std::max(z.out, 1), 0.0f);
    s->err.assign(z.layer, 0.0f);
    s->teach.assign(z.r2, 0.0f);
    s->readout_hidden_delta.assign(z.H, 0.0f);
    s->acc.assign(z.layer, 0.0f);
    s->delta.assign(z.pl + 1, std::vector<float>(z.layer, 0.0f));
    s->rdelta.assign(z.rl + 1, std::vector<float>(z.layer, 0.0f));
    out.push_back(std::move(s));
  }
}

void Network::check_can_run() const {
  if (!options_.inference_only) return;
  bool learns = learning_.effective_readout_lr() != 0.0;
  for (size_t l = 0; l < topo_.layers.size(); ++l) learns |= learning_.effective_lr(static_cast<int>(l)) != 0.0;
  if (learns)
    throw UsageError("this network was loaded for inference only (weights without momenta) and cannot learn — "
                     "freeze learning, or load the snapshot for training");
}

void Network::step(const uint8_t* frame, const std::vector<const float*>* teach) {
  check_can_run();
  if (!primed_) prologue();
  struct Ctx {
    Network* net;
    const uint8_t* frame;
    const std::vector<const float*>* teach;
  } ctx{this, frame, teach};
  for (size_t w = 0; w < ranges_.size(); ++w)
    claims_[w].word.store(Claim::pack(ranges_[w].first, ranges_[w].second), std::memory_order_relaxed);
  pool_->run(
      [](void* p, int w) {
        Ctx& c = *static_cast<Ctx*>(p);
        c.net->run_worker(w, c.frame, c.teach);
      },
      &ctx);
  ++step_;
  lateral_ever_on_ |= learning_.lateral_factor != 0.0;
  feedback_ever_on_ |= learning_.feedback_factor != 0.0;
  finish_step();
}

void Network::step_three_phase(const uint8_t* frame, const std::vector<const float*>* teach) {
  check_can_run();
  const int H = topo_.hidden_size;
  const size_t nunits = topo_.units.size();
  const int64_t t = step_;
  std::vector<std::unique_ptr<Scratch>> sc;
  size_scratch(topo_, sc, 1);
  Scratch& s = *sc[0];
  // execute0 of step t: forward from slot(t) for every unit, publish h(t) and ro(t).
  float* pub = &pub_hidden_[static_cast<size_t>(t % 2) * nunits * H];
  float* rpub = &pub_readout_[static_cast<size_t>(t % 2) * readout_pub_total_];
  for (size_t u = 0; u < nunits; ++u) {
    const UnitLayout& L = layouts_[u];
    float* set = slot(L, t);
    forward_unit(static_cast<int>(u), set);
    const float lr_norm = static_cast<float>(t == 0 ? learning_.effective_lr(topo_.units[u].layer)
                                                    : prev_lr_.at(topo_.units[u].layer));
    publish_outputs(spec_, topo_, L, static_cast<int>(u), set, params_, state_, pub + u * H, rpub + L.readout_pub,
                    lr_norm, unit_bad_[u], unit_bad_what_[u]);
  }
  // execute1 (signal, features, training) and execute2 (context) of step t for every unit.
  for (size_t u = 0; u < nunits; ++u) {
    const UnitLayout& L = layouts_[u];
    gather_signal(static_cast<int>(u), frame, pub, s.sig.data());
    float* a_new = slot(L, t + 1);
    build_next_input(static_cast<int>(u), s.sig.data(), pub, a_new, s);
    float* a_train = (t - lag_ + 1 >= 0) ? slot(L, t - lag_ + 1) : nullptr;
    train_and_forward(static_cast<int>(u), s.sig.data(), teach_patch(static_cast<int>(u), teach, s), a_train, a_new,
                      false, s);
  }
  prev_lr_.resize(topo_.layers.size());
  for (size_t l = 0; l < topo_.layers.size(); ++l) prev_lr_[l] = learning_.effective_lr(static_cast<int>(l));
  ++step_;
  lateral_ever_on_ |= learning_.lateral_factor != 0.0;
  feedback_ever_on_ |= learning_.feedback_factor != 0.0;
  finish_step();
}

std::span<const float> Network::hidden(int unit) const {
  const int H = topo_.hidden_size;
  const size_t nunits = topo_.units.size();
  return {&pub_hidden_[static_cast<size_t>(step_ % 2) * nunits * H + static_cast<size_t>(unit) * H],
          static_cast<size_t>(H)};
}

std::span<const float> Network::prediction(int unit) const {
  const UnitLayout& L = layouts_[unit];
  return {&state_[L.pred], static_cast<size_t>(topo_.units[unit].signal_size)};
}

void Network::layer_heatmap(int layer, std::vector<float>& out, bool previous) const {
  const LayerTopology& LT = topo_.layers.at(layer);
  out.assign(static_cast<size_t>(LT.heatmap_side) * LT.heatmap_side, 0.0f);
  if (LT.readout_side == 0) return;
  const int64_t b = previous ? step_ + 1 : step_;
  const float* rpub = &pub_readout_[static_cast<size_t>(b % 2) * readout_pub_total_];
  for (int u = LT.first_unit; u < LT.first_unit + LT.unit_count; ++u) {
    const UnitTopology& ut = topo_.units[u];
    const int r = ut.readout_side;
    const float* ro = rpub + layouts_[u].readout_pub;
    for (int i = 0; i < r; ++i)
      for (int j = 0; j < r; ++j) out[(ut.readout_row + i) * LT.heatmap_side + ut.readout_col + j] = ro[i * r + j];
  }
}

uint64_t Network::params_hash() const { return XXH3_64bits(params_.data(), params_.size() * sizeof(float)); }

uint64_t Network::state_hash() const {
  XXH3_state_t* st = XXH3_createState();
  XXH3_64bits_reset(st);
  XXH3_64bits_update(st, params_.data(), params_.size() * sizeof(float));
  XXH3_64bits_update(st, state_.data(), state_.size() * sizeof(float));
  XXH3_64bits_update(st, pub_hidden_.data(), pub_hidden_.size() * sizeof(float));
  XXH3_64bits_update(st, pub_readout_.data(), pub_readout_.size() * sizeof(float));
  XXH3_64bits_update(st, &step_, sizeof(step_));
  uint64_t h = XXH3_64bits_digest(st);
  XXH3_freeState(st);
  return h;
}

}  // namespace pvm
