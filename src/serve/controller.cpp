// The run control and command execution behind the console and the dashboard (serve_control.h).
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <sstream>

#include "pvm/errors.h"
#include "pvm/serve_control.h"

namespace pvm {

namespace {

// deep_dream needs a network that can feed each unit its own prediction as its signal
// (LearningState::deep_dream, PVM_SPEC.md §2.2); it is used when the network has it.
template <class L>
bool set_deep_dream(L& ls, bool on) {
  if constexpr (requires { ls.deep_dream = on; }) {
    ls.deep_dream = on;
    return true;
  } else {
    (void)ls;
    return !on;
  }
}

nlohmann::json learning_json(const LearningState& ls) {
  nlohmann::json eff = nlohmann::json::array();
  for (size_t l = 0; l < ls.layer_lr.size(); ++l) eff.push_back(ls.effective_lr(static_cast<int>(l)));
  return {{"layer_lr", ls.layer_lr},
          {"effective_lr", eff},
          {"readout_lr", ls.readout_lr},
          {"effective_readout_lr", ls.effective_readout_lr()},
          {"lateral_factor", ls.lateral_factor},
          {"feedback_factor", ls.feedback_factor},
          {"frozen", ls.frozen},
          {"predictor_frozen", ls.predictor_frozen}};
}


Reply vector_reply(const std::string& what, std::vector<float> v) { return Reply::vector(what, std::move(v)); }

bool parse_index(const std::string& s, long long& v) {
  if (s.empty() || s.size() > 12) return false;
  char* end = nullptr;
  v = std::strtoll(s.c_str(), &end, 10);
  return end == s.c_str() + s.size() && v >= 0;
}

}  // namespace

Controller::Controller() = default;

Controller::~Controller() {
  // Anyone still waiting gets an answer.
  std::lock_guard<std::mutex> lk(queue_mu_);
  for (auto& p : queue_) p->promise.set_value(Reply::error(p->cmd.name + ": the run has ended"));
  queue_.clear();
}

std::shared_future<Reply> Controller::submit(const std::string& line) {
  auto ready = [](Reply r) {
    std::promise<Reply> p;
    p.set_value(std::move(r));
    return p.get_future().share();
  };
  Command c;
  std::string err;
  try {
    if (!parse_command(line, c, err)) return ready(Reply::error(err));
  } catch (const std::exception& e) {
    return ready(Reply::error(std::string("could not read the command: ") + e.what()));
  }
  if (c.name == "help") {
    std::string text;
    nlohmann::json d = nlohmann::json::array();
    for (const auto& ci : command_table()) {
      if (!c.args.empty() && c.args[0] != ci.name) continue;
      if (!text.empty()) text += " | ";
      text += std::string(ci.usage) + (c.args.empty() ? "" : std::string(" — ") + ci.help);
      d.push_back({{"name", ci.name}, {"usage", ci.usage}, {"help", ci.help}});
    }
    if (text.empty()) return ready(Reply::error("help: no command '" + c.args[0] + "' — type `help` for the list"));
    if (tracking_)
      text += " (in `pvm track` only status, pause, resume, step, finish, get and nanscheck: the network is frozen "
              "and its frames come from the video)";
    return ready(Reply::okay((c.args.empty() ? "commands: " : "") + text, d));
  }
  if (c.name == "json" || c.name == "token" || c.name == "quit")
    return ready(Reply::error(c.name + ": only on the TCP console"));
  auto p = std::make_unique<Pending>();
  p->cmd = std::move(c);
  auto fut = p->promise.get_future().share();
  {
    std::lock_guard<std::mutex> lk(queue_mu_);
    if (ended_) return ready(Reply::error(p->cmd.name + ": the run has ended"));
    if (queue_.size() >= 1024) return ready(Reply::error(p->cmd.name + ": too many commands queued — try again"));
    queue_.push_back(std::move(p));
    has_pending_.store(true, std::memory_order_release);
  }
  queue_cv_.notify_all();
  return fut;
}

Reply Controller::call(const std::string& line, std::chrono::milliseconds timeout) {
  auto f = submit(line);
  if (f.wait_for(timeout) != std::future_status::ready)
    return Reply::error("no reply within " + std::to_string(timeout.count()) +
                        " ms (the step is long); the command still applies at the next step boundary");
  return f.get();
}

std::shared_ptr<const Topology> Controller::topology() const {
  std::lock_guard<std::mutex> lk(cap_mu_);
  return topo_;
}

std::shared_ptr<const ModelSpec> Controller::spec() const {
  std::lock_guard<std::mutex> lk(cap_mu_);
  return spec_;
}

void Controller::on_start(const TrainSession& session) {
  session_ = session;
  net_ = session.net;
  {
    std::lock_guard<std::mutex> lk(cap_mu_);
    topo_ = std::make_shared<const Topology>(net_->topology());
    spec_ = std::make_shared<const ModelSpec>(net_->spec());
  }
  const size_t nl = net_->topology().layers.size();
  err_sum_.assign(nl, 0.0);
  t_sample_ = std::chrono::steady_clock::now();
  step_sample_ = net_->steps_done();
  attached_ = true;
  publish_status(net_->steps_done());
}

void Controller::on_end(int64_t steps_done, const std::string& final_snapshot, bool finished) {
  publish_status(steps_done);
  {
    std::lock_guard<std::mutex> lk(status_mu_);
    status_["ended"] = true;
    status_["final_snapshot"] = final_snapshot;
    status_["finished_by_command"] = finished;
  }
  take_capture(steps_done);
  std::deque<std::unique_ptr<Pending>> left;
  {
    std::lock_guard<std::mutex> lk(queue_mu_);
    ended_ = true;
    left.swap(queue_);
    has_pending_ = false;
  }
  for (auto& p : left) p->promise.set_value(Reply::error(p->cmd.name + ": the run has ended"));
  attached_ = false;
  net_ = nullptr;
  cap_cv_.notify_all();
}

void Controller::drain(int64_t n) {
  // Replies are handed out after the status is republished, so a client that reads the status right
  // after a reply sees the command's effect.
  std::vector<std::pair<std::unique_ptr<Pending>, Reply>> done;
  for (int k = 0; k < 64; ++k) {  // bounded per boundary: a flood waits for the next step
    std::unique_ptr<Pending> p;
    {
      std::lock_guard<std::mutex> lk(queue_mu_);
      if (queue_.empty()) {
        has_pending_.store(false, std::memory_order_release);
        break;
      }
      p = std::move(queue_.front());
      queue_.pop_front();
      if (queue_.empty()) has_pending_.store(false, std::memory_order_release);
    }
    Reply r;
    try {
      r = execute(p->cmd, n);
    } catch (const std::exception& e) {
      r = Reply::error(p->cmd.name + ": " + e.what());
    }
    done.emplace_back(std::move(p), std::move(r));
  }
  publish_status(n);
  for (auto& [p, r] : done) p->promise.set_value(std::move(r));
}

bool Controller::at_boundary(int64_t n) {
  if (watching_.load(std::memory_order_relaxed)) {
    const auto t0 = std::chrono::steady_clock::now();
    std::swap(pred_hist_[0], pred_hist_[1]);
    pred_hist_step_[0] = pred_hist_step_[1];
    copy_predictions(*net_, pred_hist_[1]);
    pred_hist_step_[1] = n;
    serve_seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if ((n & 63) == 0) {
      std::lock_guard<std::mutex> lk(cap_mu_);
      if (std::chrono::steady_clock::now() - last_watch_ > std::chrono::seconds(5)) {
        watching_ = false;
        pred_hist_step_[0] = pred_hist_step_[1] = -1;
      }
    }
  }
  if (has_pending_.load(std::memory_order_acquire)) drain(n);
  if (want_capture_.load(std::memory_order_acquire)) take_capture(n);
  if ((n & 15) == 0 && std::chrono::steady_clock::now() - t_sample_ > std::chrono::milliseconds(250)) publish_status(n);
  while (paused_.load() && step_budget_ == 0 && !finish_) {
    if (session_.stop_requested && session_.stop_requested()) return true;
    {
      std::unique_lock<std::mutex> lk(queue_mu_);
      queue_cv_.wait_for(lk, std::chrono::milliseconds(50),
                         [&] { return has_pending_.load() || want_capture_.load(); });
    }
    if (has_pending_.load()) drain(n);
    if (want_capture_.load()) take_capture(n);
  }
  if (finish_) return false;
  if (step_budget_ > 0) --step_budget_;
  return true;
}

void Controller::predicted_frame(std::vector<uint8_t>& out) const {
  const Topology& topo = net_->topology();
  const int side = topo.input_size, ch = topo.input_channels, b = net_->spec().input_block_size;
  out.assign(static_cast<size_t>(side) * side * ch, 0);
  const LayerTopology& L0 = topo.layers[0];
  for (int i = 0; i < L0.unit_count; ++i) {
    const int u = L0.first_unit + i;
    const UnitTopology& ut = topo.units[u];
    auto p = net_->prediction(u);
    int k = 0;
    for (int r = 0; r < b; ++r) {
      uint8_t* row = out.data() + (static_cast<size_t>(ut.tile_row + r) * side + ut.tile_col) * ch;
      for (int c = 0; c < b * ch; ++c, ++k) {
        const float v = k < static_cast<int>(p.size()) ? p[k] : 0.0f;
        row[c] = static_cast<uint8_t>(std::clamp(v, 0.0f, 1.0f) * 255.0f);  // ×255 truncated, as astype(uint8)
      }
    }
  }
}

const uint8_t* Controller::input_frame(const uint8_t* frame, int64_t n) {
  if (mode_ == InputMode::kNone || mode_ == InputMode::kDeepDream) return frame;
  const Topology& topo = net_->topology();
  const int side = topo.input_size, ch = topo.input_channels;
  input_buf_.resize(static_cast<size_t>(side) * side * ch);
  const bool needs_pred = mode_ == InputMode::kDream || mode_ == InputMode::kPartialDream ||
                          mode_ == InputMode::kBlinks || mode_ == InputMode::kDreamSpot;
  if (needs_pred) predicted_frame(pred_buf_);
  apply_input_mode(mode_, frame, needs_pred ? pred_buf_.data() : frame, input_buf_.data(), side, ch, n, net_->seed(),
                   net_->spec().compat_uint8_wrap);
  return input_buf_.data();
}

void Controller::after_step(const uint8_t* input) {
  last_input_ = input;
  const LayerStats& st = net_->last_stats();
  const size_t nl = err_sum_.size();
  for (size_t l = 0; l < nl && l < st.prediction_error.size(); ++l) err_sum_[l] += st.prediction_error[l];
  if (++err_count_ < window_) return;
  nlohmann::json pt = {{"step", net_->steps_done()}};
  nlohmann::json e = nlohmann::json::array(), lr = nlohmann::json::array();
  for (size_t l = 0; l < nl; ++l) {
    e.push_back(err_sum_[l] / static_cast<double>(err_count_));
    lr.push_back(net_->learning().effective_lr(static_cast<int>(l)));
  }
  pt["err"] = std::move(e);
  pt["lr"] = std::move(lr);
  pt["readout_lr"] = net_->learning().effective_readout_lr();
  std::fill(err_sum_.begin(), err_sum_.end(), 0.0);
  err_count_ = 0;
  std::lock_guard<std::mutex> lk(status_mu_);
  history_.push_back(std::move(pt));
  if (history_.size() >= 600) {
    // Keep the curve bounded: merge neighbours (mean of the errors, the later rates) and double the window.
    nlohmann::json merged = nlohmann::json::array();
    for (size_t i = 0; i + 1 < history_.size(); i += 2) {
      nlohmann::json a = history_[i], b = history_[i + 1];
      for (size_t l = 0; l < nl; ++l) b["err"][l] = (a["err"][l].get<double>() + b["err"][l].get<double>()) / 2;
      merged.push_back(std::move(b));
    }
    history_ = std::move(merged);
    window_ *= 2;
  }
}

void Controller::publish_status(int64_t n) {
  if (!net_) return;
  const auto now = std::chrono::steady_clock::now();
  const double dt = std::chrono::duration<double>(now - t_sample_).count();
  if (dt > 0.2) {
    const double rate = (n - step_sample_) / dt;
    steps_per_s_ = paused_ && n == step_sample_ ? 0.0 : rate;
    t_sample_ = now;
    step_sample_ = n;
  }
  const Network& net = *net_;
  nlohmann::json s = {{"step", n},
                      {"first_step", session_.first_step},
                      {"last_step", session_.last_step},
                      {"steps_per_s", steps_per_s_},
                      {"model", net.spec().name},
                      {"layers", net.topology().layers.size()},
                      {"units", net.topology().units.size()},
                      {"data", session_.data_description},
                      {"input_mode", to_string(mode_)},
                      {"learning", learning_json(net.learning())},
                      {"stepping", step_budget_},
                      {"ended", false},
                      // Time the training thread spent on the dashboard (captures, prediction copies).
                      {"serve_seconds", serve_seconds_},
                      {"captures", captures_}};
  const LayerStats& st = net.last_stats();
  s["prediction_error"] = st.prediction_error;
  s["persistence_error"] = st.persistence_error;
  std::lock_guard<std::mutex> lk(status_mu_);
  status_ = std::move(s);
}

nlohmann::json Controller::status_json() const {
  std::lock_guard<std::mutex> lk(status_mu_);
  nlohmann::json s = status_.is_null() ? nlohmann::json::object() : status_;
  s["paused"] = paused_.load();
  s["history"] = history_;
  return s;
}

std::shared_ptr<const Capture> Controller::capture(std::chrono::milliseconds min_interval,
                                                   std::chrono::milliseconds timeout) {
  std::unique_lock<std::mutex> lk(cap_mu_);
  last_watch_ = std::chrono::steady_clock::now();
  watching_ = true;
  if (ended_ || (capture_ && std::chrono::steady_clock::now() - capture_time_ < min_interval)) return capture_;
  const uint64_t seq = capture_seq_;
  want_capture_ = true;
  queue_cv_.notify_all();
  cap_cv_.wait_for(lk, timeout, [&] { return capture_seq_ != seq || ended_.load(); });
  return capture_;
}

void Controller::take_capture(int64_t n) {
  want_capture_ = false;
  if (!net_) return;
  const auto t0 = std::chrono::steady_clock::now();
  const bool aligned = pred_hist_step_[0] == n - 1 && n > 0;
  auto c = std::make_shared<Capture>(capture_network(*net_, last_input_, aligned ? &pred_hist_[0] : nullptr));
  const LearningState& ls = net_->learning();
  c->info.push_back(net_->spec().name);
  c->info.push_back(fmt::format("step {}", n));
  c->info.push_back(fmt::format("{:.1f} steps/s", steps_per_s_));
  c->info.push_back(paused_ ? "paused" : "running");
  c->info.push_back(fmt::format("lr0 {:.3g}{}", ls.effective_lr(0), ls.frozen ? " frozen" : ""));
  c->info.push_back(fmt::format("lat {} fb {}", ls.lateral_factor, ls.feedback_factor));
  c->info.push_back(std::string("input ") + to_string(mode_));
  serve_seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ++captures_;
  {
    std::lock_guard<std::mutex> lk(cap_mu_);
    capture_ = std::move(c);
    capture_time_ = std::chrono::steady_clock::now();
    ++capture_seq_;
  }
  cap_cv_.notify_all();
}

Reply Controller::execute(const Command& c, int64_t n) {
  if (!net_) return Reply::error(c.name + ": no run is attached");
  LearningState& ls = net_->learning();
  const int nl = static_cast<int>(net_->topology().layers.size());
  if (c.name == "status") return cmd_status(n);
  if (tracking_ && c.name != "pause" && c.name != "resume" && c.name != "step" && c.name != "finish" &&
      c.name != "nanscheck" && c.name != "get")
    return Reply::error(c.name +
                        ": not available in `pvm track` (the network is frozen and its frames come from the "
                        "video) — use it with `pvm train --console/--dashboard`");
  if (c.name == "pause") {
    paused_ = true;
    step_budget_ = 0;
    return Reply::okay(fmt::format("paused before step {}", n));
  }
  if (c.name == "resume") {
    const bool was = paused_;
    paused_ = false;
    step_budget_ = 0;
    return Reply::okay(was ? fmt::format("resumed at step {}", n) : fmt::format("running (step {})", n));
  }
  if (c.name == "step") {
    const int64_t k = c.args.empty() ? 1 : std::stoll(c.args[0]);
    paused_ = true;
    step_budget_ = k;
    const int64_t per = std::max<int64_t>(1, session_.steps_per_boundary);
    if (tracking_)
      return Reply::okay(fmt::format("stepping {} frame(s) of {} step(s) each: pauses before step {}", k, per,
                                     n + k * per));
    return Reply::okay(fmt::format("stepping {} step(s): pauses before step {}", k, n + k));
  }
  if (c.name == "finish") {
    finish_ = true;
    if (tracking_)
      return Reply::okay(fmt::format("finishing before step {}: the boxes and video tracked so far are written next", n));
    return Reply::okay(fmt::format("finishing before step {}: final.pvm is written next", n));
  }
  if (c.name == "snapshot") {
    if (!session_.save_snapshot) return Reply::error("snapshot: this run cannot write snapshots");
    const std::string path =
        session_.save_snapshot(c.args.empty() ? fmt::format("snapshot_{:010d}.pvm", n) : c.args[0]);
    return Reply::okay(fmt::format("snapshot of step {} written to {}", n, path), {{"path", path}, {"step", n}});
  }
  if (c.name == "freeze_learning" || c.name == "unfreeze_learning") {
    ls.frozen = c.name == "freeze_learning";
    return Reply::okay(fmt::format("learning {} from step {}", ls.frozen ? "frozen" : "unfrozen", n));
  }
  if (c.name == "enable" || c.name == "disable") {
    const double f = c.name == "enable" ? 1.0 : 0.0;
    (c.args[0] == "lateral" ? ls.lateral_factor : ls.feedback_factor) = f;
    return Reply::okay(fmt::format("{} context factor {} from step {}", c.args[0], f, n));
  }
  if (c.name == "set") return cmd_set(c);
  if (c.name == "nanscheck") return cmd_nanscheck();
  if (c.name == "get") return cmd_get(c.args);
  // Everything else the parser accepts is an input mode.
  (void)nl;
  return cmd_input(c);
}

Reply Controller::cmd_set(const Command& c) {
  LearningState& ls = net_->learning();
  const int nl = static_cast<int>(ls.layer_lr.size());
  std::string note = ls.predictor_frozen ? " (the predictor is frozen for good in this run: priming)"
                     : ls.frozen         ? " (masked to 0 while learning is frozen)"
                                         : "";
  // The values were checked by parse_command.
  const auto number = [](const std::string& t) {
    double v = 0;
    parse_decimal(t, v);
    return v;
  };
  if (c.args[0] == "readout_lr") {
    ls.readout_lr = number(c.args[1]);
    return Reply::okay(fmt::format("readout_lr = {}{}", ls.readout_lr, ls.frozen ? note : ""));
  }
  const double v = number(c.args[2]);
  if (c.args[1] == "all") {
    std::fill(ls.layer_lr.begin(), ls.layer_lr.end(), v);
    return Reply::okay(fmt::format("lr of all {} layers = {}{}", nl, v, note));
  }
  const long long l = std::stoll(c.args[1]);
  if (l >= nl)
    return Reply::error(fmt::format("set lr: layer {} does not exist — this model has layers 0..{}", l, nl - 1));
  ls.layer_lr[l] = v;
  return Reply::okay(fmt::format("lr of layer {} = {}{}", l, v, note));
}

Reply Controller::cmd_input(const Command& c) {
  static const std::pair<const char*, InputMode> modes[] = {{"dream", InputMode::kDream},
                                                            {"blindspot", InputMode::kBlindspot},
                                                            {"gray", InputMode::kGray},
                                                            {"noise", InputMode::kNoise},
                                                            {"noise_spot", InputMode::kNoiseSpot},
                                                            {"inverse_spot", InputMode::kInverseSpot},
                                                            {"partial_dream", InputMode::kPartialDream},
                                                            {"blinks", InputMode::kBlinks},
                                                            {"noisy_signal", InputMode::kNoisySignal},
                                                            {"inverse_spot_noise", InputMode::kInverseSpotNoise},
                                                            {"dream_spot", InputMode::kDreamSpot},
                                                            {"deep_dream", InputMode::kDeepDream}};
  InputMode m = InputMode::kNone;
  for (const auto& [name, mode] : modes)
    if (c.name == name) m = mode;
  if (m == InputMode::kNone) return Reply::error("unknown command '" + c.name + "' — type `help` for the list");
  const bool on = c.args.empty() ? mode_ != m : c.args[0] == "on";
  const InputMode before = mode_;
  if (on) {
    if (before == InputMode::kDeepDream) set_deep_dream(net_->learning(), false);
    if (m == InputMode::kDeepDream && !set_deep_dream(net_->learning(), true))
      return Reply::error(
          "deep_dream: this build's network cannot feed units their own predictions "
          "(LearningState::deep_dream) — use `dream` for the input-level dream");
    mode_ = m;
  } else if (mode_ == m) {
    if (m == InputMode::kDeepDream) set_deep_dream(net_->learning(), false);
    mode_ = InputMode::kNone;
  }
  std::string text = fmt::format("{} {}", c.name, on ? "on" : "off");
  if (on && before != InputMode::kNone && before != m)
    text += fmt::format(" ({} off: one input mode at a time)", to_string(before));
  if (!on && before != m)
    text += before == InputMode::kNone ? " (it was not on: the input is the frame)"
                                       : fmt::format(" (it was not on; {} stays on)", to_string(before));
  return Reply::okay(text, {{"input_mode", to_string(mode_)}});
}

Reply Controller::cmd_status(int64_t n) {
  const LearningState& ls = net_->learning();
  std::string lrs;
  for (size_t l = 0; l < ls.layer_lr.size(); ++l)
    lrs += fmt::format("{}{:.3g}", l ? "," : "", ls.effective_lr(static_cast<int>(l)));
  std::string errs;
  const LayerStats& st = net_->last_stats();
  for (size_t l = 0; l < st.prediction_error.size(); ++l)
    errs += fmt::format("{}{:.4f}", l ? "," : "", st.prediction_error[l]);
  const std::string state = finish_            ? "finishing"
                            : step_budget_ > 0 ? fmt::format("stepping ({} left)", step_budget_)
                            : paused_          ? "paused"
                                               : "running";
  const std::string of = session_.last_step > 0 ? fmt::format(" of {}", session_.last_step) : std::string();
  // Paused, no step runs: the rate sampled before the pause is not the rate now.
  const double rate = paused_ && step_budget_ == 0 && !finish_ ? 0.0 : steps_per_s_;
  const std::string text = fmt::format(
      "step {}{} ({}), {:.1f} steps/s, lr [{}] readout_lr {:.3g}{}, lateral {} feedback {}, input {}, err [{}]", n, of,
      state, rate, lrs, ls.effective_readout_lr(), ls.frozen ? " (frozen)" : "", ls.lateral_factor,
      ls.feedback_factor, to_string(mode_), errs);
  nlohmann::json d = {{"step", n},
                      {"last_step", session_.last_step},
                      {"state", state},
                      {"paused", paused_.load()},
                      {"steps_per_s", rate},
                      {"learning", learning_json(ls)},
                      {"input_mode", to_string(mode_)},
                      {"prediction_error", st.prediction_error},
                      {"persistence_error", st.persistence_error}};
  return Reply::okay(text, d);
}

Reply Controller::cmd_nanscheck() {
  const Network& net = *net_;
  const auto& lay = net.layouts();
  auto find_unit = [&](size_t i, bool params) -> int {
    for (size_t u = 0; u < lay.size(); ++u)
      if (params ? (i >= lay[u].param_begin && i < lay[u].param_end) ||
                       (i >= lay[u].momentum_begin && i < lay[u].momentum_end)
                 : (i >= lay[u].state_begin && i < lay[u].state_end))
        return static_cast<int>(u);
    return -1;
  };
  struct Area {
    const char* name;
    const std::vector<float>* v;
    bool params, state;
  };
  const Area areas[] = {{"weights/momenta", &net.params(), true, false},
                        {"unit state", &net.state(), false, true},
                        {"published hidden", &net.published_hidden(), false, false},
                        {"published readout", &net.published_readout(), false, false}};
  size_t total = 0;
  std::string first;
  nlohmann::json d = nlohmann::json::object();
  for (const Area& a : areas) {
    size_t cnt = 0;
    for (size_t i = 0; i < a.v->size(); ++i) {
      if (std::isfinite((*a.v)[i])) continue;
      if (cnt++ == 0 && first.empty()) {
        first = fmt::format("first in {} at index {}", a.name, i);
        if (a.params || a.state) {
          const int u = find_unit(i, a.params);
          if (u >= 0) first += fmt::format(" (unit {}, layer {})", u, net.topology().units[u].layer);
        }
      }
    }
    d[a.name] = cnt;
    total += cnt;
  }
  if (total == 0) return Reply::okay("no NaN or Inf in weights, momenta, unit state or published vectors", d);
  return Reply::okay(fmt::format("{} NaN/Inf value(s); {}", total, first), d);
}

Reply Controller::cmd_get(const std::vector<std::string>& p) {
  const Network& net = *net_;
  const Topology& topo = net.topology();
  const int nl = static_cast<int>(topo.layers.size());
  const std::string& what = p[0];
  if (what == "step" && p.size() == 1)
    return Reply::okay(fmt::format("step {}", net.steps_done()), {{"step", net.steps_done()}});
  if (what == "learning" && p.size() == 1) {
    nlohmann::json j = learning_json(net.learning());
    return Reply::okay("learning " + j.dump(), j);
  }
  if (what == "stats" && p.size() == 1) {
    const LayerStats& st = net.last_stats();
    nlohmann::json j = {{"prediction_error", st.prediction_error},
                        {"persistence_error", st.persistence_error},
                        {"readout_error", st.readout_error}};
    return Reply::okay("stats " + j.dump(), j);
  }
  if (what == "layer") {
    long long l = -1;
    if (p.size() < 2 || !parse_index(p[1], l) || l >= nl)
      return Reply::error(fmt::format("get layer: give a layer number 0..{} — e.g. `get layer 0 hidden`", nl - 1));
    const LayerTopology& L = topo.layers[l];
    const std::string field = p.size() > 2 ? p[2] : "";
    if (p.size() > 3) return Reply::error("get layer: too many path parts — e.g. `get layer 0 hidden`");
    std::vector<float> v;
    if (field.empty()) {
      const LayerStats& st = net.last_stats();
      nlohmann::json j = {{"layer", l},
                          {"side", L.side},
                          {"units", L.unit_count},
                          {"first_unit", L.first_unit},
                          {"hidden_size", topo.hidden_size},
                          {"readout_side", L.readout_side},
                          {"heatmap_side", L.heatmap_side},
                          {"lr", net.learning().layer_lr.at(l)},
                          {"prediction_error", st.prediction_error.at(l)},
                          {"persistence_error", st.persistence_error.at(l)}};
      return Reply::okay(fmt::format("layer {} {}", l, j.dump()), j);
    }
    if (field == "hidden" || field == "prediction") {
      for (int i = 0; i < L.unit_count; ++i) {
        auto s = field == "hidden" ? net.hidden(L.first_unit + i) : net.prediction(L.first_unit + i);
        v.insert(v.end(), s.begin(), s.end());
      }
    } else if (field == "heatmap") {
      if (L.readout_side == 0) return Reply::error(fmt::format("get layer {} heatmap: this layer has no readout", l));
      net.layer_heatmap(static_cast<int>(l), v, /*previous=*/true);
    } else {
      return Reply::error("get layer L: unknown field '" + field + "' — use hidden, prediction or heatmap");
    }
    return vector_reply(fmt::format("layer {} {}", l, field), v);
  }
  if (what == "unit") {
    long long u = -1;
    size_t next = 2;
    if (p.size() >= 4) {
      long long l = -1, r = -1, c = -1;
      if (parse_index(p[1], l) && parse_index(p[2], r) && parse_index(p[3], c)) {
        if (l >= nl)
          return Reply::error(fmt::format("get unit: no layer {} — this model has layers 0..{}", l, nl - 1));
        const int side = topo.layers[l].side;
        if (r >= side || c >= side)
          return Reply::error(fmt::format("get unit: no unit at row {} column {} of layer {} — its rows and columns "
                                          "are 0..{}",
                                          r, c, l, side - 1));
        u = topo.unit(static_cast<int>(l), static_cast<int>(r), static_cast<int>(c)).id;
        next = 4;
      }
    }
    if (u < 0 && (p.size() < 2 || !parse_index(p[1], u) || u >= static_cast<long long>(topo.units.size())))
      return Reply::error(fmt::format("get unit: give a unit id 0..{} or LAYER/ROW/COL — e.g. `get unit 0 hidden`",
                                      topo.units.size() - 1));
    if (u < 0 || u >= static_cast<long long>(topo.units.size()))
      return Reply::error(fmt::format("get unit: no unit {} — ids are 0..{}", u, topo.units.size() - 1));
    const UnitTopology& ut = topo.units[u];
    const UnitLayout& L = net.layouts()[u];
    const std::string field = p.size() > next ? p[next] : "";
    if (p.size() > next + 1) return Reply::error("get unit: too many path parts — e.g. `get unit 3 hidden`");
    const std::string name = fmt::format("unit {} (layer {}, row {}, col {})", u, ut.layer, ut.row, ut.col);
    auto state_slice = [&](size_t off, size_t len) {
      const auto& st = net.state();
      return std::vector<float>(st.begin() + off, st.begin() + std::min(st.size(), off + len));
    };
    if (field.empty()) {
      nlohmann::json ctx = nlohmann::json::array();
      for (const auto& cs : ut.context) ctx.push_back({{"unit", cs.unit}, {"kind", to_string(cs.kind)}});
      nlohmann::json j = {{"unit", u},
                          {"layer", ut.layer},
                          {"row", ut.row},
                          {"col", ut.col},
                          {"signal_size", ut.signal_size},
                          {"signal_units", ut.signal_units},
                          {"context", ctx},
                          {"input_size", ut.input_size},
                          {"output_size", ut.output_size},
                          {"predictor_layers", ut.predictor_layers},
                          {"readout_layers", ut.readout_layers}};
      return Reply::okay(name + " " + j.dump(), j);
    }
    if (field == "hidden") {
      auto s = net.hidden(static_cast<int>(u));
      return vector_reply(name + " hidden", std::vector<float>(s.begin(), s.end()));
    }
    if (field == "prediction") {
      auto s = net.prediction(static_cast<int>(u));
      return vector_reply(name + " prediction", std::vector<float>(s.begin(), s.end()));
    }
    if (field == "signal") return vector_reply(name + " signal", state_slice(L.past, ut.signal_size));
    if (field == "integral") return vector_reply(name + " integral", state_slice(L.integral, ut.signal_size));
    if (field == "context") {
      nlohmann::json ctx = nlohmann::json::array();
      std::string text = name + " context:";
      for (const auto& cs : ut.context) {
        ctx.push_back({{"unit", cs.unit}, {"kind", to_string(cs.kind)}});
        text += fmt::format(" {}:{}", to_string(cs.kind), cs.unit);
      }
      return Reply::okay(text, {{"context", ctx}});
    }
    if (field == "weights") {
      nlohmann::json mats = nlohmann::json::array();
      std::string text = name + " weights:";
      auto add = [&](const char* kind, size_t k, const UnitLayout::Mat& m) {
        double sum = 0, mx = 0;
        const size_t cnt = m.size();
        for (size_t i = 0; i < cnt; ++i) {
          const double w = std::fabs(net.params()[m.w + i]);
          sum += w;
          mx = std::max(mx, w);
        }
        const double mean = cnt ? sum / cnt : 0.0;
        mats.push_back(
            {{"kind", kind}, {"index", k}, {"rows", m.in}, {"cols", m.out}, {"mean_abs", mean}, {"max_abs", mx}});
        text += fmt::format(" {}{} {}x{} mean|w| {:.4g} max|w| {:.4g};", kind, k, m.in, m.out, mean, mx);
      };
      for (size_t k = 0; k < L.predictor.size(); ++k) add("W", k, L.predictor[k]);
      for (size_t k = 0; k < L.readout.size(); ++k) add("R", k, L.readout[k]);
      return Reply::okay(text, {{"matrices", mats}});
    }
    return Reply::error("get unit: unknown field '" + field +
                        "' — use hidden, prediction, signal, integral, context or weights");
  }
  return Reply::error("get: unknown path '" + what + "' — use step, learning, stats, layer L [...] or unit U [...]");
}

}  // namespace pvm
