// The command interpreter and run control (serve_control.h): parsing, every command on a tiny
// network, determinism of commands applied at step boundaries, pause/step, input modes, a fuzz test.
#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>
#include <random>
#include <thread>

#include "pvm/schedule.h"
#include "pvm/serve_control.h"
#include "pvm/serve_panels.h"
#include "pvm/spec.h"
#include "test_support.h"

namespace pvm {
namespace {

ModelSpec tiny() { return load_spec(test::source_path("model_zoo/tiny.json")); }

// A deterministic moving pattern at the model's input size.
std::vector<uint8_t> frame_at(const ModelSpec& spec, int64_t t) {
  const int n = spec.input_size();
  std::vector<uint8_t> f(static_cast<size_t>(n) * n * 3);
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c)
      for (int k = 0; k < 3; ++k)
        f[(r * n + c) * 3 + k] = static_cast<uint8_t>((r * 31 + c * 17 + k * 50 + t * 7) % 256);
  return f;
}

// The trainer's loop shape: schedule, hook boundary, (manipulated) frame, step, after_step.
struct TinyRun {
  ModelSpec spec = tiny();
  Network net{spec, 7, 1};
  Controller ctl;
  std::vector<std::string> snapshots;
  std::vector<uint8_t> frame;  // alive as long as the controller may look at the last input
  explicit TinyRun(bool attach = true) {
    if (!attach) return;
    TrainSession s;
    s.net = &net;
    s.last_step = 1000000;
    s.save_snapshot = [this](const std::string& p) {
      snapshots.push_back(p);
      return p;
    };
    s.stop_requested = [] { return false; };
    ctl.on_start(s);
  }
  // Runs until steps_done() == end; `script` maps a step to commands submitted just before it.
  void run_to(int64_t end, const std::multimap<int64_t, std::string>& script = {}, bool hook = true) {
    while (net.steps_done() < end) {
      const int64_t n = net.steps_done();
      apply_schedule(spec, n, net.learning());
      auto range = script.equal_range(n);
      std::vector<std::shared_future<Reply>> futs;
      for (auto it = range.first; it != range.second; ++it) futs.push_back(ctl.submit(it->second));
      frame = frame_at(spec, n);
      const uint8_t* in = frame.data();
      if (hook) {
        EXPECT_TRUE(ctl.at_boundary(n));
        in = ctl.input_frame(frame.data(), n);
      }
      for (auto& fu : futs) {
        ASSERT_EQ(fu.wait_for(std::chrono::seconds(0)), std::future_status::ready);
        EXPECT_TRUE(fu.get().ok) << fu.get().text;
      }
      net.step(in);
      if (hook) ctl.after_step(in);
    }
  }
  Reply now(const std::string& line) {
    auto f = ctl.submit(line);
    ctl.drain_for_test(net.steps_done());
    EXPECT_EQ(f.wait_for(std::chrono::seconds(0)), std::future_status::ready) << line;
    Reply r = f.get();
    r.resolve();
    return r;
  }
};

TEST(ServeParse, AcceptsTheCommandsAndTheReferenceSpellings) {
  Command c;
  std::string err;
  for (const char* ok : {"status",
                         "pause",
                         "resume",
                         "step",
                         "step 5",
                         "finish",
                         "snapshot",
                         "snapshot /tmp/x.pvm",
                         "freeze_learning",
                         "unfreeze_learning",
                         "enable lateral",
                         "disable feedback",
                         "enable_lateral",
                         "disable_feedback",
                         "set lr 0 0.001",
                         "set lr all 1e-4",
                         "set readout_lr 0.01",
                         "dream",
                         "dream on",
                         "blindspot off",
                         "toggle_gray",
                         "noise",
                         "noise_spot",
                         "inverse_spot",
                         "partial_dream",
                         "blinks",
                         "noisy_signal",
                         "dream_spot",
                         "deep_dream",
                         "inverse_spot_noise",
                         "nanscheck",
                         "get step",
                         "get layer/0/hidden",
                         "get unit 0 1 1 hidden",
                         "help",
                         "help get",
                         "  status  ",
                         "status --json"}) {
    EXPECT_TRUE(parse_command(ok, c, err)) << ok << ": " << err;
  }
  EXPECT_TRUE(parse_command("enable_feedback", c, err));
  EXPECT_EQ(c.name, "enable");
  ASSERT_EQ(c.args.size(), 1u);
  EXPECT_EQ(c.args[0], "feedback");
  EXPECT_TRUE(parse_command("get layer/0/hidden --json", c, err));
  EXPECT_TRUE(c.json);
  EXPECT_EQ(c.args, (std::vector<std::string>{"layer", "0", "hidden"}));
}

TEST(ServeParse, RejectsWithAOneLineMessageNamingTheFix) {
  Command c;
  std::string err;
  struct Case {
    const char* line;
    const char* needle;
  };
  for (const Case& k :
       {Case{"", "empty"}, Case{"frobnicate", "unknown command 'frobnicate'"}, Case{"step x", "not a step count"},
        Case{"step 0", "not a step count"}, Case{"step 1 2", "usage: step [N]"}, Case{"set lr", "usage: set lr"},
        Case{"set lr 0 -1", "not a learning rate"}, Case{"set lr foo 0.1", "not a layer"},
        Case{"set lr 0 nan", "not a learning rate"}, Case{"set momentum 1", "unknown setting"},
        Case{"enable sideways", "not a context kind"}, Case{"dream maybe", "dream on"},
        Case{"python import os", "code execution is not available"}, Case{"get", "get: what?"}}) {
    EXPECT_FALSE(parse_command(k.line, c, err)) << k.line;
    EXPECT_NE(err.find(k.needle), std::string::npos) << k.line << " -> " << err;
    EXPECT_EQ(err.find('\n'), std::string::npos);
  }
}

TEST(ServeControl, RepliesAreOneLineInTextAndJson) {
  TinyRun r;
  r.run_to(3);
  Reply s = r.now("status");
  EXPECT_TRUE(s.ok);
  EXPECT_NE(s.text.find("step 3"), std::string::npos) << s.text;
  const std::string j = s.format(true);
  EXPECT_EQ(j.find('\n'), std::string::npos);
  auto parsed = nlohmann::json::parse(j);
  EXPECT_TRUE(parsed["ok"].get<bool>());
  EXPECT_EQ(parsed["data"]["step"], 3);
  EXPECT_EQ(s.format(false).rfind("ok ", 0), 0u);
  EXPECT_EQ(Reply::error("x\ny").format(false), "error: x y");
}

TEST(ServeControl, LearningCommandsChangeTheLearningState) {
  TinyRun r;
  r.run_to(1);
  EXPECT_TRUE(r.now("set lr all 0.5").ok);
  for (double v : r.net.learning().layer_lr) EXPECT_EQ(v, 0.5);
  EXPECT_TRUE(r.now("set lr 1 0.25").ok);
  EXPECT_EQ(r.net.learning().layer_lr[1], 0.25);
  Reply bad = r.now("set lr 7 0.1");
  EXPECT_FALSE(bad.ok);
  EXPECT_NE(bad.text.find("layers 0..1"), std::string::npos) << bad.text;
  EXPECT_TRUE(r.now("set readout_lr 0.125").ok);
  EXPECT_EQ(r.net.learning().readout_lr, 0.125);
  EXPECT_TRUE(r.now("freeze_learning").ok);
  EXPECT_TRUE(r.net.learning().frozen);
  EXPECT_EQ(r.net.learning().effective_lr(0), 0.0);
  EXPECT_TRUE(r.now("unfreeze_learning").ok);
  EXPECT_FALSE(r.net.learning().frozen);
  EXPECT_TRUE(r.now("enable lateral").ok);
  EXPECT_EQ(r.net.learning().lateral_factor, 1.0);
  EXPECT_TRUE(r.now("enable_feedback").ok);
  EXPECT_EQ(r.net.learning().feedback_factor, 1.0);
  EXPECT_TRUE(r.now("disable lateral").ok);
  EXPECT_EQ(r.net.learning().lateral_factor, 0.0);
}

TEST(ServeControl, GetInspectsUnitsAndLayers) {
  TinyRun r;
  r.run_to(5);
  const int H = r.net.topology().hidden_size;
  Reply h = r.now("get unit 0 hidden");
  ASSERT_TRUE(h.ok) << h.text;
  EXPECT_EQ(h.data["values"].size(), static_cast<size_t>(H));
  EXPECT_FLOAT_EQ(h.data["values"][0].get<float>(), r.net.hidden(0)[0]);
  Reply byPos = r.now("get unit 1/0/0 prediction");
  ASSERT_TRUE(byPos.ok) << byPos.text;
  const int top = r.net.topology().unit(1, 0, 0).id;
  EXPECT_EQ(byPos.data["values"].size(), r.net.prediction(top).size());
  EXPECT_TRUE(r.now("get unit 0").ok);
  EXPECT_TRUE(r.now("get unit 0 signal").ok);
  EXPECT_TRUE(r.now("get unit 0 integral").ok);
  EXPECT_TRUE(r.now("get unit 0 context").ok);
  Reply w = r.now("get unit 0 weights");
  ASSERT_TRUE(w.ok) << w.text;
  EXPECT_GE(w.data["matrices"].size(), 2u);
  Reply lay = r.now("get layer 0 hidden");
  ASSERT_TRUE(lay.ok);
  EXPECT_EQ(lay.data["values"].size(), static_cast<size_t>(4 * H));
  EXPECT_TRUE(r.now("get layer 1 heatmap").ok);
  EXPECT_TRUE(r.now("get layer 0").ok);
  EXPECT_TRUE(r.now("get learning").ok);
  EXPECT_TRUE(r.now("get stats").ok);
  EXPECT_EQ(r.now("get step").data["step"], 5);
  for (const char* badp : {"get layer 9", "get unit 99", "get unit 0 bogus", "get layer 0 bogus", "get nothing",
                           "get unit 0 hidden extra"}) {
    Reply b = r.now(badp);
    EXPECT_FALSE(b.ok) << badp;
    EXPECT_EQ(b.format(false).find('\n'), std::string::npos);
  }
}

TEST(ServeControl, NansCheckFindsAPoisonedWeight) {
  TinyRun r;
  r.run_to(2);
  Reply clean = r.now("nanscheck");
  ASSERT_TRUE(clean.ok);
  EXPECT_NE(clean.text.find("no NaN"), std::string::npos);
  const size_t at = r.net.layouts()[3].param_begin + 2;
  r.net.params()[at] = std::numeric_limits<float>::quiet_NaN();
  Reply bad = r.now("nanscheck");
  EXPECT_NE(bad.text.find("1 NaN/Inf"), std::string::npos) << bad.text;
  EXPECT_NE(bad.text.find("unit 3"), std::string::npos) << bad.text;
  // A momentum (the second half of the params arena) is found in its unit too.
  r.net.params()[at] = 0.0f;
  r.net.params()[r.net.layouts()[4].momentum_begin + 1] = std::numeric_limits<float>::infinity();
  Reply bad_m = r.now("nanscheck");
  EXPECT_NE(bad_m.text.find("1 NaN/Inf"), std::string::npos) << bad_m.text;
  EXPECT_NE(bad_m.text.find("unit 4"), std::string::npos) << bad_m.text;
}

TEST(ServeControl, SnapshotCommandUsesTheSession) {
  TinyRun r;
  r.run_to(4);
  Reply s = r.now("snapshot");
  ASSERT_TRUE(s.ok) << s.text;
  ASSERT_EQ(r.snapshots.size(), 1u);
  EXPECT_EQ(r.snapshots[0], "snapshot_0000000004.pvm");
  EXPECT_TRUE(r.now("snapshot mine.pvm").ok);
  EXPECT_EQ(r.snapshots[1], "mine.pvm");
}

TEST(ServeControl, HelpListsEveryCommand) {
  TinyRun r;
  Reply h = r.now("help");
  ASSERT_TRUE(h.ok);
  for (const auto& c : command_table()) EXPECT_NE(h.text.find(c.usage), std::string::npos) << c.name;
  Reply one = r.now("help set");
  EXPECT_NE(one.text.find("readout_lr"), std::string::npos);
  EXPECT_FALSE(r.now("help nothing").ok);
}

TEST(ServeControl, NoCommandsMeansBitIdenticalTraining) {
  TinyRun plain(false), hooked;
  plain.run_to(400, {}, /*hook=*/false);
  hooked.run_to(400);
  EXPECT_EQ(plain.net.state_hash(), hooked.net.state_hash());
}

TEST(ServeControl, SameCommandsAtTheSameStepsGiveTheSameResult) {
  const std::multimap<int64_t, std::string> script = {{20, "set lr all 0.01"},
                                                      {60, "enable lateral"},
                                                      {90, "noise on"},
                                                      {120, "disable lateral"},
                                                      {150, "dream on"},
                                                      {180, "freeze_learning"},
                                                      {200, "unfreeze_learning"},
                                                      {210, "noisy_signal"},
                                                      {240, "blinks on"},
                                                      {260, "partial_dream"},
                                                      {280, "set readout_lr 0.01"},
                                                      {300, "gray"},
                                                      {320, "gray off"}};
  TinyRun a, b, none;
  a.run_to(350, script);
  b.run_to(350, script);
  none.run_to(350);
  EXPECT_EQ(a.net.state_hash(), b.net.state_hash());
  EXPECT_NE(a.net.state_hash(), none.net.state_hash());
  // One command one step later is a different run.
  auto shifted = script;
  shifted.erase(shifted.begin());
  shifted.insert({21, "set lr all 0.01"});
  TinyRun c;
  c.run_to(350, shifted);
  EXPECT_NE(a.net.state_hash(), c.net.state_hash());
}

TEST(ServeControl, PauseBlocksTheBoundaryAndStepRunsExactlyN) {
  TinyRun r;
  r.run_to(2);
  EXPECT_TRUE(r.now("step 3").ok);
  EXPECT_TRUE(r.ctl.paused());
  for (int k = 0; k < 3; ++k) EXPECT_TRUE(r.ctl.at_boundary(2 + k));  // the three steps pass
  std::atomic<bool> returned{false};
  std::thread t([&] {
    r.ctl.at_boundary(5);  // paused: blocks until resumed
    returned = true;
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_FALSE(returned.load());
  // Commands are answered while paused.
  auto st = r.ctl.submit("status");
  ASSERT_EQ(st.wait_for(std::chrono::seconds(5)), std::future_status::ready);
  EXPECT_NE(st.get().text.find("paused"), std::string::npos) << st.get().text;
  auto res = r.ctl.submit("resume");
  ASSERT_EQ(res.wait_for(std::chrono::seconds(5)), std::future_status::ready);
  t.join();
  EXPECT_TRUE(returned.load());
  EXPECT_FALSE(r.ctl.paused());
}

TEST(ServeControl, FinishEndsTheRunAndLaterCommandsGetAnError) {
  TinyRun r;
  r.run_to(1);
  auto f = r.ctl.submit("finish");
  EXPECT_FALSE(r.ctl.at_boundary(1));
  EXPECT_TRUE(f.get().ok);
  r.ctl.on_end(1, "final.pvm", true);
  Reply late = r.ctl.call("status", std::chrono::milliseconds(100));
  EXPECT_FALSE(late.ok);
  EXPECT_NE(late.text.find("ended"), std::string::npos);
}

TEST(ServeControl, DeepDreamNeedsNetworkSupportOrWorks) {
  TinyRun r;
  r.run_to(1);
  Reply d = r.now("deep_dream on");
  EXPECT_EQ(d.format(false).find('\n'), std::string::npos);
  EXPECT_TRUE(d.ok) << d.text;  // the network implements deep dream
  // Turning off a mode that is not on says so, and what stays on.
  Reply off = r.now("dream off");
  EXPECT_EQ(off.text, "dream off (it was not on; deep_dream stays on)");
  EXPECT_EQ(off.data["input_mode"], "deep_dream");
  EXPECT_EQ(r.now("deep_dream off").text, "deep_dream off");
  EXPECT_EQ(r.now("gray off").text, "gray off (it was not on: the input is the frame)");
  // In a tracker, help says which commands apply.
  r.ctl.set_tracking(true);
  EXPECT_NE(r.now("help").text.find("in `pvm track` only status, pause"), std::string::npos);
}

TEST(ServeInput, ModesTouchTheRightPixels) {
  const int side = 8, ch = 3;
  std::vector<uint8_t> f(side * side * ch, 200), p(side * side * ch, 10), o(f.size());
  auto at = [&](int r, int c) { return o[(r * side + c) * ch]; };
  apply_input_mode(InputMode::kGray, f.data(), p.data(), o.data(), side, ch, 0, 1, false);
  for (uint8_t v : o) EXPECT_EQ(v, 127);
  apply_input_mode(InputMode::kBlindspot, f.data(), p.data(), o.data(), side, ch, 0, 1, false);
  EXPECT_EQ(at(4, 4), 127);  // centre = the square of half the height: rows/cols 2..5
  EXPECT_EQ(at(2, 2), 127);
  EXPECT_EQ(at(1, 4), 200);
  apply_input_mode(InputMode::kInverseSpot, f.data(), p.data(), o.data(), side, ch, 0, 1, false);
  EXPECT_EQ(at(4, 4), 200);
  EXPECT_EQ(at(0, 0), 127);
  apply_input_mode(InputMode::kDream, f.data(), p.data(), o.data(), side, ch, 0, 1, false);
  EXPECT_EQ(o, p);
  apply_input_mode(InputMode::kDreamSpot, f.data(), p.data(), o.data(), side, ch, 0, 1, false);
  EXPECT_EQ(at(3, 3), 10);
  EXPECT_EQ(at(0, 7), 200);
  apply_input_mode(InputMode::kPartialDream, f.data(), p.data(), o.data(), side, ch, 0, 1, false);
  EXPECT_EQ(at(3, 3), 200);
  EXPECT_EQ(at(0, 7), 10);
  apply_input_mode(InputMode::kBlinks, f.data(), p.data(), o.data(), side, ch, 21, 1, false);
  EXPECT_EQ(o, p);
  apply_input_mode(InputMode::kBlinks, f.data(), p.data(), o.data(), side, ch, 22, 1, false);
  EXPECT_EQ(o, f);
  std::vector<uint8_t> o2(f.size());
  apply_input_mode(InputMode::kNoise, f.data(), p.data(), o.data(), side, ch, 5, 1, false);
  apply_input_mode(InputMode::kNoise, f.data(), p.data(), o2.data(), side, ch, 5, 1, false);
  EXPECT_EQ(o, o2);  // reproducible
  apply_input_mode(InputMode::kNoise, f.data(), p.data(), o2.data(), side, ch, 6, 1, false);
  EXPECT_NE(o, o2);  // a new draw each step
  // noisy_signal: frame - 32 + U[0,64): saturates near 255 by default, wraps with compat_uint8_wrap.
  std::vector<uint8_t> hi(side * side * ch, 250);
  apply_input_mode(InputMode::kNoisySignal, hi.data(), p.data(), o.data(), side, ch, 3, 1, false);
  apply_input_mode(InputMode::kNoisySignal, hi.data(), p.data(), o2.data(), side, ch, 3, 1, true);
  bool wrapped = false;
  for (size_t i = 0; i < o.size(); ++i) {
    EXPECT_GE(o[i], 218);
    if (o2[i] < 100) wrapped = true;
  }
  EXPECT_TRUE(wrapped);
}

TEST(ServePanels, RenderHasOneCellPerPanel) {
  TinyRun r;
  r.run_to(30);
  std::vector<std::vector<float>> prev;
  copy_predictions(r.net, prev);
  std::vector<uint8_t> f = frame_at(r.spec, 30);
  r.net.step(f.data());
  Capture c = capture_network(r.net, f.data(), &prev);
  c.info = {"tiny", "step 31"};
  EXPECT_EQ(c.hidden.size(), r.net.topology().units.size());
  cv::Mat m = render_panels(r.net.topology(), r.spec, c, 64);
  EXPECT_EQ(m.cols, 64 * (2 + 2));
  EXPECT_EQ(m.rows, 4 * (64 + 14));
  EXPECT_EQ(m.type(), CV_8UC3);
  EXPECT_GT(cv::norm(m), 0.0);
}

// Random input of every kind must never throw, crash or give anything but one line per command.
TEST(ServeFuzz, RandomLinesAlwaysGetExactlyOneLineReply) {
  TinyRun r;
  r.run_to(2);
  std::mt19937_64 rng(12345);
  const std::vector<std::string> words = {
      "status", "get",      "set",          "lr",     "all",      "layer",      "unit",
      "hidden", "step",     "help",         "0",      "1",        "-1",         "99999999999999999999",
      "1e309",  "nan",      "on",           "off",    "dream",    "readout_lr", "/",
      "//",     "enable",   "lateral",      "--json", "snapshot", "prediction", "weights",
      "0/0/0",  "\xff\xfe", "toggle_noise", "pause",  "resume"};
  for (int i = 0; i < 4000; ++i) {
    std::string line;
    const int kind = static_cast<int>(rng() % 3);
    if (kind == 0) {  // raw bytes
      const size_t len = rng() % 80;
      for (size_t k = 0; k < len; ++k) line += static_cast<char>(rng() % 256);
    } else {  // word salad
      const int n = static_cast<int>(rng() % 6);
      for (int k = 0; k < n; ++k) line += (k ? " " : "") + words[rng() % words.size()];
      if (kind == 2 && !line.empty()) line[rng() % line.size()] = static_cast<char>(rng() % 256);
    }
    if (line.find("snapshot") != std::string::npos || line.find("pause") != std::string::npos) continue;
    auto f = r.ctl.submit(line);
    r.ctl.drain_for_test(r.net.steps_done());
    ASSERT_EQ(f.wait_for(std::chrono::seconds(0)), std::future_status::ready) << line;
    Reply rep = f.get();
    for (bool json : {false, true}) {
      const std::string out = rep.format(json);
      EXPECT_EQ(out.find('\n'), std::string::npos) << line;
      EXPECT_FALSE(out.empty());
    }
  }
  // Still a working network afterwards (with sane rates: the fuzz may have set huge ones).
  r.now("resume");
  r.now("set lr all 0");
  r.now("set readout_lr 0");
  r.run_to(10);
}

}  // namespace
}  // namespace pvm
