// Experiment 3's pieces: the trial layout, the PID controller, the Wilson interval, and the closed loop
// with the ground-truth tracker.
#include <gtest/gtest.h>

#include <cmath>

#include "pvm/sim_tools.h"
#include "pvm/tracker.h"

namespace {

using namespace pvm::sim;

TEST(SimApproach, TrialLayoutsFollowThePaper) {
  double dmin = 10, dmax = 0, amin = 100, amax = -100;
  for (int k = 0; k < 300; ++k) {
    const TrialSetup s = trial_setup(1, k);
    dmin = std::min(dmin, s.distance);
    dmax = std::max(dmax, s.distance);
    amin = std::min(amin, s.angle_deg);
    amax = std::max(amax, s.angle_deg);
  }
  EXPECT_GE(dmin, 0.5);
  EXPECT_LE(dmax, 1.0);
  EXPECT_LT(dmin, 0.52);
  EXPECT_GT(dmax, 0.98);
  EXPECT_GE(amin, -40.0);
  EXPECT_LE(amax, 40.0);
  EXPECT_LT(amin, -38.0);
  EXPECT_GT(amax, 38.0);
  EXPECT_EQ(trial_setup(1, 5).scene_seed, trial_setup(1, 5).scene_seed);
  EXPECT_NE(trial_setup(1, 5).scene_seed, trial_setup(2, 5).scene_seed);
}

TEST(SimApproach, ControllerSteersTowardsTheBoxAndSearchesWhenLost) {
  ApproachController c;
  // Box right of centre: turn right (negative yaw rate), right wheel slower.
  WheelCommand w = c.update(pvm::Box{70, 40, 10, 10}, 96, 96, 0.05);
  EXPECT_LT(w.omega, 0);
  EXPECT_LT(w.right, w.left);
  EXPECT_GT(w.v, 0);
  EXPECT_FALSE(w.searching);
  // Centred: straight ahead at full speed.
  c.reset();
  w = c.update(pvm::Box{43, 40, 10, 10}, 96, 96, 0.05);
  EXPECT_NEAR(w.omega, 0, 1e-9);
  EXPECT_NEAR(w.left, w.right, 1e-9);
  EXPECT_NEAR(w.v, PidGains{}.v_max, 1e-9);
  // Small box lost on the left: spin left in place.
  c.reset();
  c.update(pvm::Box{2, 40, 8, 8}, 96, 96, 0.05);
  w = c.update(std::nullopt, 96, 96, 0.05);
  EXPECT_TRUE(w.searching);
  EXPECT_GT(w.omega, 0);
  EXPECT_NEAR(w.v, 0, 1e-9);
  // A large box lost: keep going straight for a moment (the ball is under the view).
  c.reset();
  c.update(pvm::Box{10, 10, 76, 76}, 96, 96, 0.05);
  w = c.update(std::nullopt, 96, 96, 0.05);
  EXPECT_FALSE(w.searching);
  EXPECT_GT(w.v, 0);
}

TEST(SimApproach, WilsonInterval) {
  WilsonInterval a = wilson_interval(10, 10);
  EXPECT_DOUBLE_EQ(a.rate, 1.0);
  EXPECT_NEAR(a.lo, 0.7225, 1e-3);
  EXPECT_DOUBLE_EQ(a.hi, 1.0);
  WilsonInterval b = wilson_interval(5, 10);
  EXPECT_NEAR(b.lo, 0.2366, 1e-3);
  EXPECT_NEAR(b.hi, 0.7634, 1e-3);
  WilsonInterval c = wilson_interval(0, 20);
  EXPECT_DOUBLE_EQ(c.lo, 0.0);
  EXPECT_NEAR(c.hi, 0.1611, 1e-3);
}

TEST(SimApproach, GroundTruthTrackerReachesAStaticBall) {
  GlContext gl;
  ApproachOptions o;
  o.size = 64;
  o.seed = 3;
  auto gt = pvm::make_tracker("gt");
  const int n = 20;
  int ok = 0;
  double worst = 0;
  for (int k = 0; k < n; ++k) {
    const TrialResult r = run_approach_trial(*gt, o, k);
    ok += r.success;
    if (r.success) worst = std::max(worst, r.time);
    EXPECT_EQ(r.frames_with_box, r.frames_with_gt);
  }
  EXPECT_GE(ok, 19) << ok << "/" << n << " trials reached the ball";
  EXPECT_LT(worst, 10.0);
}

TEST(SimApproach, NullTrackerFailsOffAxisTrials) {
  // The null tracker keeps the first box: the robot drives along that bearing and misses balls far to
  // the side (a test that the closed loop depends on the tracker at all).
  GlContext gl;
  ApproachOptions o;
  o.size = 48;
  o.time_limit = 6;
  auto null = pvm::make_tracker("null");
  int ok = 0, n = 0;
  for (int k = 0; k < 40 && n < 4; ++k) {
    if (std::abs(trial_setup(o.seed, k).angle_deg) < 30) continue;
    ++n;
    ok += run_approach_trial(*null, o, k).success;
  }
  ASSERT_EQ(n, 4);
  EXPECT_LT(ok, 4);
}

}  // namespace
