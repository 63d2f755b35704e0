// Issue 6 in the daemon: the CheckRig RPC over an in-process server (real
// session manager, virtual rigs), the rig's capture counters in sessions
// (Session and PhaseTimes), and a remote rig whose agent lease is held by
// another daemon, refused when the session acquires it.
//
// Rigs are the quarter-size board (160 x 120 camera, N = 256). Waits are
// generous polls; nothing asserts on wall-clock time.
#include <gtest/gtest.h>
#include <gmock/gmock.h>

#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "../../devices/src/remote/agent_service.h"
#include "../devices/small_board.h"
#include "session_manager_testing.h"
#include "sltune/devices/rig.h"
#include "sltune/devices/sim/virtual_rig.h"
#include "sltune/server/session_manager.h"
#include "tuner_server.h"
#include "small_sessions.h"
#include "tuner_service_test_util.h"

namespace sltune::server {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

// The small board as a scene file, with changes.
class SceneFile {
 public:
  explicit SceneFile(const std::string& name, const std::function<void(nlohmann::json&)>& change = {})
      : path_(sltune::testing::TempRoot() / ("sltune-check-" + name + "-" + std::to_string(::getpid()) + ".json")) {
    nlohmann::json scene = sltune::testing::SmallBoardScene();
    if (change) change(scene);
    spec_ = sltune::testing::WriteSceneFile(path_, scene);
  }
  ~SceneFile() {
    std::error_code ignored;
    fs::remove(path_, ignored);
  }
  const std::string& spec() const { return spec_; }

 private:
  fs::path path_;
  std::string spec_;
};

v1::TuningSpec TinyCheckSpec(int iterations) {
  v1::TuningSpec spec;
  spec.set_num_patterns(3);
  spec.set_decoder("zncc3");
  spec.set_iterations(iterations);
  spec.set_minibatch_fraction(0.3);
  spec.set_ground_truth_interval(1000);  // ground truth and Jacobian once: cheap iterations
  spec.set_jacobian_interval(1000);
  spec.set_eval_interval(0);
  return spec;
}

v1::CheckRigRequest CheckRequest(const std::string& spec) {
  v1::CheckRigRequest request;
  request.set_spec(spec);
  return request;
}

std::vector<v1::SessionEvent> History(SessionManager& manager, const std::string& id) {
  v1::WatchSessionRequest request;
  request.set_session_id(id);
  request.set_from_iteration(0);
  request.set_max_queue(65536);
  request.set_max_iteration_rate_hz(0);  // every iteration
  return test_sessions::RecordedEvents(manager, request);
}

v1::Session WaitFor(SessionManager& manager, const std::string& id, const std::function<bool(const v1::Session&)>& done) {
  return test_sessions::WaitForSession(manager, id, done, "the session", std::chrono::seconds(300));
}

bool Ended(const v1::Session& s) {
  return s.state() == v1::SESSION_STATE_FINISHED || s.state() == v1::SESSION_STATE_FAILED ||
         s.state() == v1::SESSION_STATE_STOPPED;
}

// ---- CheckRig over the API ------------------------------------------------------

class CheckRigApiTest : public InProcessDaemonTest {
 protected:
  void SetUp() override {
    DaemonOptions options;
    options.exclusive_rigs = {exclusive_.spec()};  // stands in for a physical rig
    StartDaemon(options);
  }

  grpc::Status Check(const v1::CheckRigRequest& request, v1::RigCheckReport* report) {
    return Call(*stub_, &v1::Tuner::Stub::CheckRig, request, report);
  }
  v1::RigInfo Rig(const std::string& spec) {
    v1::GetRigRequest request;
    request.set_spec(spec);
    v1::RigInfo info;
    const grpc::Status status = Call(*stub_, &v1::Tuner::Stub::GetRig, request, &info);
    EXPECT_TRUE(status.ok()) << status.error_message();
    return info;
  }

