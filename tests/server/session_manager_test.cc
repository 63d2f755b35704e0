// The session manager on the virtual rig: lifecycle through every state,
// pause/resume/stop, bad arguments, queueing on an exclusive rig, the
// concurrency limit, a failing device, restart after a crash (resume from the
// last checkpoint), corrupted checkpoints, history replay, shutdown,
// evaluation and decoding.
//
// Sessions run on a quarter-size board (160 x 120 camera, N = 256) with tiny
// specs, so each test takes about a second of CPU. Waits have generous
// timeouts and nothing asserts on wall-clock time.
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <set>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "event_queue.h"
#include "session_manager_testing.h"
#include "small_sessions.h"
#include "sltune/core/checkpoint_id.h"
#include "sltune/devices/rig.h"
#include "sltune/devices/sim/virtual_rig.h"
#include "sltune/server/session_manager.h"

namespace sltune::server {
namespace {
namespace fs = std::filesystem;
using namespace std::chrono_literals;
using test_sessions::SmallBoardSpec;
using test_sessions::TinyManagerSpec;

constexpr auto kTimeout = 180s;  // generous: the test machine is shared

// A device that dies after a number of captures (a camera unplugged mid session).
// A camera that dies after `captures_left` captures (the test may give it
// more: plugged in again).
class DyingRig final : public devices::Rig {
 public:
  DyingRig(std::unique_ptr<devices::Rig> inner, std::shared_ptr<std::atomic<int>> captures_left)
      : inner_(std::move(inner)), left_(std::move(captures_left)) {
    (void)inner_->Acquire("dying");
  }

 protected:
  devices::RigDescription DoDescribe() const override { return inner_->Describe(); }
  core::StatusOr<std::vector<devices::CameraImage>> DoCapture(const core::PatternSet& patterns,
                                                              const devices::CaptureOptions& options) override {
    if ((*left_)-- <= 0) return core::Internal("camera unplugged");
    return inner_->Capture("dying", patterns, options);
  }

 private:
  std::unique_ptr<devices::Rig> inner_;
  std::shared_ptr<std::atomic<int>> left_;
};

class SessionManagerTest : public ::testing::Test {
 protected:
  void SetUp() override { rig_ = SmallBoardSpec(); }

  DaemonOptions Options(const fs::path& dir) const {
    DaemonOptions options;
    options.state_dir = dir;
    options.max_running_virtual = 2;
    options.default_checkpoint_interval = 5;
    options.max_history_events = 1000;
    options.scene_dirs = test_sessions::TestSceneDirs();
    return options;
  }
  DaemonOptions Options() const { return Options(root_ / "state"); }

  std::unique_ptr<SessionManager> Open(const DaemonOptions& options) {
    auto manager = SessionManager::Open(options);
    EXPECT_TRUE(manager.ok()) << manager.status().ToString();
    return manager.ok() ? std::move(*manager) : nullptr;
  }

  v1::CreateSessionRequest Request(int iterations, bool start, int checkpoint_interval = 5) const {
    v1::CreateSessionRequest request;
    request.set_name("test session");
    request.set_rig(rig_);
    *request.mutable_spec() = TinyManagerSpec(iterations);
    request.set_start(start);
    request.set_wait_for_rig(true);
    request.set_checkpoint_interval(checkpoint_interval);
    return request;
  }

  static v1::Session WaitFor(SessionManager& manager, const std::string& id,
                             const std::function<bool(const v1::Session&)>& done, const char* what) {
    return test_sessions::WaitForSession(manager, id, done, what, kTimeout);
  }
  static v1::Session WaitForState(SessionManager& manager, const std::string& id, v1::SessionState state) {
    return WaitFor(manager, id, [state](const v1::Session& s) { return s.state() == state; },
                   v1::SessionState_Name(state).c_str());
  }

  // Every recorded event from `from_iteration` (the session must have ended, or be ended by `until`).
  static std::vector<v1::SessionEvent> History(SessionManager& manager, const std::string& id, int from_iteration) {
    v1::WatchSessionRequest request;
    request.set_session_id(id);
    request.set_from_iteration(from_iteration);
    return test_sessions::RecordedEvents(manager, request);
  }

  static std::vector<std::string> StateReasons(const std::vector<v1::SessionEvent>& events) {
    std::vector<std::string> out;
    for (const auto& e : events)
      if (e.has_state()) out.push_back(v1::SessionState_Name(e.state().state()) + ": " + e.state().reason());
    return out;
  }

  static std::vector<int> Iterations(const std::vector<v1::SessionEvent>& events) {
    std::vector<int> out;
    for (const auto& e : events)
      if (e.has_iteration()) out.push_back(e.iteration().iteration());
    return out;
  }

