// The capture cost model (core/cost.h) against reality: real TuningJobs on the
// small virtual board. The prediction must equal what the job counted and what
// went through the rig, iteration by iteration, for several schedules; a
// budget-fitted schedule must stay within its budget when it runs.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "small_board.h"
#include "sltune/core/cost.h"
#include "sltune/core/presets.h"
#include "sltune/core/tuning.h"
#include "sltune/devices/imaging_adapter.h"

namespace sltune::devices {
namespace {

core::SessionSpec Base() {
  core::SessionSpec spec;
  spec.decoder = core::DecoderSpec{core::DecoderKind::kZncc, 1};  // the cheapest step: captures are what is tested
  spec.iterations = 12;
  spec.jacobian_interval = 5;
  spec.ground_truth_interval = 7;
  spec.eval_interval = 0;
  return spec;
}

struct RunResult {
  long long job_captures = 0;
  long long rig_captures = 0;
  std::vector<long long> per_iteration;  // IterationReport::captures after each iteration
};

RunResult RunOnSmallBoard(const core::SessionSpec& spec) {
  RunResult run;
  auto rig = SmallBoard();
  EXPECT_NE(rig, nullptr);
  if (!rig) return run;
  EXPECT_TRUE(rig->Acquire("t").ok());
  RigImagingSystem system(*rig, "t");
  auto job = core::TuningJob::Create(spec, system);
  EXPECT_TRUE(job.ok()) << job.status().ToString();
  if (!job.ok()) return run;
  (*job)->SetCallback([&](const core::IterationReport& r) { run.per_iteration.push_back(r.captures); });
  const core::Status s = (*job)->Run();
  EXPECT_TRUE(s.ok()) << s.ToString();
  run.job_captures = (*job)->captures();
  run.rig_captures = system.captures();
  return run;
}

void ExpectPredicted(const core::SessionSpec& spec, const std::string& name) {
  SCOPED_TRACE(name);
  constexpr int kColumns = 256;  // SmallBoard's N
  const RunResult run = RunOnSmallBoard(spec);
  const core::CaptureCount predicted = core::PredictCaptures(spec, kColumns).value();
  EXPECT_EQ(predicted.total(), run.job_captures);
  EXPECT_EQ(predicted.total(), run.rig_captures) << "captures the job did not count";
  ASSERT_EQ(static_cast<int>(run.per_iteration.size()), spec.total_iterations());
  for (int i = 0; i < spec.total_iterations(); ++i)
    EXPECT_EQ(core::PredictCaptures(spec, kColumns, 0, i + 1).value().total(), run.per_iteration[i]) << "iteration " << i;
}

TEST(CostModelOnTheVirtualRig, PredictsTheCapturesExactly) {
  ExpectPredicted(Base(), "plain B = 7, K = 4");

  core::SessionSpec hadamard = Base();
  hadamard.num_patterns = 3;
  hadamard.jacobian.stride = 8;  // Hadamard L = 15
  hadamard.jacobian.hadamard = true;
  hadamard.jacobian.samples = 2;
  hadamard.jacobian_interval = 4;
  hadamard.ground_truth_interval = 5;
  hadamard.iterations = 7;
  hadamard.refinement_iterations = 4;  // the refinement stage captures the same
  ExpectPredicted(hadamard, "Hadamard B = 8, 2 samples, K = 3, refinement");

  core::SessionSpec dense = Base();
  dense.num_patterns = 5;
  dense.jacobian.stride = 5;
  dense.jacobian.samples = 3;
  dense.jacobian_interval = 1;       // every iteration
  dense.ground_truth_interval = 100;  // only the first
  dense.iterations = 6;
  ExpectPredicted(dense, "B = 5, 3 samples, K = 5, Jacobian every iteration");

  core::SessionSpec none = Base();
  none.iterations = 0;
  ExpectPredicted(none, "no iterations");
}

TEST(CostModelOnTheVirtualRig, PredictsAResumedJob) {
  const core::SessionSpec spec = Base();
  auto rig = SmallBoard();
  ASSERT_NE(rig, nullptr);
  ASSERT_TRUE(rig->Acquire("t").ok());
  RigImagingSystem system(*rig, "t");
  std::string checkpoint;
  {
    auto job = core::TuningJob::Create(spec, system).value();
    ASSERT_TRUE(job->RunIterations(6).ok());
    checkpoint = job->Checkpoint();
  }
  const long long before = system.captures();
  auto resumed = core::TuningJob::Restore(spec, system, checkpoint);
  ASSERT_TRUE(resumed.ok()) << resumed.status().ToString();
  ASSERT_TRUE((*resumed)->Run().ok());
  EXPECT_EQ(system.captures() - before, core::PredictCaptures(spec, 256, 6, spec.total_iterations()).value().total());
  EXPECT_EQ((*resumed)->captures(), core::PredictCaptures(spec, 256).value().total());
}

TEST(CostModelOnTheVirtualRig, ABudgetedScheduleStaysWithinItsBudget) {
  core::SessionSpec spec = Base();
  spec.iterations = 40;
  core::CaptureBudget budget;
  budget.max_captures = 300;  // the full 40 iterations would need more
  ASSERT_GT(core::PredictCaptures(spec, 256).value().total(), budget.max_captures);
  const core::BudgetFit fit = core::FitToBudget(spec, 256, budget).value();
  ASSERT_TRUE(fit.changed);
  // 40 iterations are the minimum for a 40-iteration spec: the intervals were lengthened instead.
  EXPECT_EQ(fit.spec.iterations, 40);
  EXPECT_GT(fit.spec.jacobian_interval, spec.jacobian_interval);
  const RunResult run = RunOnSmallBoard(fit.spec);
  EXPECT_EQ(run.rig_captures, fit.captures.total());
  EXPECT_LE(run.rig_captures, budget.max_captures);

  // A longer spec is cut in iterations, to within one iteration's captures.
  spec.iterations = 130;
  budget.max_captures = 1740;
  const core::BudgetFit cut = core::FitToBudget(spec, 256, budget).value();
  ASSERT_LT(cut.spec.iterations, 130);
  ASSERT_GE(cut.spec.iterations, core::kBudgetMinIterations);
  EXPECT_EQ(cut.spec.jacobian_interval, spec.jacobian_interval);
  const RunResult cut_run = RunOnSmallBoard(cut.spec);
  EXPECT_EQ(cut_run.rig_captures, cut.captures.total());
  EXPECT_LE(cut_run.rig_captures, budget.max_captures);
  const long long next = core::PredictCaptures(spec, 256, cut.spec.iterations, cut.spec.iterations + 1).value().total();
  EXPECT_LT(*budget.max_captures - cut_run.rig_captures, next);
}

}  // namespace
}  // namespace sltune::devices
