// Issue 15, section 2: no request runs unbounded blocking work. Opening a rig
// a client names waits at most rig_open_timeout_s (a remote spec's own
// connect_timeout is cut to it); rig opens run on their own small pool with a
// bounded queue, so slow or unreachable rigs never starve the io pool; a
// shutdown ends every rig wait at once and answers the calls UNAVAILABLE; and
// ListRigs/GetRig read scene files outside the manager's lock.
//
// The remote rigs here name a loopback port that is bound but not listening:
// the agent client waits for it (wait_for_ready) until its deadline, exactly
// like an agent host that is down. Wall-clock bounds are generous margins over
// waits that would otherwise last a minute or more.
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <future>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <gmock/gmock.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "../../devices/src/remote/agent_service.h"
#include "../devices/small_board.h"
#include "session_manager_testing.h"
#include "small_sessions.h"
#include "tuner_server.h"
#include "tuner_service_test_util.h"
#include "sltune/devices/cancellation.h"
#include "sltune/server/session_manager.h"
#include "sltune/v1/tuner.grpc.pb.h"

namespace sltune::server {
namespace bounded_rig_work_test {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using ::testing::AnyOf;
using ::testing::HasSubstr;
using Clock = std::chrono::steady_clock;

// A loopback TCP port bound but not listening: connecting is refused, so an
// agent client waiting for it waits until its deadline.
class DeadPort {
 public:
  DeadPort() {
    fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t length = sizeof address;
    if (fd_ < 0 || ::bind(fd_, reinterpret_cast<sockaddr*>(&address), sizeof address) != 0 ||
        ::getsockname(fd_, reinterpret_cast<sockaddr*>(&address), &length) != 0)
      return;
    port_ = ntohs(address.sin_port);
  }
  ~DeadPort() {
    if (fd_ >= 0) ::close(fd_);
  }
  DeadPort(const DeadPort&) = delete;
  DeadPort& operator=(const DeadPort&) = delete;

  // A remote rig spec on this port whose own connect_timeout is `connect_timeout_s`.
  std::string Spec(int connect_timeout_s) const {
    return "remote:127.0.0.1:" + std::to_string(port_) +
           "?insecure_loopback=1&connect_timeout=" + std::to_string(connect_timeout_s);
  }
  int port() const { return port_; }

 private:
  int fd_ = -1;
  int port_ = 0;
};

// One call on its own thread; its status once it has returned.
class PendingCall {
 public:
  explicit PendingCall(std::function<grpc::Status()> call)
      : future_(std::async(std::launch::async, std::move(call))) {}
  bool Done(std::chrono::seconds limit) const { return future_.wait_for(limit) == std::future_status::ready; }
  grpc::Status Status() { return future_.get(); }

 private:
  std::future<grpc::Status> future_;
};

// The real session manager (with an optional rig factory and describer) and
// Tuner server in this process, on a unix socket, with service options of the
// test's choosing.
class Daemon {
 public:
  Daemon(const fs::path& dir, DaemonOptions options, TunerServiceOptions service, RigFactory factory = {},
         SpecDescriber describe = {}) {
    options.state_dir = dir / "state";
    if (options.scene_dirs.empty()) options.scene_dirs = test_sessions::TestSceneDirs();
    auto opened = factory ? OpenSessionManagerWithRigFactory(options, std::move(factory), std::move(describe))
                          : SessionManager::Open(options);
    EXPECT_TRUE(opened.ok()) << opened.status().ToString();
    if (!opened.ok()) return;
    manager_ = std::move(*opened);
    ServerOptions server_options;
    server_options.unix_socket = (dir / "sltuned.sock").string();
    server_options.service = service;
    auto started = TunerServer::Start(*manager_, server_options);
    EXPECT_TRUE(started.ok()) << started.status().ToString();
    if (!started.ok()) return;
    server_ = std::move(*started);
    stub_ = v1::Tuner::NewStub(grpc::CreateChannel(server_->addresses().front(), grpc::InsecureChannelCredentials()));
  }
  ~Daemon() { Stop(std::chrono::seconds(30)); }

  bool ok() const { return stub_ != nullptr; }
  SessionManager& manager() { return *manager_; }
  TunerServer& server() { return *server_; }

