// The learning-rate / context schedule (PVM_SPEC.md §4.1 reference form, §12 paper form). Applied
// deterministically before step N runs; every event is an equality test on N, so a model resumed at a
// later N keeps the rates and factors stored in its snapshot.
#pragma once
#include <cstdint>

#include "pvm/network.h"
#include "pvm/spec.h"

namespace pvm {

// Applies the events that fire at step N (before step N runs) to `ls`.
// Reference form: layer i gets initial_learning_rate at N = i·delay_each_layer_learning and
// final_learning_rate at N = delay_final_learning_rate + i·delay_each_layer_learning.
// Paper form: the same first event, then intermediate_learning_rate at N = i·delay_each +
// delay_final, and every layer final_learning_rate at N = final_learning_rate_at.
// Both: lateral factor 1 at enable_lateral_at and feedback factor 1 at enable_feedback_at unless
// disabled. Scheduled values are written even while frozen (the freeze only masks them).
void apply_schedule(const ModelSpec& spec, int64_t n, LearningState& ls);

// The rates the schedule has produced by the time step N runs, replaying every event from 0 (used
// to report the schedule, and by tests; training itself only applies the events of each step).
LearningState schedule_state_at(const ModelSpec& spec, int64_t n);

}  // namespace pvm
