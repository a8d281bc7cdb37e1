// The kernel implementations (AVX-512 and portable) against each other — bit for bit, on shapes that
// exercise every chunk/mask case and skipped input ranges — and against a plain double computation.
#include <gtest/gtest.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include "pvm/unit_math.h"

namespace pvm {
namespace {

struct Rng {
  uint64_t x;
  float operator()() {
    x = x * 6364136223846793005ull + 1442695040888963407ull;
    return static_cast<float>(x >> 40) / 16777216.0f - 0.5f;
  }
};

struct Case {
  int in, out;
  Skip skip;
};

// Shapes: below one chunk, exactly one, odd multiples, the model's 50/99/400+ inputs; skips that start
// and end inside, on and across chunk edges, at the row's start and at its end. Output counts cover the
// short-row kernel's groups of 16 rows with every kind of remainder (16, 32, 49 = 3 x 16 + 1,
// 37 = 2 x 16 + 4 + 1, 35 = 2 x 16 + 3).
std::vector<Case> cases() {
  return {{1, 1, {}},           {5, 3, {}},          {16, 2, {}},          {17, 4, {}},        {50, 49, {}},
          {99, 16, {}},         {433, 49, {}},       {64, 7, {3, 40}},     {100, 5, {16, 32}}, {100, 5, {0, 21}},
          {100, 5, {37, 100}},  {735, 49, {300, 734}}, {50, 3, {49, 50}},  {50, 37, {3, 40}},  {101, 35, {}},
          {99, 32, {90, 99}},   {7, 20, {}},
          // the row lengths with a kernel of their own (H + 1, 2H + 1 for H = 25, 49, 100), every kind of
          // remainder of 16 rows
          {26, 21, {}},         {50, 75, {}},        {50, 98, {}},         {50, 4, {}},        {51, 17, {}},
          {99, 1, {}},          {99, 75, {}},        {101, 108, {}},       {201, 5, {}},       {201, 16, {}}};
}

// Everything one kernel call reads and writes, so two implementations can be compared.
struct Data {
  std::vector<float> w, m, a, an, d, d2, acc, err;
  Data(const Case& c, uint64_t seed) {
    Rng r{seed};
    const size_t n = static_cast<size_t>(c.in) * c.out;
    w.resize(n);
    m.resize(n);
    for (auto& v : w) v = r();
    for (auto& v : m) v = 0.01f * r();
    a.resize(c.in);
    an.resize(c.in);
    for (auto& v : a) v = r() + 0.5f;
    for (auto& v : an) v = r() + 0.5f;
    an[c.in / 2] = 0.0f;
    // Skipped inputs are zero with zero momentum, as the caller guarantees.
    for (int i = c.skip.begin; i < c.skip.end; ++i) {
      a[i] = an[i] = 0.0f;
      for (int j = 0; j < c.out; ++j) m[static_cast<size_t>(j) * c.in + i] = 0.0f;
    }
    d.resize(c.out);
    d2.resize(c.out);
    for (auto& v : d) v = r();
    for (auto& v : d2) v = r();
    acc.assign(c.out, -7.0f);
    err.assign(c.in, -7.0f);
  }
  MatrixView view(const Case& c) { return MatrixView{w.data(), m.data(), c.in, c.out}; }
  bool operator==(const Data& o) const {
    return w == o.w && m == o.m && acc == o.acc && err == o.err;
  }
};

// Runs every kernel on fresh data for each case under implementation `impl`.
// with_prefetch: the forward kernels also get a PrefetchRange (three spans, an empty one between; a
// cache hint that must change nothing).
std::vector<Data> run_all(const std::string& impl, bool with_skip, bool with_prefetch = false) {
  EXPECT_TRUE(set_kernels(impl));
  std::vector<Data> out;
  uint64_t seed = 1;
  for (const Case& c0 : cases()) {
    Case c = c0;
    if (!with_skip) c.skip = {};
    for (int kind = 0; kind < 6; ++kind) {
      Data x(c0, seed++);
      const float eta = 0.05f, mu = 0.5f;
      std::vector<float> other(1000, 1.0f);
      PrefetchRange pf;
      if (with_prefetch) {
        pf.span[0] = {x.m.data(), x.m.data() + x.m.size()};
        pf.span[1] = {other.data() + 5, other.data() + 5};
        pf.span[2] = {other.data() + 3, other.data() + other.size()};
      }
      switch (kind) {
        case 0: preactivate_matrix(x.an.data(), x.view(c), x.acc.data(), c.skip, pf); break;
        case 1: backprop_matrix(x.view(c), x.d.data(), x.err.data(), c.in - 1); break;
        case 2: update_matrix(x.view(c), x.a.data(), x.d.data(), eta, mu, c.skip); break;
        case 3:
          update_then_forward_matrix(x.view(c), x.a.data(), x.d.data(), eta, mu, x.an.data(), x.acc.data(), c.skip,
                                     pf);
          break;
        case 4:
          update2_then_forward_matrix(x.view(c), x.a.data(), x.d.data(), x.d2.data(), eta, mu, x.an.data(),
                                      x.acc.data(), c.skip, pf);
          break;
        default: backprop_then_update_matrix(x.view(c), x.a.data(), x.d.data(), eta, mu, x.err.data(), c.in / 2);
      }
      out.push_back(std::move(x));
    }
  }
  return out;
}

class KernelSets : public ::testing::Test {
 protected:
  void SetUp() override { saved_ = kernels_name(); }
  void TearDown() override { set_kernels(saved_); }
  std::string saved_;
};

TEST_F(KernelSets, PortableIsAlwaysAvailable) {
  const auto av = available_kernels();
  EXPECT_NE(std::find(av.begin(), av.end(), "portable"), av.end());
  EXPECT_FALSE(set_kernels("no-such-kernels"));
  EXPECT_EQ(std::string(kernels_name()), saved_);
}

TEST_F(KernelSets, ImplementationsAgreeBitForBit) {
  const auto av = available_kernels();
  if (av.size() < 2) GTEST_SKIP() << "only the portable kernels run on this CPU";
  const auto b = run_all("portable", true);
  for (const std::string& impl : av) {
    if (impl == "portable") continue;
    const auto a = run_all(impl, true);
    ASSERT_EQ(a.size(), b.size());
    for (size_t i = 0; i < a.size(); ++i) EXPECT_TRUE(a[i] == b[i]) << impl << " case " << i / 6 << " kernel " << i % 6;
  }
}

// Skipping zero-input, zero-momentum inputs gives exactly what processing them gives.
TEST_F(KernelSets, SkippedInputsChangeNothing) {
  for (const std::string& impl : available_kernels()) {
    const auto skipped = run_all(impl, true);
    const auto full = run_all(impl, false);
    for (size_t i = 0; i < full.size(); ++i) EXPECT_TRUE(skipped[i] == full[i]) << impl << " " << i;
  }
}

// Prefetch ranges are hints: every kernel gives the same bits with and without them.
TEST_F(KernelSets, PrefetchRangesChangeNothing) {
  for (const std::string& impl : available_kernels()) {
    const auto with = run_all(impl, true, true);
    const auto without = run_all(impl, true, false);
    ASSERT_EQ(with.size(), without.size());
    for (size_t i = 0; i < with.size(); ++i) EXPECT_TRUE(with[i] == without[i]) << impl << " " << i;
  }
}

// A buffer whose last page cannot be read: a matrix placed to end within `pad` floats of it faults
// if a kernel loads the line after its last row's last line.
class GuardedBuffer {
 public:
  explicit GuardedBuffer(size_t floats) {
    page_ = static_cast<size_t>(sysconf(_SC_PAGESIZE));
    data_pages_ = (floats * sizeof(float) + page_ - 1) / page_ + 1;
    bytes_ = (data_pages_ + 1) * page_;
    mem_ = mmap(nullptr, bytes_, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (mem_ == MAP_FAILED) throw std::runtime_error("mmap failed");
    if (mprotect(end(), page_, PROT_NONE) != 0) throw std::runtime_error("mprotect failed");
  }
  ~GuardedBuffer() { munmap(mem_, bytes_); }
  GuardedBuffer(const GuardedBuffer&) = delete;
  GuardedBuffer& operator=(const GuardedBuffer&) = delete;
  char* end() const { return static_cast<char*>(mem_) + data_pages_ * page_; }
  float* first() const { return static_cast<float*>(mem_); }  // the readable part: [first(), end())
  size_t floats() const { return data_pages_ * page_ / sizeof(float); }

 private:
  size_t page_, data_pages_, bytes_;
  void* mem_;
};

// The forward pass reads long rows in whole cache lines in the rows' own frame (aligned loads of W,
// the inputs loaded at the row's offset, the lane sums rotated back), short rows sixteen at a time,
// and the fused updates read and write a row of W and a row of M at the same offset within their
// lines (as the network's arena keeps them) a line at a time in the rows' own frame. At every float offset,
// with M at W's offset and at another one (the portable fallback), with skips that start and end
// inside chunks, at the row's ends and across the last line, they give the portable kernels' bits —
// weights, momenta, pre-activations, and every float around the matrices unchanged — and they never
// load past the matrix or the input vectors (each ends within `pad` floats of a page that cannot be
// read).
TEST_F(KernelSets, WholeLineKernelsAtEveryOffset) {
  const Case shapes[] = {{256, 3, {}},        {257, 5, {}},         {271, 5, {255, 271}}, {300, 4, {17, 290}},
                         {512, 4, {0, 256}},  {777, 9, {245, 500}}, {1000, 2, {16, 984}}, {433, 1, {400, 433}},
                         {290, 6, {30, 31}},  {288, 4, {272, 288}}, {80, 7, {}},          {101, 5, {3, 50}},
                         {96, 3, {81, 96}},   {97, 2, {0, 17}},     {5, 3, {}},           {16, 2, {}},
                         {17, 4, {1, 16}},    {50, 49, {}},         {33, 3, {15, 18}},    {50, 37, {3, 40}},
                         {99, 16, {90, 99}},  {2600, 3, {1000, 2590}}, {26, 21, {}},      {51, 17, {}},
                         {99, 1, {}},         {101, 35, {}},        {201, 5, {}},         {50, 75, {}}};
  std::vector<std::string> impls = {"portable"};  // the reference first
  for (const std::string& impl : available_kernels())
    if (impl != "portable") impls.push_back(impl);
  for (const Case& c : shapes) {
    const size_t n = static_cast<size_t>(c.in) * c.out;
    GuardedBuffer wbuf(n + 64), mbuf(n + 64), abuf(c.in + 64), anbuf(c.in + 64);
    for (int pad = 0; pad < 16; ++pad)
      for (const int mpad : {pad, (pad * 7 + 3) % 16}) {
        float* w = reinterpret_cast<float*>(wbuf.end()) - pad - n;
        float* m = reinterpret_cast<float*>(mbuf.end()) - mpad - n;
        float* a = reinterpret_cast<float*>(abuf.end()) - (pad + 5) % 16 - c.in;
        float* an = reinterpret_cast<float*>(anbuf.end()) - (pad + 11) % 16 - c.in;
        const Data x(c, 100 + pad);
        std::copy(x.a.begin(), x.a.end(), a);
        std::copy(x.an.begin(), x.an.end(), an);
        for (int kind = 0; kind < 3; ++kind) {
          std::vector<float> wref, mref, accref;
          for (const std::string& impl : impls) {
            ASSERT_TRUE(set_kernels(impl));
            std::fill(wbuf.first(), wbuf.first() + wbuf.floats(), 3.0f);
            std::fill(mbuf.first(), mbuf.first() + mbuf.floats(), 5.0f);
            std::copy(x.w.begin(), x.w.end(), w);
            std::copy(x.m.begin(), x.m.end(), m);
            std::vector<float> acc(c.out, -7.0f);
            const MatrixView V{w, m, c.in, c.out};
            if (kind == 0) preactivate_matrix(an, V, acc.data(), c.skip);
            if (kind == 1) update_then_forward_matrix(V, a, x.d.data(), 0.05f, 0.5f, an, acc.data(), c.skip);
            if (kind == 2)
              update2_then_forward_matrix(V, a, x.d.data(), x.d2.data(), 0.05f, 0.5f, an, acc.data(), c.skip);
            std::vector<float> wall(wbuf.first(), wbuf.first() + wbuf.floats());
            std::vector<float> mall(mbuf.first(), mbuf.first() + mbuf.floats());
            if (impl == "portable") {
              wref = wall, mref = mall, accref = acc;
              continue;
            }
            const std::string what = impl + " kind " + std::to_string(kind) + " in=" + std::to_string(c.in) +
                                     " out=" + std::to_string(c.out) + " pad=" + std::to_string(pad) +
                                     " mpad=" + std::to_string(mpad);
            EXPECT_EQ(std::memcmp(acc.data(), accref.data(), acc.size() * sizeof(float)), 0) << what;
            EXPECT_EQ(std::memcmp(wall.data(), wref.data(), wall.size() * sizeof(float)), 0) << what;
            EXPECT_EQ(std::memcmp(mall.data(), mref.data(), mall.size() * sizeof(float)), 0) << what;
          }
        }
      }
  }
}

// A prefetch range is spread over a kernel's steps: enough lines per step to cover it by the end of
// the pass (e.g. 32 KiB over the 27 groups x 4 chunks of a 108 x 50 matrix read four rows at a time), at
// least one; a partial line counts as a line.
TEST(PrefetchSpread, CoversTheRangeWithinThePass) {
  std::vector<float> buf(20000);
  PrefetchRange r;
  EXPECT_EQ(prefetch_lines_per_step(r, 100), 1);  // nothing to fetch
  r.span[0] = {buf.data(), buf.data() + 8192};     // 512 lines
  EXPECT_EQ(prefetch_lines_per_step(r, 108), 5);   // 5 x 108 = 540 >= 512, 4 x 108 < 512
  EXPECT_EQ(prefetch_lines_per_step(r, 512), 1);
  EXPECT_EQ(prefetch_lines_per_step(r, 5000), 1);
  EXPECT_EQ(prefetch_lines_per_step(r, 0), 1);
  r.span[1] = {buf.data() + 9000, buf.data() + 9001};  // one float: one more line
  r.span[2] = {buf.data() + 9500, buf.data() + 9400};  // empty (end before begin)
  EXPECT_EQ(prefetch_lines_per_step(r, 513), 1);
  EXPECT_EQ(prefetch_lines_per_step(r, 512), 2);
  EXPECT_EQ(prefetch_lines_per_step(r, 1), 513);
}

// Against double precision: forward, backprop and the fused update.
TEST_F(KernelSets, MatchDoublePrecision) {
  for (const std::string& impl : available_kernels()) {
    ASSERT_TRUE(set_kernels(impl));
    for (const Case& c : cases()) {
      Data x(c, 99);
      const std::vector<float> w0 = x.w, m0 = x.m;
      const float eta = 0.05f, mu = 0.5f;
      update_then_forward_matrix(x.view(c), x.a.data(), x.d.data(), eta, mu, x.an.data(), x.acc.data(), c.skip);
      for (int j = 0; j < c.out; ++j) {
        double s = 0.0;
        for (int i = 0; i < c.in; ++i) {
          const size_t k = static_cast<size_t>(j) * c.in + i;
          const double dm = double(eta) * x.d[j] * x.a[i] + double(mu) * m0[k];
          const double nw = w0[k] + dm;
          EXPECT_NEAR(x.m[k], dm, 1e-6);
          EXPECT_NEAR(x.w[k], nw, 1e-6);
          s += double(x.an[i]) * nw;
        }
        EXPECT_NEAR(x.acc[j], s, 1e-4 * (1.0 + std::fabs(s))) << impl << " in=" << c.in << " j=" << j;
      }
      Data y(c, 7);
      backprop_matrix(y.view(c), y.d.data(), y.err.data(), c.in);
      for (int i = 0; i < c.in; ++i) {
        double e = 0.0;
        for (int j = 0; j < c.out; ++j) e += double(y.w[static_cast<size_t>(j) * c.in + i]) * y.d[j];
        EXPECT_NEAR(y.err[i], e, 1e-5 * (1.0 + std::fabs(e)));
      }
    }
  }
}

}  // namespace
}  // namespace pvm