  // sltuned's order: the server stops taking calls, the sessions (and every
  // rig wait) stop, open calls get `grace`. Returns how long it all took.
  std::chrono::duration<double> Stop(std::chrono::seconds grace) {
    const auto start = Clock::now();
    if (server_) server_->BeginShutdown();
    if (manager_) manager_->Shutdown();
    if (server_) server_->Shutdown(std::chrono::system_clock::now() + grace);
    server_.reset();
    manager_.reset();
    return Clock::now() - start;
  }

  grpc::Status GetRig(const std::string& spec, std::chrono::seconds deadline = 120s) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + deadline);
    v1::GetRigRequest request;
    request.set_spec(spec);
    v1::RigInfo reply;
    return stub_->GetRig(&context, request, &reply);
  }
  grpc::Status CreateSession(const std::string& spec) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + 120s);
    v1::CreateSessionRequest request;
    request.set_rig(spec);
    v1::Session reply;
    return stub_->CreateSession(&context, request, &reply);
  }
  grpc::Status EstimateCost(const std::string& spec) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + 120s);
    v1::EstimateCostRequest request;
    request.set_rig(spec);
    v1::EstimateCostResponse reply;
    return stub_->EstimateCost(&context, request, &reply);
  }
  // An io-pool call that needs no rig: NOT_FOUND for an unknown session.
  grpc::Status StopSession(std::chrono::seconds deadline) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + deadline);
    v1::SessionRequest request;
    request.set_session_id("s-no-such-session");
    v1::Session reply;
    return stub_->StopSession(&context, request, &reply);
  }

 private:
  std::unique_ptr<SessionManager> manager_;
  std::unique_ptr<TunerServer> server_;
  std::unique_ptr<v1::Tuner::Stub> stub_;
};

// A rig factory whose "remote:" opens wait, as for an agent that never
// answers, until the test lets go or the open's cancellation happens; other
// specs open for real. It records the bounds the daemon passed.
class SlowOpens {
 public:
  RigFactory Factory() {
    return [this](const std::string& spec,
                  const devices::RigOpenOptions& limits) -> core::StatusOr<std::unique_ptr<devices::Rig>> {
      if (spec.rfind("remote:", 0) != 0) return devices::CreateRig(spec, limits);
      std::atomic<bool> cancelled{false};
      std::optional<devices::Cancellation::Watch> watch;
      if (limits.cancellation) watch.emplace(*limits.cancellation, [&cancelled] { cancelled = true; });
      std::unique_lock lock(mutex_);
      ++waiting_;
      max_wait_s_ = limits.max_wait_s;
      had_cancellation_ = limits.cancellation != nullptr;
      changed_.notify_all();
      // The limit only keeps a broken build from hanging the test.
      const auto give_up = Clock::now() + 120s;
      while (!released_ && !cancelled && Clock::now() < give_up) changed_.wait_for(lock, 20ms);
      --waiting_;
      if (cancelled) return core::FailedPrecondition("test agent: the wait was cancelled (" + limits.cancellation->reason() + ")");
      return core::FailedPrecondition("test agent: let go by the test");
    };
  }
  bool WaitUntilWaiting(int n) {
    std::unique_lock lock(mutex_);
    return changed_.wait_for(lock, 60s, [&] { return waiting_ >= n; });
  }
  void Release() {
    std::lock_guard lock(mutex_);
    released_ = true;
  }
  double max_wait_s() {
    std::lock_guard lock(mutex_);
    return max_wait_s_;
  }
  bool had_cancellation() {
    std::lock_guard lock(mutex_);
    return had_cancellation_;
  }

 private:
  std::mutex mutex_;
  std::condition_variable changed_;
  int waiting_ = 0;
  bool released_ = false;
  double max_wait_s_ = -1;
  bool had_cancellation_ = false;
};

TEST(BoundedRigWork, TheRigOpenTimeoutIsADaemonOptionInItsRange) {
  DaemonOptions options;
  options.state_dir = "/tmp/unused";
  EXPECT_TRUE(options.Check().ok());
  EXPECT_DOUBLE_EQ(options.rig_open_timeout_s, 10);
  options.rig_open_timeout_s = 0;
  EXPECT_THAT(options.Check().message(), HasSubstr("rig_open_timeout_s must be in (0, 3600], got 0"));
  options.rig_open_timeout_s = 3601;
  EXPECT_FALSE(options.Check().ok());
}

