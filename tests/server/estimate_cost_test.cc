// EstimateCost, presets and budgets over a real gRPC server and the real
// session manager on a temporary state directory (the virtual board): the
// estimate is the cost model's, CreateSession resolves presets and budgets the
// same way (and keeps it across a daemon restart), a budgeted session stays
// within its budget, bad input is INVALID_ARGUMENT naming the field, and a
// warm start the start would refuse is refused by the estimate with the same words.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <google/protobuf/util/message_differencer.h>

#include "sltune/core/cost.h"
#include "sltune/core/presets.h"
#include "spec_convert.h"
#include "tuner_server.h"
#include "tuner_service_test_util.h"

namespace sltune::server {
namespace {

using ::testing::HasSubstr;
using google::protobuf::util::MessageDifferencer;

class EstimateCostTest : public InProcessDaemonTest {
 protected:
  void SetUp() override { StartDaemon(); }

  grpc::Status Estimate(const v1::TuningSpec& spec, v1::EstimateCostResponse* response,
                        const std::string& rig = "sim:board") {
    v1::EstimateCostRequest request;
    request.set_rig(rig);
    *request.mutable_spec() = spec;
    return Call(*stub_, &v1::Tuner::Stub::EstimateCost, request, response);
  }

};

TEST_F(EstimateCostTest, EstimatesEachPresetWithTheCostModel) {
  for (const core::SessionPreset& preset : core::SessionPresets()) {
    v1::TuningSpec spec;
    spec.set_preset(preset.name);
    v1::EstimateCostResponse response;
    const grpc::Status status = Estimate(spec, &response);
    ASSERT_TRUE(status.ok()) << status.error_message();
    const int n = response.rig().projector_columns();
    ASSERT_GT(n, 0);
    const core::CaptureCount c = core::PredictCaptures(preset.Spec(), n).value();
    EXPECT_EQ(response.cost().captures(), c.total()) << preset.name;
    EXPECT_EQ(response.cost().training_captures(), c.training);
    EXPECT_EQ(response.cost().jacobian_captures(), c.jacobian);
    EXPECT_EQ(response.cost().ground_truth_captures(), c.ground_truth);
    EXPECT_DOUBLE_EQ(response.cost().rig_s(), c.total() / core::kDefaultCaptureRateHz);
    EXPECT_GT(response.cost().compute_s(), 0.0);
    EXPECT_EQ(response.resolved_spec().iterations(), preset.Spec().iterations);
    EXPECT_EQ(response.resolved_spec().refinement_iterations(), preset.Spec().refinement_iterations);
  }
}

TEST_F(EstimateCostTest, BadRequestsAreInvalidArgumentNamingTheField) {
  v1::EstimateCostResponse response;
  v1::TuningSpec spec;
  grpc::Status s = Estimate(spec, &response, "");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), HasSubstr("rig"));
  s = Estimate(spec, &response, "nonsense:rig");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
  spec.set_preset("quick");
  s = Estimate(spec, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), HasSubstr("spec.preset must be one of fast, balanced, accurate, paper"));
  spec.Clear();
  spec.set_max_captures(10);
  s = Estimate(spec, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), HasSubstr("spec.max_captures"));
  EXPECT_THAT(s.error_message(), HasSubstr("minimal schedule"));
  spec.Clear();
  spec.set_capture_rate_hz(-1);
  s = Estimate(spec, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), HasSubstr("spec.capture_rate_hz"));
  // CreateSession refuses the same.
  v1::CreateSessionRequest create;
  create.set_rig("sim:board");
  create.mutable_spec()->set_max_captures(10);
  v1::Session session;
  s = Call(*stub_, &v1::Tuner::Stub::CreateSession, create, &session);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), HasSubstr("spec.max_captures"));
}

