// The Tuner service over a real gRPC server on a temporary unix socket.
//
// Part 1 runs on FakeSessionManager (tuner_service_test_util.h): what the
// service itself owes: argument checks naming the field, status mapping, work
// off the callback threads, exceptions contained. WatchSession's stream
// mechanics are watch_stream_test.cc's.
// Part 2 runs on the real SessionManager with a temporary state directory and
// tiny sessions on the virtual board: every RPC end to end, NOT_FOUND and
// FAILED_PRECONDITION, watch history then live events, cancellation while the
// job runs, health checking and reflection.
#include "tuner_service.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <thread>

#include "sltune/devices/backends.h"
#include "tuner_server.h"
#include "tuner_service_test_util.h"

namespace sltune::server {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

// ---- helpers ---------------------------------------------------------------------

v1::SessionRequest Id(const std::string& id) {
  v1::SessionRequest request;
  request.set_session_id(id);
  return request;
}

#define EXPECT_STATUS(status, code, text)                                         \
  do {                                                                            \
    const grpc::Status expect_status_ = (status);                                 \
    EXPECT_EQ(expect_status_.error_code(), grpc::StatusCode::code)                \
        << expect_status_.error_code() << ": " << expect_status_.error_message(); \
    EXPECT_THAT(expect_status_.error_message(), HasSubstr(text));                 \
  } while (0)

// ---- part 1: the service on a fake manager ----------------------------------------------

using FakeServiceTest = FakeManagerServiceTest;

TEST(ToGrpcStatus, MapsEveryCodeAndKeepsTheMessage) {
  EXPECT_TRUE(ToGrpcStatus(core::Status::Ok()).ok());
  const std::pair<core::Status, grpc::StatusCode> cases[] = {
      {core::InvalidArgument("a"), grpc::StatusCode::INVALID_ARGUMENT},
      {core::OutOfRange("b"), grpc::StatusCode::OUT_OF_RANGE},
      {core::FailedPrecondition("c"), grpc::StatusCode::FAILED_PRECONDITION},
      {core::NotFound("d"), grpc::StatusCode::NOT_FOUND},
      {core::Internal("e"), grpc::StatusCode::INTERNAL},
      {core::ResourceExhausted("f"), grpc::StatusCode::RESOURCE_EXHAUSTED},
  };
  for (const auto& [status, code] : cases) {
    EXPECT_EQ(ToGrpcStatus(status).error_code(), code);
    EXPECT_EQ(ToGrpcStatus(status).error_message(), status.message());
  }
  // Issue 15: a huge message (a client's echoed input) is cut, at a character boundary.
  std::string huge;
  for (int i = 0; i < 100000; ++i) huge += "\xc3\xa9";
  const grpc::Status cut = ToGrpcStatus(core::InvalidArgument(huge));
  EXPECT_LE(cut.error_message().size(), kMaxStatusMessageBytes);
  EXPECT_NE(cut.error_message().find("(message cut at"), std::string::npos);
  const std::string kept = cut.error_message().substr(0, cut.error_message().find("..."));
  EXPECT_EQ(kept.size() % 2, 0u) << "cut inside a character";
}

TEST_F(FakeServiceTest, SessionIdIsRequiredAndWellFormedForEveryRpcThatTakesOne) {
  v1::Session session;
  v1::DeleteSessionResponse deleted;
  v1::ListCheckpointsResponse checkpoints;
  v1::PatternSet patterns;
  v1::DecoderWeights decoder;
  for (const std::string& bad : std::vector<std::string>{"", "../../etc", ".hidden", "a b", std::string(129, 'a')}) {
    const std::string expected = bad.empty() ? "session_id: required" : "session_id: must be an id";
    EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::GetSession, Id(bad), &session), INVALID_ARGUMENT, expected);
    EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::StartSession, Id(bad), &session), INVALID_ARGUMENT, expected);
    EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::PauseSession, Id(bad), &session), INVALID_ARGUMENT, expected);
    EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::ResumeSession, Id(bad), &session), INVALID_ARGUMENT, expected);
    EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::StopSession, Id(bad), &session), INVALID_ARGUMENT, expected);
    EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::DeleteSession, Id(bad), &deleted), INVALID_ARGUMENT, expected);
    EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::ListCheckpoints, Id(bad), &checkpoints), INVALID_ARGUMENT, expected);
    v1::GetResultRequest result;
    result.set_session_id(bad);
    EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::GetPatterns, result, &patterns), INVALID_ARGUMENT, expected);
    EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::GetDecoder, result, &decoder), INVALID_ARGUMENT, expected);
  }
  v1::GetResultRequest result;
  result.set_session_id("s-1");
  result.set_checkpoint_id("../c-00000001");
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::GetPatterns, result, &patterns), INVALID_ARGUMENT, "checkpoint_id:");
  EXPECT_EQ(manager_.Calls(), 0);  // refused before the manager
}

