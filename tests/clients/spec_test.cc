// Tuning specs from JSON files and from flags: what parses, and errors that
// name the field.
#include <gtest/gtest.h>

#include <stdlib.h>
#include <unistd.h>

#include "sltune/client/exit_codes.h"
#include "sltune/client/spec.h"

#include "command_error.h"

namespace sltune::client {
namespace {

TEST(SpecJsonTest, ProtoNamesAndCamelCase) {
  const v1::TuningSpec spec = ParseTuningSpecJson(
      R"({"num_patterns": 6, "learningRate": 0.005, "optimizer": "OPTIMIZER_KIND_ADAM", "seed": "7",
          "circular_shifts": false, "penalty": "l1"})",
      "spec.json");
  EXPECT_EQ(spec.num_patterns(), 6);
  EXPECT_DOUBLE_EQ(spec.learning_rate(), 0.005);
  EXPECT_EQ(spec.optimizer(), v1::OPTIMIZER_KIND_ADAM);
  EXPECT_EQ(spec.seed(), 7u);
  ASSERT_TRUE(spec.has_circular_shifts());
  EXPECT_FALSE(spec.circular_shifts());
  EXPECT_EQ(spec.penalty(), "l1");
  EXPECT_FALSE(spec.has_iterations());  // unset stays unset: the daemon's default
}

TEST(SpecJsonTest, ErrorsNameTheFileAndField) {
  const std::string unknown = ErrorOf([] { ParseTuningSpecJson(R"({"learning_rat": 0.01})", "a.json"); }, ExitCode::kInvalid);
  EXPECT_NE(unknown.find("a.json"), std::string::npos) << unknown;
  EXPECT_NE(unknown.find("learning_rat"), std::string::npos) << unknown;
  const std::string type = ErrorOf([] { ParseTuningSpecJson(R"({"iterations": "many"})", "b.json"); }, ExitCode::kInvalid);
  EXPECT_NE(type.find("iterations"), std::string::npos) << type;
  const std::string syntax = ErrorOf([] { ParseTuningSpecJson(R"({"iterations": )", "c.json"); }, ExitCode::kInvalid);
  EXPECT_NE(syntax.find("c.json"), std::string::npos) << syntax;
  const std::string enumeration =
      ErrorOf([] { ParseTuningSpecJson(R"({"optimizer": "SGD"})", "d.json"); }, ExitCode::kInvalid);
  EXPECT_NE(enumeration.find("optimizer"), std::string::npos) << enumeration;
}

TEST(SpecFlagTest, OneFlagPerField) {
  const std::vector<std::string> names = TuningSpecFieldNames();
  // Every field but the message penalty_table (filled by --penalty table:FILE).
  ASSERT_EQ(names.size(), static_cast<std::size_t>(v1::TuningSpec::descriptor()->field_count()) - 1);
  EXPECT_EQ(names.front(), "num_patterns");
  EXPECT_NE(std::find(names.begin(), names.end(), "rmsprop_initial_mean_square"), names.end());
}

// The client reads a table file on its own side and sends it by value.
TEST(SpecFlagTest, PenaltyTableFileIsReadHereAndSentByValue) {
  char path[] = "/tmp/sltune-table-XXXXXX";
  const int fd = ::mkstemp(path);
  ASSERT_GE(fd, 0);
  const std::string text = R"({"offsets": [-1, 0, 1], "values": [0.5, 0, 0.5], "default": 2})";
  ASSERT_EQ(::write(fd, text.data(), text.size()), static_cast<ssize_t>(text.size()));
  ::close(fd);
  v1::TuningSpec spec;
  SetTuningSpecField(&spec, "penalty", std::string("table:") + path);
  EXPECT_EQ(spec.penalty(), "table");
  ASSERT_TRUE(spec.has_penalty_table());
  EXPECT_EQ(spec.penalty_table().offsets_size(), 3);
  EXPECT_EQ(spec.penalty_table().values(0), 0.5);
  EXPECT_EQ(spec.penalty_table().default_(), 2.0);
  ::unlink(path);
  const std::string message =
      ErrorOf([&] { SetTuningSpecField(&spec, "penalty", "table:/no/such/file.json"); }, ExitCode::kLocalIo);
  EXPECT_NE(message.find("/no/such/file.json"), std::string::npos) << message;
}

