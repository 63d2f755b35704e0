// The schedule's controls (issue 18): stopping when converged (a scripted
// sequence of held-out scores, then a job), adaptive Jacobian probing (it
// re-measures exactly when the patterns have moved far enough, or at the
// interval), and warm starts (loaded, and refused on a K, N or decoder
// mismatch naming it). Every state survives a checkpoint.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "sltune/core/convergence.h"
#include "sltune/core/tuning.h"
#include "test_world.h"

namespace sltune {
namespace {

using core::ConvergenceMonitor;
using core::ConvergenceRule;
using core::PatternSet;
using core::SessionSpec;
using core::TuningJob;
using testing::PlaneSystem;

// ---- the convergence rule on scripted scores ---------------------------------

// Feeds scores at iterations 0, step, 2 step, ...; returns the iteration that
// decided convergence (-1: never).
int ConvergedAt(const ConvergenceRule& rule, const std::vector<double>& scores, int step) {
  ConvergenceMonitor monitor(rule);
  for (std::size_t i = 0; i < scores.size(); ++i)
    if (monitor.Add(static_cast<int>(i) * step, scores[i])) return monitor.converged_at();
  return -1;
}

TEST(Convergence, StopsOnAPlateauAndNotBefore) {
  // Rising by 2 points per evaluation until iteration 500, then flat.
  std::vector<double> scores;
  for (int i = 0; i <= 20; ++i) scores.push_back(0.5 + 0.02 * std::min(i, 10));
  const ConvergenceRule rule{200, 0.005};  // evaluations every 50 iterations
  // The best of (i - 200, i] first fails to beat the best up to i - 200 by
  // more than half a point at i = 700: (500, 700] holds only 0.70s and the
  // best up to 500 is 0.70.
  EXPECT_EQ(ConvergedAt(rule, scores, 50), 700);
  // Still rising by 0.6 points per evaluation (2.4 per window): never.
  std::vector<double> slow;
  for (int i = 0; i <= 40; ++i) slow.push_back(0.5 + 0.006 * i);
  EXPECT_EQ(ConvergedAt(rule, slow, 50), -1);
  // Rising by 0.1 points per evaluation (0.4 per window, under the margin):
  // converged at the first evaluation that has a full window behind it.
  std::vector<double> crawl;
  for (int i = 0; i <= 10; ++i) crawl.push_back(0.9 + 0.001 * i);
  EXPECT_EQ(ConvergedAt(rule, crawl, 50), 200);
}

TEST(Convergence, ItTracksTheBestSoFarAsKerasEarlyStoppingDoes) {
  const ConvergenceRule rule{200, 0.005};
  // A dip to 0.60 at iteration 200 on the way up neither stops the session
  // nor delays the stop: 150 reached 0.80, and (150, 350] never beat it.
  std::vector<double> dip = {0.5, 0.6, 0.7, 0.8, 0.6, 0.8, 0.8, 0.8, 0.8};
  EXPECT_EQ(ConvergedAt(rule, dip, 50), 350);
  // A lucky early score is the best so far: it stops 200 iterations later
  // unless the scores beat it by more than the margin (here 0.84 < 0.855).
  std::vector<double> spike = {0.70, 0.85, 0.72, 0.76, 0.80, 0.84, 0.84, 0.84};
  EXPECT_EQ(ConvergedAt(rule, spike, 50), 250);
  spike[5] =
      0.86;  // beaten by more than half a point at 250: goes on until (250, 450] has no progress
  spike.insert(spike.end(), {0.86, 0.86, 0.86});
  EXPECT_EQ(ConvergedAt(rule, spike, 50), 450);
}

TEST(Convergence, MarginZeroNeedsNoProgressAtAllAndNonFiniteScoresAreIgnored) {
  const ConvergenceRule rule{100, 0.0};
  EXPECT_EQ(ConvergedAt(rule, {0.5, 0.6, 0.7, 0.7, 0.7}, 50),
            200);  // (100, 200] best 0.7 = best up to 100
  EXPECT_EQ(ConvergedAt(rule, {0.5, NAN, NAN, NAN, 0.5}, 50), 200);
  ConvergenceMonitor monitor(rule);
  EXPECT_FALSE(monitor.Add(0, 0.5));
  EXPECT_FALSE(monitor.Add(0, 0.1));  // not after the last one: ignored
  EXPECT_EQ(monitor.history().size(), 1u);
}

TEST(Convergence, TheReasonNamesTheRuleAndRestoreReplays) {
  ConvergenceMonitor monitor(ConvergenceRule{200, 0.005});
  for (int i = 0; i <= 8; ++i) monitor.Add(50 * i, i < 4 ? 0.2 * i : 0.913);
  ASSERT_TRUE(monitor.converged());
  EXPECT_EQ(monitor.reason(),
            "converged at iteration 400: the held-out exact fraction's best in the last 200 "
            "iterations (91.3%) is "
            "within 0.5 points of its best before them (91.3%)");
  ConvergenceMonitor replayed(ConvergenceRule{200, 0.005});
  replayed.Restore(monitor.history());
  EXPECT_EQ(replayed.converged_at(), 400);
  EXPECT_EQ(replayed.reason(), monitor.reason());
}

TEST(Convergence, RuleAndSpecChecksNameTheField) {
  EXPECT_NE(ConvergenceRule({0, 0.005}).Check().message().find("convergence_window"),
            std::string::npos);
  EXPECT_NE(ConvergenceRule({10, 1.5}).Check().message().find("convergence_margin"),
            std::string::npos);
  SessionSpec spec;
  spec.until_converged = true;
  spec.eval_interval = 0;
  EXPECT_NE(spec.Check().message().find("eval_interval > 0"), std::string::npos);
  spec.eval_interval = 50;
  spec.convergence.window = 20;
  EXPECT_NE(spec.Check().message().find("convergence_window must be >= eval_interval"),
            std::string::npos);
  spec.convergence.window = 50;
  EXPECT_TRUE(spec.Check().ok());
}

// ---- jobs --------------------------------------------------------------------

SessionSpec ScheduleSpec() {
  SessionSpec spec;
  spec.num_patterns = 4;
  spec.decoder = core::DecoderSpec{core::DecoderKind::kZnccNN, 3};
  spec.optimizer.learning_rate = 0.01;
  spec.iterations = 40;
  spec.ground_truth_interval = 1000;
  spec.jacobian_interval = 5;
  spec.shift_interval = 2;
  spec.eval_interval = 0;
  spec.minibatch_fraction = 0.5;
  return spec;
}

// The warning's rule is the job's: a window the last evaluation before the
// end cannot fill never stops the job, and one it just fills does.
TEST(UntilConverged, AWindowTheIterationsCannotFillIsAWarningAndNeverStops) {
  SessionSpec spec;
  spec.until_converged = true;
  spec.eval_interval = 50;
  spec.iterations = 150;
  spec.refinement_iterations = 0;
  spec.convergence.window = 200;  // the fast preset's 150 iterations with the default window
  const std::string warning = spec.UntilConvergedWarning();
  EXPECT_EQ(warning.rfind("until_converged cannot end this session early: spec.convergence_window (200) needs a "
                          "held-out evaluation at iteration 200 or later, and the last one before the end of the "
                          "150 iterations is at 149; a window of at most 149 (e.g. 50) can stop it",
                          0),
            0u)
      << warning;
  spec.convergence.window = 149;
  EXPECT_EQ(spec.UntilConvergedWarning(), "");
  spec.refinement_iterations = 100;  // then the last evaluation the rule sees is 100, a multiple of 50
  EXPECT_NE(spec.UntilConvergedWarning().find("is at 100; a window of at most 100"), std::string::npos);
  spec.convergence.window = 100;
  EXPECT_EQ(spec.UntilConvergedWarning(), "");
  spec.iterations = 40;  // one evaluation (at 0) before the refinement: no window can stop it
  spec.convergence.window = 50;
  EXPECT_NE(spec.UntilConvergedWarning().find(
                "is at 0; no window of at least eval_interval (50) can stop it: give it more iterations"),
            std::string::npos)
      << spec.UntilConvergedWarning();
  spec.iterations = 150;
  spec.until_converged = false;
  spec.convergence.window = 1000;
  EXPECT_EQ(spec.UntilConvergedWarning(), "");

  PlaneSystem system(48, 10, 64);
  for (int window : {8, 7}) {
    SessionSpec small = ScheduleSpec();
    small.iterations = 8;
    small.eval_interval = 2;
    small.holdout_fraction = 0.3;
    small.until_converged = true;
    small.convergence = {window, 1.0};  // no progress can exceed a margin of 100 points
    const bool warned = !small.UntilConvergedWarning().empty();
    EXPECT_EQ(warned, window == 8) << small.UntilConvergedWarning();
    auto job = TuningJob::Create(small, system).value();
    ASSERT_TRUE(job->Run().ok());
    EXPECT_EQ(job->converged(), !warned) << "window " << window;
    EXPECT_EQ(job->iteration(), 8);  // converged at its last iteration (7) or ran them all
  }
}

TEST(UntilConverged, AJobStopsWhereTheRuleSaysAndACheckpointKeepsIt) {
  PlaneSystem system(48, 10, 64);
  SessionSpec spec = ScheduleSpec();
  spec.eval_interval = 2;
  spec.holdout_fraction = 0.3;
  spec.until_converged = true;
  spec.convergence = {6, 1.0};  // no progress can exceed a margin of 100 points
  auto job = TuningJob::Create(spec, system).value();
  std::vector<core::IterationReport> reports;
  job->SetCallback([&](const core::IterationReport& r) { reports.push_back(r); });
  ASSERT_TRUE(job->Run().ok());
  // Evaluations at 0, 2, 4, 6: the first with a full window behind it is 6.
  ASSERT_TRUE(job->converged());
  EXPECT_TRUE(job->finished());
  EXPECT_EQ(job->iteration(), 7);
  ASSERT_EQ(reports.size(), 7u);
  EXPECT_TRUE(reports.back().converged);
  EXPECT_NE(job->converged_reason().find("converged at iteration 6"), std::string::npos);
  auto restored = TuningJob::Restore(spec, system, job->Checkpoint()).value();
  EXPECT_TRUE(restored->finished());
  EXPECT_EQ(restored->converged_reason(), job->converged_reason());

  // Without until_converged the same spec runs every iteration.
  spec.until_converged = false;
  auto full = TuningJob::Create(spec, system).value();
  ASSERT_TRUE(full->Run().ok());
  EXPECT_FALSE(full->converged());
  EXPECT_EQ(full->iteration(), 40);
}

double RmsDifference(const PatternSet& a, const PatternSet& b) {
  double sum = 0;
  for (std::size_t i = 0; i < a.values().size(); ++i) {
    const double d = static_cast<double>(a.values()[i]) - b.values()[i];
    sum += d * d;
  }
  return std::sqrt(sum / static_cast<double>(a.values().size()));
}

// Which iterations probed, and the patterns each iteration started from.
struct ProbeLog {
  std::vector<int> probed;
  std::vector<PatternSet> start;  // start[i]: the patterns iteration i stepped from
};

ProbeLog RunLogged(const SessionSpec& spec, PlaneSystem& system) {
  auto job = TuningJob::Create(spec, system).value();
  ProbeLog log;
  log.start.push_back(job->patterns());
  job->SetCallback([&](const core::IterationReport& r) {
    if (r.jacobian_probed) log.probed.push_back(r.iteration);
    log.start.push_back(job->patterns());
  });
  EXPECT_TRUE(job->Run().ok());
  EXPECT_EQ(job->jacobian_probes(), static_cast<int>(log.probed.size()));
  return log;
}

TEST(AdaptiveProbing, ReMeasuresExactlyWhenThePatternsHaveMovedFarEnough) {
  PlaneSystem system(48, 10, 64);
  SessionSpec spec = ScheduleSpec();
  spec.jacobian_interval = 12;
  // Off: every 12 iterations.
  EXPECT_EQ(RunLogged(spec, system).probed, (std::vector<int>{0, 12, 24, 36}));
  // A change no step reaches: the interval alone, counted from the last probe.
  spec.jacobian_change = 1.0;
  EXPECT_EQ(RunLogged(spec, system).probed, (std::vector<int>{0, 12, 24, 36}));
  // Any change: every iteration.
  spec.jacobian_change = 1e-12;
  EXPECT_EQ(RunLogged(spec, system).probed.size(), 40u);
  // In between: the rule, replayed on the patterns the job stepped from.
  const ProbeLog free_run = RunLogged(
      [&] {
        SessionSpec s = spec;
        s.jacobian_change = 1.0;
        return s;
      }(),
      system);
  double typical = RmsDifference(free_run.start[12], free_run.start[0]);
  ASSERT_GT(typical, 0.0);
  spec.jacobian_change = typical / 3;  // a few probes between the interval's
  const ProbeLog log = RunLogged(spec, system);
  std::vector<int> expected = {0};
  for (int i = 1; i < spec.iterations; ++i) {
    const int last = expected.back();
    if (i - last >= spec.jacobian_interval ||
        RmsDifference(log.start[static_cast<std::size_t>(i)],
                      log.start[static_cast<std::size_t>(last)]) >= spec.jacobian_change)
      expected.push_back(i);
  }
  EXPECT_EQ(log.probed, expected);
  EXPECT_GT(expected.size(), 4u);   // more often than the interval ...
  EXPECT_LT(expected.size(), 40u);  // ... and not every iteration
}

TEST(AdaptiveProbing, ACheckpointContinuesTheSameProbes) {
  PlaneSystem system(48, 10, 64);
  SessionSpec spec = ScheduleSpec();
  spec.jacobian_interval = 12;
  spec.jacobian_change = 0.002;
  const ProbeLog whole = RunLogged(spec, system);
  auto first = TuningJob::Create(spec, system).value();
  ASSERT_TRUE(first->RunIterations(17).ok());
  auto second = TuningJob::Restore(spec, system, first->Checkpoint()).value();
  std::vector<int> probed;
  for (int p : whole.probed)
    if (p < 17) probed.push_back(p);
  second->SetCallback([&](const core::IterationReport& r) {
    if (r.jacobian_probed) probed.push_back(r.iteration);
  });
  ASSERT_TRUE(second->Run().ok());
  EXPECT_EQ(probed, whole.probed);
}

TEST(WarmStart, LoadsPatternsAndWeightsAndRefusesMismatchesNamingThem) {
  PlaneSystem system(48, 10, 64);
  SessionSpec spec = ScheduleSpec();
  auto source = TuningJob::Create(spec, system).value();
  ASSERT_TRUE(source->RunIterations(10).ok());

  auto warm = TuningJob::Create(spec, system).value();
  ASSERT_TRUE(warm->StartFrom(source->patterns(), source->decoder().params()).ok());
  // Loaded bit for bit.
  EXPECT_EQ(RmsDifference(warm->patterns(), source->patterns()), 0.0);
  EXPECT_TRUE(std::equal(warm->decoder().params().begin(), warm->decoder().params().end(),
                         source->decoder().params().begin()));
  // It survives a checkpoint at iteration 0 (how the daemon keeps it).
  auto restored = TuningJob::Restore(spec, system, warm->Checkpoint()).value();
  EXPECT_EQ(RmsDifference(restored->patterns(), source->patterns()), 0.0);

  auto fresh = TuningJob::Create(spec, system).value();
  const core::Status k = fresh->StartFrom(PatternSet(3, 64), {});
  EXPECT_EQ(k.code(), core::StatusCode::kInvalidArgument);
  EXPECT_NE(k.message().find("K = 3, but num_patterns is 4"), std::string::npos) << k.message();
  const core::Status n = fresh->StartFrom(PatternSet(4, 128), {});
  EXPECT_NE(n.message().find("N = 128 columns, but the rig's projector has 64"), std::string::npos)
      << n.message();
  const std::vector<float> few(7, 0.0f);
  const core::Status d = fresh->StartFrom(source->patterns(), few);
  EXPECT_NE(d.message().find("decoder weights are 7 values"), std::string::npos) << d.message();
  // Nothing was changed by the refusals; a warm start after iteration 0 is refused.
  EXPECT_EQ(RmsDifference(fresh->patterns(), TuningJob::Create(spec, system).value()->patterns()),
            0.0);
  ASSERT_TRUE(fresh->RunIterations(1).ok());
  EXPECT_EQ(fresh->StartFrom(source->patterns(), {}).code(), core::StatusCode::kFailedPrecondition);
}

}  // namespace
}  // namespace sltune