// The request's shape only: its values (checkpoint_interval, the spec) are the
// manager's to check, once (session_manager_test: BadArgumentsNameTheField...).
TEST_F(FakeServiceTest, CreateSessionChecksNameAndRig) {
  v1::CreateSessionRequest request;
  v1::Session session;
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::CreateSession, request, &session), INVALID_ARGUMENT, "rig: required");
  request.set_rig("sim:board");
  request.set_name(std::string(129, 'n'));
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::CreateSession, request, &session), INVALID_ARGUMENT,
                "name: at most 128 characters, got 129");
  // Characters, not bytes: 128 two-byte characters are fine.
  std::string accented;
  for (int i = 0; i < 128; ++i) accented += "\xc3\xa9";
  request.set_name(accented);
  request.set_rig(std::string(5000, 'r'));
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::CreateSession, request, &session), INVALID_ARGUMENT,
                "rig: at most 4096 bytes, got 5000");
  request.set_rig("sim:board");
  // Sizes first (issue 15): a 1 MB penalty gets a short message, not a 2 MB echo.
  request.mutable_spec()->set_penalty(std::string(1 << 20, 'q'));
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::CreateSession, request, &session), INVALID_ARGUMENT,
                "spec.penalty: at most 4096 bytes, got 1048576");
  request.mutable_spec()->clear_penalty();
  for (int i = 0; i < 20000; ++i) request.mutable_spec()->mutable_penalty_table()->add_offsets(i);
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::CreateSession, request, &session), INVALID_ARGUMENT,
                "spec.penalty_table: at most 16385 entries, got 20000");
  request.mutable_spec()->clear_penalty_table();
  EXPECT_EQ(manager_.Calls(), 0);
  EXPECT_TRUE(Call(*stub_, &v1::Tuner::Stub::CreateSession, request, &session).ok());
}

TEST_F(FakeServiceTest, OtherRequestFieldsAreCheckedByName) {
  v1::RigInfo rig;
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::GetRig, v1::GetRigRequest(), &rig), INVALID_ARGUMENT, "spec: required");

  v1::ListSessionsRequest list;
  list.add_states(v1::SESSION_STATE_RUNNING);
  list.add_states(static_cast<v1::SessionState>(99));
  v1::ListSessionsResponse sessions;
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::ListSessions, list, &sessions), INVALID_ARGUMENT,
                "states[1]: must be a SessionState in [1, 8]");
  list.set_states(1, v1::SESSION_STATE_UNSPECIFIED);
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::ListSessions, list, &sessions), INVALID_ARGUMENT, "states[1]");

  v1::EvaluateRequest evaluate;
  v1::EvaluateResponse evaluated;
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::Evaluate, evaluate, &evaluated), INVALID_ARGUMENT, "rig: required");
  evaluate.set_rig("sim:board");
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::Evaluate, evaluate, &evaluated), INVALID_ARGUMENT,
                "patterns: required: one of patterns, session or code");
  evaluate.mutable_patterns()->mutable_session()->set_checkpoint_id("c-1");
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::Evaluate, evaluate, &evaluated), INVALID_ARGUMENT,
                "patterns.session.session_id: required");
  evaluate.mutable_patterns()->set_code("mps16");
  evaluate.mutable_decoder()->set_spec("zncc");
  evaluate.mutable_decoder()->set_tune_iterations(100001);
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::Evaluate, evaluate, &evaluated), INVALID_ARGUMENT,
                "decoder.tune_iterations must be in [0, 100000], got 100001");

  v1::DecodeRequest decode;
  v1::DecodeResponse decoded;
  decode.mutable_patterns()->set_code("mps16");
  decode.mutable_decoder()->set_spec("zncc");
  decode.mutable_decoder()->set_tune_iterations(5);
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::Decode, decode, &decoded), INVALID_ARGUMENT,
                "decoder.tune_iterations must be 0 for Decode");
  decode.mutable_decoder()->set_tune_iterations(0);
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::Decode, decode, &decoded), INVALID_ARGUMENT, "images: required");

  EXPECT_EQ(manager_.Calls(), 0);
}

TEST_F(FakeServiceTest, WatchSessionArgumentsAreChecked) {
  auto watch_status = [&](const v1::WatchSessionRequest& request) {
    grpc::ClientContext context;
    auto reader = stub_->WatchSession(&context, request);
    v1::SessionEvent event;
    while (reader->Read(&event)) {
    }
    return reader->Finish();
  };
  v1::WatchSessionRequest request;
  EXPECT_STATUS(watch_status(request), INVALID_ARGUMENT, "session_id: required");
  request.set_session_id("s-1");
  request.set_from_iteration(-2);
  EXPECT_STATUS(watch_status(request), INVALID_ARGUMENT, "from_iteration: must be -1");
  request.set_from_iteration(0);
  request.set_max_queue(-1);
  EXPECT_STATUS(watch_status(request), INVALID_ARGUMENT, "max_queue: must be in [1, 65536], got -1");
  request.set_max_queue(65537);
  EXPECT_STATUS(watch_status(request), INVALID_ARGUMENT, "max_queue: must be in [1, 65536], got 65537");
  request.set_max_queue(0);
  for (const double rate : {-1.0, 0.05, 1000.5, std::numeric_limits<double>::quiet_NaN(),
                            std::numeric_limits<double>::infinity()}) {
    request.set_max_iteration_rate_hz(rate);
    EXPECT_STATUS(watch_status(request), INVALID_ARGUMENT,
                  "max_iteration_rate_hz: must be 0 (every iteration) or in [0.1, 1000] Hz (unset: 10), got " +
                      core::FormatNumber(rate));
  }
  EXPECT_EQ(manager_.Calls(), 0);
  request.set_max_iteration_rate_hz(0);  // every iteration: allowed
  EXPECT_STATUS(watch_status(request), NOT_FOUND, "s-1");  // the manager's answer
  EXPECT_EQ(manager_.last_watch_request().max_queue(), 256);  // 0 = the documented default
  EXPECT_TRUE(testing::Eventually([&] { return server_->service().open_watch_streams() == 0; }));
}