TEST(SpecFlagTest, SetsEachKind) {
  v1::TuningSpec spec;
  SetTuningSpecField(&spec, "num_patterns", "8");
  SetTuningSpecField(&spec, "learning_rate", "5e-3");
  SetTuningSpecField(&spec, "seed", "18446744073709551615");
  SetTuningSpecField(&spec, "jacobian_hadamard", "true");
  SetTuningSpecField(&spec, "circular_shifts", "off");
  SetTuningSpecField(&spec, "optimizer", "adam");
  SetTuningSpecField(&spec, "decoder", "zncc-nn7");
  EXPECT_EQ(spec.num_patterns(), 8);
  EXPECT_DOUBLE_EQ(spec.learning_rate(), 0.005);
  EXPECT_EQ(spec.seed(), 18446744073709551615ull);
  EXPECT_TRUE(spec.jacobian_hadamard());
  ASSERT_TRUE(spec.has_circular_shifts());
  EXPECT_FALSE(spec.circular_shifts());
  EXPECT_EQ(spec.optimizer(), v1::OPTIMIZER_KIND_ADAM);
  EXPECT_EQ(spec.decoder(), "zncc-nn7");
  v1::TuningSpec full;
  SetTuningSpecField(&full, "optimizer", "OPTIMIZER_KIND_RMSPROP");
  EXPECT_EQ(full.optimizer(), v1::OPTIMIZER_KIND_RMSPROP);
}

TEST(SpecFlagTest, BadValuesNameTheFlag) {
  v1::TuningSpec spec;
  EXPECT_NE(ErrorOf([&] { SetTuningSpecField(&spec, "iterations", "12abc"); }, ExitCode::kUsage).find("--iterations 12abc"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { SetTuningSpecField(&spec, "tau", "hot"); }, ExitCode::kUsage).find("--tau"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { SetTuningSpecField(&spec, "circular_shifts", "maybe"); }, ExitCode::kUsage).find("true or false"),
            std::string::npos);
  const std::string enumeration = ErrorOf([&] { SetTuningSpecField(&spec, "optimizer", "sgd"); }, ExitCode::kUsage);
  EXPECT_NE(enumeration.find("rmsprop, adam"), std::string::npos) << enumeration;
  EXPECT_NE(ErrorOf([&] { SetTuningSpecField(&spec, "seed", "-1"); }, ExitCode::kUsage).find("--seed"), std::string::npos);
  // Out-of-range values parse: the daemon checks ranges and names them.
  SetTuningSpecField(&spec, "iterations", "-5");
  EXPECT_EQ(spec.iterations(), -5);
}

TEST(SpecFlagTest, PresetAndBudgetFlags) {
  v1::TuningSpec spec;
  SetTuningSpecField(&spec, "preset", "fast");
  SetTuningSpecField(&spec, "max_captures", "5000");
  SetTuningSpecField(&spec, "max_rig_minutes", "7.5");
  SetTuningSpecField(&spec, "capture_rate_hz", "30");
  EXPECT_EQ(spec.preset(), "fast");
  EXPECT_EQ(spec.max_captures(), 5000);
  EXPECT_DOUBLE_EQ(spec.max_rig_minutes(), 7.5);
  EXPECT_DOUBLE_EQ(spec.capture_rate_hz(), 30.0);
  EXPECT_NE(ErrorOf([&] { SetTuningSpecField(&spec, "max_captures", "lots"); }, ExitCode::kUsage).find("--max-captures"),
            std::string::npos);
  EXPECT_EQ(SpecFlagNames("max_rig_minutes"), "--max-rig-minutes");
  EXPECT_EQ(SpecFlagNames("capture_rate_hz"), "--capture-rate-hz,--capture-rate");
  const v1::TuningSpec from_file =
      ParseTuningSpecJson(R"({"preset": "accurate", "max_captures": "9000", "captureRateHz": 12})", "p.json");
  EXPECT_EQ(from_file.preset(), "accurate");
  EXPECT_EQ(from_file.max_captures(), 9000);
  EXPECT_DOUBLE_EQ(from_file.capture_rate_hz(), 12.0);
}

