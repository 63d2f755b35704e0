// Set-up calls over the RigAgent protocol (issue 29): an agent serving the
// virtual rig announces "setup_frames" and "exposure", and a remote rig
// shows, grabs and sets the exposure through it, frames arriving bit for bit
// as the agent's rig made them; an agent whose rig lacks them announces
// nothing, and the remote rig refuses before sending, naming the agent and
// the capability.
#include <gtest/gtest.h>

#include <memory>
#include <string>

#include "../../devices/src/remote/agent_service.h"
#include "small_board.h"
#include "sltune/devices/rig.h"
#include "sltune/devices/setup_frame.h"

namespace sltune::devices::remote {
namespace setup_test {
namespace {

bool Has(const core::Status& status, const std::string& part) {
  return status.message().find(part) != std::string::npos;
}

std::unique_ptr<AgentServer> ServeOnLoopback(std::unique_ptr<Rig> rig) {
  AgentOptions options;
  options.listen = "127.0.0.1:0";
  options.insecure_loopback = true;
  auto server = AgentServer::Start(std::move(rig), options);
  EXPECT_TRUE(server.ok()) << server.status().ToString();
  return server.ok() ? std::move(*server) : nullptr;
}

std::unique_ptr<Rig> Remote(const AgentServer& agent) {
  auto rig = CreateRig("remote:" + agent.address() + "?insecure_loopback=1");
  EXPECT_TRUE(rig.ok()) << rig.status().ToString();
  return rig.ok() ? std::move(*rig) : nullptr;
}

TEST(RemoteSetupTest, ShowGrabAndExposureThroughTheAgent) {
  auto agent = ServeOnLoopback(SmallBoard());
  ASSERT_TRUE(agent);
  auto remote = Remote(*agent);
  ASSERT_TRUE(remote);
  EXPECT_TRUE(remote->Describe().supports_setup_frames);
  EXPECT_TRUE(remote->Describe().supports_exposure);
  ASSERT_TRUE(remote->Acquire("me").ok());

  // The same frames as a local virtual rig of the same scene, grab for grab.
  auto local = SmallBoard();
  ASSERT_TRUE(local && local->Acquire("me").ok());
  SetupFrame checker;
  checker.kind = SetupFrameKind::kChecker;
  checker.square = 16;
  ASSERT_TRUE(remote->Show("me", checker).ok());
  ASSERT_TRUE(local->Show("me", checker).ok());
  auto seen = remote->Grab("me");
  auto expected = local->Grab("me");
  ASSERT_TRUE(seen.ok()) << seen.status().ToString();
  ASSERT_TRUE(expected.ok());
  EXPECT_EQ(seen->pixels, expected->pixels);

  auto exposure = remote->Exposure("me");
  ASSERT_TRUE(exposure.ok()) << exposure.status().ToString();
  EXPECT_EQ(exposure->value_us, 10000);
  EXPECT_TRUE(Has(core::Status(core::StatusCode::kOk, exposure->keep), "on the agent (")) << exposure->keep;
  ASSERT_TRUE(remote->SetExposure("me", 20000).ok());
  EXPECT_EQ(remote->Exposure("me")->value_us, 20000);
  // The agent's camera range is checked before sending, then by the agent.
  const core::Status beyond = remote->SetExposure("me", exposure->max_us * 2);
  EXPECT_EQ(beyond.code(), core::StatusCode::kInvalidArgument);
  EXPECT_TRUE(Has(beyond, "the camera's range")) << beyond.message();
  EXPECT_TRUE(remote->Release("me").ok());
}

// A rig that shows nothing: its agent announces neither capability.
class CaptureOnlyRig final : public Rig {
 public:
  CaptureOnlyRig() : inner_(SmallBoard()) { (void)inner_->Acquire("inner"); }

 protected:
  RigDescription DoDescribe() const override {
    RigDescription d = inner_->Describe();
    d.spec = "fake:capture-only";
    d.supports_setup_frames = false;
    d.supports_exposure = false;
    return d;
  }
  core::StatusOr<std::vector<CameraImage>> DoCapture(const core::PatternSet& patterns,
                                                     const CaptureOptions& options) override {
    return inner_->Capture("inner", patterns, options);
  }

 private:
  std::unique_ptr<Rig> inner_;
};

TEST(RemoteSetupTest, AnAgentWithoutTheCapabilityIsRefusedBeforeSending) {
  auto agent = ServeOnLoopback(std::make_unique<CaptureOnlyRig>());
  ASSERT_TRUE(agent);
  auto remote = Remote(*agent);
  ASSERT_TRUE(remote);
  EXPECT_FALSE(remote->Describe().supports_setup_frames);
  ASSERT_TRUE(remote->Acquire("me").ok());
  const core::Status show = remote->Show("me", SetupFrame{});
  EXPECT_EQ(show.code(), core::StatusCode::kFailedPrecondition);
  EXPECT_TRUE(Has(show, "lacks the capability 'setup_frames'")) << show.message();
  EXPECT_TRUE(Has(show, agent->address())) << show.message();
  const auto exposure = remote->Exposure("me");
  EXPECT_TRUE(Has(exposure.status(), "lacks the capability 'exposure'")) << exposure.status().message();
  EXPECT_TRUE(remote->Release("me").ok());
}

}  // namespace
}  // namespace setup_test
}  // namespace sltune::devices::remote
