// Steps per second of whole-network steps, learning (every layer learning, all context on: the steady
// state of a long run), frozen (forward passes and features only) and inference-only (frozen, no
// momenta in memory), at 1 and 2 threads, for the models of the README; the memory streams they are
// compared with; the fraction of that roofline measured in alternating rounds (BM_Fraction); single
// kernels; the whole process's peak RSS against each model's state (BM_Memory).
// PVM_KERNELS=portable|avx512 picks the kernels. Run: build/bench_step [--benchmark_filter=...]
#include <benchmark/benchmark.h>

#include <random>
#include <thread>

#include "pvm/network.h"
#include "pvm/spec.h"
#include "pvm/speed.h"
#include "pvm/unit_math.h"

namespace {

const char* kModels[] = {"paper_green_ball", "reference_experiment1_green_ball", "tiny", "paper_green_ball",
                         "paper_green_ball_192"};

// Model 3 is paper_green_ball with hidden 10×10 instead of 7×7 (3.3× the parameters), model 4 the same
// model with about 4× the units (paper_green_ball_192: 3.9× the parameters).
pvm::ModelSpec model_spec(int index) {
  pvm::ModelSpec spec = pvm::load_spec(std::string(PVM_SOURCE_DIR) + "/model_zoo/" + kModels[index] + ".json");
  if (index == 3) {
    spec.hidden_block_size = 10;
    spec.name = "paper_green_ball_h100";
  }
  return spec;
}

void BM_Step(benchmark::State& state) {
  const int threads = static_cast<int>(state.range(1));
  const bool learning = state.range(2) == 1;
  const bool inference_only = state.range(2) == 2;  // frozen, weights only (no momenta)
  pvm::ModelSpec spec = model_spec(static_cast<int>(state.range(0)));
  const std::string model = spec.name;
  pvm::Network net(spec, 1, threads, pvm::NetworkOptions{.inference_only = inference_only});
  auto& L = net.learning();
  for (auto& lr : L.layer_lr) lr = learning ? 1e-5 : 0.0;
  L.lateral_factor = 1.0;
  L.feedback_factor = 1.0;
  L.frozen = !learning;
  const size_t n = static_cast<size_t>(spec.input_size()) * spec.input_size() * spec.input_channels;
  std::vector<std::vector<uint8_t>> frames(8, std::vector<uint8_t>(n));
  std::mt19937 rng(3);
  for (auto& f : frames)
    for (auto& v : f) v = static_cast<uint8_t>(rng() & 255);
  for (int i = 0; i < 3; ++i) net.step(frames[i % 8].data());  // warm up caches and the pool
  size_t i = 0;
  for (auto _ : state) net.step(frames[i++ % 8].data());
  state.SetItemsProcessed(state.iterations());
  state.counters["params"] = static_cast<double>(net.topology().predictor_params() + net.topology().readout_params());
  // The least memory traffic a step can have (pvm::min_bytes_per_step): every trainable number read and
  // written once when learning (16 bytes per parameter), every weight read once when frozen (4 bytes).
  const double bytes = pvm::min_bytes_per_step(net.topology(), learning);
  state.counters["min_bytes_per_step"] = bytes;
  state.counters["GB_per_s"] = benchmark::Counter(bytes * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
  state.SetLabel(model + (learning ? " learning" : inference_only ? " inference-only" : " frozen") +
                 " threads=" + std::to_string(threads) + " " + pvm::kernels_name());
}

// Peak resident memory of this whole process against the model's state (issue 4's RSS target). This
// program links only the network and the speed measurement (no video decoding, no OpenCV), and this
// benchmark is registered first, so the process holds the runtime libraries, the benchmark library and
// the network: the peak RSS from the network's construction through a few steps at 2 threads (learning
// state: weights and momenta; arg 1 = 1: inference-only, weights only), over pvm::state_bytes.
void BM_Memory(benchmark::State& state) {
  const bool inference_only = state.range(1) == 1;
  pvm::ModelSpec spec = model_spec(static_cast<int>(state.range(0)));
  double base = 0, peak = 0, bytes = 0;
  bool reset = false;
  for (auto _ : state) {
    reset = pvm::reset_peak_rss();
    base = static_cast<double>(pvm::current_rss_bytes());
    pvm::Network net(spec, 1, 2, pvm::NetworkOptions{.inference_only = inference_only});
    pvm::set_speed_learning(net, !inference_only);
    const size_t n = static_cast<size_t>(spec.input_size()) * spec.input_size() * spec.input_channels;
    std::vector<uint8_t> frame(n);
    std::mt19937 rng(3);
    for (auto& v : frame) v = static_cast<uint8_t>(rng() & 255);
    for (int i = 0; i < 4; ++i) net.step(frame.data());
    bytes = static_cast<double>(pvm::state_bytes(net));
    peak = static_cast<double>(pvm::peak_rss_bytes());
  }
  if (!reset || peak <= 0) {
    state.SkipWithError("no /proc/self/clear_refs or VmHWM here: peak RSS cannot be measured");
    return;
  }
  state.counters["state_MB"] = bytes / 1e6;
  state.counters["process_before_MB"] = base / 1e6;
  state.counters["process_peak_MB"] = peak / 1e6;
  state.counters["peak_over_state"] = peak / bytes;
  state.counters["added_over_state"] = (peak - base) / bytes;
  state.SetLabel(spec.name + (inference_only ? " inference-only" : " learning") + " threads=2");
}
BENCHMARK(BM_Memory)->ArgNames({"model", "inference_only"})->ArgsProduct({{0, 1, 3, 4}, {0, 1}})->Iterations(1);

// The memory roofline: STREAM-style triad (a = b + s·c: 12 bytes per element, two reads and a write), a
// read-modify-write stream like the momentum update (16 bytes per element: read and write two arrays)
// and a read stream, over arrays far larger than the caches, split across `threads` threads: the passes
// of pvm::stream_pass, as the roofline of pvm bench-speed (one prefetch per 4 KB page ahead).
void stream_kernel(benchmark::State& state, bool rmw, bool read_only = false) {
  const int threads = static_cast<int>(state.range(0));
  const size_t n = size_t(1) << 25;  // 32 Mi floats = 128 MiB per array
  std::vector<float> a(n, 1.0f), b(n, 2.0f), c(n, 0.5f);
  std::vector<float> sums(threads, 0.0f);
  const pvm::StreamKind kind =
      read_only ? pvm::StreamKind::kRead : rmw ? pvm::StreamKind::kReadModifyWrite : pvm::StreamKind::kTriad;
  auto work = [&](size_t lo, size_t hi) { sums[lo * threads / n] += pvm::stream_pass(kind, a.data(), b.data(), c.data(), lo, hi); };
  for (auto _ : state) {
    std::vector<std::thread> ts;
    for (int t = 1; t < threads; ++t) ts.emplace_back(work, n * t / threads, n * (t + 1) / threads);
    work(0, n / threads);
    for (auto& t : ts) t.join();
    benchmark::ClobberMemory();
  }
  benchmark::DoNotOptimize(sums.data());
  const double bytes = static_cast<double>(n) * (read_only ? 4.0 : rmw ? 16.0 : 12.0);
  state.counters["GB_per_s"] = benchmark::Counter(bytes * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
}
// One kernel alone over many matrices of one shape (in × out, 128 MiB of weights + momenta in all):
// the fused update-then-forward of W0 (arg 2 = 0) or the backprop-then-update of W1 / readouts (1),
// or the forward pass alone (2). Shows what the kernel reaches against the streams above.
void BM_Kernel(benchmark::State& state) {
  const int in = static_cast<int>(state.range(0)), out = static_cast<int>(state.range(1));
  const int kind = static_cast<int>(state.range(2));
  const size_t per = static_cast<size_t>(in) * out;
  const size_t count = (size_t(64) << 20) / 4 / per;
  // Weights then momenta in one buffer, the momenta a whole number of cache lines after the weights,
  // as in the network's arena (so each M row sits at its W row's offset within a line).
  const size_t moff = (per * count + 15) / 16 * 16;
  std::vector<float> wm(moff + per * count, 0.0f), a(in, 0.5f), an(in, 0.25f), d(out, 0.1f), acc(out), err(in);
  std::fill(wm.begin(), wm.begin() + static_cast<std::ptrdiff_t>(per * count), 0.01f);
  for (auto _ : state) {
    for (size_t c = 0; c < count; ++c) {
      pvm::MatrixView V{&wm[c * per], &wm[moff + c * per], in, out};
      if (kind == 0) pvm::update_then_forward_matrix(V, a.data(), d.data(), 1e-6f, 0.5f, an.data(), acc.data());
      else if (kind == 1) pvm::backprop_then_update_matrix(V, a.data(), d.data(), 1e-6f, 0.5f, err.data(), in - 1);
      else pvm::preactivate_matrix(an.data(), V, acc.data());
    }
    benchmark::DoNotOptimize(acc.data());
    benchmark::ClobberMemory();
  }
  const double bytes = static_cast<double>(per * count) * (kind == 2 ? 4.0 : 16.0);
  state.counters["GB_per_s"] = benchmark::Counter(bytes * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
  state.SetLabel(std::string(pvm::kernels_name()));
}
BENCHMARK(BM_Kernel)->ArgNames({"in", "out", "kind"})->Args({700, 49, 0})->Args({50, 75, 1})->Args({700, 49, 2})
    ->Args({50, 75, 2})->UseRealTime()->MinTime(1.0)->Repetitions(3)->ReportAggregatesOnly(true);

void BM_Triad(benchmark::State& state) { stream_kernel(state, false); }
void BM_ReadModifyWrite(benchmark::State& state) { stream_kernel(state, true); }
// Read only (s += a[i], 16 partial sums): the frozen step's pattern, 4 bytes per element.
void BM_Read(benchmark::State& state) { stream_kernel(state, false, true); }
BENCHMARK(BM_Read)->ArgName("threads")->Arg(1)->Arg(2)->UseRealTime()->MinTime(1.0)->Repetitions(3)->ReportAggregatesOnly(true);
BENCHMARK(BM_Triad)->ArgName("threads")->Arg(1)->Arg(2)->UseRealTime()->MinTime(1.0)->Repetitions(3)->ReportAggregatesOnly(true);
BENCHMARK(BM_ReadModifyWrite)->ArgName("threads")->Arg(1)->Arg(2)->UseRealTime()->MinTime(1.0)->Repetitions(3)->ReportAggregatesOnly(true);

BENCHMARK(BM_Step)
    ->ArgNames({"model", "threads", "learning"})
    ->ArgsProduct({{0, 1, 3, 4}, {1, 2}, {1, 0, 2}})
    ->Args({2, 1, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(3.0)
    ->Repetitions(3)
    ->ReportAggregatesOnly(true);

// The fraction of the roofline, measured as `pvm bench-speed` does (pvm::measure_paired): twelve rounds
// of a 0.25 s run of steps between two 0.25 s samples of the stream it is compared with
// (read-modify-write for learning, read otherwise); the median of the rounds' ratios, and their range.
void BM_Fraction(benchmark::State& state) {
  const int threads = static_cast<int>(state.range(1));
  const bool learning = state.range(2) == 1;
  const bool inference_only = state.range(2) == 2;
  pvm::ModelSpec spec = model_spec(static_cast<int>(state.range(0)));
  pvm::Network net(spec, 1, threads, pvm::NetworkOptions{.inference_only = inference_only});
  pvm::set_speed_learning(net, learning);
  pvm::StreamSampler stream(learning ? pvm::StreamKind::kReadModifyWrite : pvm::StreamKind::kRead, threads);
  pvm::PairedSpeed p;
  for (auto _ : state) p = pvm::measure_paired(net, stream, 12, 0.25);
  state.counters["steps_per_s"] = p.steps.steps_per_s;
  state.counters["GB_per_s"] = p.steps.gb_per_s;
  state.counters["stream_GB_per_s"] = p.stream_gb_per_s;
  state.counters["fraction"] = p.fraction;
  state.counters["fraction_min"] = p.fraction_min;
  state.counters["fraction_max"] = p.fraction_max;
  state.SetLabel(spec.name + (learning ? " learning" : inference_only ? " inference-only" : " frozen") +
                 " threads=" + std::to_string(threads) + " " + pvm::kernels_name());
}
BENCHMARK(BM_Fraction)
    ->ArgNames({"model", "threads", "learning"})
    ->ArgsProduct({{0, 1, 3, 4}, {1, 2}, {1, 0, 2}})
    ->Unit(benchmark::kSecond)
    ->UseRealTime()
    ->Iterations(1);

}  // namespace

BENCHMARK_MAIN();
