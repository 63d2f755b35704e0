// The capture cost model, the presets and the budget rule (cost.h, presets.h).
// The model is checked against real TuningJob runs in
// tests/devices/cost_sim_test.cc; here against a per-iteration count written
// from tuning.h's schedule, and the budget rule's guarantees.
#include <gtest/gtest.h>

#include <string>

#include "sltune/core/cost.h"
#include "sltune/core/ground_truth.h"
#include "sltune/core/presets.h"

namespace sltune::core {
namespace {

// The schedule of tuning.h, iteration by iteration.
std::int64_t CountByIteration(const SessionSpec& spec, int num_columns, int begin, int end) {
  const int gt = GroundTruthSpec::Default(num_columns).num_patterns();
  const int jac = spec.jacobian.CapturesFor(spec.num_patterns, true);
  std::int64_t total = 0;
  for (int i = begin; i < end; ++i) {
    if (i % spec.ground_truth_interval == 0) total += gt;
    total += spec.num_patterns;
    if (i % spec.jacobian_interval == 0) total += jac;
  }
  return total;
}

TEST(GroundTruthCaptures, MatchesTheGroundTruthSpec) {
  // N = 1024: Gray + 8-step phase shifting of period 16 (8 + 2 x 7 bits) and
  // 8-step multi-frequency over 3 periods (24).
  EXPECT_EQ(GroundTruthCaptures(1024).value(), 46);
  for (int n : {16, 256, 640, 1024, 1920, 3840, 8192})
    EXPECT_EQ(GroundTruthCaptures(n).value(), GroundTruthSpec::Default(n).num_patterns()) << n;
  EXPECT_EQ(GroundTruthCaptures(4).status().code(), StatusCode::kInvalidArgument);
  // Below the ground truth's period of 16 columns no ground truth exists.
  const Status small = GroundTruthCaptures(8).status();
  EXPECT_EQ(small.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(small.message().find("N = 8"), std::string::npos) << small.message();
}

TEST(PredictCaptures, DefaultsAtN1024) {
  const CaptureCount c = PredictCaptures(SessionSpec{}, 1024).value();
  EXPECT_EQ(c.iterations, 1000);
  EXPECT_EQ(c.training, 4000);                 // K = 4 per iteration
  EXPECT_EQ(c.jacobian_acquisitions, 67);      // iterations 0, 15, ..., 990
  EXPECT_EQ(c.jacobian, 67 * 28);              // K B = 28 (the base image is the training capture)
  EXPECT_EQ(c.ground_truth_acquisitions, 20);  // 0, 50, ..., 950
  EXPECT_EQ(c.ground_truth, 20 * 46);
  EXPECT_EQ(c.total(), 4000 + 67 * 28 + 20 * 46);
}

TEST(PredictCaptures, EqualsTheScheduleIterationByIteration) {
  SessionSpec a;
  a.iterations = 97;
  a.refinement_iterations = 13;  // the refinement stage captures the same
  a.jacobian_interval = 7;
  a.ground_truth_interval = 11;
  SessionSpec b = a;
  b.num_patterns = 6;
  b.jacobian.stride = 8;
  b.jacobian.hadamard = true;  // L = 15 probes per pattern
  b.jacobian.samples = 3;
  b.jacobian_interval = 1;
  b.ground_truth_interval = 200;
  SessionSpec c = a;
  c.iterations = 0;
  c.refinement_iterations = 0;
  for (const SessionSpec& spec : {a, b, c})
    for (int n : {64, 256, 1024}) {
      const int t = spec.total_iterations();
      EXPECT_EQ(PredictCaptures(spec, n).value().total(), CountByIteration(spec, n, 0, t));
      for (int begin : {0, 1, 7, 50})
        for (int end : {begin, begin + 1, begin + 33, t}) {
          if (begin > t || end > t || end < begin) continue;
          EXPECT_EQ(PredictCaptures(spec, n, begin, end).value().total(), CountByIteration(spec, n, begin, end))
              << "[" << begin << ", " << end << ") N " << n;
        }
    }
  // Hadamard B = 8 with 3 samples: K (3 - 1 + 3 x 15) per acquisition.
  EXPECT_EQ(PredictCaptures(b, 256).value().jacobian, 110LL * 6 * (2 + 3 * 15));
}

TEST(PredictCaptures, RefusesBadInput) {
  SessionSpec spec;
  EXPECT_EQ(PredictCaptures(spec, 1024, 5, 4).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(PredictCaptures(spec, 1024, 0, 1001).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(PredictCaptures(spec, 100000).status().code(), StatusCode::kInvalidArgument);
  spec.jacobian_interval = 0;
  const Status bad = PredictCaptures(spec, 1024).status();
  EXPECT_EQ(bad.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(bad.message().find("jacobian_interval"), std::string::npos) << bad.message();
}

TEST(SessionPresets, AreDefinedAndOrderedByCost) {
  ASSERT_EQ(SessionPresetNames(), "fast, balanced, accurate, paper");
  std::int64_t previous = 0;
  for (const SessionPreset& p : SessionPresets()) {
    const SessionSpec spec = p.Spec();
    ASSERT_TRUE(spec.Check().ok()) << p.name;
    EXPECT_FALSE(p.summary.empty());
    EXPECT_FALSE(p.Describe().empty());
    const std::int64_t captures = PredictCaptures(spec, 1024).value().total();
    EXPECT_GT(captures, previous) << p.name << " should cost more than the preset before it";
    previous = captures;
  }
  // paper is the defaults' schedule and optimiser.
  const SessionSpec paper = FindSessionPreset("paper").value().Spec(), defaults;
  EXPECT_EQ(paper.iterations, defaults.iterations);
  EXPECT_EQ(paper.jacobian_interval, defaults.jacobian_interval);
  EXPECT_EQ(paper.ground_truth_interval, defaults.ground_truth_interval);
  EXPECT_EQ(paper.refinement_iterations, defaults.refinement_iterations);
  EXPECT_EQ(paper.optimizer.kind, defaults.optimizer.kind);
  EXPECT_EQ(paper.optimizer.learning_rate, defaults.optimizer.learning_rate);
  // The tuned presets: at most a third of the paper's captures at N = 1024
  // (issue 18), Adam, probes and ground truth half as often.
  const std::int64_t paper_captures = PredictCaptures(paper, 1024).value().total();
  for (const char* name : {"fast", "balanced", "accurate"}) {
    const SessionSpec tuned = FindSessionPreset(name).value().Spec();
    EXPECT_EQ(tuned.optimizer.kind, OptimizerOptions::Kind::kAdam) << name;
    EXPECT_GT(tuned.jacobian_interval, defaults.jacobian_interval) << name;
    if (std::string(name) != "accurate") {
      EXPECT_LE(3 * PredictCaptures(tuned, 1024).value().total(), paper_captures) << name;
    }
  }
}

TEST(SessionPresets, ApplyOnlyTheirFields) {
  SessionSpec spec;
  spec.num_patterns = 6;
  spec.optimizer.learning_rate = 0.01;
  spec.iterations = 5;
  spec.optimizer.decay_every = 77;
  FindSessionPreset("fast").value().ApplyTo(&spec);
  EXPECT_EQ(spec.num_patterns, 6);
  EXPECT_EQ(spec.optimizer.decay_every, 77);  // not a preset field
  EXPECT_EQ(spec.optimizer.kind, OptimizerOptions::Kind::kAdam);
  EXPECT_EQ(spec.iterations, 150);
}

TEST(SessionPresets, UnknownNameListsTheAllowedOnes) {
  const Status s = FindSessionPreset("quick").status();
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("fast, balanced, accurate, paper"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("quick"), std::string::npos) << s.message();
  EXPECT_FALSE(FindSessionPreset("fas").ok());
  EXPECT_FALSE(FindSessionPreset("fast ").ok());
}

TEST(SessionPresets, NamesAreFoundInAnyCase) {
  for (const char* name : {"Balanced", "BALANCED", "bAlAnCeD"}) {
    const auto preset = FindSessionPreset(name);
    ASSERT_TRUE(preset.ok()) << name;
    EXPECT_EQ(preset->name, "balanced");
  }
}

TEST(CaptureBudget, ChecksItsFieldsAndConvertsMinutes) {
  CaptureBudget b;
  EXPECT_TRUE(b.Check().ok());
  EXPECT_FALSE(b.active());
  b.max_rig_minutes = 0.1;  // 6 s at 15 Hz
  EXPECT_EQ(b.limit(), 90);
  b.max_captures = 50;
  EXPECT_EQ(b.limit(), 50);  // the smaller binds
  b.capture_rate_hz = 0;
  EXPECT_NE(b.Check().message().find("capture_rate_hz"), std::string::npos);
  b.capture_rate_hz = 15;
  b.max_captures = -1;
  EXPECT_NE(b.Check().message().find("max_captures"), std::string::npos);
}

TEST(FitToBudget, KeepsASpecThatFits) {
  const SessionSpec spec;
  CaptureBudget budget;
  budget.max_captures = PredictCaptures(spec, 1024).value().total();
  const BudgetFit fit = FitToBudget(spec, 1024, budget).value();
  EXPECT_FALSE(fit.changed);
  EXPECT_EQ(fit.spec.iterations, spec.iterations);
  EXPECT_EQ(fit.captures.total(), budget.max_captures);
  EXPECT_TRUE(fit.note.empty());
}

// Cost of iteration i alone.
std::int64_t IterationCost(const SessionSpec& spec, int n, int i) { return CountByIteration(spec, n, i, i + 1); }

TEST(FitToBudget, CutsIterationsToWithinOneIterationOfTheLimit) {
  SessionSpec spec;
  spec.refinement_iterations = 250;  // total 1250, a fifth refinement
  for (std::int64_t limit : {700LL, 1000LL, 2345LL, 5000LL, 8000LL}) {
    CaptureBudget budget;
    budget.max_captures = limit;
    auto fit = FitToBudget(spec, 1024, budget);
    ASSERT_TRUE(fit.ok()) << limit << ": " << fit.status().ToString();
    const int t = fit->spec.total_iterations();
    ASSERT_LT(t, spec.total_iterations());
    EXPECT_TRUE(fit->changed);
    EXPECT_EQ(fit->captures.total(), PredictCaptures(fit->spec, 1024).value().total());
    EXPECT_LE(fit->captures.total(), limit);
    EXPECT_LT(limit - fit->captures.total(), IterationCost(fit->spec, 1024, t)) << limit;
    EXPECT_GE(t, kBudgetMinIterations);
    EXPECT_EQ(fit->spec.refinement_iterations, t * 250 / 1250);  // the refinement share is kept
    EXPECT_NE(fit->note.find(std::to_string(t) + " of 1250 iterations"), std::string::npos) << fit->note;
  }
}

TEST(FitToBudget, LengthensFreeIntervalsBeforeGoingBelowTheMinimum) {
  const SessionSpec spec;  // J 15, GT 50
  // 100 iterations at J 15, GT 50 need 400 + 7 x 28 + 2 x 46 = 688; at J 30,
  // GT 100: 400 + 4 x 28 + 46 = 558.
  CaptureBudget budget;
  budget.max_captures = 600;
  BudgetFit fit = FitToBudget(spec, 1024, budget).value();
  EXPECT_EQ(fit.spec.jacobian_interval, 30);
  EXPECT_EQ(fit.spec.ground_truth_interval, 100);
  EXPECT_GE(fit.spec.iterations, kBudgetMinIterations);
  EXPECT_LE(fit.captures.total(), 600);
  EXPECT_LT(600 - fit.captures.total(), IterationCost(fit.spec, 1024, fit.spec.iterations));
  // Explicit intervals are never changed: then the minimum is 688.
  budget.fixed_jacobian_interval = budget.fixed_ground_truth_interval = true;
  const Status s = FitToBudget(spec, 1024, budget).status();
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("need 688 captures"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("jacobian_interval 15"), std::string::npos) << s.message();
}

TEST(FitToBudget, RefusesABudgetBelowTheMinimalScheduleStatingIt) {
  // The longest intervals: J 60, GT 200; 100 iterations: 400 + 2 x 28 + 46 = 502.
  CaptureBudget budget;
  budget.max_captures = 501;
  const Status s = FitToBudget(SessionSpec{}, 1024, budget).status();
  ASSERT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("need 502 captures"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("100 iterations at jacobian_interval 60, ground_truth_interval 200"), std::string::npos)
      << s.message();
  budget.max_captures = 502;
  const BudgetFit fit = FitToBudget(SessionSpec{}, 1024, budget).value();
  EXPECT_EQ(fit.spec.iterations, 100);
  EXPECT_EQ(fit.captures.total(), 502);
  // In rig minutes: 502 captures at 15 Hz are 33.5 s.
  budget.max_captures.reset();
  budget.max_rig_minutes = 33.0 / 60.0;
  const Status m = FitToBudget(SessionSpec{}, 1024, budget).status();
  EXPECT_NE(m.message().find("495 captures"), std::string::npos) << m.message();
  EXPECT_NE(m.message().find("15 Hz"), std::string::npos) << m.message();
}

TEST(FitToBudget, AShortSpecNeedsOnlyItsOwnIterations) {
  SessionSpec spec;
  spec.iterations = 20;  // fewer than kBudgetMinIterations: the minimum is the spec's own 20 at the longest intervals
  CaptureBudget budget;
  budget.max_captures = 20 * 4 + 28 + 46;  // J 60, GT 200: one of each
  const BudgetFit fit = FitToBudget(spec, 1024, budget).value();
  EXPECT_EQ(fit.spec.iterations, 20);
  EXPECT_EQ(fit.captures.total(), budget.max_captures);
  *budget.max_captures -= 1;
  EXPECT_FALSE(FitToBudget(spec, 1024, budget).ok());
}

TEST(FitToBudget, IsDeterministicAndNeverLengthens) {
  SessionSpec spec = FindSessionPreset("fast").value().Spec();
  CaptureBudget budget;
  budget.max_captures = 1000000;
  const BudgetFit big = FitToBudget(spec, 1024, budget).value();
  EXPECT_EQ(big.spec.iterations, 150);  // a budget never lengthens a session
  budget.max_captures = 600;  // binds: fast needs 832
  const BudgetFit a = FitToBudget(spec, 1024, budget).value(), b = FitToBudget(spec, 1024, budget).value();
  EXPECT_EQ(a.spec.iterations, b.spec.iterations);
  EXPECT_EQ(a.captures.total(), b.captures.total());
}

TEST(EstimateComputeSeconds, ScalesWithTheWork) {
  const SessionSpec spec;
  const double base = EstimateComputeSeconds(spec, 1024, 640, 480).value();
  EXPECT_GT(base, 0.0);
  SessionSpec twice = spec;
  twice.iterations = 2000;
  EXPECT_NEAR(EstimateComputeSeconds(twice, 1024, 640, 480).value(), 2 * base, 1e-9 * base);
  // The refinement stage computes the same.
  SessionSpec refined = spec;
  refined.refinement_iterations = 1000;
  EXPECT_NEAR(EstimateComputeSeconds(refined, 1024, 640, 480).value(), 2 * base, 1e-9 * base);
  // More features cost more, but not proportionally (the per-pixel term).
  SessionSpec narrow = spec;
  narrow.decoder.neighborhood = 3;  // pK 12 instead of 20
  const double three = EstimateComputeSeconds(narrow, 1024, 640, 480).value();
  EXPECT_LT(three, base);
  EXPECT_GT(three, base * 12.0 / 20.0);
  // Calibration point: 1000 iterations of 15% of 432 training rows = 65 rows x 640.
  EXPECT_NEAR(base, 1000 * 65 * 640 * (6.5e-6 + 4.3e-10 * 1024 * 20), 1e-6);
  SessionSpec half = spec;
  half.minibatch_fraction = 0.075;  // 32 rows
  EXPECT_NEAR(EstimateComputeSeconds(half, 1024, 640, 480).value(), base * 32.0 / 65.0, 1e-9 * base);
  EXPECT_FALSE(EstimateComputeSeconds(spec, 1024, 640, 1).ok());
  EXPECT_FALSE(ComputeEstimateBasis().empty());
}

}  // namespace
}  // namespace sltune::core