TEST_F(FakeServiceTest, ManagerErrorsKeepTheirCodes) {
  v1::Session session;
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::GetSession, Id("s-nope"), &session), NOT_FOUND, "s-nope");
  const std::string id = CreateFakeSession();
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::PauseSession, Id(id), &session), FAILED_PRECONDITION, "wrong state");
  EXPECT_TRUE(Call(*stub_, &v1::Tuner::Stub::StartSession, Id(id), &session).ok());
  EXPECT_EQ(session.state(), v1::SESSION_STATE_RUNNING);
}

TEST_F(FakeServiceTest, BlockingCallsRunOnWorkerThreadsAndDoNotStallOthers) {
  const std::string id = CreateFakeSession();
  v1::Session session;
  ASSERT_TRUE(Call(*stub_, &v1::Tuner::Stub::StartSession, Id(id), &session).ok());

  manager_.HoldEvaluate(true);
  std::thread evaluation([&] {
    v1::EvaluateRequest request;
    request.set_rig("sim:board");
    request.mutable_patterns()->set_code("mps16");
    request.mutable_decoder()->set_spec("zncc");
    v1::EvaluateResponse response;
    EXPECT_TRUE(Call(*stub_, &v1::Tuner::Stub::Evaluate, request, &response).ok());
    EXPECT_EQ(response.truth(), "simulator");
  });
  ASSERT_TRUE(manager_.WaitUntilEvaluating());
  // While an evaluation is busy: reads, state changes and streams still answer.
  EXPECT_TRUE(Call(*stub_, &v1::Tuner::Stub::GetSession, Id(id), &session).ok());
  EXPECT_TRUE(Call(*stub_, &v1::Tuner::Stub::StopSession, Id(id), &session).ok());
  v1::VersionInfo version;
  EXPECT_TRUE(Call(*stub_, &v1::Tuner::Stub::GetVersion, v1::GetVersionRequest(), &version).ok());
  manager_.HoldEvaluate(false);
  evaluation.join();

  EXPECT_THAT(manager_.ThreadOf("Evaluate"), StartsWith("rpc-compute"));
  EXPECT_THAT(manager_.ThreadOf("Stop"), StartsWith("rpc-io"));
  EXPECT_THAT(manager_.ThreadOf("Create"), StartsWith("rpc-io"));
  EXPECT_THAT(manager_.ThreadOf("Get"), ::testing::Not(StartsWith("rpc-")));  // inline: cheap
}

TEST_F(FakeServiceTest, AnExceptionFailsTheCallNotTheDaemon) {
  manager_.throw_in_list_rigs = true;
  v1::ListRigsResponse rigs;
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::ListRigs, v1::ListRigsRequest(), &rigs), INTERNAL, "boom");
  manager_.throw_in_list_rigs = false;
  EXPECT_TRUE(Call(*stub_, &v1::Tuner::Stub::ListRigs, v1::ListRigsRequest(), &rigs).ok());
  EXPECT_EQ(rigs.rigs_size(), 1);
}

// ---- part 2: the real engine ---------------------------------------------------------

// Small enough that a session takes seconds: K = 2, ZNCC, a handful of iterations.
v1::TuningSpec TinySpec(int iterations) {
  v1::TuningSpec spec;
  spec.set_num_patterns(2);
  spec.set_decoder("zncc");
  spec.set_iterations(iterations);
  spec.set_minibatch_fraction(0.05);
  spec.set_jacobian_interval(1000000);
  spec.set_ground_truth_interval(1000000);
  spec.set_eval_interval(0);
  return spec;
}

class EngineTest : public InProcessDaemonTest {
 protected:
  void SetUp() override { StartDaemon(); }

  v1::Session Create(int iterations, bool start, const std::string& rig = "sim:board") {
    v1::CreateSessionRequest request;
    request.set_name("test session");
    request.set_rig(rig);
    *request.mutable_spec() = TinySpec(iterations);
    request.set_start(start);
    request.set_wait_for_rig(true);
    request.set_checkpoint_interval(2);
    v1::Session session;
    const grpc::Status status = Call(*stub_, &v1::Tuner::Stub::CreateSession, request, &session);
    EXPECT_TRUE(status.ok()) << status.error_message();
    return session;
  }

