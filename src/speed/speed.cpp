// Speed measurement helpers (see speed.h).
#include "pvm/speed.h"

#include <algorithm>
#include <atomic>
#include <barrier>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <random>
#include <stdexcept>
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

// One prefetch per 4 KB page, this far ahead (floats): the first line of the page three pages on. The
// hardware prefetcher stops at page boundaries, and on this virtual machine a page's first access also
// waits for its translation, so the plain loops (what this was until 18 December) lose a little at
// every page. Against them, with 128 MiB arrays, alternated (medians of 21-41 rounds): the read pass
// x1.14-1.18, the triad x1.11, the read-modify-write x1.04; the read samples alternated with frozen
// paper_green_ball_192 steps in one process x1.12; and 2 MB pages (MADV_HUGEPAGE) give the plain read
// the same gain (the prefetch then adds nothing). The step's kernels prefetch every line 4 KB ahead,
// so they already had what this gives; the plain loops put the roofline below what the machine
// sustains, and every fraction above its true value (docs/performance.md).
constexpr size_t kPageFloats = 1024, kPageAheadFloats = 4 * kPageFloats;

}  // namespace

// A page at a time; the prefetches may run up to 16 KB past hi (a hint: never faults). The first pages
// of the range are prefetched at its start (a pass may be one chunk of a longer array).
float stream_pass(StreamKind kind, float* a, float* b, const float* c, size_t lo, size_t hi) {
  for (size_t k = 0; k < kPageAheadFloats && lo + k < hi; k += kPageFloats) {
    __builtin_prefetch(a + lo + k, kind == StreamKind::kRead ? 0 : 1, 3);
    if (kind != StreamKind::kRead) __builtin_prefetch(b + lo + k, kind == StreamKind::kTriad ? 0 : 1, 3);
    if (kind == StreamKind::kTriad) __builtin_prefetch(c + lo + k, 0, 3);
  }
  switch (kind) {
    case StreamKind::kRead: {
      size_t i = lo;
      float t = 0;
#if defined(__AVX2__)
      // Four independent 8-wide sums: bound by the loads, not by the add latency.
      __m256 s0 = _mm256_setzero_ps(), s1 = s0, s2 = s0, s3 = s0;
      for (; i + 32 <= hi; i += 32) {
        if (i % kPageFloats == lo % kPageFloats) __builtin_prefetch(a + i + kPageAheadFloats, 0, 3);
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
      for (; i + 16 <= hi; i += 16) {
        if (i % kPageFloats == lo % kPageFloats) __builtin_prefetch(a + i + kPageAheadFloats, 0, 3);
        for (int k = 0; k < 16; ++k) s[k] += a[i + k];
      }
      for (float v : s) t += v;
#endif
      for (; i < hi; ++i) t += a[i];
      return t;
    }
    case StreamKind::kTriad:
      for (size_t j = lo; j < hi; j += kPageFloats) {
        __builtin_prefetch(a + j + kPageAheadFloats, 1, 3);
        __builtin_prefetch(b + j + kPageAheadFloats, 0, 3);
        __builtin_prefetch(c + j + kPageAheadFloats, 0, 3);
        const size_t e = std::min(hi, j + kPageFloats);
        for (size_t i = j; i < e; ++i) a[i] = b[i] + 0.5f * c[i];
      }
      return a[lo];
    default:
      for (size_t j = lo; j < hi; j += kPageFloats) {
        __builtin_prefetch(a + j + kPageAheadFloats, 1, 3);
        __builtin_prefetch(b + j + kPageAheadFloats, 1, 3);
        const size_t e = std::min(hi, j + kPageFloats);
        for (size_t i = j; i < e; ++i) {
          const float m = 0.5f * b[i] + 1e-6f * a[i];
          b[i] = m;
          a[i] += m;
        }
      }
      return a[lo];
  }
}

StreamSampler::StreamSampler(StreamKind kind, int threads, size_t mib)
    : kind_(kind),
      threads_(std::max(1, threads)),
      n_(mib * (size_t(1) << 20) / sizeof(float)),
      a_(n_, 1.0f),
      b_(kind == StreamKind::kRead ? 0 : n_, 2.0f),
      c_(kind == StreamKind::kTriad ? n_ : 0, 0.5f) {}

double StreamSampler::bytes_per_pass() const {
  const double per_element = kind_ == StreamKind::kRead ? 4.0 : kind_ == StreamKind::kTriad ? 12.0 : 16.0;
  return static_cast<double>(n_) * per_element;
}

// A pass's chunks (floats): 1 MiB, 128 to a 128 MiB pass, taken by the threads from a shared counter.
constexpr size_t kChunkFloats = size_t(1) << 18;

double StreamSampler::sample(double seconds) {
  const double bytes = bytes_per_pass();
  std::vector<float> sink(threads_, 0.0f);
  // Passes in lockstep (a barrier before and after each, as a step's workers start and end together;
  // the caller's thread is thread 0), each pass's 1 MiB chunks taken by whichever thread is free, as a
  // step's workers take units from each other's ranges: a pass ends when its last chunk is done. (Until
  // 18 December each thread streamed a fixed half, so a pass took as long as the slower virtual CPU's
  // half; the steps now balance, so the stream must too, or it would be the lower bound.)
  std::barrier sync(threads_);
  std::atomic<size_t> next_chunk{0};
  const size_t chunks = (n_ + kChunkFloats - 1) / kChunkFloats;
  bool stop = false;
  auto share = [&](int t) {
    for (;;) {
      const size_t c = next_chunk.fetch_add(1, std::memory_order_relaxed);
      if (c >= chunks) return;
      sink[t] += stream_pass(kind_, a_.data(), b_.data(), c_.data(), c * kChunkFloats,
                             std::min(n_, (c + 1) * kChunkFloats));
    }
  };
  std::vector<std::thread> ts;
  for (int t = 1; t < threads_; ++t)
    ts.emplace_back([&, t] {
      for (;;) {
        sync.arrive_and_wait();
        if (stop) return;
        share(t);
        sync.arrive_and_wait();
      }
    });
  // Bytes over the whole sample's time, barriers included, as a step's rate is its steps over the whole
  // run's time, hand-offs included: until 18 December this was the median pass, which dropped the passes
  // a busy host slowed while every slowed step still counted (at 2 threads the median ran 2-9 % above
  // the whole sample's rate, at 1 thread 0-2 %; docs/performance.md).
  sync.arrive_and_wait();  // every thread ready
  const auto t0 = Clock::now();
  int64_t passes = 0;
  double elapsed = 0;
  for (;;) {
    share(0);
    sync.arrive_and_wait();  // the pass is done when its last chunk is
    ++passes;
    elapsed = std::chrono::duration<double>(Clock::now() - t0).count();
    if (elapsed >= seconds) break;
    next_chunk.store(0, std::memory_order_relaxed);  // ordered before the others' next claims by the barrier
    sync.arrive_and_wait();  // the next pass starts
  }
  last_passes_ = passes;
  last_seconds_ = elapsed;
  stop = true;
  sync.arrive_and_wait();
  for (auto& t : ts) t.join();
  for (float v : sink) sink_ += v;
  volatile float keep = sink_;  // the passes' results are used
  (void)keep;
  return bytes * static_cast<double>(passes) / elapsed * 1e-9;
}

double stream_bandwidth(StreamKind kind, int threads, int repeats, size_t mib) {
  StreamSampler s(kind, threads, mib);
  s.sample(0);  // warm-up: pages touched once
  std::vector<double> rates;
  for (int r = 0; r < std::max(1, repeats); ++r) rates.push_back(s.sample(0));  // one pass each
  return median(rates);
}

std::vector<double> paired_ratios(const std::vector<double>& step_gb_per_s, const std::vector<double>& streams) {
  if (step_gb_per_s.empty() || streams.size() != step_gb_per_s.size() + 1)
    throw std::invalid_argument("paired ratios: needs one more stream sample than step figures, and at least one");
  std::vector<double> r;
  for (size_t i = 0; i < step_gb_per_s.size(); ++i) r.push_back(step_gb_per_s[i] / (0.5 * (streams[i] + streams[i + 1])));
  return r;
}

double paired_fraction(const std::vector<double>& step_gb_per_s, const std::vector<double>& streams) {
  return median(paired_ratios(step_gb_per_s, streams));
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

namespace {
// Random frames of a network's input size, stepped through in turn.
struct Frames {
  explicit Frames(const ModelSpec& spec)
      : v(8, std::vector<uint8_t>(static_cast<size_t>(spec.input_size()) * spec.input_size() * spec.input_channels)) {
    std::mt19937 rng(3);
    for (auto& f : v)
      for (auto& x : f) x = static_cast<uint8_t>(rng() & 255);
  }
  const uint8_t* next() { return v[i++ % v.size()].data(); }
  std::vector<std::vector<uint8_t>> v;
  size_t i = 0;
};

// Steps for at least `seconds`; returns steps/s and adds the steps to `count`.
double timed_run(Network& net, Frames& frames, double seconds, int64_t& count) {
  const auto t0 = Clock::now();
  int64_t k = 0;
  double s = 0;
  do {
    net.step(frames.next());
    ++k;
    s = std::chrono::duration<double>(Clock::now() - t0).count();
  } while (s < seconds);
  count += k;
  return static_cast<double>(k) / s;
}
}  // namespace

StepSpeed measure_steps(Network& net, int repeats, double seconds_each) {
  Frames frames(net.spec());
  for (int w = 0; w < 3; ++w) net.step(frames.next());
  StepSpeed out;
  std::vector<double> rates;
  for (int r = 0; r < std::max(1, repeats); ++r) rates.push_back(timed_run(net, frames, seconds_each, out.steps));
  out.steps_per_s = median(rates);
  const bool learning = !net.learning().frozen;
  out.gb_per_s = min_bytes_per_step(net.topology(), learning) * out.steps_per_s * 1e-9;
  return out;
}

PairedSpeed measure_paired(Network& net, StreamSampler& stream, int rounds, double seconds_each) {
  Frames frames(net.spec());
  for (int w = 0; w < 3; ++w) net.step(frames.next());
  const double bytes = min_bytes_per_step(net.topology(), !net.learning().frozen);
  PairedSpeed out;
  std::vector<double> rates;
  out.stream_samples.push_back(stream.sample(seconds_each));
  for (int r = 0; r < std::max(1, rounds); ++r) {
    net.step(frames.next());  // the stream has just evicted the network from the caches
    rates.push_back(timed_run(net, frames, seconds_each, out.steps.steps));
    out.round_gb_per_s.push_back(bytes * rates.back() * 1e-9);
    out.stream_samples.push_back(stream.sample(seconds_each));
  }
  out.steps.steps_per_s = median(rates);
  out.steps.gb_per_s = bytes * out.steps.steps_per_s * 1e-9;
  out.stream_gb_per_s = median(out.stream_samples);
  const std::vector<double> r = paired_ratios(out.round_gb_per_s, out.stream_samples);
  out.fraction = median(r);
  out.fraction_min = *std::min_element(r.begin(), r.end());
  out.fraction_max = *std::max_element(r.begin(), r.end());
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

RssParts current_rss_parts() { return RssParts{status_kib("RssAnon") * 1024, status_kib("RssFile") * 1024}; }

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
