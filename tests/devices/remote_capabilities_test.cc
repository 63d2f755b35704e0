// Row patterns and scripted poses over the RigAgent protocol (issue 16): the
// agent announces the capabilities its rig has, the remote rig refuses a
// request the agent would not understand before sending anything (an agent
// without "row_patterns" ignores the axis and projects columns), the agent
// refuses what its rig cannot do, and a rows capture at a pose travels end to
// end bit for bit.
#include <gtest/gtest.h>

#include <atomic>
#include <memory>
#include <string>

#include "../../devices/src/remote/agent_client.h"
#include "../../devices/src/remote/agent_service.h"
#include "sltune/devices/rig.h"
#include "sltune/devices/sim/virtual_rig.h"

namespace sltune::devices::remote {
namespace capabilities_test {
namespace {

bool Has(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

// An agent's rig that can do neither rows nor poses (like any real rig, and
// what an agent from before rows looks like on the wire: no capabilities),
// counting what reaches its device.
class ColumnsOnlyRig final : public Rig {
 public:
  ColumnsOnlyRig(std::unique_ptr<Rig> inner, std::shared_ptr<std::atomic<int>> captures)
      : inner_(std::move(inner)), captures_(std::move(captures)) {
    (void)inner_->Acquire("columns-only");
  }

 protected:
  RigDescription DoDescribe() const override {
    RigDescription d = inner_->Describe();
    d.spec = "fake:columns-only";
    d.supports_rows = false;
    d.scripted_poses = 0;
    d.supports_setup_frames = false;  // nor set-up calls (issue 29): no capability at all
    d.supports_exposure = false;
    return d;
  }
  core::StatusOr<std::vector<CameraImage>> DoCapture(const core::PatternSet& patterns,
                                                     const CaptureOptions& options) override {
    ++*captures_;
    return inner_->Capture("columns-only", patterns, options);
  }

 private:
  std::unique_ptr<Rig> inner_;
  std::shared_ptr<std::atomic<int>> captures_;
};

std::unique_ptr<AgentServer> ServeOnLoopback(std::unique_ptr<Rig> rig) {
  AgentOptions options;
  options.listen = "127.0.0.1:0";
  options.insecure_loopback = true;
  auto server = AgentServer::Start(std::move(rig), options);
  EXPECT_TRUE(server.ok()) << server.status().ToString();
  return server.ok() ? std::move(*server) : nullptr;
}

std::unique_ptr<Rig> OpenOrFail(const std::string& spec) {
  auto rig = CreateRig(spec);
  EXPECT_TRUE(rig.ok()) << rig.status().ToString();
  return rig.ok() ? std::move(*rig) : nullptr;
}

ChannelSettings LoopbackChannel(const AgentServer& agent) {
  ChannelSettings settings;
  settings.target = agent.address();
  settings.tls = false;
  return settings;
}

core::PatternSet Stripes(int k, int n) {
  core::PatternSet patterns(k, n);
  for (int p = 0; p < k; ++p)
    for (int i = 0; i < n; ++i) patterns.at(p, i) = ((i >> (p + 2)) & 1) ? 0.9f : 0.1f;
  return patterns;
}

TEST(RemoteCapabilities, AnAgentWithoutRowsOrPosesIsRefusedBeforeAnythingIsSent) {
  auto captures = std::make_shared<std::atomic<int>>(0);
  auto inner = OpenOrFail("sim:calib");
  ASSERT_NE(inner, nullptr);
  auto agent = ServeOnLoopback(std::make_unique<ColumnsOnlyRig>(std::move(inner), captures));
  ASSERT_NE(agent, nullptr);
  const std::string spec = "remote:" + agent->address() + "?insecure_loopback=1";
  auto rig = OpenOrFail(spec);
  ASSERT_NE(rig, nullptr);
  const RigDescription d = rig->Describe();
  EXPECT_FALSE(d.supports_rows);
  EXPECT_EQ(d.scripted_poses, 0);
  ASSERT_TRUE(rig->Acquire("s-1").ok());

  auto rows = rig->Capture("s-1", Stripes(2, d.projector_rows), {PatternAxis::kRows, -1});
  ASSERT_FALSE(rows.ok());
  EXPECT_EQ(rows.status().code(), core::StatusCode::kFailedPrecondition);
  const std::string& why = rows.status().message();
  EXPECT_TRUE(Has(why, "the agent at " + agent->address())) << why;
  EXPECT_TRUE(Has(why, "(version \"")) << why;
  EXPECT_TRUE(Has(why, "lacks the capability 'row_patterns'")) << why;
  EXPECT_TRUE(Has(why, "refused before sending")) << why;

  auto posed = rig->Capture("s-1", Stripes(1, d.projector_columns), {PatternAxis::kColumns, 0});
  ASSERT_FALSE(posed.ok());
  EXPECT_EQ(posed.status().code(), core::StatusCode::kFailedPrecondition);
  EXPECT_TRUE(Has(posed.status().message(), "lacks the capability 'scripted_poses'")) << posed.status().message();
  EXPECT_EQ(captures->load(), 0) << "nothing reached the agent's device";

  // Columns still work.
  auto columns = rig->Capture("s-1", Stripes(1, d.projector_columns));
  ASSERT_TRUE(columns.ok()) << columns.status().ToString();
  EXPECT_EQ(captures->load(), 1);
}

TEST(RemoteCapabilities, TheAgentRefusesWhatItsRigCannotAndChecksTheLengthPerAxis) {
  // A client that skips the check (another implementation) meets the agent's own refusal.
  auto captures = std::make_shared<std::atomic<int>>(0);
  auto inner = OpenOrFail("sim:calib");
  ASSERT_NE(inner, nullptr);
  const RigDescription local = inner->Describe();
  auto columns_only = ServeOnLoopback(std::make_unique<ColumnsOnlyRig>(std::move(inner), captures));
  ASSERT_NE(columns_only, nullptr);
  AgentClient old_style(LoopbackChannel(*columns_only));
  AgentInfo info;
  ASSERT_TRUE(old_style.Describe(10, true, &info).ok());
  EXPECT_TRUE(info.capabilities.empty());
  LeaseGrant lease;
  ASSERT_TRUE(old_style.Acquire("tester", 5, &lease).ok());
  std::vector<CameraImage> images;
  RpcStatus status = old_style.Capture(lease.lease_id, Stripes(1, local.projector_rows), {PatternAxis::kRows, -1}, 10,
                                       info.rig, &images);
  EXPECT_EQ(status.code, RpcCode::kFailedPrecondition) << status.ToString();
  EXPECT_TRUE(Has(status.message, "cannot project row patterns")) << status.ToString();
  status = old_style.Capture(lease.lease_id, Stripes(1, local.projector_columns), {PatternAxis::kColumns, 3}, 10,
                             info.rig, &images);
  EXPECT_EQ(status.code, RpcCode::kFailedPrecondition) << status.ToString();
  EXPECT_TRUE(Has(status.message, "no scripted poses")) << status.ToString();
  EXPECT_EQ(captures->load(), 0);

  // An agent whose rig has rows and poses announces both (and the virtual rig's
  // set-up calls, remote_setup_test.cc) and checks each axis's length and the pose.
  auto agent = ServeOnLoopback(OpenOrFail("sim:calib"));
  ASSERT_NE(agent, nullptr);
  AgentClient client(LoopbackChannel(*agent));
  ASSERT_TRUE(client.Describe(10, true, &info).ok());
  EXPECT_EQ(info.capabilities,
            (std::vector<std::string>{"row_patterns", "scripted_poses", "setup_frames", "exposure"}));
  EXPECT_TRUE(info.rig.supports_rows);
  EXPECT_EQ(info.rig.scripted_poses, 10);
  ASSERT_TRUE(client.Acquire("tester", 5, &lease).ok());
  status = client.Capture(lease.lease_id, Stripes(1, local.projector_columns), {PatternAxis::kRows, -1}, 10,
                          info.rig, &images);
  EXPECT_EQ(status.code, RpcCode::kInvalidArgument) << status.ToString();
  EXPECT_TRUE(Has(status.message, "num_columns must be this rig's projector_rows (along rows, 768), got 1024"))
      << status.ToString();
  status = client.Capture(lease.lease_id, Stripes(1, local.projector_columns), {PatternAxis::kColumns, 10}, 10,
                          info.rig, &images);
  EXPECT_EQ(status.code, RpcCode::kInvalidArgument) << status.ToString();
  EXPECT_TRUE(Has(status.message, "pose must be in [0, 9]")) << status.ToString();
  status = client.Capture(lease.lease_id, Stripes(1, local.projector_rows), {PatternAxis::kRows, 9}, 10, info.rig,
                          &images);
  EXPECT_TRUE(status.ok()) << status.ToString();
  EXPECT_EQ(images.size(), 1u);
}

TEST(RemoteCapabilities, RowsAtAPoseThroughAnAgentEqualTheLocalRigBitForBit) {
  auto agent = ServeOnLoopback(OpenOrFail("sim:calib"));
  ASSERT_NE(agent, nullptr);
  auto remote = OpenOrFail("remote:" + agent->address() + "?insecure_loopback=1");
  auto local = OpenOrFail("sim:calib");
  ASSERT_TRUE(remote && local);
  const RigDescription d = remote->Describe();
  EXPECT_EQ(d.kind, "remote");
  EXPECT_TRUE(d.supports_rows);
  EXPECT_EQ(d.scripted_poses, 10);
  ASSERT_TRUE(remote->Acquire("s-1").ok());
  ASSERT_TRUE(local->Acquire("s-1").ok());
  // The same sequence of captures on both: the same noise seeds.
  const struct {
    int length;
    CaptureOptions options;
  } captures[] = {{d.projector_rows, {PatternAxis::kRows, -1}},
                  {d.projector_rows, {PatternAxis::kRows, 4}},
                  {d.projector_columns, {PatternAxis::kColumns, 7}},
                  {d.projector_columns, {PatternAxis::kColumns, -1}}};
  for (const auto& c : captures) {
    SCOPED_TRACE(std::string(PatternAxisName(c.options.axis)) + " pose " + std::to_string(c.options.pose));
    const core::PatternSet patterns = Stripes(3, c.length);
    auto there = remote->Capture("s-1", patterns, c.options);
    auto here = local->Capture("s-1", patterns, c.options);
    ASSERT_TRUE(there.ok()) << there.status().ToString();
    ASSERT_TRUE(here.ok()) << here.status().ToString();
    ASSERT_EQ(there->size(), 3u);
    for (int k = 0; k < 3; ++k) EXPECT_EQ((*there)[k].pixels, (*here)[k].pixels) << "frame " << k;
  }
  // A pose beyond the agent's: the base class's range check, before sending.
  auto beyond = remote->Capture("s-1", Stripes(1, d.projector_columns), {PatternAxis::kColumns, 10});
  ASSERT_FALSE(beyond.ok());
  EXPECT_EQ(beyond.status().code(), core::StatusCode::kInvalidArgument);
  EXPECT_TRUE(Has(beyond.status().message(), "pose must be in [-1, 9]")) << beyond.status().message();
}

}  // namespace
}  // namespace capabilities_test
}  // namespace sltune::devices::remote
