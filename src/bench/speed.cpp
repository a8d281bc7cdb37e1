// Speed measurement helpers (see speed.h).
#include "pvm/speed.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <random>
#include <string>
#include <thread>

#if defined(__AVX2__)
#include <immintrin.h>
#endif

namespace pvm {

const char* to_string(StreamKind k) {
  switch (k) {
    case StreamKind::kRead: return "read";
    case StreamKind::kTriad: return "triad";
    default: return "read-modify-write";
  }
}

namespace {

using Clock = std::chrono::steady_clock;

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// One pass of the stream over [lo, hi); returns a value that depends on the data (kept alive).
float stream_pass(StreamKind kind, float* a, float* b, const float* c, size_t lo, size_t hi) {
  switch (kind) {
    case StreamKind::kRead: {
      size_t i = lo;
      float t = 0;
#if defined(__AVX2__)
      // Four independent 8-wide sums: bound by the loads, not by the add latency.
      __m256 s0 = _mm256_setzero_ps(), s1 = s0, s2 = s0, s3 = s0;
      for (; i + 32 <= hi; i += 32) {
        s0 = _mm256_add_ps(s0, _mm256_loadu_ps(a + i));
        s1 = _mm256_add_ps(s1, _mm256_loadu_ps(a + i + 8));
        s2 = _mm256_add_ps(s2, _mm256_loadu_ps(a + i + 16));
        s3 = _mm256_add_ps(s3, _mm256_loadu_ps(a + i + 24));
      }
      alignas(32) float lanes[8];
      _mm256_store_ps(lanes, _mm256_add_ps(_mm256_add_ps(s0, s1), _mm256_add_ps(s2, s3)));
      for (float v : lanes) t += v;
#else
      float s[16] = {};
      for (; i + 16 <= hi; i += 16)
        for (int k = 0; k < 16; ++k) s[k] += a[i + k];
      for (float v : s) t += v;
#endif
      for (; i < hi; ++i) t += a[i];
      return t;
    }
    case StreamKind::kTriad:
      for (size_t i = lo; i < hi; ++i) a[i] = b[i] + 0.5f * c[i];
      return a[lo];
    default:
      for (size_t i = lo; i < hi; ++i) {
        const float m = 0.5f * b[i] + 1e-6f * a[i];
        b[i] = m;
        a[i] += m;
      }
      return a[lo];
  }
}

}  // namespace

double stream_bandwidth(StreamKind kind, int threads, int repeats, size_t mib) {
  threads = std::max(1, threads);
  const size_t n = mib * (size_t(1) << 20) / sizeof(float);
  std::vector<float> a(n, 1.0f), b(kind == StreamKind::kRead ? 0 : n, 2.0f), c(kind == StreamKind::kTriad ? n : 0, 0.5f);
  const double bytes = static_cast<double>(n) * (kind == StreamKind::kRead ? 4.0 : kind == StreamKind::kTriad ? 12.0 : 16.0);
  std::vector<float> sink(threads, 0.0f);
  auto pass = [&] {
    std::vector<std::thread> ts;
    for (int t = 1; t < threads; ++t)
      ts.emplace_back([&, t] { sink[t] += stream_pass(kind, a.data(), b.data(), c.data(), n * t / threads, n * (t + 1) / threads); });
    sink[0] += stream_pass(kind, a.data(), b.data(), c.data(), 0, n / threads);
    for (auto& t : ts) t.join();
  };
  pass();  // warm-up: pages touched, threads started once
  std::vector<double> rates;
  for (int r = 0; r < std::max(1, repeats); ++r) {
    const auto t0 = Clock::now();
    pass();
    const double s = std::chrono::duration<double>(Clock::now() - t0).count();
    rates.push_back(bytes / s * 1e-9);
  }
  volatile float keep = sink[0];
  (void)keep;
  return median(rates);
}

double min_bytes_per_step(const Topology& t, bool learning) {
  const double params = static_cast<double>(t.predictor_params() + t.readout_params());
  return learning ? 16.0 * params : 4.0 * params;
}

void set_speed_learning(Network& net, bool learning) {
  auto& L = net.learning();
  for (auto& lr : L.layer_lr) lr = learning ? 1e-5 : 0.0;
  L.readout_lr = 0.0;
  L.lateral_factor = 1.0;
  L.feedback_factor = 1.0;
  L.frozen = !learning;
}

StepSpeed measure_steps(Network& net, int repeats, double seconds_each) {
  const ModelSpec& spec = net.spec();
  const size_t n = static_cast<size_t>(spec.input_size()) * spec.input_size() * spec.input_channels;
  std::vector<std::vector<uint8_t>> frames(8, std::vector<uint8_t>(n));
  std::mt19937 rng(3);
  for (auto& f : frames)
    for (auto& v : f) v = static_cast<uint8_t>(rng() & 255);
  size_t i = 0;
  for (int w = 0; w < 3; ++w) net.step(frames[i++ % 8].data());
  StepSpeed out;
  std::vector<double> rates;
  for (int r = 0; r < std::max(1, repeats); ++r) {
    const auto t0 = Clock::now();
    int64_t k = 0;
    double s = 0;
    do {
      net.step(frames[i++ % 8].data());
      ++k;
      s = std::chrono::duration<double>(Clock::now() - t0).count();
    } while (s < seconds_each);
    rates.push_back(static_cast<double>(k) / s);
    out.steps += k;
  }
  out.steps_per_s = median(rates);
  const bool learning = !net.learning().frozen;
  out.gb_per_s = min_bytes_per_step(net.topology(), learning) * out.steps_per_s * 1e-9;
  return out;
}

namespace {
int64_t status_kib(const char* key) {
  std::ifstream f("/proc/self/status");
  std::string line;
  const std::string k = std::string(key) + ":";
  while (std::getline(f, line)) {
    if (line.rfind(k, 0) == 0) return std::stoll(line.substr(k.size()));
  }
  return 0;
}
}  // namespace

int64_t peak_rss_bytes() { return status_kib("VmHWM") * 1024; }
int64_t current_rss_bytes() { return status_kib("VmRSS") * 1024; }

bool reset_peak_rss() {
  std::ofstream f("/proc/self/clear_refs");
  if (!f) return false;
  f << "5";
  f.flush();
  return static_cast<bool>(f);
}

int64_t state_bytes(const Network& net) {
  const size_t floats = net.params().size() + net.state().size() + net.published_hidden().size() +
                        net.published_readout().size();
  return static_cast<int64_t>(floats * sizeof(float));
}

}  // namespace pvm