TEST(SpecFlagTest, BareBooleansAndWarmStarts) {
  EXPECT_TRUE(IsBoolSpecField("until_converged"));
  EXPECT_TRUE(IsBoolSpecField("circular_shifts"));
  EXPECT_FALSE(IsBoolSpecField("iterations"));
  EXPECT_FALSE(IsBoolSpecField("no_such_field"));
  // SESSION, SESSION:CHECKPOINT, SESSION:ITERATION.
  v1::WarmStart warm = WarmStartFrom("s-20261218-101010-abcd");
  EXPECT_EQ(warm.patterns().session().session_id(), "s-20261218-101010-abcd");
  EXPECT_EQ(warm.patterns().session().checkpoint_id(), "");
  EXPECT_FALSE(warm.has_decoder());  // the daemon takes the session's own
  warm = WarmStartFrom("s-1:c-00000300");
  EXPECT_EQ(warm.patterns().session().checkpoint_id(), "c-00000300");
  warm = WarmStartFrom("s-1:300");
  EXPECT_EQ(warm.patterns().session().checkpoint_id(), "c-00000300");
  for (const char* bad : {":300", "s-1:", ""})
    EXPECT_NE(ErrorOf([&] { WarmStartFrom(bad); }, ExitCode::kUsage).find("--from: expected SESSION[:CHECKPOINT]"),
              std::string::npos)
        << bad;
  EXPECT_NE(ErrorOf([] { WarmStartFrom("s-1:123456789"); }, ExitCode::kUsage).find("more than 8 digits"),
            std::string::npos);
  // An existing file is a pattern file, sent by value.
  char path[] = "/tmp/sltune-warm-XXXXXX";
  const int fd = ::mkstemp(path);
  ASSERT_GE(fd, 0);
  const std::string text = R"({"patterns": [[0,0.1,0.2,0.3,0.4,0.5,0.6,0.7], [1,0.9,0.8,0.7,0.6,0.5,0.4,0.3]]})";
  ASSERT_EQ(::write(fd, text.data(), text.size()), static_cast<ssize_t>(text.size()));
  ::close(fd);
  warm = WarmStartFrom(path);
  ::unlink(path);
  ASSERT_TRUE(warm.patterns().has_patterns());
  EXPECT_EQ(warm.patterns().patterns().num_patterns(), 2);
  EXPECT_EQ(warm.patterns().patterns().values_size(), 16);
}

TEST(CostTest, FormatsTheExpectedCost) {
  v1::CostEstimate cost;
  cost.set_captures(6796);
  cost.set_training_captures(4000);
  cost.set_jacobian_captures(1876);
  cost.set_ground_truth_captures(920);
  cost.set_capture_rate_hz(15);
  cost.set_rig_s(6796 / 15.0);
  cost.set_compute_s(54.3);
  EXPECT_EQ(FormatCostEstimate(cost),
            "expected: 6796 captures (training 4000, Jacobian 1876, ground truth 920), 7.6 rig minutes at 15 Hz, "
            "~0.9 min compute (estimate)");
  cost.set_compute_s(1.0);
  cost.set_budget_note("budget 3000 captures: 436 of 1000 iterations");
  const std::string text = FormatCostEstimate(cost);
  EXPECT_NE(text.find("<0.1 min compute"), std::string::npos) << text;
  EXPECT_NE(text.find("\nbudget: budget 3000 captures: 436 of 1000 iterations"), std::string::npos) << text;
}

TEST(JsonTest, ToJsonUsesProtoNamesAndPrintsDefaults) {
  v1::Session session;
  session.set_id("s-1");
  const std::string text = ToJson(session);
  EXPECT_NE(text.find("\"id\":\"s-1\""), std::string::npos) << text;
  EXPECT_NE(text.find("\"last_checkpoint_iteration\":0"), std::string::npos) << text;
  v1::Session back;
  FromJson(text, "session", &back);
  EXPECT_EQ(back.id(), "s-1");
}

// protobuf's JSON parser recurses per level: the nesting is bounded first (issue 27).
TEST(SpecFile, DeepNestingIsRefusedBeforeProtobufParsesIt) {
  for (const std::size_t levels : {std::size_t(100000), std::size_t(1000000)}) {
    const std::string deep = std::string(levels, '[') + std::string(levels, ']');
    const std::string message =
        ErrorOf([&] { ParseTuningSpecJson(R"({"penalty_table": {"offsets": )" + deep + "}}", "d.json"); },
                ExitCode::kInvalid);
    EXPECT_NE(message.find("d.json: not valid JSON at line 1"), std::string::npos) << message;
    EXPECT_NE(message.find("nested deeper than 64 levels"), std::string::npos) << message;
  }
}

}  // namespace
}  // namespace sltune::client