TEST_F(EstimateCostTest, AWarmStartIsCheckedAsCreateSessionChecksIt) {
  v1::TuningSpec spec;
  spec.set_num_patterns(6);
  v1::WarmStart warm;
  warm.mutable_patterns()->set_code("mps16");
  warm.mutable_patterns()->set_num_patterns(4);
  auto estimate_with = [&](const v1::WarmStart& w, v1::EstimateCostResponse* response) {
    v1::EstimateCostRequest request;
    request.set_rig("sim:board");
    *request.mutable_spec() = spec;
    *request.mutable_warm_start() = w;
    return Call(*stub_, &v1::Tuner::Stub::EstimateCost, request, response);
  };
  auto create_with = [&](const v1::WarmStart& w) {
    v1::CreateSessionRequest request;
    request.set_rig("sim:board");
    *request.mutable_spec() = spec;
    *request.mutable_warm_start() = w;
    v1::Session session;
    return Call(*stub_, &v1::Tuner::Stub::CreateSession, request, &session);
  };
  v1::EstimateCostResponse response;
  // K = 4 patterns for a K = 6 session.
  grpc::Status estimated = estimate_with(warm, &response);
  grpc::Status created = create_with(warm);
  EXPECT_EQ(estimated.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(estimated.error_message(),
              HasSubstr("warm_start.patterns: they are K = 4 patterns, but spec.num_patterns is 6"));
  EXPECT_EQ(estimated.error_code(), created.error_code());
  EXPECT_EQ(estimated.error_message(), created.error_message());
  // A session that does not exist.
  v1::WarmStart missing;
  missing.mutable_patterns()->mutable_session()->set_session_id("s-00000000-000000-nope");
  estimated = estimate_with(missing, &response);
  created = create_with(missing);
  EXPECT_NE(estimated.error_code(), grpc::StatusCode::OK);
  EXPECT_EQ(estimated.error_code(), created.error_code());
  EXPECT_EQ(estimated.error_message(), created.error_message());
  // A decoder from a session without an id: the request's shape, before any work.
  v1::WarmStart empty_decoder = warm;
  empty_decoder.mutable_decoder()->mutable_session();
  estimated = estimate_with(empty_decoder, &response);
  EXPECT_EQ(estimated.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(estimated.error_message(), HasSubstr("warm_start.decoder"));
  // A warm start that fits costs what the session costs without one.
  spec.set_num_patterns(4);
  ASSERT_TRUE(estimate_with(warm, &response).ok());
  v1::EstimateCostResponse plain;
  ASSERT_TRUE(Estimate(spec, &plain).ok());
  EXPECT_TRUE(MessageDifferencer::Equals(response.cost(), plain.cost()));
}

TEST_F(EstimateCostTest, CreateSessionResolvesLikeTheEstimateAndKeepsItAcrossARestart) {
  v1::TuningSpec spec;
  spec.set_preset("accurate");
  spec.set_max_rig_minutes(2);
  spec.set_capture_rate_hz(20);  // 2400 captures, fewer than accurate's 3236
  spec.set_learning_rate(0.002);
  v1::EstimateCostResponse estimate;
  ASSERT_TRUE(Estimate(spec, &estimate).ok());
  EXPECT_EQ(estimate.cost().budget_captures(), 2400);
  EXPECT_LE(estimate.cost().captures(), 2400);
  EXPECT_LT(estimate.resolved_spec().iterations(), 600);
  EXPECT_DOUBLE_EQ(estimate.resolved_spec().learning_rate(), 0.002);

  v1::CreateSessionRequest create;
  create.set_rig("sim:board");
  *create.mutable_spec() = spec;
  v1::Session session;
  const grpc::Status s = Call(*stub_, &v1::Tuner::Stub::CreateSession, create, &session);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_TRUE(MessageDifferencer::Equals(session.resolved_spec(), estimate.resolved_spec()));
  EXPECT_TRUE(MessageDifferencer::Equals(session.expected_cost(), estimate.cost()));
  EXPECT_EQ(session.spec().preset(), "accurate");  // as given
  EXPECT_EQ(session.total_iterations(),
            estimate.resolved_spec().iterations() + estimate.resolved_spec().refinement_iterations());

  StopDaemon();
  StartDaemon();
  v1::SessionRequest get;
  get.set_session_id(session.id());
  v1::Session reloaded;
  ASSERT_TRUE(Call(*stub_, &v1::Tuner::Stub::GetSession, get, &reloaded).ok());
  EXPECT_TRUE(MessageDifferencer::Equals(reloaded.resolved_spec(), estimate.resolved_spec()));
  EXPECT_TRUE(MessageDifferencer::Equals(reloaded.expected_cost(), estimate.cost()));
}

TEST_F(EstimateCostTest, ABudgetedSessionStaysWithinItsBudget) {
  v1::TuningSpec spec;  // K = 2, ZNCC, one ground truth and one Jacobian: cheap captures
  spec.set_num_patterns(2);
  spec.set_decoder("zncc");
  spec.set_minibatch_fraction(0.05);
  spec.set_eval_interval(0);
  spec.set_iterations(140);
  spec.set_jacobian_interval(1000000);
  spec.set_ground_truth_interval(1000000);
  v1::EstimateCostResponse estimate;
  ASSERT_TRUE(Estimate(spec, &estimate).ok());
  const std::int64_t full = estimate.cost().captures();
  const std::int64_t budget = full - 51;  // 25 iterations of 2 captures too many, and one more
  spec.set_max_captures(budget);
  ASSERT_TRUE(Estimate(spec, &estimate).ok());
  EXPECT_EQ(estimate.resolved_spec().iterations(), 140 - 26);
  EXPECT_EQ(estimate.cost().captures(), full - 52);

  v1::CreateSessionRequest create;
  create.set_rig("sim:board");
  *create.mutable_spec() = spec;
  create.set_start(true);
  create.set_wait_for_rig(true);
  v1::Session session;
  const grpc::Status s = Call(*stub_, &v1::Tuner::Stub::CreateSession, create, &session);
  ASSERT_TRUE(s.ok()) << s.error_message();
  v1::SessionRequest get;
  get.set_session_id(session.id());
  ASSERT_TRUE(testing::Eventually(
      [&] {
        return Call(*stub_, &v1::Tuner::Stub::GetSession, get, &session).ok() &&
               (session.state() == v1::SESSION_STATE_FINISHED || session.state() == v1::SESSION_STATE_FAILED);
      },
      std::chrono::seconds(600)));
  ASSERT_EQ(session.state(), v1::SESSION_STATE_FINISHED) << session.error();
  EXPECT_EQ(session.captures(), estimate.cost().captures());
  EXPECT_LE(session.captures(), budget);
}

}  // namespace
}  // namespace sltune::server