  SceneFile board_{"board"};
  SceneFile exclusive_{"exclusive"};
};

TEST_F(CheckRigApiTest, MeasuresAVirtualRig) {
  v1::RigCheckReport report;
  const grpc::Status status = Check(CheckRequest(board_.spec()), &report);
  ASSERT_TRUE(status.ok()) << status.error_message();
  // The geometry is the rig's own description.
  const v1::RigInfo described = Rig(board_.spec());
  EXPECT_EQ(report.rig().spec(), board_.spec());
  EXPECT_EQ(report.rig().kind(), "sim");
  EXPECT_TRUE(report.rig().is_virtual());
  EXPECT_EQ(report.rig().state(), v1::RIG_STATE_AVAILABLE);  // after the check
  EXPECT_EQ(report.rig().camera_width(), described.camera_width());
  EXPECT_EQ(report.rig().camera_height(), described.camera_height());
  EXPECT_EQ(report.rig().projector_columns(), described.projector_columns());
  EXPECT_EQ(report.rig().bit_depth(), described.bit_depth());
  EXPECT_EQ(report.rig().camera_width(), 160);
  EXPECT_EQ(report.rig().projector_columns(), 256);
  // Captures: 2 levels + 8 noise frames + a ground truth + a Jacobian.
  EXPECT_GT(report.captures(), 2 + 8);
  EXPECT_GT(report.seconds(), 0);
  EXPECT_NEAR(report.capture_rate_hz(), static_cast<double>(report.captures()) / report.seconds(),
              1e-9 * report.capture_rate_hz());
  // The virtual rig has no latency to measure and drops nothing.
  EXPECT_EQ(report.latency_frames(), -1);
  EXPECT_EQ(report.dropped_frames(), 0);
  EXPECT_EQ(report.retried_frames(), 0);
  // Levels, from the board preset's radiometry (docs/virtual-rig.md): a pixel
  // reads albedo * (E + ambient), exposure and gain 1, with E the projector's
  // irradiance, power * radiance * cos / d^2 = 0.7 .. 1.05 radiance on this
  // board (about 1 m away, tilted 10 degrees), ambient 0.02, radiance =
  // 0.01 + 0.99 q^2.2. The albedo is random in [0.1, 0.95], its median in
  // [0.35, 0.7]. So the median white is in [0.35 * 0.72, 0.7 * 1.07] =
  // [0.25, 0.75], the median black in [0.35 * 0.027, 0.7 * 0.031] = [0.009,
  // 0.022], and the contrast (0.99 E times the albedo) in [0.24, 0.73].
  EXPECT_GT(report.black_level(), 0.005) << report.DebugString();
  EXPECT_LT(report.black_level(), 0.03) << report.DebugString();
  EXPECT_GT(report.white_level(), 0.25) << report.DebugString();
  EXPECT_LT(report.white_level(), 0.75) << report.DebugString();
  EXPECT_DOUBLE_EQ(report.contrast(), report.white_level() - report.black_level());
  EXPECT_GT(report.contrast(), 0.24) << report.DebugString();
  EXPECT_LT(report.contrast(), 0.73) << report.DebugString();
  EXPECT_GT(report.lit_fraction(), 0.5);
  EXPECT_LT(report.saturated_fraction(), 0.01);  // at most 0.95 * 1.07: hardly a pixel at full scale
  // Noise at mid-grey (q = 0.5: radiance 0.225, so a median level of 0.06 ..
  // 0.18 of full scale): shot noise with a 10000 e- full well gives
  // sqrt(600 .. 1800) e- = 0.63 .. 1.08 counts at 8 bits; 4 e- of read noise
  // and the quantisation (0.29 counts) add a little in quadrature.
  EXPECT_GT(report.noise_counts(), 0.5) << report.DebugString();
  EXPECT_LT(report.noise_counts(), 1.3) << report.DebugString();
  EXPECT_NEAR(report.noise_counts(), report.noise() * 255, 1e-9);
  // The preset's slight defocus (sigma 0.6 columns) stays inside B = 7.
  ASSERT_TRUE(report.support_measured());
  EXPECT_EQ(report.stride(), 7);
  EXPECT_GE(report.column_support(), 1);
  EXPECT_LT(report.column_support(), 7);
  EXPECT_TRUE(report.jacobian_exact());
  EXPECT_GT(report.truth_pixels(), 160 * 120 / 2);
  EXPECT_TRUE(report.warnings().empty()) << report.DebugString();
  // The check gave the rig back: a session could take it now.
  EXPECT_EQ(Rig(board_.spec()).state(), v1::RIG_STATE_AVAILABLE);
}

TEST_F(CheckRigApiTest, ABlurredProjectorOrASmallStrideIsNotExact) {
  // Defocus sigma 3 columns: the response spans about +-2.5 sigma, beyond B = 7.
  SceneFile blurred("blurred", [](nlohmann::json& scene) { scene["projector"]["defocus"] = 3.0; });
  v1::RigCheckReport report;
  ASSERT_TRUE(Check(CheckRequest(blurred.spec()), &report).ok());
  ASSERT_TRUE(report.support_measured());
  EXPECT_GE(report.column_support(), 7) << report.DebugString();
  EXPECT_FALSE(report.jacobian_exact());
  EXPECT_THAT(report.warnings(), ::testing::Contains(HasSubstr("reaches stride B = 7")));
  // The sharp board at B = 2: the centre column and its neighbours do not fit in 2.
  v1::CheckRigRequest small_stride = CheckRequest(board_.spec());
  small_stride.set_stride(2);
  ASSERT_TRUE(Check(small_stride, &report).ok());
  EXPECT_EQ(report.stride(), 2);
  EXPECT_GE(report.column_support(), 2) << report.DebugString();
  EXPECT_FALSE(report.jacobian_exact());
}

TEST_F(CheckRigApiTest, WithoutTheSupportTheCheckCapturesLevelsAndNoiseOnly) {
  v1::CheckRigRequest request = CheckRequest(board_.spec());
  request.set_noise_frames(4);
  request.set_measure_support(false);
  v1::RigCheckReport report;
  ASSERT_TRUE(Check(request, &report).ok());
  EXPECT_EQ(report.captures(), 2 + 4);
  EXPECT_FALSE(report.support_measured());
  EXPECT_FALSE(report.jacobian_exact());
  EXPECT_GT(report.noise(), 0);
}

TEST_F(CheckRigApiTest, BadArgumentsNameTheFieldAndRange) {
  v1::RigCheckReport report;
  struct Bad {
    std::function<void(v1::CheckRigRequest&)> change;
    std::string text;
  };
  const std::vector<Bad> bad = {
      {[](v1::CheckRigRequest& r) { r.set_spec(""); }, "spec: required"},
      {[](v1::CheckRigRequest& r) { r.set_noise_frames(1); }, "noise_frames: must be in [2, 32], got 1"},
      {[](v1::CheckRigRequest& r) { r.set_noise_frames(33); }, "noise_frames: must be in [2, 32], got 33"},
      {[](v1::CheckRigRequest& r) { r.set_stride(1); }, "stride: must be in [2, 64], got 1"},
      {[](v1::CheckRigRequest& r) { r.set_stride(65); }, "stride: must be in [2, 64], got 65"},
  };
  for (const Bad& b : bad) {
    v1::CheckRigRequest request = CheckRequest(board_.spec());
    b.change(request);
    const grpc::Status status = Check(request, &report);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << b.text;
    EXPECT_THAT(status.error_message(), HasSubstr(b.text));
  }
  // Unknown rigs: the same code and reason as GetRig gives.
  for (const std::string spec : {"sim:no-such-preset", "nosuchkind:0"}) {
    v1::GetRigRequest get;
    get.set_spec(spec);
    v1::RigInfo info;
    const grpc::Status described = Call(*stub_, &v1::Tuner::Stub::GetRig, get, &info);
    const grpc::Status checked = Check(CheckRequest(spec), &report);
    ASSERT_FALSE(checked.ok()) << spec;
    EXPECT_TRUE(checked.error_code() == grpc::StatusCode::NOT_FOUND ||
                checked.error_code() == grpc::StatusCode::INVALID_ARGUMENT)
        << spec << ": " << checked.error_code();
    EXPECT_EQ(checked.error_code(), described.error_code()) << spec;
    EXPECT_THAT(checked.error_message(), HasSubstr(spec));
  }
}

TEST_F(CheckRigApiTest, ABusyPhysicalRigIsFailedPreconditionNamingItsHolder) {
  v1::CreateSessionRequest create;
  create.set_rig(exclusive_.spec());
  *create.mutable_spec() = TinyCheckSpec(1000000);
  create.set_start(true);
  v1::Session session;
  ASSERT_TRUE(Call(*stub_, &v1::Tuner::Stub::CreateSession, create, &session).ok());
  WaitFor(*manager_, session.id(), [](const v1::Session& s) { return s.state() == v1::SESSION_STATE_RUNNING; });
  v1::CheckRigRequest request = CheckRequest(exclusive_.spec());
  request.set_measure_support(false);
  v1::RigCheckReport report;
  const grpc::Status busy = Check(request, &report);
  EXPECT_EQ(busy.error_code(), grpc::StatusCode::FAILED_PRECONDITION) << busy.error_message();
  EXPECT_THAT(busy.error_message(), HasSubstr(session.id()));
  // The session was not disturbed, and once it stops the check takes the rig and gives it back.
  EXPECT_EQ(Rig(exclusive_.spec()).holder(), session.id());
  ASSERT_TRUE(Call(*stub_, &v1::Tuner::Stub::StopSession, [&] {
                v1::SessionRequest id;
                id.set_session_id(session.id());
                return id;
              }(), &session).ok());
  const grpc::Status free = Check(request, &report);
  ASSERT_TRUE(free.ok()) << free.error_message();
  EXPECT_FALSE(report.rig().is_virtual());  // it stands in for a physical rig
  EXPECT_EQ(report.rig().state(), v1::RIG_STATE_AVAILABLE);
  EXPECT_EQ(report.rig().holder(), "");
  EXPECT_EQ(Rig(exclusive_.spec()).holder(), "");
  EXPECT_EQ(Rig(exclusive_.spec()).state(), v1::RIG_STATE_AVAILABLE);
}

// ---- capture counters in sessions ----------------------------------------------------

// A device that throws away the first frame of every capture and grabs it
// again (like a projector-camera rig whose frame code caught a stale frame):
// each capture really captures K + 1 images and returns K.
class DroppingRig final : public devices::Rig {
 public:
  explicit DroppingRig(std::unique_ptr<devices::Rig> inner) : inner_(std::move(inner)) { (void)inner_->Acquire("dropping"); }
  std::atomic<long long> calls{0};