  v1::Session Get(const std::string& id) {
    v1::Session session;
    EXPECT_TRUE(Call(*stub_, &v1::Tuner::Stub::GetSession, Id(id), &session).ok());
    return session;
  }

  bool WaitFor(const std::string& id, const std::function<bool(const v1::Session&)>& condition) {
    return testing::Eventually([&] { return condition(Get(id)); }, std::chrono::seconds(600));
  }

  // Reads a whole watch stream.
  std::vector<v1::SessionEvent> WatchAll(const std::string& id, int from_iteration, grpc::Status* status) {
    grpc::ClientContext context;
    v1::WatchSessionRequest request;
    request.set_session_id(id);
    request.set_from_iteration(from_iteration);
    request.set_max_queue(65536);
    request.set_max_iteration_rate_hz(0);  // every iteration
    auto reader = stub_->WatchSession(&context, request);
    std::vector<v1::SessionEvent> events;
    v1::SessionEvent event;
    while (reader->Read(&event)) events.push_back(event);
    *status = reader->Finish();
    return events;
  }

};

TEST_F(EngineTest, VersionRigsHealthAndReflection) {
  v1::VersionInfo version;
  ASSERT_TRUE(Call(*stub_, &v1::Tuner::Stub::GetVersion, v1::GetVersionRequest(), &version).ok());
  EXPECT_EQ(version.api(), "sltune.v1");
  EXPECT_FALSE(version.version().empty());

  v1::ListRigsResponse rigs;
  ASSERT_TRUE(Call(*stub_, &v1::Tuner::Stub::ListRigs, v1::ListRigsRequest(), &rigs).ok());
  bool has_board = false;
  for (const auto& rig : rigs.rigs()) has_board = has_board || rig.spec() == "sim:board";
  EXPECT_TRUE(has_board);
  EXPECT_EQ(rigs.cameras_size(), 0);  // discovery only when asked
  EXPECT_EQ(rigs.discovery_notes_size(), 0);
  // Asked: the rigs still, and whatever the host has, with a note for each backend that could not look.
  v1::ListRigsRequest discover;
  discover.set_discover_cameras(true);
  v1::ListRigsResponse found;
  ASSERT_TRUE(Call(*stub_, &v1::Tuner::Stub::ListRigs, discover, &found).ok());
  EXPECT_EQ(found.rigs_size(), rigs.rigs_size());
  for (const v1::DiscoveredCamera& camera : found.cameras()) {
    EXPECT_TRUE(camera.kind() == "genicam" || camera.kind() == "v4l2" || camera.kind() == "libcamera") << camera.kind();
    EXPECT_FALSE(camera.id().empty());
  }
  if (!devices::kWithGenicam) {
    bool named = false;
    for (const std::string& note : found.discovery_notes()) named = named || note.find("SLTUNE_WITH_GENICAM") != std::string::npos;
    EXPECT_TRUE(named);
  }

  v1::GetRigRequest get_rig;
  get_rig.set_spec("sim:board");
  v1::RigInfo rig;
  ASSERT_TRUE(Call(*stub_, &v1::Tuner::Stub::GetRig, get_rig, &rig).ok());
  EXPECT_TRUE(rig.is_virtual());
  EXPECT_GT(rig.projector_columns(), 0);
  EXPECT_GT(rig.camera_width(), 0);
  get_rig.set_spec("nonsense:rig");
  const grpc::Status unknown = Call(*stub_, &v1::Tuner::Stub::GetRig, get_rig, &rig);
  EXPECT_TRUE(unknown.error_code() == grpc::StatusCode::NOT_FOUND ||
              unknown.error_code() == grpc::StatusCode::INVALID_ARGUMENT)
      << unknown.error_code() << " " << unknown.error_message();

  EXPECT_EQ(testing::HealthStatus(channel_, ""), 1);  // SERVING
  EXPECT_EQ(testing::HealthStatus(channel_, "sltune.v1.Tuner"), 1);
  EXPECT_EQ(testing::HealthStatus(channel_, "no.such.Service"), -1);  // NOT_FOUND
  const auto services = testing::ReflectionServices(channel_);
  EXPECT_THAT(services, ::testing::Contains("sltune.v1.Tuner"));
  EXPECT_THAT(services, ::testing::Contains("grpc.health.v1.Health"));
}