  sltune::testing::TempDir dir_{"sltune-manager"};
  const fs::path root_ = dir_.path();
  std::string rig_;
};

TEST_F(SessionManagerTest, LifecycleFromCreatedToFinishedAndDeleted) {
  auto manager = Open(Options());
  ASSERT_NE(manager, nullptr);
  auto created = manager->Create(Request(12, false));
  ASSERT_TRUE(created.ok()) << created.status().ToString();
  const std::string id = created->id();
  EXPECT_EQ(id.rfind("s-", 0), 0u);
  EXPECT_EQ(id.size(), std::string("s-YYYYMMDD-HHMMSS-XXXX").size()) << id;
  EXPECT_EQ(created->state(), v1::SESSION_STATE_CREATED);
  EXPECT_EQ(created->total_iterations(), 12);
  EXPECT_EQ(created->last_checkpoint_iteration(), -1);
  EXPECT_EQ(created->checkpoint_interval(), 5);
  EXPECT_FALSE(created->spec().has_tau()) << "the spec as given";
  EXPECT_EQ(created->resolved_spec().tau(), 200.0) << "the spec as run";
  EXPECT_TRUE(fs::exists(root_ / "state" / "sessions" / id / "session.json"));
  EXPECT_TRUE(fs::exists(root_ / "state" / "sessions" / id / "status.json"));

  EXPECT_EQ(manager->GetPatterns([&] { v1::GetResultRequest r; r.set_session_id(id); return r; }()).status().code(),
            core::StatusCode::kFailedPrecondition)
      << "no patterns before the first start";

  auto started = manager->Start(id);
  ASSERT_TRUE(started.ok()) << started.status().ToString();
  EXPECT_TRUE(started->state() == v1::SESSION_STATE_RUNNING || started->state() == v1::SESSION_STATE_QUEUED);
  EXPECT_EQ(manager->Start(id).status().code(), core::StatusCode::kFailedPrecondition) << "already started";
  EXPECT_EQ(manager->Delete(id).code(), core::StatusCode::kFailedPrecondition) << "running sessions are not deleted";

  const v1::Session finished = WaitForState(*manager, id, v1::SESSION_STATE_FINISHED);
  EXPECT_EQ(finished.iteration(), 12);
  EXPECT_EQ(finished.last_checkpoint_iteration(), 12) << "the final state is checkpointed";
  EXPECT_GT(finished.captures(), 0);
  EXPECT_GT(finished.elapsed_s(), 0.0);
  EXPECT_GT(finished.last_metrics().valid_pixels(), 0);
  EXPECT_EQ(manager->Pause(id).status().code(), core::StatusCode::kFailedPrecondition);
  EXPECT_EQ(manager->Stop(id).status().code(), core::StatusCode::kFailedPrecondition);
  EXPECT_EQ(manager->Start(id).status().code(), core::StatusCode::kFailedPrecondition) << "finished is final";

  const auto events = History(*manager, id, 0);
  EXPECT_EQ(Iterations(events), (std::vector<int>{0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11}));
  const auto states = StateReasons(events);
  ASSERT_EQ(states.size(), 4u);
  EXPECT_EQ(states[0].rfind("SESSION_STATE_CREATED", 0), 0u);
  EXPECT_EQ(states[1].rfind("SESSION_STATE_QUEUED", 0), 0u);
  EXPECT_EQ(states[2].rfind("SESSION_STATE_RUNNING", 0), 0u);
  EXPECT_EQ(states[3].rfind("SESSION_STATE_FINISHED", 0), 0u);
  int metrics = 0, checkpoints = 0;
  std::int64_t last_sequence = 0;
  for (const auto& e : events) {
    metrics += e.has_metrics();
    checkpoints += e.has_checkpoint();
    EXPECT_GT(e.sequence(), last_sequence);
    last_sequence = e.sequence();
    EXPECT_FALSE(e.live());
  }
  EXPECT_EQ(metrics, 4) << "iterations 0, 4, 8 and the last";
  EXPECT_EQ(checkpoints, 3) << "iterations 5, 10 and the final 12";

  v1::GetResultRequest current;
  current.set_session_id(id);
  auto patterns = manager->GetPatterns(current);
  ASSERT_TRUE(patterns.ok()) << patterns.status().ToString();
  EXPECT_EQ(patterns->num_patterns(), 3);
  EXPECT_EQ(patterns->num_columns(), 256);
  ASSERT_EQ(patterns->values_size(), 3 * 256);
  for (float v : patterns->values()) ASSERT_TRUE(v >= 0.0f && v <= 1.0f);
  EXPECT_EQ(patterns->iteration(), 12);
  EXPECT_EQ(patterns->decoder(), "zncc-nn3");
  auto decoder = manager->GetDecoder(current);
  ASSERT_TRUE(decoder.ok());
  EXPECT_EQ(decoder->kind(), "zncc-nn3");
  EXPECT_EQ(decoder->params_size(), 4 * 81 + 4 * 9 + 32);

  // The checkpointed patterns at the end are the current ones (read offline).
  auto listed = manager->ListCheckpoints(id);
  ASSERT_TRUE(listed.ok());
  ASSERT_EQ(listed->checkpoints_size(), 3);
  EXPECT_EQ(listed->checkpoints(0).checkpoint_id(), "c-00000005");
  EXPECT_EQ(listed->checkpoints(2).checkpoint_id(), "c-00000012");
  EXPECT_EQ(listed->checkpoints(2).checksum().rfind("sha256:", 0), 0u);
  v1::GetResultRequest at_end = current;
  at_end.set_checkpoint_id("c-00000012");
  auto from_checkpoint = manager->GetPatterns(at_end);
  ASSERT_TRUE(from_checkpoint.ok()) << from_checkpoint.status().ToString();
  EXPECT_EQ(from_checkpoint->checkpoint_id(), "c-00000012");
  EXPECT_TRUE(std::equal(from_checkpoint->values().begin(), from_checkpoint->values().end(), patterns->values().begin()));
  v1::GetResultRequest earlier = current;
  earlier.set_checkpoint_id("c-00000005");
  auto at_five = manager->GetPatterns(earlier);
  ASSERT_TRUE(at_five.ok());
  EXPECT_EQ(at_five->iteration(), 5);
  EXPECT_FALSE(std::equal(at_five->values().begin(), at_five->values().end(), patterns->values().begin()));
  earlier.set_checkpoint_id("c-00000007");
  EXPECT_EQ(manager->GetPatterns(earlier).status().code(), core::StatusCode::kNotFound);
  earlier.set_checkpoint_id("seven");
  EXPECT_EQ(manager->GetDecoder(earlier).status().code(), core::StatusCode::kInvalidArgument);

  ASSERT_TRUE(manager->Delete(id).ok());
  EXPECT_EQ(manager->Get(id).status().code(), core::StatusCode::kNotFound);
  EXPECT_FALSE(fs::exists(root_ / "state" / "sessions" / id));
  EXPECT_EQ(manager->Delete(id).code(), core::StatusCode::kNotFound);
}

TEST_F(SessionManagerTest, PauseResumeStopAndRestartFromTheStopCheckpoint) {
  auto manager = Open(Options());
  ASSERT_NE(manager, nullptr);
  auto created = manager->Create(Request(1000, true, 1000));
  ASSERT_TRUE(created.ok()) << created.status().ToString();
  const std::string id = created->id();
  WaitFor(*manager, id, [](const v1::Session& s) { return s.iteration() >= 2; }, "two iterations");

  auto paused = manager->Pause(id);
  ASSERT_TRUE(paused.ok()) << paused.status().ToString();
  EXPECT_EQ(paused->state(), v1::SESSION_STATE_PAUSED);
  EXPECT_EQ(manager->Pause(id).status().code(), core::StatusCode::kFailedPrecondition);
  const int at_pause = paused->iteration();
  std::this_thread::sleep_for(300ms);
  const int later = manager->Get(id)->iteration();
  EXPECT_LE(later, at_pause + 1) << "a paused job finishes at most the iteration in flight";

  auto resumed = manager->Resume(id);
  ASSERT_TRUE(resumed.ok());
  EXPECT_EQ(resumed->state(), v1::SESSION_STATE_RUNNING);
  EXPECT_EQ(manager->Resume(id).status().code(), core::StatusCode::kFailedPrecondition);
  WaitFor(*manager, id, [later](const v1::Session& s) { return s.iteration() >= later + 2; }, "progress after resume");

  auto stopped = manager->Stop(id);
  ASSERT_TRUE(stopped.ok()) << stopped.status().ToString();
  EXPECT_EQ(stopped->state(), v1::SESSION_STATE_STOPPED);
  EXPECT_EQ(stopped->state_reason(), "stopped by a client");
  const int at_stop = stopped->iteration();
  EXPECT_EQ(stopped->last_checkpoint_iteration(), at_stop) << "Stop writes a checkpoint first";

  // Started again, it continues from the stop's checkpoint.
  ASSERT_TRUE(manager->Start(id).ok());
  WaitFor(*manager, id, [at_stop](const v1::Session& s) { return s.iteration() >= at_stop + 1; }, "progress after restart");
  auto paused_again = manager->Pause(id);
  ASSERT_TRUE(paused_again.ok());
  auto stopped_paused = manager->Stop(id);  // a paused session stops too
  ASSERT_TRUE(stopped_paused.ok());
  EXPECT_EQ(stopped_paused->state(), v1::SESSION_STATE_STOPPED);

  const auto events = History(*manager, id, 0);
  const auto states = StateReasons(events);
  const std::string resumed_reason = "resumed from checkpoint c-" + std::string(8 - std::to_string(at_stop).size(), '0') +
                                     std::to_string(at_stop) + " at iteration " + std::to_string(at_stop);
  EXPECT_NE(std::find_if(states.begin(), states.end(),
                         [&](const std::string& s) { return s.find(resumed_reason) != std::string::npos; }),
            states.end())
      << "expected a state event '" << resumed_reason << "'";
  const auto iterations = Iterations(events);
  for (std::size_t i = 0; i < iterations.size(); ++i) EXPECT_EQ(iterations[i], static_cast<int>(i)) << "each iteration once";
  ASSERT_TRUE(manager->Delete(id).ok());
}

TEST_F(SessionManagerTest, BadArgumentsNameTheFieldAndUnknownSessionsAreNotFound) {
  auto manager = Open(Options());
  ASSERT_NE(manager, nullptr);
  auto request = Request(5, false);
  request.mutable_spec()->set_tau(-1);
  auto bad_tau = manager->Create(request);
  ASSERT_EQ(bad_tau.status().code(), core::StatusCode::kInvalidArgument);
  EXPECT_EQ(bad_tau.status().message().rfind("spec.tau must be in (0, 1e+06]", 0), 0u) << bad_tau.status().message();

  request = Request(5, false);
  request.mutable_spec()->set_num_patterns(33);
  EXPECT_EQ(manager->Create(request).status().message(), "spec.num_patterns must be in [2, 32], got 33");

  request = Request(5, false);
  request.mutable_spec()->set_decoder("zncc-nn2");
  EXPECT_NE(manager->Create(request).status().message().find("spec.decoder"), std::string::npos);

  request = Request(5, false);
  request.set_checkpoint_interval(0);
  auto bad_interval = manager->Create(request);
  EXPECT_EQ(bad_interval.status().code(), core::StatusCode::kInvalidArgument);
  EXPECT_NE(bad_interval.status().message().find("checkpoint_interval must be in [1, 1000000]"), std::string::npos);

  request = Request(5, false);
  request.set_name(std::string(129, 'x'));
  EXPECT_NE(manager->Create(request).status().message().find("name: at most 128 characters, got 129"), std::string::npos);

  request = Request(5, false);
  request.set_name("\x1b[31mred");
  EXPECT_EQ(manager->Create(request).status().message(),
            "name: control characters (U+0000-U+001F, U+007F-U+009F) are not allowed, got U+001B at character 1");
  request.set_name("ok \xc2\x9b" "2J");
  EXPECT_NE(manager->Create(request).status().message().find("got U+009B at character 4"), std::string::npos);

  request = Request(5, false);
  request.clear_rig();
  EXPECT_NE(manager->Create(request).status().message().find("rig is required"), std::string::npos);
  request.set_rig("sim:nosuchpreset");
  EXPECT_EQ(manager->Create(request).status().code(), core::StatusCode::kNotFound);
  request.set_rig("camera0");
  EXPECT_EQ(manager->Create(request).status().code(), core::StatusCode::kInvalidArgument);
  request.set_rig("v4l2:/dev/no-such-video-device");
  auto no_device = manager->Create(request);
  ASSERT_FALSE(no_device.ok());
  EXPECT_NE(no_device.status().message().find("v4l2:/dev/no-such-video-device"), std::string::npos)
      << no_device.status().message();
  EXPECT_TRUE(manager->List({}).empty()) << "nothing was created";

  for (auto call : std::vector<std::function<core::Status()>>{
           [&] { return manager->Start("s-nope").status(); }, [&] { return manager->Pause("s-nope").status(); },
           [&] { return manager->Resume("s-nope").status(); }, [&] { return manager->Stop("s-nope").status(); },
           [&] { return manager->Get("s-nope").status(); }, [&] { return manager->Delete("s-nope"); },
           [&] { return manager->ListCheckpoints("s-nope").status(); }}) {
    const core::Status status = call();
    EXPECT_EQ(status.code(), core::StatusCode::kNotFound) << status.ToString();
    EXPECT_NE(status.message().find("s-nope"), std::string::npos);
  }
  EXPECT_EQ(manager->Get("").status().code(), core::StatusCode::kInvalidArgument);
  v1::WatchSessionRequest watch;
  watch.set_session_id("s-nope");
  EXPECT_EQ(manager->Watch(watch).status().code(), core::StatusCode::kNotFound);

  auto created = manager->Create(Request(5, false));
  ASSERT_TRUE(created.ok());
  watch.set_session_id(created->id());
  watch.set_max_queue(70000);
  EXPECT_NE(manager->Watch(watch).status().message().find("max_queue must be in [1, 65536]"), std::string::npos);
  watch.set_max_queue(0);
  watch.set_max_iteration_rate_hz(0.01);
  EXPECT_NE(manager->Watch(watch).status().message().find("max_iteration_rate_hz must be 0 (every iteration) or in [0.1, 1000] Hz, got 0.01"),
            std::string::npos);
  watch.clear_max_iteration_rate_hz();
  watch.set_from_iteration(-2);
  EXPECT_EQ(manager->Watch(watch).status().code(), core::StatusCode::kInvalidArgument);
  EXPECT_EQ(manager->Pause(created->id()).status().code(), core::StatusCode::kFailedPrecondition);

  DaemonOptions bad = Options();
  bad.max_running_virtual = 0;
  auto refused = SessionManager::Open(bad);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("max_running_virtual must be in [1, 64]"), std::string::npos);
}

TEST_F(SessionManagerTest, AnExclusiveRigIsHeldByOneSessionAndTheOthersQueueInOrder) {
  DaemonOptions options = Options();
  options.exclusive_rigs = {rig_};
  auto manager = Open(options);
  ASSERT_NE(manager, nullptr);
  auto a = manager->Create(Request(1000, true, 1000));
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  WaitForState(*manager, a->id(), v1::SESSION_STATE_RUNNING);
  auto b = manager->Create(Request(1000, true, 1000));
  auto c = manager->Create(Request(1000, true, 1000));
  ASSERT_TRUE(b.ok() && c.ok());
  EXPECT_EQ(b->state(), v1::SESSION_STATE_QUEUED);
  EXPECT_EQ(b->queue_position(), 0);
  EXPECT_EQ(c->state(), v1::SESSION_STATE_QUEUED);
  EXPECT_EQ(c->queue_position(), 1);

  auto rig = manager->GetRig(rig_);
  ASSERT_TRUE(rig.ok()) << rig.status().ToString();
  EXPECT_FALSE(rig->is_virtual()) << "listed as exclusive, it stands in for a physical rig";
  EXPECT_EQ(rig->holder(), a->id());
  EXPECT_TRUE(rig->state() == v1::RIG_STATE_ACQUIRED || rig->state() == v1::RIG_STATE_CAPTURING);
  ASSERT_EQ(rig->queued_sessions_size(), 2);
  EXPECT_EQ(rig->queued_sessions(0), b->id());
  EXPECT_EQ(rig->projector_columns(), 256);
  const auto rigs = manager->ListRigs();
  EXPECT_TRUE(std::any_of(rigs.begin(), rigs.end(), [&](const v1::RigInfo& r) { return r.spec() == rig_ && r.holder() == a->id(); }));
  EXPECT_TRUE(std::any_of(rigs.begin(), rigs.end(), [](const v1::RigInfo& r) { return r.spec() == "sim:board" && r.is_virtual(); }));

  // Not waiting: refused, naming the holder.
  auto impatient = Request(10, true);
  impatient.set_wait_for_rig(false);
  auto refused = manager->Create(impatient);
  ASSERT_EQ(refused.status().code(), core::StatusCode::kFailedPrecondition);
  EXPECT_NE(refused.status().message().find(a->id()), std::string::npos) << refused.status().message();
  impatient.set_start(false);
  auto later = manager->Create(impatient);
  ASSERT_TRUE(later.ok());
  auto refused_start = manager->Start(later->id());
  ASSERT_EQ(refused_start.status().code(), core::StatusCode::kFailedPrecondition);
  EXPECT_NE(refused_start.status().message().find(a->id()), std::string::npos);
  EXPECT_EQ(manager->Get(later->id())->state(), v1::SESSION_STATE_CREATED);

  // An evaluation cannot take a held rig either.
  v1::EvaluateRequest evaluate;
  evaluate.set_rig(rig_);
  evaluate.mutable_patterns()->set_code("hamiltonian");
  evaluate.mutable_decoder()->set_spec("zncc");
  EXPECT_EQ(manager->rig_operations().Evaluate(evaluate).status().code(),
            core::StatusCode::kFailedPrecondition);

  // A stops: B gets the rig, C moves up.
  ASSERT_TRUE(manager->Stop(a->id()).ok());
  WaitForState(*manager, b->id(), v1::SESSION_STATE_RUNNING);
  EXPECT_EQ(manager->Get(c->id())->queue_position(), 0);
  EXPECT_EQ(manager->GetRig(rig_)->holder(), b->id());
  // A queued session can be stopped without ever running.
  auto c_stopped = manager->Stop(c->id());
  ASSERT_TRUE(c_stopped.ok());
  EXPECT_EQ(c_stopped->state(), v1::SESSION_STATE_STOPPED);
  EXPECT_EQ(c_stopped->iteration(), 0);
  ASSERT_TRUE(manager->Stop(b->id()).ok());
  EXPECT_EQ(manager->GetRig(rig_)->holder(), "");
  EXPECT_EQ(manager->GetRig(rig_)->state(), v1::RIG_STATE_AVAILABLE);
}

TEST_F(SessionManagerTest, VirtualSessionsRunUpToTheLimitAndTheRestQueue) {
  DaemonOptions options = Options();
  options.max_running_virtual = 1;
  auto manager = Open(options);
  ASSERT_NE(manager, nullptr);
  auto a = manager->Create(Request(1000, true, 1000));
  auto b = manager->Create(Request(6, true));
  ASSERT_TRUE(a.ok() && b.ok());
  WaitForState(*manager, a->id(), v1::SESSION_STATE_RUNNING);
  WaitFor(*manager, a->id(), [](const v1::Session& s) { return s.iteration() >= 1; }, "a running");
  EXPECT_EQ(manager->Get(b->id())->state(), v1::SESSION_STATE_QUEUED);
  EXPECT_EQ(manager->Get(b->id())->queue_position(), 0);
  v1::ListSessionsRequest queued;
  queued.add_states(v1::SESSION_STATE_QUEUED);
  ASSERT_EQ(manager->List(queued).size(), 1u);
  EXPECT_EQ(manager->List(queued)[0].id(), b->id());
  const auto all = manager->List({});
  ASSERT_EQ(all.size(), 2u);
  EXPECT_GE(all[0].created_unix_ms(), all[1].created_unix_ms()) << "newest first";

  ASSERT_TRUE(manager->Stop(a->id()).ok());
  WaitForState(*manager, b->id(), v1::SESSION_STATE_FINISHED);
}

TEST_F(SessionManagerTest, AFailingDeviceFailsItsSessionReleasesTheRigAndTheSessionContinuesWhenItIsBack) {
  DaemonOptions options = Options();
  options.exclusive_rigs = {rig_};
  std::atomic<int> opened{0};
  auto captures_left = std::make_shared<std::atomic<int>>(60);
  auto manager = OpenSessionManagerWithRigFactory(options, [&](const std::string& spec, const devices::RigOpenOptions& limits)
                                                               -> core::StatusOr<std::unique_ptr<devices::Rig>> {
    auto inner = devices::CreateRig(spec, limits);
    if (!inner.ok()) return inner.status();
    ++opened;
    return std::unique_ptr<devices::Rig>(new DyingRig(std::move(*inner), captures_left));
  });
  ASSERT_TRUE(manager.ok()) << manager.status().ToString();
  auto a = (*manager)->Create(Request(1000, true));
  ASSERT_TRUE(a.ok());
  auto b = (*manager)->Create(Request(1000, true));  // waits for the rig, then gets the dead device too
  ASSERT_TRUE(b.ok());
  const v1::Session failed = WaitForState(**manager, a->id(), v1::SESSION_STATE_FAILED);
  EXPECT_NE(failed.error().find("camera unplugged"), std::string::npos) << failed.error();
  const auto states = StateReasons(History(**manager, a->id(), 0));
  ASSERT_FALSE(states.empty());
  EXPECT_NE(states.back().find("camera unplugged"), std::string::npos);
  // The rig was released: the next session in the queue got it (and failed on the same dead camera).
  const v1::Session b_failed = WaitForState(**manager, b->id(), v1::SESSION_STATE_FAILED);
  EXPECT_NE(b_failed.error().find("camera unplugged"), std::string::npos);
  EXPECT_EQ((*manager)->GetRig(rig_)->holder(), "");
  EXPECT_EQ(opened.load(), 1) << "one object for an exclusive rig";
  // The daemon goes on.
  EXPECT_TRUE((*manager)->Create(Request(5, false)).ok());
  // The camera is plugged in again: the failed session continues from its last checkpoint.
  const int checkpoint = failed.last_checkpoint_iteration();
  ASSERT_GE(checkpoint, 0) << "a checkpoint before the camera died";
  captures_left->store(1000000);
  auto restarted = (*manager)->Start(a->id());
  ASSERT_TRUE(restarted.ok()) << restarted.status().ToString();
  WaitFor(**manager, a->id(), [&](const v1::Session& s) { return s.iteration() >= checkpoint + 3; },
          "progress after the restart");
  ASSERT_TRUE((*manager)->Stop(a->id()).ok());
  const auto reasons = StateReasons(History(**manager, a->id(), 0));
  const auto has = [&](const std::string& text) {
    return std::any_of(reasons.begin(), reasons.end(), [&](const std::string& r) { return r.find(text) != std::string::npos; });
  };
  EXPECT_TRUE(has("restarted from FAILED")) << ::testing::PrintToString(reasons);
  EXPECT_TRUE(has("resumed from checkpoint " + core::CheckpointId(checkpoint) + " at iteration " + std::to_string(checkpoint)))
      << ::testing::PrintToString(reasons);
}

TEST_F(SessionManagerTest, AfterACrashInterruptedSessionsResumeFromTheirLastCheckpoint) {
  const fs::path crashed = root_ / "crashed";
  std::string id;
  int checkpoint = -1, reached = -1;
  {
    auto manager = Open(Options());
    ASSERT_NE(manager, nullptr);
    auto created = manager->Create(Request(16, true, 5));
    ASSERT_TRUE(created.ok());
    id = created->id();
    WaitFor(*manager, id, [](const v1::Session& s) { return s.last_checkpoint_iteration() >= 5 && s.iteration() >= 7; },
            "a checkpoint and two more iterations");
    // The copy is what a kill -9 leaves: status RUNNING/PAUSED, progress past the checkpoint.
    // The pause lands between iterations; when that happens to be right on a checkpoint
    // (every 5), nothing is past it, so resume and pause again a little later.
    for (int attempt = 0; attempt < 8; ++attempt) {
      auto paused = manager->Pause(id);
      ASSERT_TRUE(paused.ok());
      std::this_thread::sleep_for(200ms);  // the iteration in flight, if any, lands
      const v1::Session frozen = *manager->Get(id);
      checkpoint = frozen.last_checkpoint_iteration();
      reached = frozen.iteration();
      if (reached > checkpoint || reached >= 14) break;
      ASSERT_TRUE(manager->Resume(id).ok());
      const int target = reached + 1;
      WaitFor(*manager, id, [target](const v1::Session& s) { return s.iteration() >= target; }, "one more iteration");
    }
    fs::copy(root_ / "state", crashed, fs::copy_options::recursive);
    std::ofstream(crashed / "sessions" / id / "progress.jsonl", std::ios::app) << "{\"sequence\":\"999\",\"iter";
  }
  ASSERT_GT(reached, checkpoint) << "iterations past the checkpoint are lost and repeated";

  auto manager = Open(Options(crashed));
  ASSERT_NE(manager, nullptr);
  const auto sessions = manager->List({});
  ASSERT_EQ(sessions.size(), 1u) << "every old session is listed";
  // The pause outlives the crash (issue 27, item 4); resumed, the session
  // starts from its last checkpoint like an interrupted one.
  EXPECT_EQ(sessions[0].state(), v1::SESSION_STATE_PAUSED);
  ASSERT_TRUE(manager->Resume(id).ok());
  const v1::Session finished = WaitForState(*manager, id, v1::SESSION_STATE_FINISHED);
  EXPECT_EQ(finished.iteration(), 16);

  const auto events = History(*manager, id, 0);
  const auto states = StateReasons(events);
  const std::string checkpoint_id = "c-" + std::string(8 - std::to_string(checkpoint).size(), '0') + std::to_string(checkpoint);
  auto has = [&](const std::string& text) {
    return std::any_of(states.begin(), states.end(), [&](const std::string& s) { return s.find(text) != std::string::npos; });
  };
  EXPECT_TRUE(has("SESSION_STATE_QUEUED: resumed by a client"));
  EXPECT_TRUE(has("resumed from checkpoint " + checkpoint_id + " at iteration " + std::to_string(checkpoint)))
      << "resumed from the last checkpoint";
  bool torn_warning = false;
  for (const auto& e : events) torn_warning |= e.has_warning() && e.warning().find("torn") != std::string::npos;
  EXPECT_TRUE(torn_warning) << "the torn progress line was reported";
  // History holds every iteration once: the repeated ones replaced the lost ones.
  std::vector<int> expected(16);
  for (int i = 0; i < 16; ++i) expected[i] = i;
  EXPECT_EQ(Iterations(events), expected);
  // The sequence continues past the old file's.
  std::set<std::int64_t> sequences;
  for (const auto& e : events) EXPECT_TRUE(sequences.insert(e.sequence()).second) << "sequence " << e.sequence() << " twice";
}

// What a kill -9 leaves behind, taken while a session runs: files may vanish
// (pruned checkpoints) or be half-written (the last progress line) during the copy.
void CopyTreeAsACrashWould(const fs::path& from, const fs::path& to) {
  std::error_code error;
  for (auto it = fs::recursive_directory_iterator(from, error); !error && it != fs::recursive_directory_iterator();
       it.increment(error)) {
    const fs::path target = to / fs::relative(it->path(), from, error);
    std::error_code ignored;
    if (it->is_directory(ignored))
      fs::create_directories(target, ignored);
    else
      fs::copy_file(it->path(), target, fs::copy_options::overwrite_existing, ignored);
  }
}

TEST_F(SessionManagerTest, ASessionCopiedWhileRunningResumesFromACheckpointAndRepeatsTheLostIterations) {
  const fs::path crashed = root_ / "crashed";
  std::string id;
  {
    auto manager = Open(Options());
    ASSERT_NE(manager, nullptr);
    auto created = manager->Create(Request(1000, true, 5));
    ASSERT_TRUE(created.ok());
    id = created->id();
    WaitFor(*manager, id, [](const v1::Session& s) { return s.last_checkpoint_iteration() >= 5 && s.iteration() >= 7; },
            "a checkpoint and two more iterations");
    CopyTreeAsACrashWould(root_ / "state", crashed);
    ASSERT_TRUE(manager->Stop(id).ok());
  }
  auto manager = Open(Options(crashed));
  ASSERT_NE(manager, nullptr);
  int resumed_at = -1;
  const auto deadline = std::chrono::steady_clock::now() + kTimeout;
  while (resumed_at < 0 && std::chrono::steady_clock::now() < deadline) {
    for (const std::string& reason : StateReasons(History(*manager, id, 0))) {
      const auto at = reason.find("resumed from checkpoint c-");
      if (at != std::string::npos) resumed_at = std::stoi(reason.substr(at + 26, 8));
    }
    std::this_thread::sleep_for(5ms);
  }
  ASSERT_GE(resumed_at, 5) << "resumed from a checkpoint";
  EXPECT_EQ(resumed_at % 5, 0);
  WaitFor(*manager, id, [&](const v1::Session& s) { return s.iteration() >= resumed_at + 3; }, "iterations after the resume");
  const v1::Session stopped = *manager->Stop(id);
  std::vector<int> expected(stopped.iteration());
  for (int i = 0; i < stopped.iteration(); ++i) expected[i] = i;
  EXPECT_EQ(Iterations(History(*manager, id, 0)), expected) << "every iteration once in the replayed history";
}

TEST_F(SessionManagerTest, WithoutResumeInterruptedSessionsWaitForAStart) {
  const fs::path crashed = root_ / "crashed";
  std::string id;
  {
    auto manager = Open(Options());
    ASSERT_NE(manager, nullptr);
    auto created = manager->Create(Request(12, true, 5));
    ASSERT_TRUE(created.ok());
    id = created->id();
    WaitFor(*manager, id, [](const v1::Session& s) { return s.last_checkpoint_iteration() >= 5; }, "a checkpoint");
    ASSERT_TRUE(manager->Pause(id).ok());
    std::this_thread::sleep_for(200ms);
    fs::copy(root_ / "state", crashed, fs::copy_options::recursive);
  }
  {
    // The pause froze the copy; a kill -9 of the running session would leave RUNNING there.
    const fs::path status = crashed / "sessions" / id / "status.json";
    std::stringstream text;
    text << std::ifstream(status).rdbuf();
    std::string json = text.str();
    const auto at = json.find("SESSION_STATE_PAUSED");
    ASSERT_NE(at, std::string::npos) << json;
    json.replace(at, std::strlen("SESSION_STATE_PAUSED"), "SESSION_STATE_RUNNING");
    std::ofstream(status) << json;
  }
  DaemonOptions options = Options(crashed);
  options.resume_interrupted = false;
  auto manager = Open(options);
  ASSERT_NE(manager, nullptr);
  EXPECT_EQ(manager->Get(id)->state(), v1::SESSION_STATE_INTERRUPTED);
  v1::GetResultRequest result;
  result.set_session_id(id);
  auto patterns = manager->GetPatterns(result);
  ASSERT_TRUE(patterns.ok()) << "read from the newest checkpoint: " << patterns.status().ToString();
  EXPECT_EQ(patterns->checkpoint_id(), "c-00000005");
  ASSERT_TRUE(manager->Start(id).ok());
  EXPECT_EQ(WaitForState(*manager, id, v1::SESSION_STATE_FINISHED).iteration(), 12);
}

// Issue 27, item 4: a pause is the user's and outlives the daemon, through a
// clean shutdown (which checkpoints it and keeps it PAUSED) and through a
// crash (status.json says PAUSED): the next start neither resumes nor
// interrupts it. Resume then continues from its last checkpoint; Stop and
// Delete work on it without a worker.
TEST_F(SessionManagerTest, APauseOutlivesAShutdownAndACrash) {
  std::string id;
  int at_shutdown = -1;
  {
    auto manager = Open(Options());
    ASSERT_NE(manager, nullptr);
    auto created = manager->Create(Request(100000, true, 1000));
    ASSERT_TRUE(created.ok()) << created.status().ToString();
    id = created->id();
    WaitFor(
        *manager, id, [](const v1::Session& s) { return s.iteration() >= 3; }, "three iterations");
    ASSERT_TRUE(manager->Pause(id).ok());
    std::this_thread::sleep_for(100ms);  // the iteration in flight lands
    manager->Shutdown();
    const v1::Session kept = *manager->Get(id);
    EXPECT_EQ(kept.state(), v1::SESSION_STATE_PAUSED) << kept.state_reason();
    EXPECT_EQ(kept.state_reason(), "paused by a client (kept across a daemon shutdown)");
    at_shutdown = kept.iteration();
    EXPECT_EQ(kept.last_checkpoint_iteration(), at_shutdown) << "the shutdown checkpoints it";
  }
  {
    auto manager = Open(Options());
    ASSERT_NE(manager, nullptr);
    std::this_thread::sleep_for(300ms);  // a resume would have begun by now
    const v1::Session loaded = *manager->Get(id);
    EXPECT_EQ(loaded.state(), v1::SESSION_STATE_PAUSED) << loaded.state_reason();
    EXPECT_EQ(loaded.iteration(), at_shutdown);
    EXPECT_EQ(manager->Start(id).status().code(), core::StatusCode::kFailedPrecondition)
        << "resume it instead";
    auto resumed = manager->Resume(id);
    ASSERT_TRUE(resumed.ok()) << resumed.status().ToString();
    WaitFor(
        *manager, id, [&](const v1::Session& s) { return s.iteration() >= at_shutdown + 2; },
        "progress after resume");
    ASSERT_TRUE(manager->Pause(id).ok());
    std::this_thread::sleep_for(100ms);
    fs::copy(root_ / "state", root_ / "crashed",
             fs::copy_options::recursive);  // what a kill -9 leaves
  }
  auto manager = Open(Options(root_ / "crashed"));
  ASSERT_NE(manager, nullptr);
  std::this_thread::sleep_for(300ms);
  EXPECT_EQ(manager->Get(id)->state(), v1::SESSION_STATE_PAUSED)
      << manager->Get(id)->state_reason();
  EXPECT_EQ(manager->Delete(id).code(), core::StatusCode::kFailedPrecondition) << "stop it first";
  auto stopped = manager->Stop(id);
  ASSERT_TRUE(stopped.ok()) << stopped.status().ToString();
  EXPECT_EQ(stopped->state(), v1::SESSION_STATE_STOPPED);
  EXPECT_EQ(stopped->state_reason(), "stopped by a client while paused");
  EXPECT_TRUE(manager->Delete(id).ok());
}

TEST_F(SessionManagerTest, ACorruptedCheckpointIsRefusedByItsIdAndTheResumeFallsBack) {
  auto manager = Open(Options());
  ASSERT_NE(manager, nullptr);
  auto created = manager->Create(Request(1000, true, 5));
  ASSERT_TRUE(created.ok());
  const std::string id = created->id();
  WaitFor(*manager, id, [](const v1::Session& s) { return s.last_checkpoint_iteration() >= 10; }, "two checkpoints");
  const v1::Session stopped = *manager->Stop(id);
  const auto listed = manager->ListCheckpoints(id);
  ASSERT_TRUE(listed.ok());
  ASSERT_GE(listed->checkpoints_size(), 2);
  const v1::CheckpointInfo newest = listed->checkpoints(listed->checkpoints_size() - 1);
  const v1::CheckpointInfo previous = listed->checkpoints(listed->checkpoints_size() - 2);
  EXPECT_EQ(newest.iteration(), stopped.iteration());

  const fs::path path = root_ / "state" / "sessions" / id / "checkpoints" / (newest.checkpoint_id() + ".ckpt");
  {
    std::fstream file(path, std::ios::in | std::ios::out | std::ios::binary);
    file.seekp(100);
    file.put('\x5a');
  }
  v1::GetResultRequest request;
  request.set_session_id(id);
  request.set_checkpoint_id(newest.checkpoint_id());
  auto refused = manager->GetPatterns(request);
  ASSERT_EQ(refused.status().code(), core::StatusCode::kFailedPrecondition);
  // Named by its id: clients never see the state directory's paths (issue 15).
  EXPECT_NE(refused.status().message().find("checkpoint " + newest.checkpoint_id() + " refused"), std::string::npos)
      << refused.status().message();
  EXPECT_EQ(refused.status().message().find(root_.string()), std::string::npos) << refused.status().message();
  EXPECT_NE(refused.status().message().find("checksum mismatch"), std::string::npos);

  // Started again, it skips the corrupted checkpoint (with a warning naming it) and resumes from the previous one.
  ASSERT_TRUE(manager->Start(id).ok());
  WaitFor(*manager, id, [&](const v1::Session& s) { return s.iteration() > previous.iteration() + 1; }, "progress");
  ASSERT_TRUE(manager->Stop(id).ok());
  const auto events = History(*manager, id, 0);
  bool warned = false;
  for (const auto& e : events)
    warned |= e.has_warning() && e.warning().find("checkpoint " + newest.checkpoint_id()) != std::string::npos &&
              e.warning().find(root_.string()) == std::string::npos &&
              e.warning().find("falling back to the previous checkpoint " + previous.checkpoint_id()) != std::string::npos;
  EXPECT_TRUE(warned) << "a warning names the refused checkpoint (not its path) and the fallback";
  const auto states = StateReasons(events);
  EXPECT_TRUE(std::any_of(states.begin(), states.end(), [&](const std::string& s) {
    return s.find("resumed from checkpoint " + previous.checkpoint_id()) != std::string::npos;
  }));
}

TEST_F(SessionManagerTest, ALateWatcherGetsHistoryThenLiveEventsUntilTheEnd) {
  auto manager = Open(Options());
  ASSERT_NE(manager, nullptr);
  auto created = manager->Create(Request(14, true, 5));
  ASSERT_TRUE(created.ok());
  const std::string id = created->id();
  WaitFor(*manager, id, [](const v1::Session& s) { return s.iteration() >= 6; }, "six iterations");

  v1::WatchSessionRequest request;
  request.set_session_id(id);
  request.set_from_iteration(3);
  request.set_max_queue(65536);  // no coalescing: every event must arrive
  request.set_max_iteration_rate_hz(0);
  auto queue = manager->Watch(request);
  ASSERT_TRUE(queue.ok());
  std::atomic<int> notified{0};
  (*queue)->SetNotify([&] { ++notified; });
  std::vector<v1::SessionEvent> events;
  const auto deadline = std::chrono::steady_clock::now() + kTimeout;
  while (!(*queue)->Done() && std::chrono::steady_clock::now() < deadline) {
    v1::SessionEvent event;
    if ((*queue)->TryPop(&event))
      events.push_back(event);
    else
      std::this_thread::sleep_for(2ms);
  }
  ASSERT_TRUE((*queue)->Done()) << "the stream ends with the session";
  EXPECT_GT(notified.load(), 0);
  std::vector<int> iterations = Iterations(events);
  std::vector<int> expected;
  for (int i = 3; i < 14; ++i) expected.push_back(i);
  EXPECT_EQ(iterations, expected) << "history from iteration 3, then live, each iteration once";
  ASSERT_FALSE(events.empty());
  EXPECT_FALSE(events.front().live()) << "history first";
  EXPECT_TRUE(events.back().live());
  EXPECT_TRUE(events.back().has_state());
  EXPECT_EQ(events.back().state().state(), v1::SESSION_STATE_FINISHED);
  bool seen_live = false;
  for (const auto& e : events) {
    if (e.live()) seen_live = true;
    EXPECT_TRUE(!seen_live || e.live()) << "no history after live events";
  }

  // After the end: history only, then done at once; -1 = nothing.
  const auto replay = History(*manager, id, 10);
  EXPECT_EQ(Iterations(replay), (std::vector<int>{10, 11, 12, 13}));
  request.set_from_iteration(-1);
  auto live_only = manager->Watch(request);
  ASSERT_TRUE(live_only.ok());
  EXPECT_TRUE((*live_only)->Done());
}

TEST_F(SessionManagerTest, ASlowWatcherCoalescesIterationsButKeepsEveryOtherEvent) {
  auto manager = Open(Options());
  ASSERT_NE(manager, nullptr);
  auto created = manager->Create(Request(12, false, 5));
  ASSERT_TRUE(created.ok());
  v1::WatchSessionRequest request;
  request.set_session_id(created->id());
  request.set_from_iteration(-1);
  request.set_max_queue(1);
  auto queue = manager->Watch(request);
  ASSERT_TRUE(queue.ok());
  ASSERT_TRUE(manager->Start(created->id()).ok());
  WaitForState(*manager, created->id(), v1::SESSION_STATE_FINISHED);  // the watcher never read meanwhile
  std::vector<v1::SessionEvent> events;
  v1::SessionEvent event;
  while ((*queue)->TryPop(&event)) events.push_back(event);
  EXPECT_TRUE((*queue)->Done());
  int iteration_events = 0, metrics = 0, checkpoints = 0;
  std::int64_t represented = 0;
  for (const auto& e : events) {
    if (e.has_iteration()) ++iteration_events, represented += 1 + e.coalesced();
    metrics += e.has_metrics();
    checkpoints += e.has_checkpoint();
  }
  EXPECT_EQ(represented, 12) << "every iteration is either delivered or counted in `coalesced`";
  EXPECT_LT(iteration_events, 12);
  EXPECT_EQ(metrics, 4) << "metrics are never dropped";
  EXPECT_EQ(checkpoints, 3) << "checkpoints are never dropped";
  ASSERT_FALSE(events.empty());
  EXPECT_EQ(events.back().state().state(), v1::SESSION_STATE_FINISHED);
  EXPECT_EQ(events.back().live(), true);

  // A cancelled watcher gets nothing more.
  auto other = manager->Create(Request(4, false, 5));
  ASSERT_TRUE(other.ok());
  request.set_session_id(other->id());
  auto cancelled = manager->Watch(request);
  ASSERT_TRUE(cancelled.ok());
  (*cancelled)->Cancel();
  ASSERT_TRUE(manager->Start(other->id()).ok());
  WaitForState(*manager, other->id(), v1::SESSION_STATE_FINISHED);
  EXPECT_FALSE((*cancelled)->TryPop(&event));
  EXPECT_TRUE((*cancelled)->Done());
}

TEST_F(SessionManagerTest, ShutdownCheckpointsAndInterruptsAndTheNextOpenResumes) {
  std::string running_id, queued_id;
  int at_shutdown = 0;
  {
    DaemonOptions options = Options();
    options.max_running_virtual = 1;
    auto manager = Open(options);
    ASSERT_NE(manager, nullptr);
    auto running = manager->Create(Request(30, true, 1000));
    auto queued = manager->Create(Request(4, true, 5));
    ASSERT_TRUE(running.ok() && queued.ok());
    running_id = running->id();
    queued_id = queued->id();
    WaitFor(*manager, running_id, [](const v1::Session& s) { return s.iteration() >= 2; }, "two iterations");
    v1::WatchSessionRequest watch;
    watch.set_session_id(running_id);
    watch.set_from_iteration(-1);
    auto watcher = manager->Watch(watch);
    ASSERT_TRUE(watcher.ok());
    manager->Shutdown();
    manager->Shutdown();  // idempotent
    const v1::Session interrupted = *manager->Get(running_id);
    EXPECT_EQ(interrupted.state(), v1::SESSION_STATE_INTERRUPTED);
    EXPECT_EQ(interrupted.state_reason(), "daemon shutdown");
    at_shutdown = interrupted.iteration();
    EXPECT_EQ(interrupted.last_checkpoint_iteration(), at_shutdown) << "shutdown writes a checkpoint";
    EXPECT_EQ(manager->Get(queued_id)->state(), v1::SESSION_STATE_INTERRUPTED);
    const auto states = StateReasons(History(*manager, running_id, 0));
    EXPECT_EQ(states.back(), "SESSION_STATE_INTERRUPTED: daemon shutdown");
    v1::SessionEvent event;
    while ((*watcher)->TryPop(&event)) {
    }
    EXPECT_TRUE((*watcher)->Done()) << "watch streams end at shutdown";
    EXPECT_EQ(manager->Create(Request(4, false)).status().code(), core::StatusCode::kFailedPrecondition);
    EXPECT_EQ(manager->Start(queued_id).status().code(), core::StatusCode::kFailedPrecondition);
  }  // the destructor calls Shutdown again: harmless
  auto manager = Open(Options());
  ASSERT_NE(manager, nullptr);
  EXPECT_EQ(WaitForState(*manager, running_id, v1::SESSION_STATE_FINISHED).iteration(), 30);
  EXPECT_EQ(WaitForState(*manager, queued_id, v1::SESSION_STATE_FINISHED).iteration(), 4);
  const auto states = StateReasons(History(*manager, running_id, 0));
  const std::string resumed = "at iteration " + std::to_string(at_shutdown);
  EXPECT_TRUE(std::any_of(states.begin(), states.end(), [&](const std::string& s) {
    return s.find("resumed from checkpoint") != std::string::npos && s.find(resumed) != std::string::npos;
  }));
}

TEST_F(SessionManagerTest, EvaluateCodesAndSessionResultsOnTheVirtualRig) {
  auto manager = Open(Options());
  ASSERT_NE(manager, nullptr);
  v1::EvaluateRequest request;
  request.set_rig(rig_);
  request.mutable_patterns()->set_code("hamiltonian");
  request.mutable_decoder()->set_spec("zncc5");
  request.set_return_maps(true);
  auto evaluated = manager->rig_operations().Evaluate(request);
  ASSERT_TRUE(evaluated.ok()) << evaluated.status().ToString();
  EXPECT_EQ(evaluated->truth(), "simulator");
  EXPECT_GT(evaluated->metrics().valid_pixels(), 160 * 120 / 2);
  EXPECT_GT(evaluated->metrics().exact(), 0.0);
  EXPECT_EQ(evaluated->patterns().num_patterns(), 4);
  EXPECT_EQ(evaluated->patterns().num_columns(), 256);
  EXPECT_EQ(evaluated->patterns().rig(), rig_);
  EXPECT_EQ(evaluated->decoder().kind(), "zncc5");
  EXPECT_EQ(evaluated->error().values_size(), 160 * 120);
  EXPECT_EQ(evaluated->disparity().width(), 160);

  // The same patterns sent back explicitly score the same way (a fresh rig has fresh noise: close, not equal).
  v1::EvaluateRequest explicit_request = request;
  *explicit_request.mutable_patterns()->mutable_patterns() = evaluated->patterns();
  explicit_request.set_return_maps(false);
  auto again = manager->rig_operations().Evaluate(explicit_request);
  ASSERT_TRUE(again.ok()) << again.status().ToString();
  EXPECT_NEAR(again->metrics().exact(), evaluated->metrics().exact(), 0.1);
  EXPECT_EQ(again->error().values_size(), 0);

  // A session's patterns and decoder, with decoder tuning on the rig's own ground truth.
  auto created = manager->Create(Request(6, true, 5));
  ASSERT_TRUE(created.ok());
  WaitForState(*manager, created->id(), v1::SESSION_STATE_FINISHED);
  v1::EvaluateRequest from_session;
  from_session.set_rig(rig_);
  from_session.mutable_patterns()->mutable_session()->set_session_id(created->id());
  from_session.mutable_decoder()->mutable_session()->set_session_id(created->id());
  auto session_result = manager->rig_operations().Evaluate(from_session);
  ASSERT_TRUE(session_result.ok()) << session_result.status().ToString();
  EXPECT_EQ(session_result->patterns().session_id(), created->id());
  EXPECT_EQ(session_result->decoder().kind(), "zncc-nn3");
  from_session.mutable_decoder()->set_spec("zncc-nn3");
  from_session.mutable_decoder()->set_tune_iterations(3);
  auto tuned = manager->rig_operations().Evaluate(from_session);
  ASSERT_TRUE(tuned.ok()) << tuned.status().ToString();
  EXPECT_EQ(tuned->decoder().kind(), "zncc-nn3");

  // Bad arguments name their field.
  struct Case {
    const char* expected;
    std::function<void(v1::EvaluateRequest&)> change;
  } cases[] = {
      {"rig is required", [](auto& r) { r.clear_rig(); }},
      {"patterns.code must be one of", [](auto& r) { r.mutable_patterns()->set_code("debruijn"); }},
      {"patterns.num_patterns must be 4 for mps16", [](auto& r) { r.mutable_patterns()->set_code("mps16"), r.mutable_patterns()->set_num_patterns(5); }},
      {"patterns.num_patterns must be in [3, 5] for hamiltonian", [](auto& r) { r.mutable_patterns()->set_num_patterns(6); }},
      {"patterns.num_patterns for gray", [](auto& r) { r.mutable_patterns()->set_code("gray"), r.mutable_patterns()->set_num_patterns(5); }},
      {"patterns: one of", [](auto& r) { r.mutable_patterns()->Clear(); }},
      {"patterns.patterns.values must hold", [&](auto& r) {
         *r.mutable_patterns()->mutable_patterns() = evaluated->patterns();
         r.mutable_patterns()->mutable_patterns()->mutable_values()->RemoveLast();
       }},
      {"patterns.patterns.values[7] must be in [0, 1]", [&](auto& r) {
         *r.mutable_patterns()->mutable_patterns() = evaluated->patterns();
         r.mutable_patterns()->mutable_patterns()->set_values(7, 1.5f);
       }},
      {"patterns.patterns.num_columns must equal the rig's N = 256", [&](auto& r) {
         r.mutable_patterns()->mutable_patterns()->set_num_patterns(2);
         r.mutable_patterns()->mutable_patterns()->set_num_columns(128);
       }},
      {"patterns.session: session \"s-nope\" not found", [](auto& r) { r.mutable_patterns()->mutable_session()->set_session_id("s-nope"); }},
      {"decoder.spec", [](auto& r) { r.mutable_decoder()->set_spec("nn"); }},
      {"decoder.weights.num_patterns", [](auto& r) {
         r.mutable_decoder()->mutable_weights()->set_kind("zncc");
         r.mutable_decoder()->mutable_weights()->set_num_patterns(3);
       }},
      {"decoder.tune_iterations must be in [0, 100000]", [](auto& r) { r.mutable_decoder()->set_tune_iterations(-1); }},
      {"decoder.tune_iterations needs a zncc-nn decoder", [](auto& r) { r.mutable_decoder()->set_tune_iterations(2); }},
      {"options.max_column must be -1", [](auto& r) { r.mutable_options()->set_max_column(300); }},
      {"options.min_column must be <= options.max_column", [](auto& r) {
         r.mutable_options()->set_min_column(20), r.mutable_options()->set_max_column(10);
       }},
      {"options.min_score must be in [-1, 1]", [](auto& r) { r.mutable_options()->set_min_score(2); }},
  };
  for (const Case& c : cases) {
    v1::EvaluateRequest bad = request;
    c.change(bad);
    auto refused = manager->rig_operations().Evaluate(bad);
    ASSERT_FALSE(refused.ok()) << c.expected;
    EXPECT_NE(refused.status().message().find(c.expected), std::string::npos)
        << "expected '" << c.expected << "' in: " << refused.status().message();
  }
  // No decoder: the daemon's default (DecoderOrDefault), untrained, or ZNCC-NN_5 when tuned.
  v1::EvaluateRequest defaulted = request;
  defaulted.clear_decoder();
  auto untrained = manager->rig_operations().Evaluate(defaulted);
  ASSERT_TRUE(untrained.ok()) << untrained.status().ToString();
  EXPECT_EQ(untrained->decoder().kind(), core::kDefaultDecoderSpec);
  defaulted.mutable_decoder()->set_tune_iterations(2);
  auto tuned_default = manager->rig_operations().Evaluate(defaulted);
  ASSERT_TRUE(tuned_default.ok()) << tuned_default.status().ToString();
  EXPECT_EQ(tuned_default->decoder().kind(), core::kDefaultTunedDecoderSpec);
  EXPECT_GT(tuned_default->decoder().params_size(), 0);
}

TEST_F(SessionManagerTest, DecodeUploadedFramesIntoACorrespondenceMap) {
  auto manager = Open(Options());
  ASSERT_NE(manager, nullptr);
  v1::EvaluateRequest evaluate;
  evaluate.set_rig(rig_);
  evaluate.mutable_patterns()->set_code("mps16");
  evaluate.mutable_decoder()->set_spec("zncc5");
  auto evaluated = manager->rig_operations().Evaluate(evaluate);
  ASSERT_TRUE(evaluated.ok()) << evaluated.status().ToString();
  const v1::PatternSet& patterns = evaluated->patterns();

  // Capture the patterns ourselves and upload the frames, as a client with its own camera would.
  auto rig = devices::CreateRig(rig_);
  ASSERT_TRUE(rig.ok());
  ASSERT_TRUE((*rig)->Acquire("test").ok());
  core::PatternSet set(patterns.num_patterns(), patterns.num_columns());
  std::copy(patterns.values().begin(), patterns.values().end(), set.values().begin());
  auto images = (*rig)->Capture("test", set);
  ASSERT_TRUE(images.ok());
  v1::DecodeRequest request;
  *request.mutable_patterns()->mutable_patterns() = patterns;
  request.mutable_decoder()->set_spec("zncc5");
  for (const auto& image : *images) {
    v1::Frame* frame = request.add_images();
    frame->set_width(image.width);
    frame->set_height(image.height);
    frame->set_format(v1::PIXEL_FORMAT_GRAY8);
    frame->set_bit_depth(8);
    std::string bytes(image.pixels.size(), '\0');
    for (std::size_t i = 0; i < bytes.size(); ++i) bytes[i] = static_cast<char>(std::lround(image.pixels[i] * 255.0f));
    frame->set_data(bytes);
  }
  auto decoded = manager->rig_operations().Decode(request);
  ASSERT_TRUE(decoded.ok()) << decoded.status().ToString();
  EXPECT_EQ(decoded->width(), 160);
  EXPECT_EQ(decoded->height(), 120);
  ASSERT_EQ(decoded->column_size(), 160 * 120);
  EXPECT_GT(decoded->decided_pixels(), 160 * 120 / 2);
  EXPECT_EQ(decoded->score().values_size(), 160 * 120);
  for (int p = 0; p < decoded->column_size(); ++p) {
    const int column = decoded->column(p);
    if (column < 0) {
      ASSERT_TRUE(std::isnan(decoded->disparity().values(p)));
    } else {
      ASSERT_LT(column, 256);
      ASSERT_FLOAT_EQ(decoded->disparity().values(p), static_cast<float>(column - p % 160));
    }
  }

  // The same frames as 16-bit and float decode to the same columns.
  v1::DecodeRequest as_float = request;
  for (int k = 0; k < as_float.images_size(); ++k) {
    v1::Frame* frame = as_float.mutable_images(k);
    std::string bytes(frame->data().size() * 4, '\0');
    for (std::size_t i = 0; i < frame->data().size(); ++i) {
      const float v = static_cast<float>(static_cast<unsigned char>(frame->data()[i])) / 255.0f;
      std::memcpy(bytes.data() + 4 * i, &v, 4);
    }
    frame->set_format(v1::PIXEL_FORMAT_GRAY32F_LE);
    frame->set_data(bytes);
  }
  auto float_decoded = manager->rig_operations().Decode(as_float);
  ASSERT_TRUE(float_decoded.ok()) << float_decoded.status().ToString();
  EXPECT_EQ(float_decoded->decided_pixels(), decoded->decided_pixels());
  v1::DecodeRequest as_16 = request;
  for (int k = 0; k < as_16.images_size(); ++k) {
    v1::Frame* frame = as_16.mutable_images(k);
    std::string bytes(frame->data().size() * 2, '\0');
    for (std::size_t i = 0; i < frame->data().size(); ++i) bytes[2 * i + 1] = frame->data()[i];  // v * 256, LE
    frame->set_format(v1::PIXEL_FORMAT_GRAY16_LE);
    frame->set_bit_depth(16);
    frame->set_data(bytes);
  }
  auto decoded_16 = manager->rig_operations().Decode(as_16);
  ASSERT_TRUE(decoded_16.ok()) << decoded_16.status().ToString();
  EXPECT_GT(decoded_16->decided_pixels(), 160 * 120 / 2);
  // The one frame codec's value checks (tuner.proto): a 12-bit frame's level
  // above 4095, a float outside [0, 1]. Both passed before (issue 14).
  v1::DecodeRequest above_depth = as_16;
  above_depth.mutable_images(1)->set_bit_depth(12);  // levels v * 256 reach 65280
  auto refused_level = manager->rig_operations().Decode(above_depth);
  ASSERT_FALSE(refused_level.ok());
  EXPECT_NE(refused_level.status().message().find("images[1].data: GRAY16_LE pixel"), std::string::npos)
      << refused_level.status().message();
  EXPECT_NE(refused_level.status().message().find("above 2^12 - 1"), std::string::npos) << refused_level.status().message();
  v1::DecodeRequest above_one = as_float;
  {
    const float v = 1.5f;
    std::memcpy(above_one.mutable_images(2)->mutable_data()->data() + 4 * 7, &v, 4);
  }
  auto refused_float = manager->rig_operations().Decode(above_one);
  ASSERT_FALSE(refused_float.ok());
  EXPECT_NE(refused_float.status().message().find("images[2].data: FLOAT32_LE pixel 7 is 1.5; values must be in [0, 1]"),
            std::string::npos)
      << refused_float.status().message();

  // Naming the code with the projector's N instead of uploading the patterns decodes identically.
  v1::DecodeRequest by_code = request;
  by_code.mutable_patterns()->set_code("mps16");
  by_code.set_num_columns(patterns.num_columns());
  auto decoded_by_code = manager->rig_operations().Decode(by_code);
  ASSERT_TRUE(decoded_by_code.ok()) << decoded_by_code.status().ToString();
  ASSERT_EQ(decoded_by_code->column_size(), decoded->column_size());
  for (int p = 0; p < decoded->column_size(); ++p) ASSERT_EQ(decoded_by_code->column(p), decoded->column(p)) << p;

  struct Case {
    const char* expected;
    std::function<void(v1::DecodeRequest&)> change;
  } cases[] = {
      {"images must hold K = 4 frames", [](auto& r) { r.mutable_images()->RemoveLast(); }},
      {"images[1] must be 160 x 120", [](auto& r) { r.mutable_images(1)->set_width(80); }},
      {"images[2].data must hold width x height x 1 = 19200 bytes", [](auto& r) { r.mutable_images(2)->mutable_data()->pop_back(); }},
      {"images[0].format must be", [](auto& r) { r.mutable_images(0)->set_format(v1::PIXEL_FORMAT_UNSPECIFIED); }},
      {"images[3].bit_depth must be in [1, 8]", [](auto& r) { r.mutable_images(3)->set_bit_depth(12); }},
      {"decoder.tune_iterations must be 0", [](auto& r) { r.mutable_decoder()->set_tune_iterations(5); }},
      {"num_columns must be in [8, 8192] when patterns.code is given", [](auto& r) { r.mutable_patterns()->set_code("mps16"); }},
      {"num_columns must be in [8, 8192] when patterns.code is given", [](auto& r) {
         r.mutable_patterns()->set_code("mps16");
         r.set_num_columns(4);  // core's kMinColumns is 8: 4 passed the old [2, 65536] and failed later
       }},
  };
  for (const Case& c : cases) {
    v1::DecodeRequest bad = request;
    c.change(bad);
    auto refused = manager->rig_operations().Decode(bad);
    ASSERT_FALSE(refused.ok()) << c.expected;
    EXPECT_EQ(refused.status().code(), core::StatusCode::kInvalidArgument);
    EXPECT_NE(refused.status().message().find(c.expected), std::string::npos)
        << "expected '" << c.expected << "' in: " << refused.status().message();
  }
}

// Session names count code points, as the Tuner service does (issue 14): 128 x
// "e-acute" (256 bytes) was refused by the daemon after the service let it pass.
TEST_F(SessionManagerTest, SessionNamesCountCharactersNotBytes) {
  auto manager = Open(Options());
  ASSERT_NE(manager, nullptr);
  std::string accented;
  for (int i = 0; i < 128; ++i) accented += "\xC3\xA9";
  v1::CreateSessionRequest request = Request(5, false);
  request.set_name(accented);
  auto created = manager->Create(request);
  ASSERT_TRUE(created.ok()) << created.status().ToString();
  EXPECT_EQ(created->name(), accented);
  request.set_name(accented + "\xC3\xA9");
  auto refused = manager->Create(request);
  EXPECT_EQ(refused.status().code(), core::StatusCode::kInvalidArgument);
  EXPECT_EQ(refused.status().message(), "name: at most 128 characters, got 129");
}

TEST_F(SessionManagerTest, AnUnreadableSessionFolderIsSkippedNotFatal) {
  std::string id;
  {
    auto manager = Open(Options());
    ASSERT_NE(manager, nullptr);
    auto created = manager->Create(Request(4, false));
    ASSERT_TRUE(created.ok());
    id = created->id();
  }
  fs::create_directories(root_ / "state" / "sessions" / "s-garbage");
  std::ofstream(root_ / "state" / "sessions" / "s-garbage" / "session.json") << "{broken";
  auto manager = Open(Options());
  ASSERT_NE(manager, nullptr);
  const auto sessions = manager->List({});
  ASSERT_EQ(sessions.size(), 1u);
  EXPECT_EQ(sessions[0].id(), id);
  EXPECT_EQ(sessions[0].state(), v1::SESSION_STATE_CREATED);
  EXPECT_EQ(sessions[0].name(), "test session");
  EXPECT_EQ(sessions[0].spec().iterations(), 4);
}

}  // namespace
}  // namespace sltune::server
