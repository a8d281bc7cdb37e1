// Schedule: the equality semantics of PVM_SPEC.md §4.1 with the golden vectors of §10, and the paper
// form of §12.
#include <gtest/gtest.h>

#include "pvm/schedule.h"

namespace pvm {
namespace {

ModelSpec reference_gb() {
  ModelSpec s;
  s.preset = Preset::kReference;
  s.schedule = ScheduleForm::kReference;
  s.initial_learning_rate = 0.0002;
  s.final_learning_rate = 0.00001;
  s.delay_each_layer_learning = 100000;
  s.delay_final_learning_rate = 100000;
  s.enable_lateral_at = 700000;
  s.enable_feedback_at = 900000;
  return s;
}

void expect_rates(const LearningState& ls, std::vector<double> want) {
  ASSERT_EQ(ls.layer_lr.size(), want.size());
  for (size_t i = 0; i < want.size(); ++i) EXPECT_DOUBLE_EQ(ls.layer_lr[i], want[i]) << "layer " << i;
}

TEST(Schedule, ReferenceGoldenVectors) {
  ModelSpec s = reference_gb();
  expect_rates(schedule_state_at(s, 0), {2e-4, 0, 0, 0, 0, 0});
  expect_rates(schedule_state_at(s, 100000), {1e-5, 2e-4, 0, 0, 0, 0});
  expect_rates(schedule_state_at(s, 550000), {1e-5, 1e-5, 1e-5, 1e-5, 1e-5, 2e-4});
  expect_rates(schedule_state_at(s, 600000), {1e-5, 1e-5, 1e-5, 1e-5, 1e-5, 1e-5});
  expect_rates(schedule_state_at(s, 5000000), {1e-5, 1e-5, 1e-5, 1e-5, 1e-5, 1e-5});
  EXPECT_EQ(schedule_state_at(s, 699999).lateral_factor, 0.0);
  EXPECT_EQ(schedule_state_at(s, 700000).lateral_factor, 1.0);
  EXPECT_EQ(schedule_state_at(s, 899999).feedback_factor, 0.0);
  EXPECT_EQ(schedule_state_at(s, 900000).feedback_factor, 1.0);
}

TEST(Schedule, EqualityTestsOnlyFireAtTheirStep) {
  ModelSpec s = reference_gb();
  LearningState ls;
  ls.layer_lr.assign(6, 0.0);
  apply_schedule(s, 100001, ls);  // nothing fires
  expect_rates(ls, {0, 0, 0, 0, 0, 0});
  // Replaying every step equals the event replay.
  ModelSpec t = s;
  t.delay_each_layer_learning = 7;
  t.delay_final_learning_rate = 5;
  t.enable_lateral_at = 20;
  t.enable_feedback_at = 31;
  LearningState step_by_step;
  step_by_step.layer_lr.assign(6, 0.0);
  for (int64_t n = 0; n <= 60; ++n) {
    apply_schedule(t, n, step_by_step);
    LearningState replay = schedule_state_at(t, n);
    ASSERT_EQ(step_by_step.layer_lr, replay.layer_lr) << n;
    ASSERT_EQ(step_by_step.lateral_factor, replay.lateral_factor) << n;
    ASSERT_EQ(step_by_step.feedback_factor, replay.feedback_factor) << n;
  }
}

TEST(Schedule, DisabledContextNeverTurnsOn) {
  ModelSpec s = reference_gb();
  s.disable_lateral = true;
  s.disable_feedback = true;
  LearningState ls = schedule_state_at(s, 2000000);
  EXPECT_EQ(ls.lateral_factor, 0.0);
  EXPECT_EQ(ls.feedback_factor, 0.0);
}

TEST(Schedule, PaperForm) {
  ModelSpec s;  // paper preset defaults
  ASSERT_EQ(s.schedule, ScheduleForm::kPaper);
  expect_rates(schedule_state_at(s, 0), {2e-4, 0, 0, 0, 0, 0});
  expect_rates(schedule_state_at(s, 100000), {5e-5, 2e-4, 0, 0, 0, 0});
  expect_rates(schedule_state_at(s, 550000), {5e-5, 5e-5, 5e-5, 5e-5, 5e-5, 2e-4});
  expect_rates(schedule_state_at(s, 700000), {5e-5, 5e-5, 5e-5, 5e-5, 5e-5, 5e-5});
  expect_rates(schedule_state_at(s, 1499999), {5e-5, 5e-5, 5e-5, 5e-5, 5e-5, 5e-5});
  expect_rates(schedule_state_at(s, 1500000), {1e-5, 1e-5, 1e-5, 1e-5, 1e-5, 1e-5});
  EXPECT_EQ(schedule_state_at(s, 700000).lateral_factor, 1.0);
  EXPECT_EQ(schedule_state_at(s, 900000).feedback_factor, 1.0);
}

TEST(Schedule, FreezeMasksWithoutLosingRates) {
  LearningState ls;
  ls.layer_lr = {1e-4, 2e-4};
  ls.readout_lr = 1e-5;
  ls.frozen = true;
  EXPECT_EQ(ls.effective_lr(1), 0.0);
  EXPECT_EQ(ls.effective_readout_lr(), 0.0);
  ls.frozen = false;
  EXPECT_EQ(ls.effective_lr(1), 2e-4);
  EXPECT_EQ(ls.effective_readout_lr(), 1e-5);
}

}  // namespace
}  // namespace pvm
