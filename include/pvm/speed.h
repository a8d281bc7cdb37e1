// Speed measurement against the memory roofline (issue 4, docs/performance.md), shared by
// `pvm bench-speed` and bench/bench_step: stream bandwidths, steps per second, bytes a step must move,
// peak resident memory.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "pvm/network.h"
#include "pvm/spec.h"

namespace pvm {

enum class StreamKind {
  kRead,            // s += a[i]: 4 bytes per element (the frozen step's pattern: weights read once)
  kTriad,           // a[i] = b[i] + s*c[i]: 12 bytes per element (STREAM convention)
  kReadModifyWrite  // m = s*m + t; w += m over two arrays: 16 bytes per element (the learning step's)
};
const char* to_string(StreamKind k);

// One pass of a stream over elements [lo, hi) of its arrays (a, and b, c where the kind has them), with
// one prefetch per 4 KB page a few pages ahead: read returns the sum of a; triad sets a = b + 0.5 c;
// read-modify-write sets m = 0.5 b + 1e-6 a, b = m, a += m. (What StreamSampler times; exposed for tests.)
float stream_pass(StreamKind kind, float* a, float* b, const float* c, size_t lo, size_t hi);

// Sustained bandwidth in GB/s (1e9 bytes/s) of `kind` over arrays of `mib` MiB each (far larger than
// the caches), split over `threads` threads (in lockstep, as StreamSampler): the median of `repeats`
// timed passes after one warm-up.
double stream_bandwidth(StreamKind kind, int threads, int repeats = 5, size_t mib = 128);

// The least memory traffic of one step: every trainable number read and written once when learning
// (weight and momentum, float32: 16 bytes per parameter), every weight read once when frozen (4).
double min_bytes_per_step(const Topology& t, bool learning);

// The arrays of a stream (as stream_bandwidth) kept for repeated samples, so that a stream can be
// measured between step runs, again and again, in the same process.
class StreamSampler {
 public:
  StreamSampler(StreamKind kind, int threads, size_t mib = 128);
  // GB/s of passes over the arrays for at least `seconds` (at least one pass): the bytes of every pass
  // over the time from the first pass's start to the last one's end. The threads start and end each
  // pass together, as the workers of a step do, and take its 1 MiB chunks from a shared counter, as the
  // workers take units from each other, so a slower thread streams less of the pass.
  double sample(double seconds);
  // The last sample's passes and seconds (its GB/s = passes * bytes_per_pass() / seconds / 1e9).
  int64_t last_passes() const { return last_passes_; }
  double last_seconds() const { return last_seconds_; }
  double bytes_per_pass() const;
  StreamKind kind() const { return kind_; }
  int threads() const { return threads_; }

 private:
  StreamKind kind_;
  int threads_;
  size_t n_;
  std::vector<float> a_, b_, c_;
  float sink_ = 0;
  int64_t last_passes_ = 0;
  double last_seconds_ = 0;
};

struct StepSpeed {
  double steps_per_s = 0;  // median over the repeats
  double gb_per_s = 0;     // min_bytes_per_step * steps_per_s / 1e9
  int64_t steps = 0;       // timed steps in all
};

// Times whole-network steps of `net` as it is set up (learning state included) on random frames:
// `repeats` runs of at least `seconds_each` seconds after a few warm-up steps.
StepSpeed measure_steps(Network& net, int repeats, double seconds_each);

// A step figure against its roofline, measured in rounds that alternate with samples of the stream:
// stream, then (one untimed step, a timed run, stream) per round. The fraction is the median over the
// rounds of the step's GB/s over the mean of the stream samples just before and just after it, so that
// the drift of a shared machine (its bandwidth moves by tens of percent from one minute to the next)
// cancels in each ratio.
struct PairedSpeed {
  StepSpeed steps;                      // median steps/s over the rounds
  double stream_gb_per_s = 0;           // median of the stream samples
  double fraction = 0;                  // median of the rounds' ratios (paired_fraction)
  double fraction_min = 0, fraction_max = 0;  // the lowest and highest of the rounds' ratios
  std::vector<double> round_gb_per_s;   // each round's step GB/s
  std::vector<double> stream_samples;   // rounds + 1 samples, the first before the first round
};
PairedSpeed measure_paired(Network& net, StreamSampler& stream, int rounds, double seconds_each);

// Median over i of step_gb_per_s[i] / ((streams[i] + streams[i + 1]) / 2). Throws std::invalid_argument
// unless there is one more stream sample than step figures and at least one step figure.
double paired_fraction(const std::vector<double>& step_gb_per_s, const std::vector<double>& streams);
// The rounds' ratios themselves, in round order (same requirements).
std::vector<double> paired_ratios(const std::vector<double>& step_gb_per_s, const std::vector<double>& streams);

// Puts `net` in the steady state of a long run for speed measurement: every layer learning at a tiny
// rate, all context on (learning = true), or everything frozen with the context on (false).
void set_speed_learning(Network& net, bool learning);

// Peak resident set size of this process so far (VmHWM), in bytes; 0 if unknown.
int64_t peak_rss_bytes();
// Current resident set size (VmRSS), in bytes; 0 if unknown.
int64_t current_rss_bytes();
// What this process's resident memory is made of now (/proc/self/status): private anonymous pages
// (heap, the network) and pages of mapped files (the executable and its shared libraries); 0 if unknown.
struct RssParts {
  int64_t anon_bytes = 0;  // RssAnon
  int64_t file_bytes = 0;  // RssFile
};
RssParts current_rss_parts();
// Resets the peak to the current RSS (Linux /proc/self/clear_refs); false if not possible.
bool reset_peak_rss();

// Bytes of a network's learned and dynamic state: params (weights, and momenta unless inference
// only), per-unit state, published vectors.
int64_t state_bytes(const Network& net);

}  // namespace pvm
