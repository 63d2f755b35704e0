// A camera that stopped answering and was opened again within its budget
// (a GenICam camera's reconnect, docs/hardware.md) does not stop the session,
// but it is loud: the session counts it (Session.camera_reconnects) and says
// so in a warning event, also when the camera is behind a remote agent (the
// RigAgent frame's camera_reconnects).
#include <gtest/gtest.h>

#include <atomic>
#include <memory>
#include <string>
#include <vector>

#include "../../devices/src/remote/agent_service.h"
#include "../devices/small_board.h"
#include "small_sessions.h"
#include "sltune/server/session_manager.h"
#include "sltune/testing/temp_dir.h"

namespace sltune::server {
namespace {

// The small board, whose camera "reconnects" once, during capture number `at`
// (counted in its capture stats as a camera rig counts CameraFrame::reconnects).
class ReconnectingRig final : public devices::Rig {
 public:
  ReconnectingRig(std::unique_ptr<devices::Rig> inner, int at) : inner_(std::move(inner)), at_(at) {
    (void)inner_->Acquire("inner");
  }

 protected:
  devices::RigDescription DoDescribe() const override { return inner_->Describe(); }
  core::StatusOr<std::vector<devices::CameraImage>> DoCapture(const core::PatternSet& patterns,
                                                              const devices::CaptureOptions& options) override {
    if (++captures_ == at_) reconnects_.store(1);
    return inner_->Capture("inner", patterns, options);
  }
  devices::CaptureStats DoCaptureStats(devices::CaptureStats counted) const override {
    counted.reconnects = reconnects_.load();
    return counted;
  }

 private:
  std::unique_ptr<devices::Rig> inner_;
  int at_;
  int captures_ = 0;
  std::atomic<long long> reconnects_{0};
};

TEST(CameraReconnect, ASessionCountsItAndWarnsThroughARemoteAgent) {
  devices::remote::AgentOptions agent_options;
  agent_options.listen = "127.0.0.1:0";
  agent_options.insecure_loopback = true;
  auto agent = devices::remote::AgentServer::Start(std::make_unique<ReconnectingRig>(devices::SmallBoard(), 12),
                                                   agent_options);
  ASSERT_TRUE(agent.ok()) << agent.status().ToString();

  testing::TempDir dir;
  DaemonOptions options;
  options.state_dir = dir.path() / "state";
  options.max_history_events = 100000;
  auto manager = SessionManager::Open(options);
  ASSERT_TRUE(manager.ok()) << manager.status().ToString();
  v1::CreateSessionRequest create;
  create.set_rig("remote:" + (*agent)->address() + "?insecure_loopback=1");
  *create.mutable_spec() = test_sessions::TinyManagerSpec(8);
  create.set_start(true);
  auto created = (*manager)->Create(create);
  ASSERT_TRUE(created.ok()) << created.status().ToString();
  const v1::Session done = test_sessions::WaitForSession(
      **manager, created->id(), [](const v1::Session& s) { return s.state() == v1::SESSION_STATE_FINISHED; },
      "FINISHED");
  EXPECT_EQ(done.camera_reconnects(), 1);
  v1::WatchSessionRequest watch;
  watch.set_session_id(created->id());
  watch.set_from_iteration(0);
  int warnings = 0;
  for (const v1::SessionEvent& event : test_sessions::RecordedEvents(**manager, watch))
    if (event.has_warning() &&
        event.warning().find("the camera stopped answering and was opened again (1 time(s) in this "
                                       "session") != std::string::npos)
      ++warnings;
  EXPECT_EQ(warnings, 1) << "one warning, at the iteration it happened in";
  (*manager).reset();
  (*agent)->Shutdown(1.0);
}

}  // namespace
}  // namespace sltune::server
