// The tuning job at the extremes (issue 7, section 3; docs/numerics.md):
// learning rates 1e-6..1, K = 2 and 12, N = 64 and 3840, black, saturated and
// 8/16-bit rigs, a Jacobian with zero columns, and the non-finite guard
// (stop, or roll back with halved learning rates) driven by injected NaN/Inf.
// Never a non-finite value in the patterns, the weights or a checkpoint.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include "sltune/core/tuning.h"
#include "test_world.h"

namespace sltune {
namespace {

using core::ImagingSystem;
using testing::PlaneSystem;
using core::PatternSet;
using core::SessionSpec;
using core::Status;
using core::TuningJob;

SessionSpec SmallSpec(int k = 4) {
  SessionSpec spec;
  spec.num_patterns = k;
  spec.decoder = core::DecoderSpec{core::DecoderKind::kZnccNN, 3};
  spec.optimizer.learning_rate = 0.01;
  spec.iterations = 6;
  spec.ground_truth_interval = 100;
  spec.jacobian_interval = 3;
  spec.shift_interval = 2;
  spec.eval_interval = 0;
  spec.minibatch_fraction = 0.5;
  return spec;
}

bool AllFinite(std::span<const float> v) {
  return std::all_of(v.begin(), v.end(), [](float x) { return std::isfinite(x); });
}

// The invariants after any run: patterns finite and in [0, 1], weights
// finite, and the checkpoint (which Restore refuses if any pattern, weight,
// moment or Jacobian value is non-finite) restores to the same state.
void ExpectSaneState(const TuningJob& job, const SessionSpec& spec, ImagingSystem& system) {
  for (float v : job.patterns().values()) ASSERT_TRUE(v >= 0.0f && v <= 1.0f) << v;
  ASSERT_TRUE(AllFinite(job.decoder().params()));
  const std::string ckpt = job.Checkpoint();
  auto restored = TuningJob::Restore(spec, system, ckpt);
  ASSERT_TRUE(restored.ok()) << restored.status().ToString();
  EXPECT_EQ((*restored)->Checkpoint(), ckpt);
  EXPECT_EQ((*restored)->learning_rate_halvings(), job.learning_rate_halvings());
}

struct Reports {
  std::vector<core::IterationReport> all;
  void Attach(TuningJob& job) {
    job.SetCallback([this](const core::IterationReport& r) { all.push_back(r); });
  }
};

TEST(NumericsTuning, LearningRatesFromOneMillionthToOne) {
  for (auto kind : {core::OptimizerOptions::Kind::kRmsprop, core::OptimizerOptions::Kind::kAdam}) {
    std::vector<float> movement;
    for (double lr : {1e-6, 1e-3, 1.0}) {
      SCOPED_TRACE(std::string(core::OptimizerKindName(kind)) + " lr " + std::to_string(lr));
      PlaneSystem system(48, 8, 64);
      SessionSpec spec = SmallSpec();
      spec.optimizer.kind = kind;
      spec.optimizer.learning_rate = lr;
      auto job = TuningJob::Create(spec, system).value();
      const std::vector<float> start(job->patterns().values().begin(), job->patterns().values().end());
      Reports reports;
      reports.Attach(*job);
      ASSERT_TRUE(job->Run().ok());
      ASSERT_EQ(reports.all.size(), 6u);
      for (const auto& r : reports.all) {
        EXPECT_TRUE(std::isfinite(r.loss));
        EXPECT_GT(r.ground_truth_pixels, 48 * 8 / 2);
      }
      float moved = 0;
      for (std::size_t i = 0; i < start.size(); ++i)
        moved = std::max(moved, std::abs(job->patterns().values()[i] - start[i]));
      // RMSprop starting at mean square 1 steps at most lr sqrt(1/(1-0.9)) per
      // iteration, Adam about lr: at 1e-6 the patterns barely move (band
      // limiting and float rounding add ~1e-7), at 1 they hit the clamp.
      if (lr == 1e-6) {
        EXPECT_LT(moved, 6 * 1e-6 * std::sqrt(10.0) + 2e-6);
      }
      if (lr == 1.0 && kind == core::OptimizerOptions::Kind::kAdam) {
        EXPECT_GT(moved, 0.3f);
      }
      movement.push_back(moved);
      ExpectSaneState(*job, spec, system);
    }
    std::printf("[numerics lr %s] max pattern movement after 6 iterations: lr 1e-6 %.2e, 1e-3 %.2e, 1 %.2e\n",
                core::OptimizerKindName(kind), movement[0], movement[1], movement[2]);
    EXPECT_LT(movement[0], movement[1]);
    EXPECT_LT(movement[1], movement[2]);
  }
}

TEST(NumericsTuning, TwoAndTwelvePatterns) {
  for (int k : {2, 12}) {
    SCOPED_TRACE(k);
    PlaneSystem system(48, 8, 64);
    SessionSpec spec = SmallSpec(k);
    spec.decoder = core::DecoderSpec{core::DecoderKind::kZnccNN, 9};  // widest p too
    spec.tau = 1e4;
    spec.iterations = 4;
    auto job = TuningJob::Create(spec, system).value();
    Reports reports;
    reports.Attach(*job);
    ASSERT_TRUE(job->Run().ok());
    ASSERT_EQ(reports.all.size(), 4u);
    for (const auto& r : reports.all) EXPECT_TRUE(std::isfinite(r.loss));
    ExpectSaneState(*job, spec, system);
  }
}

TEST(NumericsTuning, NarrowAndWideProjectors) {
  for (int n : {64, 3840}) {
    SCOPED_TRACE(n);
    PlaneSystem system(n == 64 ? 48 : 960, 4, n);
    SessionSpec spec = SmallSpec(3);
    spec.decoder = core::DecoderSpec{core::DecoderKind::kZncc, 3};
    spec.iterations = 2;
    spec.minibatch_fraction = 0.3;
    auto job = TuningJob::Create(spec, system).value();
    Reports reports;
    reports.Attach(*job);
    ASSERT_TRUE(job->Run().ok());
    ASSERT_EQ(reports.all.size(), 2u);
    EXPECT_GT(reports.all[0].ground_truth_pixels, 0);
    for (const auto& r : reports.all) EXPECT_TRUE(std::isfinite(r.loss));
    ExpectSaneState(*job, spec, system);
  }
}

// Black and saturated rigs decode no ground truth: no valid pixel, loss 0,
// zero gradients, so the patterns stay where they are; 8- and 16-bit rigs
// train like the exact one.
TEST(NumericsTuning, BlackSaturatedAndQuantisedRigs) {
  for (double level : {0.0, 1.0}) {
    SCOPED_TRACE(level);
    PlaneSystem system(48, 8, 64);
    system.constant = level;
    const SessionSpec spec = SmallSpec();
    auto job = TuningJob::Create(spec, system).value();
    const std::vector<float> start(job->patterns().values().begin(), job->patterns().values().end());
    Reports reports;
    reports.Attach(*job);
    const Status s = job->Run();
    ASSERT_TRUE(s.ok()) << s.ToString();
    for (const auto& r : reports.all) {
      EXPECT_EQ(r.ground_truth_pixels, 0);
      EXPECT_EQ(r.loss, 0.0);
    }
    float moved = 0;
    for (std::size_t i = 0; i < start.size(); ++i)
      moved = std::max(moved, std::abs(job->patterns().values()[i] - start[i]));
    EXPECT_LT(moved, 1e-6f);
    ExpectSaneState(*job, spec, system);
  }
  std::vector<double> losses;
  for (int bits : {0, 16, 8}) {
    SCOPED_TRACE(bits);
    PlaneSystem system(48, 8, 64);
    system.bits = bits;
    const SessionSpec spec = SmallSpec();
    auto job = TuningJob::Create(spec, system).value();
    Reports reports;
    reports.Attach(*job);
    ASSERT_TRUE(job->Run().ok());
    losses.push_back(reports.all.back().loss);
    ExpectSaneState(*job, spec, system);
  }
  std::printf("[numerics rig bits] final loss exact %.5f, 16-bit %.5f, 8-bit %.5f\n", losses[0], losses[1], losses[2]);
  // Quantisation moves the decoded ground truth by up to ~0.01 column, which
  // flips pixels across tol:0's step: the losses differ by a few such pixels.
  EXPECT_NEAR(losses[1], losses[0], 1e-2);
  EXPECT_NEAR(losses[2], losses[0], 0.1);
}

// A Jacobian with zero columns (here: all of them, and then a band of 16)
// leaves only the direct term; the session runs and stays finite.
TEST(NumericsTuning, JacobianWithZeroColumns) {
  for (bool all : {true, false}) {
    SCOPED_TRACE(all);
    PlaneSystem system(48, 8, 64);
    const SessionSpec spec = SmallSpec();
    auto job = TuningJob::Create(spec, system).value();
    job->SetJacobianSource([&](const PatternSet& projected, std::span<const float> corr) {
      auto jac = core::AcquireJacobian(system, projected, corr, spec.jacobian);
      if (!jac.ok()) return jac;
      for (int k = 0; k < jac->num_patterns; ++k)
        for (std::size_t m = 0; m < jac->first.size(); ++m)
          for (int b = 0; b < jac->stride; ++b)
            if (all || (jac->first[m] + b >= 20 && jac->first[m] + b < 36))
              jac->values[(static_cast<std::size_t>(k) * jac->first.size() + m) * jac->stride + b] = 0.0f;
      return jac;
    });
    Reports reports;
    reports.Attach(*job);
    ASSERT_TRUE(job->Run().ok());
    ASSERT_EQ(reports.all.size(), 6u);
    for (const auto& r : reports.all) EXPECT_TRUE(std::isfinite(r.loss));
    ExpectSaneState(*job, spec, system);
  }
}

// The guard, stop mode (the default): a NaN pixel from the rig stops the
// session at that iteration with the reason, before anything is updated.
TEST(NumericsGuard, NanPixelStopsTheSessionWithTheReason) {
  PlaneSystem system(48, 8, 64);
  const SessionSpec spec = SmallSpec();
  auto job = TuningJob::Create(spec, system).value();
  ASSERT_TRUE(job->RunIterations(2).ok());
  const std::string before = job->Checkpoint();
  system.poison_call = system.calls();  // the next capture: iteration 2's training images
  const Status s = job->Run();
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.code(), core::StatusCode::kFailedPrecondition);
  EXPECT_NE(s.message().find("iteration 2"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("non-finite pixel"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("session stops"), std::string::npos) << s.message();
  EXPECT_EQ(job->iteration(), 2);
  // Nothing reached the state: same patterns, weights, optimisers.
  auto restored = TuningJob::Restore(spec, system, before).value();
  EXPECT_TRUE(std::equal(job->patterns().values().begin(), job->patterns().values().end(),
                         restored->patterns().values().begin()));
  EXPECT_TRUE(std::equal(job->decoder().params().begin(), job->decoder().params().end(),
                         restored->decoder().params().begin()));
  ExpectSaneState(*job, spec, system);
}

// Roll-back mode: a transient NaN (or Inf) pixel costs one retry of the
// iteration at half the learning rate; the session completes, says so in the
// iteration's report, and the halving survives a checkpoint.
TEST(NumericsGuard, TransientNonFinitePixelIsRolledBack) {
  for (float poison : {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity()}) {
    SCOPED_TRACE(poison);
    PlaneSystem system(48, 8, 64);
    SessionSpec spec = SmallSpec();
    spec.nonfinite_retries = 2;
    auto job = TuningJob::Create(spec, system).value();
    Reports reports;
    reports.Attach(*job);
    ASSERT_TRUE(job->RunIterations(3).ok());
    system.poison_call = system.calls();
    system.poison = poison;
    ASSERT_TRUE(job->Run().ok());
    ASSERT_EQ(reports.all.size(), 6u);
    EXPECT_EQ(job->learning_rate_halvings(), 1);
    EXPECT_EQ(reports.all[3].rollbacks, 1);
    EXPECT_NE(reports.all[3].warning.find("non-finite pixel"), std::string::npos) << reports.all[3].warning;
    EXPECT_NE(reports.all[3].warning.find("rolled back"), std::string::npos) << reports.all[3].warning;
    EXPECT_DOUBLE_EQ(reports.all[3].learning_rate, 0.5 * reports.all[2].learning_rate);
    for (int i : {4, 5}) EXPECT_EQ(reports.all[i].rollbacks, 0);
    ExpectSaneState(*job, spec, system);
  }
}

// A persistently broken Jacobian (NaN entries) is re-measured on each retry;
// after nonfinite_retries roll-backs the session stops with the reason, the
// state untouched, and the checkpoint holds no non-finite value.
TEST(NumericsGuard, PersistentNanJacobianStopsAfterTheRetryLimit) {
  PlaneSystem system(48, 8, 64);
  SessionSpec spec = SmallSpec();
  spec.nonfinite_retries = 3;
  auto job = TuningJob::Create(spec, system).value();
  int calls = 0;
  job->SetJacobianSource([&](const PatternSet& projected, std::span<const float> corr) {
    auto jac = core::AcquireJacobian(system, projected, corr, spec.jacobian);
    if (jac.ok() && ++calls > 1) jac->values[jac->values.size() / 3] = std::numeric_limits<float>::quiet_NaN();
    return jac;
  });
  ASSERT_TRUE(job->RunIterations(3).ok());  // iteration 0's Jacobian is clean
  const std::vector<float> before(job->patterns().values().begin(), job->patterns().values().end());
  const Status s = job->Run();
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("iteration 3"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("Jacobian"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("after 3 roll-back(s)"), std::string::npos) << s.message();
  EXPECT_EQ(calls, 1 + 4);  // the first try and 3 retries
  EXPECT_EQ(job->learning_rate_halvings(), 3);
  EXPECT_EQ(job->iteration(), 3);
  EXPECT_TRUE(std::equal(before.begin(), before.end(), job->patterns().values().begin()));
  ExpectSaneState(*job, spec, system);
}

// An Inf in the Jacobian (a saturated probe) is refused at acquisition: it
// would otherwise sit in the checkpoint until the next refresh.
TEST(NumericsGuard, InfJacobianIsRefused) {
  PlaneSystem system(48, 8, 64);
  const SessionSpec spec = SmallSpec();
  auto job = TuningJob::Create(spec, system).value();
  job->SetJacobianSource([&](const PatternSet& projected, std::span<const float> corr) {
    auto jac = core::AcquireJacobian(system, projected, corr, spec.jacobian);
    if (jac.ok()) jac->values.back() = -std::numeric_limits<float>::infinity();
    return jac;
  });
  const std::vector<float> before(job->patterns().values().begin(), job->patterns().values().end());
  const Status s = job->Run();
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("iteration 0: the measured Jacobian holds a non-finite value"), std::string::npos)
      << s.message();
  EXPECT_TRUE(std::equal(before.begin(), before.end(), job->patterns().values().begin()));
  ExpectSaneState(*job, spec, system);
}

TEST(NumericsGuard, RetryLimitIsChecked) {
  SessionSpec spec;
  spec.nonfinite_retries = 65;
  const Status s = spec.Check();
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("nonfinite_retries"), std::string::npos);
  spec.nonfinite_retries = -1;
  EXPECT_FALSE(spec.Check().ok());
}

// Range messages use FormatNumber, the convention of status.h (issue 14): not
// std::to_string's "(0.000000, 1000000.000000], got -1.000000".
TEST(SessionSpecCheck, RangeMessagesPrintNumbersInTheirShortestForm) {
  SessionSpec spec;
  spec.tau = -1;
  EXPECT_EQ(spec.Check().message(), "session tau must be in (0, 1e+06], got -1");
  spec = SessionSpec{};
  spec.minibatch_fraction = 1.25;
  EXPECT_EQ(spec.Check().message(), "session minibatch_fraction must be in (0, 1], got 1.25");
  spec = SessionSpec{};
  spec.iterations = -3;
  EXPECT_EQ(spec.Check().message(), "session iterations must be in [0, 1000000], got -3");
}

}  // namespace
}  // namespace sltune
