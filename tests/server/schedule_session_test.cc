// Issue 18 through the session manager: until_converged ends a session early
// with state_reason saying why, and a warm start takes another session's
// patterns and decoder (kept as checkpoint 0), refusing mismatched K, N or
// decoder naming the field.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <string>

#include "sltune/server/session_manager.h"
#include "small_sessions.h"

namespace sltune::server {
namespace {

namespace fs = std::filesystem;

class ScheduleSessionTest : public ::testing::Test {
 protected:
  void SetUp() override {
    DaemonOptions options;
    options.state_dir = root_ / "state";
    options.scene_dirs = test_sessions::TestSceneDirs();
    auto manager = SessionManager::Open(options);
    ASSERT_TRUE(manager.ok()) << manager.status().ToString();
    manager_ = std::move(*manager);
  }
  void TearDown() override { manager_.reset(); }

  v1::Session RunToEnd(v1::CreateSessionRequest request) {
    request.set_start(true);
    auto created = manager_->Create(request);
    EXPECT_TRUE(created.ok()) << created.status().ToString();
    if (!created.ok()) return {};
    return test_sessions::WaitForSession(
        *manager_, created->id(),
        [](const v1::Session& s) {
          return s.state() == v1::SESSION_STATE_FINISHED || s.state() == v1::SESSION_STATE_FAILED;
        },
        "the session's end");
  }

  static v1::CreateSessionRequest Request(int iterations) {
    v1::CreateSessionRequest request;
    request.set_rig(test_sessions::SmallBoardSpec());
    *request.mutable_spec() = test_sessions::TinyManagerSpec(iterations);
    return request;
  }

  sltune::testing::TempDir dir_{"sltune-schedule"};
  const fs::path root_ = dir_.path();
  std::unique_ptr<SessionManager> manager_;
};

TEST_F(ScheduleSessionTest, UntilConvergedFinishesEarlyAndSaysWhy) {
  v1::CreateSessionRequest request = Request(60);
  request.mutable_spec()->set_until_converged(true);
  request.mutable_spec()->set_convergence_window(8);
  request.mutable_spec()->set_convergence_margin(1.0);  // no progress exceeds 100 points
  const v1::Session done = RunToEnd(request);
  ASSERT_EQ(done.state(), v1::SESSION_STATE_FINISHED) << done.DebugString();
  // Evaluations every 4 iterations: the first with a full window behind it is at 8.
  EXPECT_EQ(done.iteration(), 9);
  EXPECT_EQ(done.total_iterations(), 60);
  EXPECT_NE(done.state_reason().find("converged at iteration 8"), std::string::npos)
      << done.state_reason();
  EXPECT_NE(done.state_reason().find("stopped after 9 of 60 iterations (until_converged)"),
            std::string::npos)
      << done.state_reason();
  EXPECT_TRUE(done.resolved_spec().until_converged());
  EXPECT_NE(done.expected_cost().captures_note().find("until_converged"), std::string::npos);

  // A window shorter than the evaluation interval is refused naming both fields.
  request.mutable_spec()->set_convergence_window(2);
  auto refused = manager_->Create(request);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), core::StatusCode::kInvalidArgument);
  EXPECT_EQ(refused.status().message().rfind(
                "spec.convergence_window must be >= eval_interval (4)", 0),
            0u)
      << refused.status().message();
  // Without held-out evaluations there is nothing to converge on.
  request.mutable_spec()->set_convergence_window(8);
  request.mutable_spec()->set_eval_interval(0);
  refused = manager_->Create(request);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().message().rfind("spec.until_converged needs held-out evaluations", 0), 0u)
      << refused.status().message();
  // A window the 60 iterations cannot fill runs, with a warning from its creation on.
  request.mutable_spec()->set_eval_interval(4);
  request.mutable_spec()->set_convergence_window(60);
  request.set_start(false);
  auto warned = manager_->Create(request);
  ASSERT_TRUE(warned.ok()) << warned.status().ToString();
  EXPECT_EQ(warned->warning().rfind("until_converged cannot end this session early: spec.convergence_window (60)", 0),
            0u)
      << warned->warning();
  EXPECT_NE(warned->expected_cost().captures_note().find("warning: until_converged cannot end"), std::string::npos)
      << warned->expected_cost().captures_note();
}