TEST_F(EngineTest, SessionRunsToTheEndAndItsResultsCanBeFetched) {
  const v1::Session created = Create(6, /*start=*/false);
  ASSERT_FALSE(created.id().empty());
  EXPECT_EQ(created.state(), v1::SESSION_STATE_CREATED);
  EXPECT_EQ(created.name(), "test session");
  EXPECT_EQ(created.resolved_spec().num_patterns(), 2);

  v1::ListSessionsRequest only_created;
  only_created.add_states(v1::SESSION_STATE_CREATED);
  v1::ListSessionsResponse listed;
  ASSERT_TRUE(Call(*stub_, &v1::Tuner::Stub::ListSessions, only_created, &listed).ok());
  ASSERT_EQ(listed.sessions_size(), 1);
  EXPECT_EQ(listed.sessions(0).id(), created.id());
  v1::ListSessionsRequest only_running;
  only_running.add_states(v1::SESSION_STATE_RUNNING);
  ASSERT_TRUE(Call(*stub_, &v1::Tuner::Stub::ListSessions, only_running, &listed).ok());
  EXPECT_EQ(listed.sessions_size(), 0);

  // FAILED_PRECONDITION for the wrong state.
  v1::Session session;
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::PauseSession, Id(created.id()), &session), FAILED_PRECONDITION, "");
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::ResumeSession, Id(created.id()), &session), FAILED_PRECONDITION, "");

  ASSERT_TRUE(Call(*stub_, &v1::Tuner::Stub::StartSession, Id(created.id()), &session).ok());
  EXPECT_TRUE(session.state() == v1::SESSION_STATE_QUEUED || session.state() == v1::SESSION_STATE_RUNNING ||
              session.state() == v1::SESSION_STATE_FINISHED)
      << session.state();

  // From iteration 0: the whole history, then live events, until FINISHED.
  grpc::Status watch_status;
  const auto events = WatchAll(created.id(), 0, &watch_status);
  EXPECT_TRUE(watch_status.ok()) << watch_status.error_message();
  ASSERT_FALSE(events.empty());
  std::vector<int> iterations;
  std::int64_t last_sequence = 0;
  for (const auto& event : events) {
    EXPECT_GT(event.sequence(), last_sequence);
    last_sequence = event.sequence();
    if (event.has_iteration()) iterations.push_back(event.iteration().iteration());
  }
  EXPECT_EQ(iterations, (std::vector<int>{0, 1, 2, 3, 4, 5}));
  ASSERT_TRUE(events.back().has_state());
  EXPECT_EQ(events.back().state().state(), v1::SESSION_STATE_FINISHED);

  session = Get(created.id());
  EXPECT_EQ(session.state(), v1::SESSION_STATE_FINISHED);
  EXPECT_EQ(session.iteration(), 6);
  EXPECT_EQ(session.total_iterations(), 6);
  EXPECT_GT(session.captures(), 0);

  v1::GetResultRequest current;
  current.set_session_id(created.id());
  v1::PatternSet patterns;
  ASSERT_TRUE(Call(*stub_, &v1::Tuner::Stub::GetPatterns, current, &patterns).ok());
  EXPECT_EQ(patterns.num_patterns(), 2);
  EXPECT_EQ(patterns.values_size(), patterns.num_patterns() * patterns.num_columns());
  EXPECT_EQ(patterns.session_id(), created.id());
  v1::DecoderWeights decoder;
  ASSERT_TRUE(Call(*stub_, &v1::Tuner::Stub::GetDecoder, current, &decoder).ok());
  EXPECT_THAT(decoder.kind(), StartsWith("zncc"));

  v1::ListCheckpointsResponse checkpoints;
  ASSERT_TRUE(Call(*stub_, &v1::Tuner::Stub::ListCheckpoints, Id(created.id()), &checkpoints).ok());
  ASSERT_GT(checkpoints.checkpoints_size(), 0);
  const v1::CheckpointInfo& first = checkpoints.checkpoints(0);
  EXPECT_THAT(first.checkpoint_id(), StartsWith("c-"));
  EXPECT_THAT(first.checksum(), StartsWith("sha256:"));
  v1::GetResultRequest from_checkpoint = current;
  from_checkpoint.set_checkpoint_id(first.checkpoint_id());
  v1::PatternSet checkpointed;
  ASSERT_TRUE(Call(*stub_, &v1::Tuner::Stub::GetPatterns, from_checkpoint, &checkpointed).ok());
  EXPECT_EQ(checkpointed.checkpoint_id(), first.checkpoint_id());
  EXPECT_EQ(checkpointed.iteration(), first.iteration());
  from_checkpoint.set_checkpoint_id("c-99999999");
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::GetPatterns, from_checkpoint, &checkpointed), NOT_FOUND, "");

  // A finished session cannot be paused or resumed; it can be deleted.
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::PauseSession, Id(created.id()), &session), FAILED_PRECONDITION, "");
  v1::DeleteSessionResponse deleted;
  ASSERT_TRUE(Call(*stub_, &v1::Tuner::Stub::DeleteSession, Id(created.id()), &deleted).ok());
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::GetSession, Id(created.id()), &session), NOT_FOUND, created.id());
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::DeleteSession, Id(created.id()), &deleted), NOT_FOUND, "");
}