// A client that names a remote agent with connect_timeout = 90 s gets its
// answer after the daemon's rig_open_timeout_s (1 s here), naming the limit.
TEST(BoundedRigWork, AClientsRigOpenWaitsNoLongerThanTheDaemonAllows) {
  testing::TempDir dir;
  DeadPort port;
  ASSERT_NE(port.port(), 0);
  DaemonOptions options;
  options.rig_open_timeout_s = 1;
  Daemon daemon(dir.path(), options, {});
  ASSERT_TRUE(daemon.ok());
  const auto start = Clock::now();
  const grpc::Status status = daemon.GetRig(port.Spec(90), 60s);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::FAILED_PRECONDITION) << status.error_message();
  EXPECT_THAT(status.error_message(), HasSubstr("rig_open_timeout_s"));
  EXPECT_THAT(status.error_message(), HasSubstr("connect_timeout = 90 s"));
  EXPECT_LT(Clock::now() - start, 45s) << "waited for the spec's connect_timeout, not the daemon's limit";
  // CreateSession looks the rig up the same way.
  const grpc::Status created = daemon.CreateSession(port.Spec(90));
  EXPECT_EQ(created.error_code(), grpc::StatusCode::FAILED_PRECONDITION) << created.error_message();
  EXPECT_THAT(created.error_message(), HasSubstr("rig_open_timeout_s"));
  EXPECT_LT(daemon.Stop(30s), 20s);
}

// Rig opens that hang (every one a client can start) occupy the rig pool,
// never the io pool: with one io thread, StopSession still answers at once.
// A call that finds the rig pool's queue full is refused at once, naming the
// limit. The shutdown ends the opens still waiting.
TEST(BoundedRigWork, SlowRigOpensNeitherStarveTheIoPoolNorQueueWithoutBound) {
  testing::TempDir dir;
  SlowOpens opens;
  DaemonOptions options;
  options.rig_open_timeout_s = 3600;
  TunerServiceOptions service;
  service.io_threads = 1;
  service.rig_threads = 1;
  service.max_queued_rig_calls = 1;
  Daemon daemon(dir.path(), options, service, opens.Factory());
  ASSERT_TRUE(daemon.ok());
  struct ReleaseAtEnd {  // before the daemon goes, whatever failed
    SlowOpens& opens;
    ~ReleaseAtEnd() { opens.Release(); }
  } release_at_end{opens};

  PendingCall first([&] { return daemon.GetRig("remote:agent-a:1"); });
  ASSERT_TRUE(opens.WaitUntilWaiting(1)) << "the first open never started";
  EXPECT_DOUBLE_EQ(opens.max_wait_s(), 3600) << "the daemon passes rig_open_timeout_s to the factory";
  EXPECT_TRUE(opens.had_cancellation());

  const grpc::Status stopped = daemon.StopSession(20s);
  EXPECT_EQ(stopped.error_code(), grpc::StatusCode::NOT_FOUND)
      << "the io pool waited behind a rig open: " << stopped.error_message();

  // One of these waits in the queue, the other finds it full.
  PendingCall second([&] { return daemon.CreateSession("remote:agent-b:1"); });
  PendingCall third([&] { return daemon.EstimateCost("remote:agent-c:1"); });
  const auto give_up = Clock::now() + 30s;
  while (!second.Done(0s) && !third.Done(0s) && Clock::now() < give_up) std::this_thread::sleep_for(10ms);
  ASSERT_TRUE(second.Done(0s) || third.Done(0s)) << "no call was refused although the rig queue was full";
  PendingCall& refused = second.Done(0s) ? second : third;
  PendingCall& queued = second.Done(0s) ? third : second;
  const grpc::Status refusal = refused.Status();
  EXPECT_EQ(refusal.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << refusal.error_message();
  EXPECT_THAT(refusal.error_message(), HasSubstr("too many calls are opening rigs: 1 at a time and 1 waiting"));
  EXPECT_FALSE(queued.Done(0s));

  // The shutdown ends the waiting open at once; both calls hear that the daemon stops.
  EXPECT_LT(daemon.Stop(30s), 20s);
  ASSERT_TRUE(first.Done(10s));
  ASSERT_TRUE(queued.Done(10s));
  for (grpc::Status status : {first.Status(), queued.Status()}) {
    EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAVAILABLE) << status.error_message();
    EXPECT_THAT(status.error_message(), HasSubstr("shutting down"));
  }
}

