// The TuningSpec rows (sltune/core/tuning_fields.h) and the checks that read
// them: their text, and core's messages naming the API's fields.
#include "sltune/core/tuning_fields.h"

#include <gtest/gtest.h>

#include <set>
#include <string>

#include "sltune/core/cost.h"
#include "sltune/core/tuning.h"

namespace sltune::core {
namespace {

TEST(TuningFields, NamesAreUniqueAndEachRowFindsItself) {
  std::set<std::string_view> names;
  for (const TuningField& field : kTuningFields) {
    EXPECT_TRUE(names.insert(field.name).second) << field.name << " has two rows";
    EXPECT_EQ(FindTuningField(field.name), &field);
  }
  EXPECT_EQ(FindTuningField("tau_"), nullptr);
  static_assert(TuningFieldNamed("tau").default_value.number == 200.0);
  static_assert(TuningDefault<int>("iterations") == 1000);
}

TEST(TuningFields, RangesAndDefaultsReadAsTheyAreTyped) {
  EXPECT_EQ(TuningFieldNamed("num_patterns").range.Text(), "[2, 32]");
  EXPECT_EQ(TuningFieldNamed("tau").range.Text(), "(0, 1e+06]");
  EXPECT_EQ(TuningFieldNamed("init_high").range.Text(), "[init_low, 1]");
  EXPECT_EQ(TuningFieldNamed("decoder").range.Text(), "p odd in [1, 9]");
  EXPECT_EQ(TuningFieldNamed("seed").range.Text(), "");
  EXPECT_EQ(TuningFieldNamed("learning_rate").DefaultText(), "0.001");
  EXPECT_EQ(TuningFieldNamed("circular_shifts").DefaultText(), "true");
  EXPECT_EQ(TuningFieldNamed("jacobian_hadamard").DefaultText(), "false");
  EXPECT_EQ(TuningFieldNamed("penalty").DefaultText(), "tol:0");
  EXPECT_EQ(TuningFieldNamed("max_captures").DefaultText(), "");
  EXPECT_EQ(TuningFieldNamed("tau").Path(), "spec.tau");
}

TEST(TuningFields, HelpIsTheRowsPartsInOrder) {
  EXPECT_EQ(TuningFieldNamed("tau").HelpText(), "softmax temperature, default 200, (0, 1e+06]");
  EXPECT_EQ(TuningFieldNamed("iterations").HelpText(),
            "training iterations, default 1000, [0, 1000000]");
  EXPECT_EQ(TuningFieldNamed("jacobian_hadamard").HelpText(),
            "multiplexed probes, true/false, default false");
  EXPECT_EQ(TuningFieldNamed("seed").HelpText(), "of the random generator, default 1");
  const TuningField bare{.name = "x", .kind = TuningFieldKind::kInteger};
  EXPECT_EQ(bare.HelpText(), "");
  const TuningField ranged{
      .name = "x", .kind = TuningFieldKind::kReal, .range = Closed(0, 2), .default_value = 0.0};
  EXPECT_EQ(ranged.HelpText(), "default 0, [0, 2]");
}

TEST(TuningFields, CheckTuningFieldUsesTheRowsNameAndRange) {
  EXPECT_TRUE(CheckTuningField(TuningFieldNamed("num_patterns"), 2).ok());
  EXPECT_EQ(CheckTuningField(TuningFieldNamed("num_patterns"), 33).message(),
            "spec.num_patterns must be in [2, 32], got 33");
  EXPECT_EQ(CheckTuningField(TuningFieldNamed("max_captures"), std::int64_t{0}).message(),
            "spec.max_captures must be in [1, 1000000000000000], got 0");
  EXPECT_EQ(CheckTuningField(TuningFieldNamed("init_high"), 0.5, 0.6).message(),
            "spec.init_high must be in [0.6, 1], got 0.5");
  EXPECT_TRUE(CheckTuningField(TuningFieldNamed("init_high"), 0.6, 0.6).ok());
  // A row checked with the wrong kind of value is a bug of the caller, not the user's.
  EXPECT_EQ(CheckTuningField(TuningFieldNamed("tau"), 3).code(), StatusCode::kInternal);
  EXPECT_EQ(CheckTuningField(TuningFieldNamed("iterations"), 3.0).code(), StatusCode::kInternal);
  EXPECT_EQ(CheckTuningField(TuningFieldNamed("init_high"), 0.5).code(), StatusCode::kInternal);
  EXPECT_EQ(CheckTuningField(TuningFieldNamed("tau"), 0.5, 0.1).code(), StatusCode::kInternal);
  EXPECT_EQ(CheckTuningField(TuningFieldNamed("seed"), 1).code(), StatusCode::kInternal);
}

// Core's checks name the API's field, also where core keeps it elsewhere
// (optimizer.decay_every is spec.lr_decay_every).
TEST(TuningFields, SessionSpecCheckNamesTheApiField) {
  SessionSpec spec;
  spec.optimizer.decay_every = 0;
  EXPECT_EQ(spec.Check().message(), "spec.lr_decay_every must be in [1, 2147483647], got 0");
  spec = SessionSpec{};
  spec.jacobian.step = 0.9;
  EXPECT_EQ(spec.Check().message(), "spec.jacobian_step must be in [1e-04, 0.5], got 0.9");
  spec = SessionSpec{};
  spec.convergence.margin = 2;
  EXPECT_EQ(spec.Check().message(), "spec.convergence_margin must be in [0, 1], got 2");
  spec = SessionSpec{};
  spec.init_low = 0.9;
  EXPECT_EQ(spec.Check().message(), "spec.init_high must be in [0.9, 1], got 0.55");
  spec = SessionSpec{};
  spec.until_converged = true;
  spec.eval_interval = 0;
  EXPECT_EQ(spec.Check().message().rfind("spec.until_converged needs held-out evaluations", 0), 0u);
  spec.eval_interval = 300;
  EXPECT_EQ(spec.Check().message(),
            "spec.convergence_window must be >= eval_interval (300) so that it holds an "
            "evaluation, got 200");
  EXPECT_TRUE(SessionSpec{}.Check().ok());
}

TEST(TuningFields, CaptureBudgetCheckNamesTheApiFieldAndUnsetIsNoLimit) {
  CaptureBudget budget;
  EXPECT_TRUE(budget.Check().ok());
  budget.max_captures = 0;  // set: not "no limit"
  EXPECT_EQ(budget.Check().message(), "spec.max_captures must be in [1, 1000000000000000], got 0");
  budget.max_captures.reset();
  budget.max_rig_minutes = -2;
  EXPECT_EQ(budget.Check().message(), "spec.max_rig_minutes must be in (0, 1e+09], got -2");
  budget.max_rig_minutes.reset();
  budget.capture_rate_hz = 0;
  EXPECT_EQ(budget.Check().message(), "spec.capture_rate_hz must be in (0, 1e+05], got 0");
}

}  // namespace
}  // namespace sltune::core