TEST_F(EngineTest, UnknownSessionsAreNotFoundEverywhere) {
  const std::string id = "s-20260101-000000-none";
  v1::Session session;
  v1::DeleteSessionResponse deleted;
  v1::ListCheckpointsResponse checkpoints;
  v1::PatternSet patterns;
  v1::DecoderWeights decoder;
  v1::GetResultRequest result;
  result.set_session_id(id);
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::GetSession, Id(id), &session), NOT_FOUND, id);
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::StartSession, Id(id), &session), NOT_FOUND, id);
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::PauseSession, Id(id), &session), NOT_FOUND, id);
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::ResumeSession, Id(id), &session), NOT_FOUND, id);
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::StopSession, Id(id), &session), NOT_FOUND, id);
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::DeleteSession, Id(id), &deleted), NOT_FOUND, id);
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::ListCheckpoints, Id(id), &checkpoints), NOT_FOUND, id);
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::GetPatterns, result, &patterns), NOT_FOUND, id);
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::GetDecoder, result, &decoder), NOT_FOUND, id);
  grpc::Status watch_status;
  WatchAll(id, -1, &watch_status);
  EXPECT_STATUS(watch_status, NOT_FOUND, id);
}

TEST_F(EngineTest, BadSpecIsRefusedNamingTheField) {
  v1::CreateSessionRequest request;
  request.set_rig("sim:board");
  *request.mutable_spec() = TinySpec(5);
  request.mutable_spec()->set_learning_rate(2);
  v1::Session session;
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::CreateSession, request, &session), INVALID_ARGUMENT,
                "spec.learning_rate");
  request.mutable_spec()->clear_learning_rate();
  request.set_rig("nonsense:rig");
  const grpc::Status bad_rig = Call(*stub_, &v1::Tuner::Stub::CreateSession, request, &session);
  EXPECT_EQ(bad_rig.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << bad_rig.error_message();
}

TEST_F(EngineTest, PauseResumeStopAndDeleteWhileRunning) {
  const v1::Session created = Create(1000000, /*start=*/true);
  ASSERT_TRUE(WaitFor(created.id(), [](const v1::Session& s) {
    return s.state() == v1::SESSION_STATE_RUNNING && s.iteration() >= 1;
  }));
  v1::Session session;
  v1::DeleteSessionResponse deleted;
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::DeleteSession, Id(created.id()), &deleted), FAILED_PRECONDITION, "");
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::StartSession, Id(created.id()), &session), FAILED_PRECONDITION, "");

  ASSERT_TRUE(Call(*stub_, &v1::Tuner::Stub::PauseSession, Id(created.id()), &session).ok());
  ASSERT_TRUE(WaitFor(created.id(), [](const v1::Session& s) { return s.state() == v1::SESSION_STATE_PAUSED; }));
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::PauseSession, Id(created.id()), &session), FAILED_PRECONDITION, "");
  ASSERT_TRUE(Call(*stub_, &v1::Tuner::Stub::ResumeSession, Id(created.id()), &session).ok());
  EXPECT_EQ(session.state(), v1::SESSION_STATE_RUNNING);
  const int resumed_at = Get(created.id()).iteration();
  ASSERT_TRUE(WaitFor(created.id(), [&](const v1::Session& s) { return s.iteration() > resumed_at; }));

  ASSERT_TRUE(Call(*stub_, &v1::Tuner::Stub::StopSession, Id(created.id()), &session).ok());
  EXPECT_EQ(session.state(), v1::SESSION_STATE_STOPPED);  // returns once the job has stopped
  EXPECT_GE(session.last_checkpoint_iteration(), 0);      // stopping writes a checkpoint
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::StopSession, Id(created.id()), &session), FAILED_PRECONDITION, "");
  ASSERT_TRUE(Call(*stub_, &v1::Tuner::Stub::DeleteSession, Id(created.id()), &deleted).ok());
}

TEST_F(EngineTest, LateWatcherGetsHistoryThenLiveEvents) {
  const v1::Session created = Create(1000000, /*start=*/true);
  ASSERT_TRUE(WaitFor(created.id(), [](const v1::Session& s) { return s.iteration() >= 4; }));

  grpc::ClientContext context;
  v1::WatchSessionRequest request;
  request.set_session_id(created.id());
  request.set_from_iteration(2);
  request.set_max_queue(65536);
  request.set_max_iteration_rate_hz(0);  // every iteration
  auto reader = stub_->WatchSession(&context, request);
  v1::SessionEvent event;
  std::vector<int> history;
  int first_live = -1;
  while (reader->Read(&event)) {
    if (!event.has_iteration()) continue;
    if (!event.live()) {
      EXPECT_EQ(first_live, -1) << "history after live events";
      history.push_back(event.iteration().iteration());
    } else {
      first_live = event.iteration().iteration();
      break;
    }
  }
  ASSERT_GE(history.size(), 2u);
  EXPECT_EQ(history.front(), 2);  // from_iteration
  for (std::size_t i = 1; i < history.size(); ++i) EXPECT_EQ(history[i], history[i - 1] + 1);
  EXPECT_EQ(first_live, history.back() + 1);  // no gap and no repeat between history and live
  context.TryCancel();
  while (reader->Read(&event)) {
  }
  EXPECT_EQ(reader->Finish().error_code(), grpc::StatusCode::CANCELLED);

  // Live only: the first event comes after the watch began.
  grpc::ClientContext live_context;
  request.set_from_iteration(-1);
  const int now = Get(created.id()).iteration();
  auto live = stub_->WatchSession(&live_context, request);
  ASSERT_TRUE(live->Read(&event));
  EXPECT_TRUE(event.live());
  if (event.has_iteration()) {
    EXPECT_GE(event.iteration().iteration(), now - 1);
  }
  live_context.TryCancel();
  while (live->Read(&event)) {
  }
  live->Finish();
}

