// The speed measurement's arithmetic: the paired fraction by hand, the stream sampler's figures, a
// paired measurement of the tiny model whose figures agree with each other and the byte formula, and the
// resident-memory probes (peak RSS follows touched memory; this area maps no OpenCV, so the bench/
// programs built on it measure the model's own memory).
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "pvm/speed.h"
#include "test_support.h"

namespace pvm {
namespace {

TEST(PairedFraction, MedianOfEachRoundAgainstItsTwoStreams) {
  // Rounds 10, 20, 30 GB/s between stream samples 20, 20, 40, 40: 10/20, 20/30, 30/40.
  EXPECT_DOUBLE_EQ(paired_fraction({10, 20, 30}, {20, 20, 40, 40}), 20.0 / 30.0);
  // Even count: mean of the middle two (0.5 and 0.75 of 0.25, 0.5, 0.75, 1.0).
  EXPECT_DOUBLE_EQ(paired_fraction({5, 10, 15, 20}, {20, 20, 20, 20, 20}), 0.625);
  // A drifting stream: the same 30 GB/s is 100 % of 30 and 50 % of 60.
  EXPECT_DOUBLE_EQ(paired_fraction({30}, {20, 40}), 1.0);
  EXPECT_DOUBLE_EQ(paired_fraction({30}, {60, 60}), 0.5);
}

TEST(PairedFraction, RatiosInRoundOrder) {
  const std::vector<double> r = paired_ratios({10, 20, 30}, {20, 20, 40, 40});
  ASSERT_EQ(r.size(), 3u);
  EXPECT_DOUBLE_EQ(r[0], 0.5);
  EXPECT_DOUBLE_EQ(r[1], 20.0 / 30.0);
  EXPECT_DOUBLE_EQ(r[2], 0.75);
  EXPECT_THROW(paired_ratios({1}, {1}), std::invalid_argument);
}

TEST(PairedFraction, NeedsOneMoreStreamSampleThanRounds) {
  EXPECT_THROW(paired_fraction({}, {1}), std::invalid_argument);
  EXPECT_THROW(paired_fraction({1, 2}, {1, 2}), std::invalid_argument);
  EXPECT_THROW(paired_fraction({1}, {1, 2, 3}), std::invalid_argument);
}

// The passes go a page at a time with prefetches ahead: every element of [lo, hi) is read or written
// exactly as the plain loop would, none outside it, for ranges that start and end inside a page.
TEST(StreamPass, EveryElementOfTheRangeAndNoOther) {
  const size_t n = 5000;
  for (auto [lo, hi] : {std::pair<size_t, size_t>{0, n}, {7, 4103}, {1000, 1031}, {3, 3}, {2048, 3072}}) {
    std::vector<float> a(n), b(n), c(n);
    auto fill = [&] {
      for (size_t i = 0; i < n; ++i) a[i] = float(i % 7), b[i] = float(i % 5) + 1, c[i] = float(i % 3) * 2;
    };
    fill();
    double want = 0;
    for (size_t i = lo; i < hi; ++i) want += a[i];  // small integers: every order of the sum is exact
    EXPECT_EQ(stream_pass(StreamKind::kRead, a.data(), nullptr, nullptr, lo, hi), static_cast<float>(want)) << lo;
    stream_pass(StreamKind::kTriad, a.data(), b.data(), c.data(), lo, hi);
    for (size_t i = 0; i < n; ++i)
      ASSERT_EQ(a[i], i >= lo && i < hi ? b[i] + 0.5f * c[i] : float(i % 7)) << lo << " " << i;
    fill();
    stream_pass(StreamKind::kReadModifyWrite, a.data(), b.data(), nullptr, lo, hi);
    for (size_t i = 0; i < n; ++i) {
      const float a0 = float(i % 7), b0 = float(i % 5) + 1, m = 0.5f * b0 + 1e-6f * a0;
      const bool in = i >= lo && i < hi;
      ASSERT_EQ(b[i], in ? m : b0) << lo << " " << i;
      ASSERT_EQ(a[i], in ? a0 + m : a0) << lo << " " << i;
    }
  }
}

TEST(StreamSampler, EveryKindAtOneAndTwoThreads) {
  for (StreamKind k : {StreamKind::kRead, StreamKind::kTriad, StreamKind::kReadModifyWrite})
    for (int t : {1, 2}) {
      StreamSampler s(k, t, 16);
      EXPECT_EQ(s.kind(), k);
      EXPECT_EQ(s.threads(), t);
      const auto t0 = std::chrono::steady_clock::now();
      const double g = s.sample(0.02);
      const double outer = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      EXPECT_TRUE(std::isfinite(g)) << to_string(k) << " " << t;
      EXPECT_GT(g, 0.1) << to_string(k) << " " << t;
      EXPECT_LT(g, 10000.0) << to_string(k) << " " << t;
      // The sample is every pass's bytes over the sample's whole time (not its median pass).
      EXPECT_GE(s.last_passes(), 1) << to_string(k) << " " << t;
      EXPECT_GE(s.last_seconds(), 0.02) << to_string(k) << " " << t;
      EXPECT_LE(s.last_seconds(), outer) << to_string(k) << " " << t;
      // Every pass counts: the figure is at least all passes' bytes over the call's own time.
      EXPECT_GE(g, s.bytes_per_pass() * s.last_passes() / outer * 1e-9) << to_string(k) << " " << t;
      EXPECT_NEAR(g, s.bytes_per_pass() * s.last_passes() / s.last_seconds() * 1e-9, 1e-9 * g);
      const double per_element = k == StreamKind::kRead ? 4.0 : k == StreamKind::kTriad ? 12.0 : 16.0;
      EXPECT_EQ(s.bytes_per_pass(), per_element * 16 * (1 << 20) / 4);
      const double b = stream_bandwidth(k, t, 2, 16);  // the same passes, counted rather than timed
      EXPECT_TRUE(std::isfinite(b)) << to_string(k) << " " << t;
      EXPECT_GT(b, 0.1) << to_string(k) << " " << t;
    }
}

TEST(MeasurePaired, TinyModelRoundsAndStreamsAgree) {
  Network net(load_spec(test::source_path("model_zoo/tiny.json")), 1, 1);
  for (bool learning : {true, false}) {
    set_speed_learning(net, learning);
    StreamSampler stream(learning ? StreamKind::kReadModifyWrite : StreamKind::kRead, 1, 16);
    const PairedSpeed p = measure_paired(net, stream, 3, 0.02);
    ASSERT_EQ(p.round_gb_per_s.size(), 3u);
    ASSERT_EQ(p.stream_samples.size(), 4u);
    EXPECT_DOUBLE_EQ(p.fraction, paired_fraction(p.round_gb_per_s, p.stream_samples));
    const std::vector<double> r = paired_ratios(p.round_gb_per_s, p.stream_samples);
    EXPECT_DOUBLE_EQ(p.fraction_min, *std::min_element(r.begin(), r.end()));
    EXPECT_DOUBLE_EQ(p.fraction_max, *std::max_element(r.begin(), r.end()));
    EXPECT_LE(p.fraction_min, p.fraction);
    EXPECT_LE(p.fraction, p.fraction_max);
    const double bytes = min_bytes_per_step(net.topology(), learning);
    EXPECT_EQ(bytes, (learning ? 16.0 : 4.0) * 12230);
    EXPECT_NEAR(p.steps.gb_per_s, bytes * p.steps.steps_per_s * 1e-9, 1e-12 * p.steps.gb_per_s);
    EXPECT_GT(p.steps.steps_per_s, 100.0);
    // Each round ran for at least its 0.02 s, so at least that many steps were counted.
    EXPECT_GE(p.steps.steps, static_cast<int64_t>(3 * 0.02 * 100));
    // The median step rate is one of the rounds' (an odd count).
    bool found = false;
    for (double g : p.round_gb_per_s) found |= std::fabs(g - p.steps.gb_per_s) <= 1e-12 * g;
    EXPECT_TRUE(found);
  }
}

TEST(PeakRss, FollowsTouchedMemoryAndResets) {
  ASSERT_TRUE(reset_peak_rss()) << "/proc/self/clear_refs not writable";
  const int64_t base = current_rss_bytes();
  ASSERT_GT(base, 0);
  EXPECT_LE(peak_rss_bytes() - base, int64_t(4) << 20);  // the reset brought the peak down to about now
  {
    const size_t bytes = size_t(64) << 20;
    std::vector<char> big(bytes);
    std::memset(big.data(), 1, bytes);  // touched: resident
    const int64_t peak = peak_rss_bytes();
    EXPECT_GE(peak - base, int64_t(63) << 20);
    EXPECT_LE(peak - base, int64_t(72) << 20);
    EXPECT_GE(current_rss_bytes() - base, int64_t(63) << 20);
    // Private pages: the vector's are anonymous; the test program's code is file pages.
    const RssParts parts = current_rss_parts();
    EXPECT_GE(parts.anon_bytes, int64_t(63) << 20);
    EXPECT_GT(parts.file_bytes, 0);
    EXPECT_LE(parts.anon_bytes + parts.file_bytes, current_rss_bytes() + (int64_t(1) << 20));
  }
  // Freed (returned to the system: a block this large is its own mapping), then reset: the peak is
  // back near the base.
  ASSERT_TRUE(reset_peak_rss());
  EXPECT_LE(peak_rss_bytes() - base, int64_t(8) << 20);
}

TEST(PeakRss, NoVideoLibrariesInTheSpeedArea) {
  // bench_step's BM_Memory reports the whole process's peak RSS as the model's; that holds only while
  // the speed area (and so this test program) links no OpenCV or FFmpeg.
  std::ifstream maps("/proc/self/maps");
  ASSERT_TRUE(maps);
  std::string line;
  int mapped = 0;
  while (std::getline(maps, line)) {
    ++mapped;
    EXPECT_EQ(line.find("libopencv"), std::string::npos) << line;
    EXPECT_EQ(line.find("libavcodec"), std::string::npos) << line;
  }
  EXPECT_GT(mapped, 0);
}

}  // namespace
}  // namespace pvm
