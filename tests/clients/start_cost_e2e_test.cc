// `sltune start` and the expected cost (docs/presets.md), end to end: sltuned
// as a process, the CLI as a process. --dry-run prints the estimate and
// creates nothing; a real start prints it first; presets, budgets and the
// capture rate reach the daemon through the flags; errors keep their exit codes.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "sltune/testing/cli_process.h"
#include "sltune/testing/daemon_process.h"
#include "sltune/testing/end_to_end_test.h"

namespace sltune::client {
namespace {

using json = nlohmann::json;
using testing::CliResult;
using testing::Daemon;
using testing::JsonOut;
using testing::RunSltune;

class StartCostTest : public testing::EndToEndTest {
 protected:
  void SetUp() override {
    EndToEndTest::SetUp();
    if (IsSkipped()) return;
    daemon_ = std::make_unique<Daemon>(dir_.path());
    std::string why;
    ASSERT_TRUE(daemon_->Start(&why)) << why;
  }

  CliResult Cli(std::vector<std::string> args) {
    args.insert(args.begin(), {"--server", daemon_->socket_address()});
    return RunSltune(dir_.path(), args);
  }

  std::unique_ptr<Daemon> daemon_;
};

TEST_F(StartCostTest, DryRunPrintsTheEstimateAndCreatesNothing) {
  const CliResult text = Cli({"start", "--rig", "sim:board", "--preset", "fast", "--dry-run"});
  ASSERT_EQ(text.exit_code, 0) << text.err;
  // fast: 150 iterations of K = 4, Adam at 0.01.
  EXPECT_NE(text.out.find("expected: "), std::string::npos) << text.out;
  EXPECT_NE(text.out.find("captures (training 600, Jacobian "), std::string::npos) << text.out;
  EXPECT_NE(text.out.find(" rig minutes at 15 Hz, "), std::string::npos) << text.out;
  EXPECT_NE(text.out.find("min compute (estimate)"), std::string::npos) << text.out;
  EXPECT_NE(text.out.find("resolved: 150 iterations + 0 refinement, adam at learning rate 0.01, jacobian every 30, "
                          "ground truth every 100"),
            std::string::npos)
      << text.out;

  const CliResult machine = Cli({"--json", "start", "--rig", "sim:board", "--preset", "fast", "--dry-run"});
  ASSERT_EQ(machine.exit_code, 0) << machine.err;
  const json estimate = JsonOut(machine);
  const json& cost = estimate["cost"];
  const long long captures = std::stoll(cost.value("captures", std::string("0")));  // int64 prints as a string
  EXPECT_EQ(captures, std::stoll(cost.value("training_captures", std::string("0"))) +
                          std::stoll(cost.value("jacobian_captures", std::string("0"))) +
                          std::stoll(cost.value("ground_truth_captures", std::string("0"))));
  EXPECT_NE(text.out.find("expected: " + std::to_string(captures) + " captures"), std::string::npos) << text.out;
  EXPECT_EQ(estimate["resolved_spec"].value("iterations", 0), 150);

  const CliResult ls = Cli({"--json", "ls"});
  ASSERT_EQ(ls.exit_code, 0) << ls.err;
  EXPECT_TRUE(JsonOut(ls).value("sessions", json::array()).empty()) << ls.out;
}

TEST_F(StartCostTest, BudgetAndCaptureRateFlagsReachTheDaemon) {
  const CliResult budget =
      Cli({"--json", "start", "--rig", "sim:board", "--max-rig-minutes", "2", "--capture-rate", "30", "--dry-run"});
  ASSERT_EQ(budget.exit_code, 0) << budget.err;
  const json cost = JsonOut(budget)["cost"];
  EXPECT_EQ(cost.value("budget_captures", std::string()), "3600");  // 2 minutes at 30 Hz
  EXPECT_LE(std::stoll(cost.value("captures", std::string("0"))), 3600);
  EXPECT_DOUBLE_EQ(cost.value("capture_rate_hz", 0.0), 30.0);
  EXPECT_FALSE(cost.value("budget_note", std::string()).empty());

  // A real start prints the estimate first, and the session keeps it.
  const CliResult created = Cli({"start", "--rig", "sim:board", "--max-captures", "3000", "--no-start"});
  ASSERT_EQ(created.exit_code, 0) << created.err;
  const auto expected_at = created.out.find("expected: "), session_at = created.out.find("session ");
  ASSERT_NE(expected_at, std::string::npos) << created.out;
  ASSERT_NE(session_at, std::string::npos) << created.out;
  EXPECT_LT(expected_at, session_at) << "the cost comes before the session is created: " << created.out;
  EXPECT_NE(created.out.find("\nbudget: budget 3000 captures: "), std::string::npos) << created.out;
  const CliResult listed = Cli({"--json", "ls"});
  const json sessions = JsonOut(listed).value("sessions", json::array());
  ASSERT_EQ(sessions.size(), 1u) << listed.out;
  EXPECT_LE(std::stoll(sessions[0]["expected_cost"].value("captures", std::string("0"))), 3000);
  const CliResult status = Cli({"status", sessions[0].value("id", std::string())});
  ASSERT_EQ(status.exit_code, 0) << status.err;
  EXPECT_NE(status.out.find(sessions[0]["expected_cost"].value("captures", std::string("-")) + " captures, "),
            std::string::npos)
      << status.out;
  EXPECT_NE(status.out.find("rig minutes at 15 Hz (budget 3000 captures: "), std::string::npos) << status.out;
}

TEST_F(StartCostTest, UntilConvergedAndWarmStartFlagsReachTheDaemon) {
  // A bare --until-converged is true; the estimate says its counts are the most.
  const CliResult converged =
      Cli({"start", "--rig", "sim:board", "--preset", "balanced", "--until-converged", "--jacobian-change", "0.02",
           "--dry-run"});
  ASSERT_EQ(converged.exit_code, 0) << converged.err;
  EXPECT_NE(converged.out.find("resolved: 300 iterations + 0 refinement, adam at learning rate 0.01, jacobian every 30, "
                               "ground truth every 100 (or at 0.02 RMS pattern change), or fewer: until converged"),
            std::string::npos)
      << converged.out;
  EXPECT_NE(converged.out.find("note: adaptive probing: the Jacobian counts are the least"), std::string::npos)
      << converged.out;
  EXPECT_NE(converged.out.find("until_converged: the counts are the most"), std::string::npos) << converged.out;
  // The fast preset's 150 iterations cannot fill the default window of 200: the dry run says so.
  const CliResult cannot_stop =
      Cli({"start", "--rig", "sim:board", "--preset", "fast", "--until-converged", "--dry-run"});
  ASSERT_EQ(cannot_stop.exit_code, 0) << cannot_stop.err;
  EXPECT_NE(cannot_stop.out.find("note: warning: until_converged cannot end this session early: "
                                 "spec.convergence_window (200) needs a held-out evaluation at iteration 200"),
            std::string::npos)
      << cannot_stop.out;
  const CliResult explicit_false = Cli({"--json", "start", "--rig", "sim:board", "--until-converged", "false", "--dry-run"});
  ASSERT_EQ(explicit_false.exit_code, 0) << explicit_false.err;
  EXPECT_FALSE(JsonOut(explicit_false)["resolved_spec"].value("until_converged", true));
  // --from a session that does not exist: NOT_FOUND naming the field, nothing created.
  const CliResult missing = Cli({"start", "--rig", "sim:board", "--from", "s-20260101-000000-none:300", "--no-start"});
  EXPECT_EQ(missing.exit_code, 3) << missing.err;  // NOT_FOUND
  EXPECT_NE(missing.err.find("warm_start.patterns.session: "), std::string::npos) << missing.err;
  EXPECT_TRUE(JsonOut(Cli({"--json", "ls"})).value("sessions", json::array()).empty());
}

TEST_F(StartCostTest, RefusedInputKeepsItsExitCode) {
  const CliResult preset = Cli({"start", "--rig", "sim:board", "--preset", "quick", "--dry-run"});
  EXPECT_EQ(preset.exit_code, 4) << preset.err;  // INVALID_ARGUMENT
  EXPECT_NE(preset.err.find("spec.preset must be one of fast, balanced, accurate, paper"), std::string::npos) << preset.err;
  const CliResult small = Cli({"start", "--rig", "sim:board", "--max-captures", "10"});
  EXPECT_EQ(small.exit_code, 4) << small.err;
  EXPECT_NE(small.err.find("minimal schedule"), std::string::npos) << small.err;
  const CliResult ls = Cli({"--json", "ls"});
  EXPECT_TRUE(JsonOut(ls).value("sessions", json::array()).empty()) << ls.out;
  const CliResult with_id = Cli({"start", "s-20261213-000000-abcd", "--dry-run"});
  EXPECT_EQ(with_id.exit_code, 1) << with_id.err;  // usage
}

}  // namespace
}  // namespace sltune::client