TEST_F(EngineTest, ARateLimitedWatcherGetsEveryIterationCountedAndEveryOtherEventInOrder) {
  constexpr int kIterations = 40;
  const v1::Session created = Create(kIterations, /*start=*/false);
  v1::WatchSessionRequest request;
  request.set_session_id(created.id());
  request.set_from_iteration(-1);
  request.set_max_queue(65536);
  request.set_max_iteration_rate_hz(2);  // far below the tiny session's rate
  grpc::ClientContext limited_context, every_context;
  auto limited = stub_->WatchSession(&limited_context, request);
  request.set_max_iteration_rate_hz(0);
  auto every = stub_->WatchSession(&every_context, request);
  limited->WaitForInitialMetadata();  // both registered before the first event
  every->WaitForInitialMetadata();
  v1::Session session;
  ASSERT_TRUE(Call(*stub_, &v1::Tuner::Stub::StartSession, Id(created.id()), &session).ok());
  const auto read_all = [](grpc::ClientReader<v1::SessionEvent>& reader) {
    std::vector<v1::SessionEvent> events;
    v1::SessionEvent event;
    while (reader.Read(&event)) events.push_back(event);
    EXPECT_TRUE(reader.Finish().ok());
    return events;
  };
  const auto limited_events = read_all(*limited);
  const auto every_events = read_all(*every);
  // Everything but the iterations, in order: identical for both.
  const auto others = [](const std::vector<v1::SessionEvent>& events) {
    std::vector<std::string> out;
    for (const auto& e : events)
      if (!e.has_iteration()) out.push_back(e.SerializeAsString());
    return out;
  };
  EXPECT_EQ(others(limited_events), others(every_events));
  std::vector<int> every_iterations, limited_iterations;
  std::int64_t represented = 0;
  for (const auto& e : every_events) {
    if (!e.has_iteration()) continue;
    every_iterations.push_back(e.iteration().iteration());
    EXPECT_EQ(e.coalesced(), 0);
  }
  for (const auto& e : limited_events) {
    if (!e.has_iteration()) continue;
    limited_iterations.push_back(e.iteration().iteration());
    represented += 1 + e.coalesced();
  }
  ASSERT_EQ(every_iterations.size(), static_cast<std::size_t>(kIterations));
  for (int i = 0; i < kIterations; ++i) EXPECT_EQ(every_iterations[i], i);
  EXPECT_EQ(represented, kIterations) << "each iteration sent or counted once";
  ASSERT_FALSE(limited_iterations.empty());
  EXPECT_EQ(limited_iterations.back(), kIterations - 1) << "the last iteration is never lost";
  EXPECT_TRUE(std::is_sorted(limited_iterations.begin(), limited_iterations.end()));
  ASSERT_FALSE(limited_events.empty());
  EXPECT_EQ(limited_events.back().state().state(), v1::SESSION_STATE_FINISHED);
}

TEST_F(EngineTest, CancelledWatchersAreDroppedWhileTheSessionRunsOn) {
  const v1::Session created = Create(1000000, /*start=*/true);
  constexpr int kWatchers = 5;
  std::vector<std::unique_ptr<grpc::ClientContext>> contexts;
  std::vector<std::unique_ptr<grpc::ClientReader<v1::SessionEvent>>> readers;
  for (int i = 0; i < kWatchers; ++i) {
    contexts.push_back(std::make_unique<grpc::ClientContext>());
    v1::WatchSessionRequest request;
    request.set_session_id(created.id());
    readers.push_back(stub_->WatchSession(contexts.back().get(), request));
  }
  v1::SessionEvent event;
  for (auto& reader : readers) ASSERT_TRUE(reader->Read(&event));
  EXPECT_EQ(server_->service().open_watch_streams(), kWatchers);
  for (auto& context : contexts) context->TryCancel();
  for (auto& reader : readers) {
    while (reader->Read(&event)) {
    }
    EXPECT_EQ(reader->Finish().error_code(), grpc::StatusCode::CANCELLED);
  }
  EXPECT_TRUE(testing::Eventually([&] { return server_->service().open_watch_streams() == 0; }));
  const int after_cancel = Get(created.id()).iteration();
  ASSERT_TRUE(WaitFor(created.id(), [&](const v1::Session& s) { return s.iteration() >= after_cancel + 2; }));
  v1::Session session;
  ASSERT_TRUE(Call(*stub_, &v1::Tuner::Stub::StopSession, Id(created.id()), &session).ok());
}

