// Steps per second of whole-network steps, learning (every layer learning, all context on: the steady
// state of a long run) and frozen (forward passes and features only), at 1 and 2 threads, for the
// models of the README. Run: build/bench_step [--benchmark_filter=...]
#include <benchmark/benchmark.h>

#include <random>

#include "pvm/network.h"
#include "pvm/spec.h"

namespace {

const char* kModels[] = {"paper_green_ball", "reference_experiment1_green_ball", "tiny"};

void BM_Step(benchmark::State& state) {
  const char* model = kModels[state.range(0)];
  const int threads = static_cast<int>(state.range(1));
  const bool learning = state.range(2) != 0;
  pvm::ModelSpec spec = pvm::load_spec(std::string(PVM_SOURCE_DIR) + "/model_zoo/" + model + ".json");
  pvm::Network net(spec, 1, threads);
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
  state.SetLabel(std::string(model) + (learning ? " learning" : " frozen") + " threads=" + std::to_string(threads));
}

BENCHMARK(BM_Step)
    ->ArgNames({"model", "threads", "learning"})
    ->ArgsProduct({{0, 1}, {1, 2}, {1, 0}})
    ->Args({2, 1, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(3.0)
    ->Repetitions(3)
    ->ReportAggregatesOnly(true);

}  // namespace

BENCHMARK_MAIN();
