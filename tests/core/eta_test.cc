// The ETA (eta.h) against scripted sessions whose remaining time is known:
// periodic Jacobians, ground truths, evaluations and checkpoints, a rig that
// slows down, and inputs outside the domain.
#include "sltune/core/eta.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

namespace sltune::core {
namespace {

// One scripted iteration as the daemon sees it.
struct ScriptedIteration {
  double wall = 0, jacobian = 0, ground_truth = 0;
};

// Issue 17's session: 1000 iterations of base 0.2 s; a Jacobian (1.0 s) every
// 15, the ground truth (6 s) every 50, the held-out evaluation (0.5 s, inside
// compute) every 50 and at the last one, a checkpoint (0.3 s) after every
// 50th, which the daemon's tick puts into the next iteration's wall time.
// From iteration `slow_from` on, everything takes `slowdown` times as long.
constexpr int kEtaTotal = 1000;

std::vector<ScriptedIteration> ScriptedSession(int slow_from = kEtaTotal, double slowdown = 1) {
  std::vector<ScriptedIteration> script;
  for (int i = 0; i < kEtaTotal; ++i) {
    const double scale = i >= slow_from ? slowdown : 1.0;
    ScriptedIteration it;
    it.jacobian = i % 15 == 0 ? 1.0 * scale : 0;
    it.ground_truth = i % 50 == 0 ? 6.0 * scale : 0;
    const double eval = i % 50 == 0 || i + 1 == kEtaTotal ? 0.5 * scale : 0;
    const double checkpoint = i > 0 && i % 50 == 0 ? 0.3 * scale : 0;
    it.wall = 0.2 * scale + it.jacobian + it.ground_truth + eval + checkpoint;
    script.push_back(it);
  }
  return script;
}

// Seconds from the end of iteration done - 1 to the session's end (its last
// checkpoint, written after the last iteration, included).
double TrueSecondsLeft(const std::vector<ScriptedIteration>& script, int done,
                       double last_checkpoint) {
  double seconds = last_checkpoint;
  for (int i = done; i < kEtaTotal; ++i) seconds += script[static_cast<std::size_t>(i)].wall;
  return seconds;
}

EtaSchedule IssueSchedule() {
  EtaSchedule schedule;
  schedule.jacobian_interval = 15;
  schedule.ground_truth_interval = 50;
  schedule.eval_interval = 50;
  schedule.checkpoint_interval = 50;
  schedule.total_iterations = kEtaTotal;
  return schedule;
}

TEST(EtaEstimator, WithinThreePercentOfTheScriptedSessionWhereTheOldAverageWasFarOff) {
  const std::vector<ScriptedIteration> script = ScriptedSession();
  EtaEstimator eta(IssueSchedule());
  EXPECT_EQ(eta.window(), 100);  // two evaluation and checkpoint periods
  double old_average = 0;        // the daemon's former EMA (0.8 / 0.2) of the wall time
  for (int i = 0; i < kEtaTotal; ++i) {
    const ScriptedIteration& it = script[static_cast<std::size_t>(i)];
    eta.Add(i, it.wall, it.jacobian, it.ground_truth);
    old_average = old_average <= 0 ? it.wall : 0.8 * old_average + 0.2 * it.wall;
    const int done = i + 1;
    if (done != 100 && done != 270 && done != 500 && done != 900) continue;
    const double truth = TrueSecondsLeft(script, done, 0.3);
    const double ours = eta.SecondsLeft();
    const double old = old_average * (kEtaTotal - done);
    EXPECT_NEAR(ours / truth, 1.0, 0.03) << done << " done: " << ours << " s for " << truth << " s";
    // 27%: 290.7 s for 291.0 s, where the old average said 167.0 s (1m45s-like).
    EXPECT_LT(old / truth, 0.75) << done << " done: the old average said " << old << " s";
  }
  EXPECT_EQ(eta.SecondsLeft(), 0);  // all done
}

TEST(EtaEstimator, FollowsARigThatSlowsDownWithinAWindow) {
  const std::vector<ScriptedIteration> script = ScriptedSession(500, 2.0);
  EtaEstimator eta(IssueSchedule());
  for (int i = 0; i < kEtaTotal; ++i) {
    const ScriptedIteration& it = script[static_cast<std::size_t>(i)];
    eta.Add(i, it.wall, it.jacobian, it.ground_truth);
    const int done = i + 1;
    const double truth = TrueSecondsLeft(script, done, 0.6);
    if (done == 500) {
      EXPECT_LT(eta.SecondsLeft() / truth, 0.6);  // the slowdown not seen yet
    }
    // One window (100 iterations) after the change, and on to 90%.
    if (done >= 500 + eta.window() && done <= 900) {
      ASSERT_NEAR(eta.SecondsLeft() / truth, 1.0, 0.03) << done << " done";
    }
  }
}

TEST(EtaEstimator, CountsThePhasesStillScheduledNearTheEnd) {
  // Only Jacobians, each 10 s, every 15 of 100 iterations of 1 s: with 90
  // done, the one at 90 is still due; with 91 done, none is.
  EtaSchedule schedule;
  schedule.jacobian_interval = 15;
  schedule.ground_truth_interval = 0;
  schedule.eval_interval = 0;
  schedule.checkpoint_interval = 0;
  schedule.total_iterations = 100;
  EtaEstimator eta(schedule);
  EXPECT_EQ(eta.window(), 32);
  for (int i = 0; i < 90; ++i) eta.Add(i, i % 15 == 0 ? 11.0 : 1.0, i % 15 == 0 ? 10.0 : 0.0, 0);
  EXPECT_DOUBLE_EQ(eta.SecondsLeft(),
                   10 * 1.0 + 1 * 10.0);  // 90..99: ten of 1 s, the Jacobian at 90
  eta.Add(90, 11.0, 10.0, 0);
  EXPECT_DOUBLE_EQ(eta.SecondsLeft(), 9 * 1.0);
}

TEST(EtaEstimator, WindowHoldsEachSpikeAnIntegralNumberOfTimes) {
  EtaSchedule schedule;
  schedule.total_iterations = 1000;
  schedule.eval_interval = 30;
  schedule.checkpoint_interval = 50;
  EXPECT_EQ(EtaEstimator(schedule).window(), 150);  // LCM 150 >= 2 x 50
  schedule.eval_interval = 0;
  schedule.checkpoint_interval = 7;
  EXPECT_EQ(EtaEstimator(schedule).window(), 35);  // >= 32
  schedule.eval_interval = 997;
  schedule.checkpoint_interval = 991;                // LCM far above the cap
  EXPECT_EQ(EtaEstimator(schedule).window(), 1994);  // 2 x 997
  schedule.eval_interval = 1000000;
  EXPECT_EQ(EtaEstimator(schedule).window(), EtaEstimator::kMaxWindow);
}

TEST(EtaEstimator, UnknownUntilTimedAndFiniteOnBadInput) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  EtaSchedule schedule;
  schedule.total_iterations = 100;
  EtaEstimator eta(schedule);
  EXPECT_EQ(eta.SecondsLeft(), 0);  // nothing yet
  eta.Add(0, nan, 0, 0);
  eta.Add(1, -1, 0, 0);
  eta.Add(2, inf, 0, 0);
  eta.Add(3, 1, nan, 0);
  eta.Add(4, 1, 0, -2);
  eta.Add(5, 2e7, 0, 0);
  EXPECT_EQ(eta.SecondsLeft(), 0);  // no timing kept
  eta.Add(-1, 1, 0, 0);
  eta.Add(100, 1, 0, 0);
  eta.Add(5, 1, 0, 0);  // not after the last index
  EXPECT_EQ(eta.SecondsLeft(), 0);
  // Iteration 6 timed, but the Jacobian (due at 15) and the ground truth
  // (due at 50) never were: still unknown rather than too short.
  eta.Add(6, 1, 0, 0);
  EXPECT_EQ(eta.SecondsLeft(), 0);
  for (int i = 7; i <= 50; ++i) eta.Add(i, i % 15 == 0 ? 3 : 1, i % 15 == 0 ? 2 : 0, 0);
  // 49 x 1 s + the Jacobians at 60, 75 and 90 x 2 s (the ground truth, timed
  // at 50, is not due again before 100).
  EXPECT_DOUBLE_EQ(eta.SecondsLeft(), 49 + 3 * 2.0);
  // Zero walls (a phase longer than the tick) give a base of 0, never below.
  EtaEstimator zero(schedule);
  for (int i = 0; i < 50; ++i) zero.Add(i, 0, i % 15 == 0 ? 0.5 : 0, 0);
  EXPECT_DOUBLE_EQ(zero.SecondsLeft(), 3 * 0.5);  // the Jacobians at 60, 75, 90
  for (int i = 50; i < 100; ++i) zero.Add(i, 0, 0, 0);
  EXPECT_EQ(zero.SecondsLeft(), 0);  // total reached
  EtaEstimator absurd(schedule);
  absurd.Add(0, EtaEstimator::kMaxSeconds, EtaEstimator::kMaxSeconds, 0);
  EXPECT_TRUE(std::isfinite(absurd.SecondsLeft()));
  EXPECT_GT(absurd.SecondsLeft(), 0);
  // An empty schedule.
  EtaEstimator empty({0, 0, 0, 0, 0});
  empty.Add(0, 1, 0, 0);
  EXPECT_EQ(empty.SecondsLeft(), 0);
}

}  // namespace
}  // namespace sltune::core