TEST_F(EngineTest, ShutdownInterruptsRunningSessionsAndEndsTheirStreams) {
  const v1::Session created = Create(1000000, /*start=*/true);
  ASSERT_TRUE(WaitFor(created.id(), [](const v1::Session& s) { return s.iteration() >= 1; }));
  grpc::ClientContext context;
  v1::WatchSessionRequest request;
  request.set_session_id(created.id());
  auto reader = stub_->WatchSession(&context, request);
  v1::SessionEvent event;
  ASSERT_TRUE(reader->Read(&event));

  server_->BeginShutdown();
  manager_->Shutdown();
  v1::SessionState last_state = v1::SESSION_STATE_UNSPECIFIED;
  while (reader->Read(&event)) {
    if (event.has_state()) last_state = event.state().state();
  }
  EXPECT_STATUS(reader->Finish(), UNAVAILABLE, "shutting down");
  EXPECT_EQ(last_state, v1::SESSION_STATE_INTERRUPTED);
  server_->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(30));
  EXPECT_EQ(server_->service().open_watch_streams(), 0);
}

TEST_F(EngineTest, EvaluateAndDecode) {
  v1::GetRigRequest get_rig;
  get_rig.set_spec("sim:board");
  v1::RigInfo rig;
  ASSERT_TRUE(Call(*stub_, &v1::Tuner::Stub::GetRig, get_rig, &rig).ok());

  v1::EvaluateRequest evaluate;
  evaluate.set_rig("sim:board");
  evaluate.mutable_patterns()->set_code("mps16");
  evaluate.mutable_decoder()->set_spec("zncc");
  v1::EvaluateResponse evaluated;
  const grpc::Status status = Call(*stub_, &v1::Tuner::Stub::Evaluate, evaluate, &evaluated);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_GT(evaluated.metrics().valid_pixels(), 0);
  EXPECT_EQ(evaluated.truth(), "simulator");
  ASSERT_EQ(evaluated.patterns().num_patterns(), 4);
  const v1::PatternSet& patterns = evaluated.patterns();
  const int n = patterns.num_columns();

  // Frames that show projector column x at pixel x: decoding them must give
  // x back (an ideal camera looking straight at the projector).
  v1::DecodeRequest decode;
  *decode.mutable_patterns()->mutable_patterns() = patterns;
  decode.mutable_decoder()->set_spec("zncc");
  constexpr int kRows = 2;
  for (int k = 0; k < patterns.num_patterns(); ++k) {
    v1::Frame* frame = decode.add_images();
    frame->set_width(n);
    frame->set_height(kRows);
    frame->set_format(v1::PIXEL_FORMAT_GRAY32F_LE);
    std::string data;
    for (int y = 0; y < kRows; ++y) {
      for (int x = 0; x < n; ++x) {
        const float value = patterns.values(k * n + x);
        char bytes[sizeof(float)];
        std::memcpy(bytes, &value, sizeof(float));  // little-endian host (x86-64, arm64)
        data.append(bytes, sizeof(float));
      }
    }
    frame->set_data(data);
  }
  v1::DecodeResponse decoded;
  const grpc::Status decode_status = Call(*stub_, &v1::Tuner::Stub::Decode, decode, &decoded);
  ASSERT_TRUE(decode_status.ok()) << decode_status.error_message();
  EXPECT_EQ(decoded.width(), n);
  EXPECT_EQ(decoded.height(), kRows);
  ASSERT_EQ(decoded.column_size(), n * kRows);
  int exact = 0;
  for (int x = 0; x < n; ++x) exact += decoded.column(x) == x ? 1 : 0;
  EXPECT_GT(exact, n * 9 / 10);

  // The manager's own checks come through with their field names.
  decode.mutable_images(1)->set_width(n - 1);
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::Decode, decode, &decoded), INVALID_ARGUMENT, "images[1]");
}

class ExclusiveRigTest : public EngineTest {
 protected:
  // "sim:board" stands in for a physical rig: one session at a time.
  void SetUp() override {
    DaemonOptions options;
    options.exclusive_rigs = {"sim:board"};
    StartDaemon(options);
  }
};

TEST_F(ExclusiveRigTest, BusyRigIsFailedPreconditionWhenNotWaiting) {
  const v1::Session holder = Create(1000000, /*start=*/true);
  ASSERT_TRUE(WaitFor(holder.id(), [](const v1::Session& s) { return s.state() == v1::SESSION_STATE_RUNNING; }));
  v1::CreateSessionRequest request;
  request.set_rig("sim:board");
  *request.mutable_spec() = TinySpec(5);
  request.set_start(true);
  request.set_wait_for_rig(false);
  v1::Session session;
  EXPECT_STATUS(Call(*stub_, &v1::Tuner::Stub::CreateSession, request, &session), FAILED_PRECONDITION,
                holder.id());
  request.set_wait_for_rig(true);
  ASSERT_TRUE(Call(*stub_, &v1::Tuner::Stub::CreateSession, request, &session).ok());
  EXPECT_EQ(session.state(), v1::SESSION_STATE_QUEUED);
  EXPECT_EQ(session.queue_position(), 0);
  ASSERT_TRUE(Call(*stub_, &v1::Tuner::Stub::StopSession, Id(holder.id()), &session).ok());
}

}  // namespace
}  // namespace sltune::server