// SIGTERM while clients wait for remote agents that never answer (the
// daemon's limit at its maximum, the specs' connect_timeout a minute): the
// shutdown takes its grace period at most, not the agents' timeouts, and
// every call ends UNAVAILABLE or CANCELLED.
TEST(BoundedRigWork, AShutdownEndsRigOpensInFlightWithinItsGrace) {
  testing::TempDir dir;
  DeadPort port;
  ASSERT_NE(port.port(), 0);
  DaemonOptions options;
  options.rig_open_timeout_s = 3600;
  Daemon daemon(dir.path(), options, {});
  ASSERT_TRUE(daemon.ok());
  const std::string spec = port.Spec(60);
  std::vector<std::unique_ptr<PendingCall>> calls;
  for (int i = 0; i < 3; ++i) calls.push_back(std::make_unique<PendingCall>([&] { return daemon.GetRig(spec); }));
  calls.push_back(std::make_unique<PendingCall>([&] { return daemon.CreateSession(spec); }));
  calls.push_back(std::make_unique<PendingCall>([&] { return daemon.EstimateCost(spec); }));
  std::this_thread::sleep_for(1s);  // let them reach the daemon (one that does not is refused: still UNAVAILABLE)
  for (const auto& call : calls) ASSERT_FALSE(call->Done(0s)) << "a call ended before the shutdown";

  EXPECT_LT(daemon.Stop(2s), 2s + 10s) << "the shutdown waited for the agents' connect_timeout";
  for (const auto& call : calls) {
    ASSERT_TRUE(call->Done(10s));
    const grpc::Status status = call->Status();
    EXPECT_THAT(status.error_code(), AnyOf(grpc::StatusCode::UNAVAILABLE, grpc::StatusCode::CANCELLED))
        << status.error_code() << ": " << status.error_message();
  }
}

// A camera behind an agent that stops answering mid-session: once `Stick()`
// is called, every capture waits (until `Free()`; the limit only keeps a
// broken build from hanging).
class StickingRig final : public devices::Rig {
 public:
  explicit StickingRig(std::unique_ptr<devices::Rig> inner) : inner_(std::move(inner)) { (void)inner_->Acquire("stick"); }
  void Stick() { stuck_ = true; }
  void Free() {
    std::lock_guard lock(mutex_);
    stuck_ = false;
    changed_.notify_all();
  }
  bool WaitUntilStuck() {
    std::unique_lock lock(mutex_);
    return changed_.wait_for(lock, 120s, [this] { return waiting_ > 0; });
  }

 protected:
  devices::RigDescription DoDescribe() const override { return inner_->Describe(); }
  core::StatusOr<std::vector<devices::CameraImage>> DoCapture(const core::PatternSet& patterns,
                                                              const devices::CaptureOptions& options) override {
    {
      std::unique_lock lock(mutex_);
      if (stuck_) {
        ++waiting_;
        changed_.notify_all();
        changed_.wait_for(lock, 120s, [this] { return !stuck_; });
        --waiting_;
      }
    }
    return inner_->Capture("stick", patterns, options);
  }

 private:
  std::unique_ptr<devices::Rig> inner_;
  std::mutex mutex_;
  std::condition_variable changed_;
  std::atomic<bool> stuck_{false};
  int waiting_ = 0;
};

// A session on a remote rig whose capture hangs (capture_timeout and the
// retry budget a minute) does not hold the shutdown up: the capture is
// cancelled and the session is INTERRUPTED, to resume from its last
// checkpoint after a restart.
TEST(BoundedRigWork, AShutdownInterruptsASessionWhoseRemoteCaptureHangs) {
  auto board = std::make_unique<StickingRig>(devices::SmallBoard());
  StickingRig& camera = *board;
  devices::remote::AgentOptions agent_options;
  agent_options.listen = "127.0.0.1:0";
  agent_options.insecure_loopback = true;
  auto agent = devices::remote::AgentServer::Start(std::move(board), agent_options);
  ASSERT_TRUE(agent.ok()) << agent.status().ToString();
  struct FreeAtEnd {  // before the agent goes, whatever failed
    StickingRig& camera;
    ~FreeAtEnd() { camera.Free(); }
  } free_at_end{camera};

  testing::TempDir dir;
  DaemonOptions options;
  options.state_dir = dir.path() / "state";
  auto manager = SessionManager::Open(options);
  ASSERT_TRUE(manager.ok()) << manager.status().ToString();
  v1::CreateSessionRequest create;
  create.set_rig("remote:" + (*agent)->address() + "?insecure_loopback=1&capture_timeout=60&retry_budget=60");
  *create.mutable_spec() = test_sessions::TinyManagerSpec(100000);
  create.set_checkpoint_interval(1);
  create.set_start(true);
  auto created = (*manager)->Create(create);
  ASSERT_TRUE(created.ok()) << created.status().ToString();
  const std::string id = created->id();
  test_sessions::WaitForSession(**manager, id, [](const v1::Session& s) { return s.last_checkpoint_iteration() >= 2; },
                                "a checkpoint");
  camera.Stick();
  ASSERT_TRUE(camera.WaitUntilStuck());

  const auto start = Clock::now();
  (*manager)->Shutdown();
  EXPECT_LT(Clock::now() - start, 20s) << "the shutdown waited for the capture_timeout";
  const auto ended = (*manager)->Get(id);
  ASSERT_TRUE(ended.ok());
  EXPECT_EQ(ended->state(), v1::SESSION_STATE_INTERRUPTED) << ended->state_reason();
  EXPECT_THAT(ended->state_reason(), HasSubstr("daemon shutdown (cut short: "));
  EXPECT_THAT(ended->state_reason(), HasSubstr("the wait was cancelled (the daemon is shutting down)"));
  EXPECT_GE(ended->last_checkpoint_iteration(), 2) << "resumes from its last checkpoint";
}

