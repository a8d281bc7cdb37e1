// Network snapshots: exact round trip, bit-identical resume (2N straight = N + save + load + N, with
// a different thread count after the load), wrong-model detection, and the committed v1 fixture.
#include <gtest/gtest.h>

#include <limits>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iterator>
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

// Tensors are read straight into a network built from the (not yet verified) metadata: damage anywhere
// — metadata, tensor data, checksum — must still be a SnapshotError, for full and inference-only loads.
TEST(NetworkSnapshot, DamagedFilesAreErrorsWithDirectPlacement) {
  const std::string dir = test::temp_dir("netsnap_damage");
  Network net(tiny(), 3, 1);
  run(net, 0, 5);
  save_network(dir + "/ok.pvm", net);
  std::ifstream in(dir + "/ok.pvm", std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GT(bytes.size(), 1000u);
  std::mt19937 rng(11);
  for (int k = 0; k < 60; ++k) {
    std::string b = bytes;
    // The first 20 flips hit the metadata region, the rest anywhere.
    const size_t pos = k < 20 ? 16 + rng() % 600 : rng() % b.size();
    b[pos] = static_cast<char>(b[pos] ^ (1 << (rng() % 8)));
    const std::string path = dir + "/bad.pvm";
    std::ofstream(path, std::ios::binary) << b;
    EXPECT_THROW(load_network(path, 1), SnapshotError) << "flip at " << pos;
    EXPECT_THROW(load_network(path, 1, NetworkOptions{.inference_only = true}), SnapshotError) << "flip at " << pos;
  }
}

// Loaded for inference only: half the parameter memory, and frozen steps give the same bits as the
// full network loaded from the same file (hidden vectors, readouts, predictions).
TEST(NetworkSnapshot, InferenceOnlyLoadRunsTheSameFrozenSteps) {
  const std::string dir = test::temp_dir("netsnap_infer");
  ModelSpec spec = tiny();
  Network net(spec, 5, 1);
  run(net, 0, 60);
  save_network(dir + "/n.pvm", net);
  LoadedNetwork full = load_network(dir + "/n.pvm", 2);
  LoadedNetwork lite = load_network(dir + "/n.pvm", 1, NetworkOptions{.inference_only = true});
  ASSERT_TRUE(lite.net->inference_only());
  EXPECT_EQ(lite.net->params().size(), full.net->weight_count());
  EXPECT_EQ(full.net->params().size(), full.net->momentum_offset() + full.net->weight_count());
  for (Network* n : {full.net.get(), lite.net.get()}) n->learning().frozen = true;
  for (int t = 60; t < 80; ++t) {
    auto f = frame_for(spec, t);
    full.net->step(f.data());
    lite.net->step(f.data());
  }
  EXPECT_EQ(full.net->published_hidden(), lite.net->published_hidden());
  EXPECT_EQ(full.net->published_readout(), lite.net->published_readout());
  for (int u = 0; u < static_cast<int>(spec.input_size() > 0 ? full.net->topology().units.size() : 0); ++u) {
    auto a = full.net->prediction(u), b = lite.net->prediction(u);
    ASSERT_TRUE(std::equal(a.begin(), a.end(), b.begin())) << "unit " << u;
  }
  // It cannot learn, and it cannot be saved.
  lite.net->learning().frozen = false;
  auto f = frame_for(spec, 80);
  EXPECT_THROW(lite.net->step(f.data()), UsageError);
  EXPECT_THROW(save_network(dir + "/lite.pvm", *lite.net), UsageError);
  EXPECT_FALSE(std::filesystem::exists(dir + "/lite.pvm"));
}

// An inference-only network builds each unit's activation set in its worker's own buffer (not the unit's
// slot in the state): with units of different sizes in turn on each worker (every layer, bias slots at
// different places), two-step prediction and the reference's readout, at 2 and 3 threads, its frozen steps
// still give exactly the full network's published vectors, readouts and predictions.
TEST(NetworkSnapshot, InferenceOnlyStepsMatchTheFullNetworkOnEveryShape) {
  const std::string dir = test::temp_dir("netsnap_infer_shapes");
  ModelSpec two = tiny();
  two.predict_two_steps = true;
  two.readout_backprop = false;
  two.backpropagate_readout_error = false;
  for (const ModelSpec& spec : {tiny(), two, load_spec(test::source_path("model_zoo/small.json")),
                                load_spec(test::source_path("model_zoo/reference_experiment1_green_ball.json"))}) {
    Network net(spec, 3, 1);
    run(net, 0, 40);  // context on from step 31
    save_network(dir + "/n.pvm", net);
    for (int threads : {2, 3}) {
      LoadedNetwork full = load_network(dir + "/n.pvm", 1);
      LoadedNetwork lite = load_network(dir + "/n.pvm", threads, NetworkOptions{.inference_only = true});
      const int n = static_cast<int>(lite.net->topology().units.size());
      // At 2 threads the first worker starts with nothing: it visits only units it takes from the other's
      // range, into its own activation buffer (worker_set).
      if (threads == 2) lite.net->set_worker_ranges({{0, 0}, {0, n}});
      for (Network* m : {full.net.get(), lite.net.get()}) m->learning().frozen = true;
      for (int t = 40; t < 52; ++t) {
        auto f = frame_for(spec, t);
        full.net->step(f.data());
        lite.net->step(f.data());
        ASSERT_EQ(full.net->published_hidden(), lite.net->published_hidden()) << spec.description << " step " << t;
        ASSERT_EQ(full.net->published_readout(), lite.net->published_readout()) << spec.description << " step " << t;
      }
      for (int u = 0; u < static_cast<int>(full.net->topology().units.size()); ++u) {
        auto a = full.net->prediction(u), b = lite.net->prediction(u);
        ASSERT_TRUE(std::equal(a.begin(), a.end(), b.begin())) << spec.description << " unit " << u;
      }
      EXPECT_EQ(full.net->last_stats().prediction_error, lite.net->last_stats().prediction_error);
      if (threads == 2) {
        EXPECT_GT(lite.net->units_taken_over(), 0) << spec.description;
      }
    }
  }
}

// Where the layouts before "split-output-major" kept each matrix: per unit, every predictor matrix
// then every readout matrix, weights then momenta (computed here independently of the network).
struct OldMat {
  const UnitLayout::Mat* now;
  size_t w, m;
};
std::vector<OldMat> old_layout_offsets(const Network& net) {
  std::vector<OldMat> out;
  size_t p = 0;
  for (const UnitLayout& L : net.layouts())
    for (const auto* mats : {&L.predictor, &L.readout})
      for (const UnitLayout::Mat& m : *mats) {
        out.push_back({&m, p, p + m.size()});
        p += 2 * m.size();
      }
  EXPECT_EQ(p, 2 * net.weight_count());
  return out;
}

// The current layout: all weights, then from the next multiple of 16 floats all momenta in the same
// order (the gap holds zeros); matrices of a unit in the order a learning visit streams them (readout
// last to first, predictor last to first).
TEST(NetworkSnapshot, ParamsAreWeightsThenMomentaInStreamingOrder) {
  Network net(tiny(), 1, 1);
  const size_t half = net.weight_count();
  const size_t moff = net.momentum_offset();
  EXPECT_EQ(moff % 16, 0u);
  EXPECT_GE(moff, half);
  EXPECT_LT(moff, half + 16);
  EXPECT_NE(moff, half) << "tiny's weight count is not a multiple of 16, so the gap is tested";
  ASSERT_EQ(net.params().size(), moff + half);
  for (size_t i = half; i < moff; ++i) EXPECT_EQ(net.params()[i], 0.0f);
  size_t expect = 0;
  for (const UnitLayout& L : net.layouts()) {
    EXPECT_EQ(L.param_begin, expect);
    for (size_t k = L.readout.size(); k-- > 0;) {
      EXPECT_EQ(L.readout[k].w, expect);
      EXPECT_EQ(L.readout[k].m, expect + moff);
      expect += L.readout[k].size();
    }
    for (size_t k = L.predictor.size(); k-- > 0;) {
      EXPECT_EQ(L.predictor[k].w, expect);
      EXPECT_EQ(L.predictor[k].m, expect + moff);
      expect += L.predictor[k].size();
    }
    EXPECT_EQ(L.param_end, expect);
    EXPECT_EQ(L.momentum_begin, L.param_begin + moff);
    EXPECT_EQ(L.momentum_end, L.param_end + moff);
  }
  EXPECT_EQ(expect, half);
  Network lite(tiny(), 1, 1, NetworkOptions{.inference_only = true});
  EXPECT_EQ(lite.params().size(), half);
  EXPECT_EQ(lite.weight_count(), half);
  EXPECT_EQ(lite.layouts()[2].predictor[0].w, net.layouts()[2].predictor[0].w);
  EXPECT_EQ(lite.layouts()[2].predictor[0].m, lite.layouts()[2].predictor[0].w);
}

// A snapshot written by format version 1 is committed; every later reader must load it.
TEST(NetworkSnapshot, CommittedFormatV1FixtureLoads) {
  const std::string path = test::source_path("tests/fixtures/tiny_v1.pvm");
  ASSERT_TRUE(std::filesystem::exists(path)) << path;
  LoadedNetwork ln = load_network(path, 1);
  EXPECT_EQ(ln.net->spec().name, "tiny");
  EXPECT_EQ(ln.net->steps_done(), 100);
  // Written before the output-major layout: each matrix is moved and transposed on load, value for value.
  EXPECT_FALSE(ln.meta.contains("param_layout"));
  const SnapshotContents raw = read_snapshot_file(path);
  const float* p = raw.get("params").f32();
  size_t checked = 0;
  for (const OldMat& o : old_layout_offsets(*ln.net)) {
    const UnitLayout::Mat& m = *o.now;
    for (int i = 0; i < m.in; ++i)
      for (int j = 0; j < m.out; ++j) {
        ASSERT_EQ(ln.net->params()[m.w + static_cast<size_t>(j) * m.in + i], p[o.w + static_cast<size_t>(i) * m.out + j]);
        ASSERT_EQ(ln.net->params()[m.m + static_cast<size_t>(j) * m.in + i], p[o.m + static_cast<size_t>(i) * m.out + j]);
        ++checked;
      }
  }
  EXPECT_EQ(checked, ln.net->weight_count());
  // A re-save records the layout and loads back to the same state.
  const std::string dir = test::temp_dir("fixture_resave");
  save_network(dir + "/again.pvm", *ln.net);
  LoadedNetwork again = load_network(dir + "/again.pvm", 1);
  EXPECT_EQ(again.meta["param_layout"], "split-output-major-padded");
  EXPECT_EQ(again.net->state_hash(), ln.net->state_hash());
  run(*ln.net, 100, 110);  // and it keeps running
  EXPECT_EQ(ln.net->steps_done(), 110);
}

// A network loaded at step 40 of this file's run(), continued to 50, holds bit for bit what `at50`
// (loaded at step 50 of the same run) holds.
void expect_resumes_to(Network& from40, const Network& at50) {
  run(from40, 40, 50);
  EXPECT_EQ(from40.params(), at50.params());
  EXPECT_EQ(from40.state(), at50.state());
  EXPECT_EQ(from40.published_hidden(), at50.published_hidden());
  EXPECT_EQ(from40.state_hash(), at50.state_hash());
}

// Loaded for inference only, `path` holds exactly the weights of `full` (loaded from it for training).
LoadedNetwork expect_inference_only_weights(const std::string& path, const Network& full) {
  LoadedNetwork lite = load_network(path, 1, NetworkOptions{.inference_only = true});
  EXPECT_EQ(lite.net->params().size(), full.weight_count());
  EXPECT_TRUE(lite.net->params().size() <= full.params().size() &&
              std::equal(lite.net->params().begin(), lite.net->params().end(), full.params().begin()));
  return lite;
}

// The two committed snapshots of one old run, at steps 40 and 50 (`stem`_40.pvm, `stem`_50.pvm), loaded
// for training (with 2 and 1 threads), written in `layout`.
void load_old_run(const std::string& stem, const std::string& layout, LoadedNetwork& a, LoadedNetwork& b) {
  a = load_network(test::source_path("tests/fixtures/" + stem + "_40.pvm"), 2);
  b = load_network(test::source_path("tests/fixtures/" + stem + "_50.pvm"), 1);
  EXPECT_EQ(a.meta["param_layout"], layout);
  ASSERT_EQ(a.net->steps_done(), 40);
  ASSERT_EQ(b.net->steps_done(), 50);
}

// Two snapshots of one run written by the pvm of the "output-major" layout (commit 8e209b7) at
// steps 40 and 50 (tiny, seed 5, this file's run()). Loaded now, step 40 continued to 50 with the
// current code gives bit for bit the weights, momenta and state that the old code reached, both
// loaded for training (tensors read straight into the network) and for inference only.
TEST(NetworkSnapshot, OutputMajorSnapshotsConvertAndResumeBitExactly) {
  const std::string p40 = test::source_path("tests/fixtures/tiny_output_major_40.pvm");
  const std::string p50 = test::source_path("tests/fixtures/tiny_output_major_50.pvm");
  LoadedNetwork a, b;
  ASSERT_NO_FATAL_FAILURE(load_old_run("tiny_output_major", "output-major", a, b));
  // Value for value: every matrix of the file is where the network keeps it now.
  const SnapshotContents raw = read_snapshot_file(p40);
  const float* p = raw.get("params").f32();
  for (const OldMat& o : old_layout_offsets(*a.net)) {
    ASSERT_TRUE(std::equal(p + o.w, p + o.w + o.now->size(), a.net->params().begin() + o.now->w));
    ASSERT_TRUE(std::equal(p + o.m, p + o.m + o.now->size(), a.net->params().begin() + o.now->m));
  }
  const auto n2 = static_cast<std::ptrdiff_t>(2 * a.net->weight_count());  // the file's params
  EXPECT_NE(std::vector<float>(a.net->params().begin(), a.net->params().begin() + n2), std::vector<float>(p, p + n2))
      << "the layout did change";
  expect_resumes_to(*a.net, *b.net);
  // Inference only: the weights, converted the same way.
  expect_inference_only_weights(p50, *b.net);
}

// Two snapshots of one run written by the pvm of the "split-output-major" layout (commit 4a7c58c: the
// momenta right after the weights, no gap) at steps 40 and 50 (tiny, seed 5, 2 threads, this file's
// run()). Loaded now, each part lands at its new offset; step 40 continued to 50 with the current
// code gives bit for bit what the old code reached, loaded for training and for inference only; a
// re-save writes the current layout.
TEST(NetworkSnapshot, SplitSnapshotsConvertAndResumeBitExactly) {
  const std::string p40 = test::source_path("tests/fixtures/tiny_split_40.pvm");
  const std::string p50 = test::source_path("tests/fixtures/tiny_split_50.pvm");
  LoadedNetwork a, b;
  ASSERT_NO_FATAL_FAILURE(load_old_run("tiny_split", "split-output-major", a, b));
  const size_t n = a.net->weight_count(), moff = a.net->momentum_offset();
  ASSERT_NE(n, moff);
  const SnapshotContents raw = read_snapshot_file(p40);
  const Tensor& t = raw.get("params");
  ASSERT_EQ(t.element_count(), static_cast<int64_t>(2 * n));
  const float* p = t.f32();
  const std::vector<float>& q = a.net->params();
  EXPECT_TRUE(std::equal(p, p + n, q.begin()));
  EXPECT_TRUE(std::equal(p + n, p + 2 * n, q.begin() + static_cast<std::ptrdiff_t>(moff)));
  for (size_t i = n; i < moff; ++i) EXPECT_EQ(q[i], 0.0f);
  expect_resumes_to(*a.net, *b.net);
  LoadedNetwork lite = expect_inference_only_weights(p50, *b.net);
  const std::string dir = test::temp_dir("split_resave");
  save_network(dir + "/again.pvm", *b.net);
  LoadedNetwork again = load_network(dir + "/again.pvm", 1);
  EXPECT_EQ(again.meta["param_layout"], "split-output-major-padded");
  EXPECT_EQ(read_snapshot_file(dir + "/again.pvm").get("params").element_count(), static_cast<int64_t>(moff + n));
  EXPECT_EQ(again.net->state_hash(), b.net->state_hash());
  LoadedNetwork lite2 = load_network(dir + "/again.pvm", 1, NetworkOptions{.inference_only = true});
  EXPECT_EQ(lite2.net->params(), lite.net->params());
}

// Metadata values a writer never produces, in a file whose checksum holds (hand-edited): each is a
// SnapshotError naming it. A negative step once indexed the state ring out of bounds.
TEST(NetworkSnapshot, OutOfRangeMetadataIsRefused) {
  const std::string dir = test::temp_dir("netsnap_range");
  Network net(tiny(), 1, 1);
  run(net, 0, 3);
  save_network(dir + "/a.pvm", net);
  const SnapshotContents c = read_snapshot_file(dir + "/a.pvm");
  std::vector<TensorView> views;
  for (const Tensor& t : c.tensors) views.push_back({t.name, t.dtype, t.shape, t.bytes.data()});
  struct Case {
    const char* pointer;
    nlohmann::json value;
    const char* part;
  };
  const Case cases[] = {
      {"/step", -5, "step = -5 is out of range"},
      {"/step", int64_t{9223372036854775807}, "step = 9223372036854775807 is out of range"},
      {"/step", 1e30, "step = 1e+30 is out of range"},  // once shown as its conversion to int64
      {"/step", uint64_t{18446744073709551615ull}, "step = 18446744073709551615 is out of range"},
      {"/seed", -1, "seed = -1 is not a whole number >= 0"},  // once read as 18446744073709551615
      {"/seed", 2.5, "seed = 2.5 is not a whole number >= 0"},
      {"/learning/readout_lr", -1.0, "readout learning rate is negative"},
      {"/learning/layer_lr/0", -0.5, "a layer learning rate is negative"},
      {"/run", "x", "'run' section is not an object"},
      {"/run/data", "clip.avi", "run.data is not a list of paths"},
      {"/run/data", nlohmann::json::array({1, 2}), "run.data is not a list of paths"},
      {"/run/frames_delivered", "x", "run.frames_delivered is not a frame count"},
      {"/run/frames_delivered", -3, "run.frames_delivered is not a frame count"},
      {"/run/repeat_next_frame", "x", "run.repeat_next_frame is not true or false"},
      {"/run/supervised", 1, "run.supervised is not true or false"},
      {"/run/readout_trained", "yes", "run.readout_trained is not true or false"},
      {"/run/data_hex", nlohmann::json::array({"zz"}), "run.data_hex is not a list of hex-encoded paths"},
      {"/run/data_fingerprint", "x", "run.data_fingerprint is not a data fingerprint"},
      {"/run/data_fingerprint", {{"entries", nlohmann::json::array({{{"kind", "file"}, {"bytes", -4}}})},
                                 {"frames_per_cycle", 3}},
       "run.data_fingerprint is not a data fingerprint"},
  };
  for (const Case& k : cases) {
    nlohmann::json meta = c.meta;
    meta.erase("state_hash");
    if (!meta.contains("run")) meta["run"] = nlohmann::json::object();
    meta[nlohmann::json::json_pointer(k.pointer)] = k.value;
    write_snapshot_file(dir + "/b.pvm", meta, views);
    for (bool inference_only : {false, true}) {
      try {
        load_network(dir + "/b.pvm", 1, NetworkOptions{.inference_only = inference_only});
        ADD_FAILURE() << "loaded " << k.pointer << " = " << k.value.dump();
      } catch (const SnapshotError& e) {
        EXPECT_NE(std::string(e.what()).find(k.part), std::string::npos) << e.what();
      }
    }
  }
}

// Weights that are not finite are refused on load, naming the snapshot (they failed at the first step,
// blamed on the learning rates, and `pvm info` showed nothing wrong).
TEST(NetworkSnapshot, NonFiniteWeightsAreRefused) {
  const std::string dir = test::temp_dir("netsnap_nan");
  Network net(tiny(), 1, 1);
  run(net, 0, 3);
  net.params()[10] = std::numeric_limits<float>::quiet_NaN();  // a weight (momenta are not loaded inference-only)
  save_network(dir + "/a.pvm", net);
  for (bool inference_only : {false, true}) {
    try {
      load_network(dir + "/a.pvm", 1, NetworkOptions{.inference_only = inference_only});
      ADD_FAILURE() << "loaded non-finite weights";
    } catch (const SnapshotError& e) {
      EXPECT_NE(std::string(e.what()).find("a.pvm: its weights hold a non-finite value"), std::string::npos)
          << e.what();
    }
  }
}

// A tensor of the right size in the wrong type says so (it said "has N values but needs N").
TEST(NetworkSnapshot, WrongTensorTypeIsNamed) {
  const std::string dir = test::temp_dir("netsnap_dtype");
  Network net(tiny(), 1, 1);
  run(net, 0, 3);
  save_network(dir + "/a.pvm", net);
  SnapshotContents c = read_snapshot_file(dir + "/a.pvm");
  c.meta.erase("state_hash");
  std::vector<double> wide(c.get("params").element_count());
  std::vector<TensorView> views;
  for (const Tensor& t : c.tensors) {
    if (t.name == "params")
      views.push_back({t.name, DType::kF64, t.shape, wide.data()});
    else
      views.push_back({t.name, t.dtype, t.shape, t.bytes.data()});
  }
  write_snapshot_file(dir + "/b.pvm", c.meta, views);
  for (bool inference_only : {false, true}) {
    try {
      load_network(dir + "/b.pvm", 1, NetworkOptions{.inference_only = inference_only});
      ADD_FAILURE() << "loaded float64 params";
    } catch (const SnapshotError& e) {
      EXPECT_NE(std::string(e.what()).find("tensor 'params' is not float32"), std::string::npos) << e.what();
    }
  }
}

// A layout this pvm does not know is refused with the fix.
TEST(NetworkSnapshot, UnknownParamLayoutIsRefused) {
  const std::string dir = test::temp_dir("netsnap_layout");
  Network net(tiny(), 1, 1);
  run(net, 0, 3);
  save_network(dir + "/a.pvm", net);
  SnapshotContents c = read_snapshot_file(dir + "/a.pvm");
  c.meta["param_layout"] = "diagonal";
  std::vector<TensorView> views;
  for (const char* n : {"params", "state", "published_hidden", "published_readout"}) {
    const Tensor& t = c.get(n);
    views.push_back({n, DType::kF32, {t.element_count()}, t.f32()});
  }
  write_snapshot_file(dir + "/b.pvm", c.meta, views);
  try {
    load_network(dir + "/b.pvm", 1);
    FAIL() << "loaded an unknown layout";
  } catch (const SnapshotError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("param_layout \"diagonal\""), std::string::npos) << msg;
    EXPECT_NE(msg.find("upgrade pvm"), std::string::npos) << msg;
  }
}

}  // namespace
}  // namespace pvm
