// Network snapshots: exact round trip, bit-identical resume (2N straight = N + save + load + N, with
// a different thread count after the load), wrong-model detection, and the committed v1 fixture.
#include <gtest/gtest.h>

#include <filesystem>
#include <random>

#include "pvm/errors.h"
#include "pvm/network_snapshot.h"
#include "test_support.h"

namespace pvm {
namespace {

ModelSpec tiny() { return load_spec(test::source_path("model_zoo/tiny.json")); }

std::vector<uint8_t> frame_for(const ModelSpec& s, int t) {
  std::vector<uint8_t> f(static_cast<size_t>(s.input_size()) * s.input_size() * s.input_channels);
  std::mt19937 rng(static_cast<uint32_t>(t % 17));
  for (auto& v : f) v = static_cast<uint8_t>(rng() & 255);
  return f;
}

void run(Network& net, int from, int to) {
  for (int t = from; t < to; ++t) {
    for (auto& lr : net.learning().layer_lr) lr = 0.01;
    net.learning().lateral_factor = t > 20 ? 1.0 : 0.0;
    net.learning().feedback_factor = t > 30 ? 1.0 : 0.0;
    auto f = frame_for(net.spec(), t);
    net.step(f.data());
  }
}

TEST(NetworkSnapshot, RoundTripIsExact) {
  std::string dir = test::temp_dir("netsnap_rt");
  Network net(tiny(), 5, 2);
  run(net, 0, 57);
  net.learning().frozen = true;
  save_network(dir + "/a.pvm", net, {{"note", "hello"}});
  LoadedNetwork ln = load_network(dir + "/a.pvm", 1);
  EXPECT_EQ(ln.net->state_hash(), net.state_hash());
  EXPECT_EQ(ln.net->steps_done(), 57);
  EXPECT_EQ(ln.net->seed(), 5u);
  EXPECT_TRUE(ln.net->learning().frozen);
  EXPECT_EQ(ln.net->learning().layer_lr, net.learning().layer_lr);
  EXPECT_EQ(ln.run["note"], "hello");
  EXPECT_EQ(ln.net->spec().to_json(), net.spec().to_json());
}

TEST(NetworkSnapshot, ResumeIsBitIdentical) {
  std::string dir = test::temp_dir("netsnap_resume");
  Network straight(tiny(), 9, 1);
  run(straight, 0, 120);
  Network first(tiny(), 9, 2);
  run(first, 0, 60);
  save_network(dir + "/half.pvm", first);
  LoadedNetwork ln = load_network(dir + "/half.pvm", 3);
  run(*ln.net, 60, 120);
  EXPECT_EQ(ln.net->state_hash(), straight.state_hash());
  EXPECT_EQ(ln.net->params_hash(), straight.params_hash());
}

TEST(NetworkSnapshot, WrongModelIsRejected) {
  std::string dir = test::temp_dir("netsnap_wrong");
  Network net(tiny(), 1, 1);
  run(net, 0, 3);
  save_network(dir + "/ok.pvm", net);
  SnapshotContents c = read_snapshot_file(dir + "/ok.pvm");
  // Same tensors, but metadata describing a bigger model.
  nlohmann::json meta = c.meta;
  meta["spec"]["hidden_block_size"] = 4;
  std::vector<TensorView> views;
  for (const Tensor& t : c.tensors) views.push_back({t.name, t.dtype, t.shape, t.bytes.data()});
  write_snapshot_file(dir + "/wrong.pvm", meta, views);
  try {
    load_network(dir + "/wrong.pvm");
    FAIL() << "expected SnapshotError";
  } catch (const SnapshotError& e) {
    EXPECT_NE(std::string(e.what()).find("wrong model"), std::string::npos) << e.what();
  }
  // A container that is valid but holds no network.
  write_snapshot_file(dir + "/other.pvm", {{"kind", "something-else"}}, {});
  EXPECT_THROW(load_network(dir + "/other.pvm"), SnapshotError);
}

// A snapshot written by format version 1 is committed; every later reader must load it.
TEST(NetworkSnapshot, CommittedFormatV1FixtureLoads) {
  const std::string path = test::source_path("tests/fixtures/tiny_v1.pvm");
  ASSERT_TRUE(std::filesystem::exists(path)) << path;
  LoadedNetwork ln = load_network(path, 1);
  EXPECT_EQ(ln.net->spec().name, "tiny");
  EXPECT_EQ(ln.net->steps_done(), 100);
  // Written before the output-major layout: the matrices are transposed on load, value for value.
  EXPECT_FALSE(ln.meta.contains("param_layout"));
  const SnapshotContents raw = read_snapshot_file(path);
  const float* p = raw.get("params").f32();
  size_t checked = 0;
  for (const UnitLayout& L : ln.net->layouts())
    for (const UnitLayout::Mat& m : L.predictor)
      for (int i = 0; i < m.in; ++i)
        for (int j = 0; j < m.out; ++j) {
          ASSERT_EQ(ln.net->params()[m.w + static_cast<size_t>(j) * m.in + i], p[m.w + static_cast<size_t>(i) * m.out + j]);
          ASSERT_EQ(ln.net->params()[m.m + static_cast<size_t>(j) * m.in + i], p[m.m + static_cast<size_t>(i) * m.out + j]);
          ++checked;
        }
  EXPECT_GT(checked, 1000u);
  // A re-save records the layout and loads back to the same state.
  const std::string dir = test::temp_dir("fixture_resave");
  save_network(dir + "/again.pvm", *ln.net);
  LoadedNetwork again = load_network(dir + "/again.pvm", 1);
  EXPECT_EQ(again.meta["param_layout"], "output-major");
  EXPECT_EQ(again.net->state_hash(), ln.net->state_hash());
  run(*ln.net, 100, 110);  // and it keeps running
  EXPECT_EQ(ln.net->steps_done(), 110);
}

}  // namespace
}  // namespace pvm