TEST_F(ScheduleSessionTest, AWarmStartTakesThePatternsAndDecoderAndRefusesMismatches) {
  const v1::Session source = RunToEnd(Request(6));
  ASSERT_EQ(source.state(), v1::SESSION_STATE_FINISHED);
  v1::GetResultRequest of_source;
  of_source.set_session_id(source.id());
  const v1::PatternSet source_patterns = manager_->GetPatterns(of_source).value();
  const v1::DecoderWeights source_decoder = manager_->GetDecoder(of_source).value();

  v1::CreateSessionRequest warm = Request(4);
  *warm.mutable_warm_start()->mutable_patterns()->mutable_session() = of_source;
  auto created = manager_->Create(warm);
  ASSERT_TRUE(created.ok()) << created.status().ToString();
  EXPECT_EQ(created->state(), v1::SESSION_STATE_CREATED);
  EXPECT_EQ(created->last_checkpoint_iteration(), 0);
  EXPECT_NE(
      created->state_reason().find("warm start from session " + source.id() + " with its decoder"),
      std::string::npos)
      << created->state_reason();
  // Before it runs, its patterns and weights are the source's (checkpoint c-00000000).
  v1::GetResultRequest of_warm;
  of_warm.set_session_id(created->id());
  const v1::PatternSet initial = manager_->GetPatterns(of_warm).value();
  EXPECT_EQ(initial.checkpoint_id(), "c-00000000");
  ASSERT_EQ(initial.values_size(), source_patterns.values_size());
  EXPECT_TRUE(std::equal(initial.values().begin(), initial.values().end(),
                         source_patterns.values().begin()));
  const v1::DecoderWeights weights = manager_->GetDecoder(of_warm).value();
  ASSERT_EQ(weights.params_size(), source_decoder.params_size());
  EXPECT_TRUE(std::equal(weights.params().begin(), weights.params().end(),
                         source_decoder.params().begin()));
  // And it runs from there.
  ASSERT_TRUE(manager_->Start(created->id()).ok());
  const v1::Session ran = test_sessions::WaitForSession(
      *manager_, created->id(),
      [](const v1::Session& s) { return s.state() == v1::SESSION_STATE_FINISHED; },
      "the warm-started session's end");
  EXPECT_EQ(ran.iteration(), 4);

  // K: the source has 3 patterns.
  v1::CreateSessionRequest bad = warm;
  bad.mutable_spec()->set_num_patterns(4);
  bad.mutable_spec()->set_decoder("zncc-nn3");
  auto refused = manager_->Create(bad);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), core::StatusCode::kInvalidArgument);
  EXPECT_NE(refused.status().message().find(
                "warm_start.patterns: they are K = 3 patterns, but spec.num_patterns is 4"),
            std::string::npos)
      << refused.status().message();
  // The decoder: the source trained zncc-nn3.
  bad = warm;
  bad.mutable_spec()->set_decoder("zncc-nn5");
  refused = manager_->Create(bad);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("'s decoder is zncc-nn3, but spec.decoder is zncc-nn5"),
            std::string::npos)
      << refused.status().message();
  // N: patterns sent by value for another projector.
  bad = Request(4);
  v1::PatternSet& wrong_n = *bad.mutable_warm_start()->mutable_patterns()->mutable_patterns();
  wrong_n.set_num_patterns(3);
  wrong_n.set_num_columns(128);
  wrong_n.mutable_values()->Resize(3 * 128, 0.5f);
  refused = manager_->Create(bad);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find(
                "warm_start.patterns.patterns.num_columns must equal the rig's N = 256"),
            std::string::npos)
      << refused.status().message();
  // A session that does not exist.
  bad = Request(4);
  bad.mutable_warm_start()->mutable_patterns()->mutable_session()->set_session_id(
      "s-20260101-000000-none");
  refused = manager_->Create(bad);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), core::StatusCode::kNotFound) << refused.status().message();
  EXPECT_EQ(refused.status().message().rfind("warm_start.patterns.session: ", 0), 0u)
      << refused.status().message();
  // Nothing was created by the refusals.
  EXPECT_EQ(manager_->List(v1::ListSessionsRequest()).size(), 2u);
}

}  // namespace
}  // namespace sltune::server