 protected:
  devices::RigDescription DoDescribe() const override { return inner_->Describe(); }
  core::StatusOr<std::vector<devices::CameraImage>> DoCapture(const core::PatternSet& patterns,
                                                              const devices::CaptureOptions& options) override {
    core::PatternSet first(1, patterns.num_columns());
    for (int n = 0; n < patterns.num_columns(); ++n) first.at(0, n) = patterns.at(0, n);
    auto stale = inner_->Capture("dropping", first, options);  // the frame that is dropped
    if (!stale.ok()) return stale.status();
    ++calls;
    return inner_->Capture("dropping", patterns, options);
  }
  devices::CaptureStats DoCaptureStats(devices::CaptureStats counted) const override {
    counted.dropped = calls.load();
    counted.retried = calls.load();
    return counted;
  }

 private:
  std::unique_ptr<devices::Rig> inner_;
};

class CaptureStatsTest : public ::testing::Test {
 protected:
  DaemonOptions Options() const {
    DaemonOptions options;
    options.state_dir = dir_.path() / "state";
    options.default_checkpoint_interval = 5;
    options.scene_dirs = test_sessions::TestSceneDirs();
    return options;
  }
  SceneFile board_{"stats"};
  testing::TempDir dir_;
};

TEST_F(CaptureStatsTest, AVirtualSessionReportsAPositiveRateAndNothingDropped) {
  auto manager = SessionManager::Open(Options());
  ASSERT_TRUE(manager.ok()) << manager.status().ToString();
  v1::CreateSessionRequest create;
  create.set_rig(board_.spec());
  *create.mutable_spec() = TinyCheckSpec(6);
  create.set_start(true);
  auto created = (*manager)->Create(create);
  ASSERT_TRUE(created.ok()) << created.status().ToString();
  const v1::Session done = WaitFor(**manager, created->id(), Ended);
  ASSERT_EQ(done.state(), v1::SESSION_STATE_FINISHED) << done.error();
  EXPECT_GT(done.capture_rate_hz(), 0);
  EXPECT_GT(done.capture_seconds(), 0);
  EXPECT_EQ(done.dropped_frames(), 0);
  EXPECT_EQ(done.retried_frames(), 0);
  // Every image the job captured went through the rig: rate x seconds = captures.
  EXPECT_EQ(std::llround(done.capture_rate_hz() * done.capture_seconds()), done.captures());
  int iterations = 0;
  for (const v1::SessionEvent& event : History(**manager, done.id())) {
    if (!event.has_iteration()) continue;
    ++iterations;
    EXPECT_GT(event.iteration().times().capture_rate_hz(), 0) << event.DebugString();
    EXPECT_EQ(event.iteration().times().dropped_frames(), 0);
    EXPECT_EQ(event.iteration().times().retried_frames(), 0);
  }
  EXPECT_EQ(iterations, 6);
}

TEST_F(CaptureStatsTest, DroppedFramesAddUpOverIterationsAndRuns) {
  DaemonOptions options = Options();
  options.exclusive_rigs = {board_.spec()};
  DroppingRig* device = nullptr;
  auto manager = OpenSessionManagerWithRigFactory(
      options,
      [&](const std::string& spec, const devices::RigOpenOptions& limits) -> core::StatusOr<std::unique_ptr<devices::Rig>> {
        auto inner = devices::CreateRig(spec, limits);
        if (!inner.ok()) return inner.status();
        auto rig = std::make_unique<DroppingRig>(std::move(*inner));
        device = rig.get();
        return std::unique_ptr<devices::Rig>(std::move(rig));
      });
  ASSERT_TRUE(manager.ok()) << manager.status().ToString();
  v1::CreateSessionRequest create;
  create.set_rig(board_.spec());
  *create.mutable_spec() = TinyCheckSpec(1000000);
  create.set_start(true);
  auto created = (*manager)->Create(create);
  ASSERT_TRUE(created.ok()) << created.status().ToString();
  const std::string id = created->id();

  // First run: stop after a few iterations.
  WaitFor(**manager, id, [](const v1::Session& s) { return s.iteration() >= 3; });
  auto stopped = (*manager)->Stop(id);
  ASSERT_TRUE(stopped.ok()) << stopped.status().ToString();
  ASSERT_NE(device, nullptr);
  const long long first_run = device->calls.load();
  EXPECT_GT(first_run, 0);
  EXPECT_EQ(stopped->dropped_frames(), first_run);
  EXPECT_EQ(stopped->retried_frames(), first_run);
  EXPECT_GT(stopped->capture_rate_hz(), 0);
  long long per_iteration = 0;
  for (const v1::SessionEvent& event : History(**manager, id))
    if (event.has_iteration()) per_iteration += event.iteration().times().dropped_frames();
  EXPECT_EQ(per_iteration, first_run) << "every capture of the run happens within some iteration";

  // Second run (resumed from the stop checkpoint): the totals carry on.
  ASSERT_TRUE((*manager)->Start(id).ok());
  const int resumed_at = stopped->iteration();
  WaitFor(**manager, id, [&](const v1::Session& s) {
    return s.state() == v1::SESSION_STATE_RUNNING && s.iteration() >= resumed_at + 3;
  });
  stopped = (*manager)->Stop(id);
  ASSERT_TRUE(stopped.ok()) << stopped.status().ToString();
  const long long both_runs = device->calls.load();
  EXPECT_GT(both_runs, first_run);
  EXPECT_EQ(stopped->dropped_frames(), both_runs);
  EXPECT_EQ(stopped->retried_frames(), both_runs);
  EXPECT_GT(stopped->capture_seconds(), 0);
  // The totals survive a daemon restart (they are part of status.json).
  manager->reset();
  auto reopened = SessionManager::Open(options);
  ASSERT_TRUE(reopened.ok()) << reopened.status().ToString();
  auto loaded = (*reopened)->Get(id);
  ASSERT_TRUE(loaded.ok());
  EXPECT_EQ(loaded->dropped_frames(), both_runs);
  EXPECT_DOUBLE_EQ(loaded->capture_seconds(), stopped->capture_seconds());
}

// ---- a remote rig another daemon holds ----------------------------------------------------

TEST(RemoteRigSession, AnotherDaemonsLeaseFailsTheSessionAtAcquireNamingTheHolder) {
  devices::remote::AgentOptions agent_options;
  agent_options.listen = "127.0.0.1:0";
  agent_options.insecure_loopback = true;
  agent_options.lease_ttl_s = 0.5;
  auto agent = devices::remote::AgentServer::Start(devices::SmallBoard(), agent_options);
  ASSERT_TRUE(agent.ok()) << agent.status().ToString();
  const std::string spec = "remote:" + (*agent)->address() + "?insecure_loopback=1&retry_budget=30&backoff=0.05";
  // The other daemon: its own RemoteRig on the same agent, holding it.
  auto other = devices::CreateRig(spec);
  ASSERT_TRUE(other.ok()) << other.status().ToString();
  ASSERT_TRUE((*other)->Acquire("other-daemon-session").ok());

  testing::TempDir dir;
  DaemonOptions options;
  options.state_dir = dir.path() / "state";
  options.scene_dirs = test_sessions::TestSceneDirs();
  auto manager = SessionManager::Open(options);
  ASSERT_TRUE(manager.ok()) << manager.status().ToString();
  v1::CreateSessionRequest create;
  create.set_rig(spec);
  *create.mutable_spec() = TinyCheckSpec(5);
  create.set_start(true);
  create.set_wait_for_rig(true);
  auto created = (*manager)->Create(create);
  ASSERT_TRUE(created.ok()) << created.status().ToString();
  const v1::Session failed = WaitFor(**manager, created->id(), Ended);
  EXPECT_EQ(failed.state(), v1::SESSION_STATE_FAILED);
  EXPECT_THAT(failed.error(), HasSubstr("leased by 'other-daemon-session"));
  EXPECT_THAT(failed.error(), HasSubstr("cannot take the agent's lease"));
  EXPECT_EQ(failed.captures(), 0) << "refused at Acquire, before any capture";
  // A check is refused the same way; once the other daemon lets go, it measures the remote rig.
  v1::CheckRigRequest check = CheckRequest(spec);
  check.set_measure_support(false);
  auto refused = (*manager)->rig_operations().CheckRig(check);
  EXPECT_EQ(refused.status().code(), core::StatusCode::kFailedPrecondition);
  EXPECT_THAT(refused.status().message(), HasSubstr("leased by 'other-daemon-session"));
  ASSERT_TRUE((*other)->Release("other-daemon-session").ok());
  auto report = (*manager)->rig_operations().CheckRig(check);
  ASSERT_TRUE(report.ok()) << report.status().ToString();
  EXPECT_EQ(report->rig().kind(), "remote");
  EXPECT_EQ(report->rig().camera_width(), 160);
  EXPECT_EQ(report->captures(), 2 + 8);
  EXPECT_EQ(report->dropped_frames(), 0);
  (*manager)->Shutdown();
}

}  // namespace
}  // namespace sltune::server
