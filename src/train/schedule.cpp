// Learning-rate and context schedule, both forms (see schedule.h).
#include "pvm/schedule.h"

#include <algorithm>
#include <set>

namespace pvm {

void apply_schedule(const ModelSpec& spec, int64_t n, LearningState& ls) {
  const int layers = spec.layer_count();
  if (static_cast<int>(ls.layer_lr.size()) != layers) ls.layer_lr.resize(layers, 0.0);
  const int64_t each = spec.delay_each_layer_learning;
  const int64_t fin = spec.delay_final_learning_rate;
  for (int i = 0; i < layers; ++i) {
    if (n == each * i) ls.layer_lr[i] = spec.initial_learning_rate;
    if (n == fin + each * i) {
      ls.layer_lr[i] = spec.schedule == ScheduleForm::kReference ? spec.final_learning_rate
                                                                  : spec.intermediate_learning_rate;
    }
  }
  if (spec.schedule == ScheduleForm::kPaper && n == spec.final_learning_rate_at) {
    for (int i = 0; i < layers; ++i) ls.layer_lr[i] = spec.final_learning_rate;
  }
  if (!spec.disable_lateral && n == spec.enable_lateral_at) ls.lateral_factor = 1.0;
  if (!spec.disable_feedback && n == spec.enable_feedback_at) ls.feedback_factor = 1.0;
}

LearningState schedule_state_at(const ModelSpec& spec, int64_t n) {
  LearningState ls;
  ls.layer_lr.assign(spec.layer_count(), 0.0);
  // Only the event steps matter; visit them in order.
  std::set<int64_t> events;
  const int layers = spec.layer_count();
  for (int i = 0; i < layers; ++i) {
    events.insert(spec.delay_each_layer_learning * i);
    events.insert(spec.delay_final_learning_rate + spec.delay_each_layer_learning * i);
  }
  events.insert(spec.final_learning_rate_at);
  events.insert(spec.enable_lateral_at);
  events.insert(spec.enable_feedback_at);
  for (int64_t e : events) {
    if (e > n) break;
    apply_schedule(spec, e, ls);
  }
  return ls;
}

}  // namespace pvm