// A scene file that is slow to read (a network file system) holds up neither
// the sessions nor other rigs: ListRigs and GetRig read it without the
// manager's lock.
TEST(BoundedRigWork, ScenesAreReadWithoutTheManagersLock) {
  testing::TempDir dir;
  const std::string slow = "sim:/slow/file/system/scene.json";
  std::mutex mutex;
  std::condition_variable changed;
  int reading = 0;
  bool released = false;
  SpecDescriber describe = [&](const std::string& spec) -> core::StatusOr<v1::RigInfo> {
    if (spec != slow) return DescribeSpec(spec, nullptr);
    std::unique_lock lock(mutex);
    ++reading;
    changed.notify_all();
    changed.wait(lock, [&] { return released; });
    v1::RigInfo info;
    info.set_spec(spec);
    info.set_kind("sim");
    info.set_is_virtual(true);
    info.set_projector_columns(256);
    return info;
  };
  DaemonOptions options;
  options.state_dir = dir.path() / "state";
  options.rigs = {slow};  // the administrator's: listed and openable
  auto manager = OpenSessionManagerWithRigFactory(
      options, [](const std::string& spec, const devices::RigOpenOptions& limits) { return devices::CreateRig(spec, limits); },
      describe);
  ASSERT_TRUE(manager.ok()) << manager.status().ToString();
  auto release = [&] {
    std::lock_guard lock(mutex);
    released = true;
    changed.notify_all();
  };

  auto listed = std::async(std::launch::async, [&] { return (*manager)->ListRigs(); });
  auto got = std::async(std::launch::async, [&] { return (*manager)->GetRig(slow); });
  bool both_reading = false;
  {
    std::unique_lock lock(mutex);
    both_reading = changed.wait_for(lock, 30s, [&] { return reading == 2; });
  }
  // Both are reading the slow file: the manager still answers.
  auto others = std::async(std::launch::async, [&] {
    const bool listed_sessions = (*manager)->List(v1::ListSessionsRequest()).empty();
    const bool got_preset = (*manager)->GetRig("sim:board").ok();
    return listed_sessions && got_preset;
  });
  const bool answered = others.wait_for(30s) == std::future_status::ready;
  release();  // before any ASSERT: the futures wait for their calls
  EXPECT_TRUE(both_reading) << "one read of the scene waited for the other's lock";
  EXPECT_TRUE(answered) << "a scene file was read under the manager's lock";
  EXPECT_TRUE(others.get());
  const std::vector<v1::RigInfo> rigs = listed.get();
  const auto slow_rig = std::find_if(rigs.begin(), rigs.end(), [&](const v1::RigInfo& rig) { return rig.spec() == slow; });
  ASSERT_NE(slow_rig, rigs.end());
  EXPECT_EQ(slow_rig->projector_columns(), 256);
  EXPECT_EQ(slow_rig->state(), v1::RIG_STATE_AVAILABLE);
  auto slow_info = got.get();
  ASSERT_TRUE(slow_info.ok()) << slow_info.status().ToString();
  EXPECT_EQ(slow_info->projector_columns(), 256);
  (*manager)->Shutdown();
}

}  // namespace bounded_rig_work_test
}  // namespace sltune::server
