// Remote rigs over loopback, with the agent in this process: the RigAgent
// protocol (leases, tokens, errors), RemoteRig (bit-exact captures, lease
// keeping, retries and their budget, deadlines, re-acquiring after an agent
// restart) and a tuning job through a remote virtual rig. Waits are generous
// polls; nothing asserts how fast something happened.
#include "small_board.h"
#include "../../devices/src/remote/remote_rig.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <condition_variable>
#include <functional>
#include <future>
#include <memory>
#include <mutex>
#include <random>
#include <thread>

#include "../../devices/src/remote/agent_client.h"
#include "../../devices/src/remote/agent_service.h"
#include "sltune/devices/cancellation.h"
#include "sltune/devices/frame_codec.h"
#include "sltune/core/tuning.h"
#include "sltune/devices/imaging_adapter.h"
#include "sltune/devices/rig.h"
#include "sltune/devices/sim/virtual_rig.h"
#include "sltune/testing/temp_dir.h"

namespace sltune::devices::remote {
namespace {

using namespace std::chrono_literals;
namespace fs = std::filesystem;

bool Contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

// Polls `condition` until it holds or `limit` passes (generous: a loaded CI
// machine must never fail a test by being slow).
bool Eventually(const std::function<bool()>& condition, std::chrono::seconds limit = 20s) {
  const auto give_up = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < give_up) {
    if (condition()) return true;
    std::this_thread::sleep_for(20ms);
  }
  return condition();
}

// A rig whose captures take `delay` (a slow camera or a congested agent host).
class SlowRig final : public Rig {
 public:
  SlowRig(std::unique_ptr<Rig> inner, std::chrono::milliseconds delay) : inner_(std::move(inner)), delay_(delay) {
    (void)inner_->Acquire("slow");
  }

 protected:
  RigDescription DoDescribe() const override { return inner_->Describe(); }
  core::StatusOr<std::vector<CameraImage>> DoCapture(const core::PatternSet& patterns,
                                                     const CaptureOptions& options) override {
    std::this_thread::sleep_for(delay_);
    return inner_->Capture("slow", patterns, options);
  }

 private:
  std::unique_ptr<Rig> inner_;
  std::chrono::milliseconds delay_;
};

// Opened by the test; a GateRig's captures wait for it (a camera that hangs).
class Gate {
 public:
  void Enter() {
    std::unique_lock lock(mutex_);
    ++entered_;
    changed_.notify_all();
    changed_.wait_for(lock, 120s, [this] { return open_; });
  }
  bool WaitUntilEntered() {
    std::unique_lock lock(mutex_);
    return changed_.wait_for(lock, 60s, [this] { return entered_ > 0; });
  }
  void Open() {
    std::lock_guard lock(mutex_);
    open_ = true;
    changed_.notify_all();
  }

 private:
  std::mutex mutex_;
  std::condition_variable changed_;
  int entered_ = 0;
  bool open_ = false;
};

class GateRig final : public Rig {
 public:
  GateRig(std::unique_ptr<Rig> inner, std::shared_ptr<Gate> gate) : inner_(std::move(inner)), gate_(std::move(gate)) {
    (void)inner_->Acquire("gate");
  }

 protected:
  RigDescription DoDescribe() const override { return inner_->Describe(); }
  core::StatusOr<std::vector<CameraImage>> DoCapture(const core::PatternSet& patterns,
                                                     const CaptureOptions& options) override {
    gate_->Enter();
    return inner_->Capture("gate", patterns, options);
  }

 private:
  std::unique_ptr<Rig> inner_;
  std::shared_ptr<Gate> gate_;
};

std::unique_ptr<AgentServer> StartAgent(std::unique_ptr<Rig> rig, double ttl_s = 10.0, std::string token = "",
                                        std::string listen = "127.0.0.1:0") {
  AgentOptions options;
  options.listen = std::move(listen);
  options.insecure_loopback = true;
  options.lease_ttl_s = ttl_s;
  options.token = std::move(token);
  auto server = AgentServer::Start(std::move(rig), options);
  EXPECT_TRUE(server.ok()) << server.status().ToString();
  return server.ok() ? std::move(*server) : nullptr;
}

std::string SpecFor(const AgentServer& agent, const std::string& extra = "") {
  return "remote:" + agent.address() + "?insecure_loopback=1" + (extra.empty() ? "" : "&" + extra);
}

ChannelSettings PlainChannel(const AgentServer& agent, std::string token = "") {
  ChannelSettings settings;
  settings.target = agent.address();
  settings.tls = false;
  settings.token = std::move(token);
  return settings;
}

core::PatternSet RandomPatterns(int k, int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> uniform(0.0f, 1.0f);
  core::PatternSet patterns(k, n);
  for (float& v : patterns.values()) v = uniform(rng);
  return patterns;
}

std::unique_ptr<Rig> MustCreate(const std::string& spec) {
  auto rig = CreateRig(spec);
  EXPECT_TRUE(rig.ok()) << rig.status().ToString();
  return rig.ok() ? std::move(*rig) : nullptr;
}

std::string WriteTempFile(const std::string& name, const std::string& text) {
  const fs::path path = fs::temp_directory_path() / (name + "-" + std::to_string(::getpid()));
  std::ofstream(path) << text;
  return path.string();
}

// ---- frames on the wire ----------------------------------------------------------

TEST(FrameCodec, IntegerLevelsTravelAsIntegersAndComeBackBitForBit) {
  for (int bits : {1, 8, 10, 12, 16}) {
    CameraImage image{7, 3, bits, {}};
    for (int i = 0; i < 21; ++i) image.pixels.push_back(NormalisedLevel((i * 977) % (1 << bits), bits));
    const EncodedFrame frame = EncodeFrame(image);
    EXPECT_EQ(frame.format, bits <= 8 ? FrameFormat::kGray8 : FrameFormat::kGray16Le) << bits;
    EXPECT_EQ(frame.data.size(), 21u * BytesPerPixel(frame.format));
    auto back = DecodeFrame(frame.format, frame.width, frame.height, frame.bit_depth, frame.data);
    ASSERT_TRUE(back.ok()) << back.status().ToString();
    EXPECT_EQ(std::memcmp(back->pixels.data(), image.pixels.data(), 21 * sizeof(float)), 0) << bits;
  }
}

TEST(FrameCodec, ValuesNoLevelReproducesTravelAsFloats) {
  CameraImage image{2, 2, 8, {0.0f, 0.3f, 1.0f, 0.5f}};  // 0.3 and 0.5 are no k / 255
  const EncodedFrame frame = EncodeFrame(image);
  EXPECT_EQ(frame.format, FrameFormat::kFloat32Le);
  auto back = DecodeFrame(frame.format, 2, 2, 8, frame.data);
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->pixels, image.pixels);
}

TEST(FrameCodec, MalformedFramesAreRefusedNamingTheProblem) {
  auto short_data = DecodeFrame(FrameFormat::kGray16Le, 4, 2, 12, std::string(15, '\0'));
  ASSERT_FALSE(short_data.ok());
  EXPECT_TRUE(Contains(short_data.status().message(), "16 bytes, got 15")) << short_data.status().message();
  auto too_high = DecodeFrame(FrameFormat::kGray16Le, 1, 1, 10, std::string("\xff\x07", 2));
  ASSERT_FALSE(too_high.ok());
  EXPECT_TRUE(Contains(too_high.status().message(), "level 2047")) << too_high.status().message();
  float nan = std::numeric_limits<float>::quiet_NaN();
  auto not_finite = DecodeFrame(FrameFormat::kFloat32Le, 1, 1, 8, std::string(reinterpret_cast<char*>(&nan), 4));
  EXPECT_FALSE(not_finite.ok());
  EXPECT_FALSE(DecodeFrame(FrameFormat::kUnspecified, 1, 1, 8, "x").ok());
}

// ---- specs and options ---------------------------------------------------------------

TEST(RemoteRigSpec, OptionsParseAndBadSpecsAreRefusedNamingTheProblem) {
  auto full = ParseRemoteRigSpec(
      "remote:rig.lab:50061?token_file=/etc/t&ca=/etc/ca.pem&server_name=pi&capture_timeout=2.5&retry_budget=60&"
      "backoff=0.1&max_backoff=3&connect_timeout=1&rpc_timeout=2");
  ASSERT_TRUE(full.ok()) << full.status().ToString();
  EXPECT_EQ(full->target, "rig.lab:50061");
  EXPECT_EQ(full->token_file, "/etc/t");
  EXPECT_EQ(full->ca_file, "/etc/ca.pem");
  EXPECT_EQ(full->server_name, "pi");
  EXPECT_EQ(full->capture_timeout_s, 2.5);
  EXPECT_EQ(full->retry_budget_s, 60);
  EXPECT_EQ(full->max_backoff_s, 3);
  EXPECT_FALSE(full->insecure_loopback);
  auto unix_socket = ParseRemoteRigSpec("remote:unix:/run/sltune/agent.sock");
  ASSERT_TRUE(unix_socket.ok());
  EXPECT_EQ(unix_socket->target, "unix:/run/sltune/agent.sock");
  EXPECT_TRUE(ParseRemoteRigSpec("remote:[::1]:7000?insecure_loopback=1").ok());

  const std::vector<std::pair<std::string, std::string>> bad = {
      {"remote:", "names no agent"},
      {"remote:rig.lab", "names no port"},
      {"remote:rig.lab:99999", "port in [1, 65535]"},
      {"remote:rig.lab:5?colour=red", "unknown option \"colour\""},
      {"remote:rig.lab:5?capture_timeout=-1", "capture_timeout must be in (0, 3600]"},
      {"remote:rig.lab:5?retry_budget=soon", "retry_budget must be in [0, 86400]"},
      {"remote:rig.lab:5?backoff=2&max_backoff=1", "max_backoff"},
      {"remote:10.0.0.7:5?insecure_loopback=1", "only for loopback hosts"},
  };
  for (const auto& [spec, expected] : bad) {
    auto parsed = ParseRemoteRigSpec(spec);
    ASSERT_FALSE(parsed.ok()) << spec;
    EXPECT_EQ(parsed.status().code(), core::StatusCode::kInvalidArgument) << spec;
    EXPECT_TRUE(Contains(parsed.status().message(), expected)) << spec << " -> " << parsed.status().message();
    // CreateRig refuses it the same way, before any network traffic.
    auto rig = CreateRig(spec);
    ASSERT_FALSE(rig.ok());
    EXPECT_TRUE(Contains(rig.status().message(), expected)) << rig.status().message();
  }
  // Found by fuzz_remote_spec: the whole spec, and the whole option, were
  // echoed. Messages show a 200-byte prefix of the spec and 64 of an option.
  const std::string long_option = "remote:rig.lab:5?" + std::string(5000, 'x') + "=1";
  auto parsed = ParseRemoteRigSpec(long_option);
  ASSERT_FALSE(parsed.ok());
  EXPECT_LT(parsed.status().message().size(), 600u) << parsed.status().message();
  EXPECT_TRUE(Contains(parsed.status().message(), "(5019 bytes)")) << parsed.status().message();
}

TEST(RemoteRigSpec, AnUnreachableAgentIsAnErrorNamingIt) {
  // Port 1 on loopback: nothing listens there.
  auto rig = CreateRig("remote:127.0.0.1:1?insecure_loopback=1&connect_timeout=0.3");
  ASSERT_FALSE(rig.ok());
  EXPECT_TRUE(Contains(rig.status().message(), "127.0.0.1:1")) << rig.status().message();
  EXPECT_TRUE(Contains(rig.status().message(), "is sltune-agent running there?")) << rig.status().message();
}

TEST(AgentOptions, TcpNeedsTlsAndATokenOrAnExplicitLoopbackException) {
  AgentOptions options;
  options.listen = "0.0.0.0:50061";
  EXPECT_TRUE(Contains(CheckAgentOptions(options).message(), "needs TLS"));
  options.insecure_loopback = true;
  EXPECT_TRUE(Contains(CheckAgentOptions(options).message(), "only listens on loopback"));
  options.listen = "127.0.0.1:50061";
  EXPECT_TRUE(CheckAgentOptions(options).ok());
  options = {};
  options.listen = "0.0.0.0:50061";
  options.tls_cert_file = "cert.pem";
  options.tls_key_file = "key.pem";
  EXPECT_TRUE(Contains(CheckAgentOptions(options).message(), "needs a bearer token"));
  options.token = "short";
  EXPECT_TRUE(Contains(CheckAgentOptions(options).message(), "at least 16 characters, got 5"));
  options.token = "with space 0123456789";
  EXPECT_TRUE(Contains(CheckAgentOptions(options).message(), "printable ASCII"));
  options.token = "0123456789abcdef";
  EXPECT_TRUE(CheckAgentOptions(options).ok());
  options = {};
  options.listen = "unix:/tmp/agent.sock";
  EXPECT_TRUE(CheckAgentOptions(options).ok());
  options.lease_ttl_s = 0;
  EXPECT_TRUE(Contains(CheckAgentOptions(options).message(), "lease TTL must be in [0.05, 3600]"));
}

// ---- captures ------------------------------------------------------------------------

TEST(RemoteRig, CapturesEqualALocalVirtualRigBitForBit) {
  auto agent = StartAgent(MustCreate("sim:board"));
  ASSERT_NE(agent, nullptr);
  auto local = MustCreate("sim:board");
  auto remote = MustCreate(SpecFor(*agent));
  ASSERT_NE(local, nullptr);
  ASSERT_NE(remote, nullptr);
  const RigDescription l = local->Describe(), r = remote->Describe();
  EXPECT_EQ(r.kind, "remote");
  EXPECT_EQ(r.spec, SpecFor(*agent));
  EXPECT_EQ(r.projector_columns, l.projector_columns);
  EXPECT_EQ(r.camera_width, l.camera_width);
  EXPECT_EQ(r.camera_height, l.camera_height);
  EXPECT_EQ(r.bit_depth, l.bit_depth);
  // The agent advertises is_virtual: the remote rig says its images are simulated.
  EXPECT_TRUE(l.simulated);
  EXPECT_TRUE(r.simulated);
  ASSERT_TRUE(local->Acquire("t").ok());
  ASSERT_TRUE(remote->Acquire("t").ok());
  // Three captures: the simulator seeds each capture's noise with its capture
  // counter, so equal images also show that every capture reached the device once.
  for (int round = 0; round < 3; ++round) {
    const core::PatternSet patterns = RandomPatterns(round + 2, l.projector_columns, 100 + round);
    auto want = local->Capture("t", patterns);
    auto got = remote->Capture("t", patterns);
    ASSERT_TRUE(want.ok()) << want.status().ToString();
    ASSERT_TRUE(got.ok()) << got.status().ToString();
    ASSERT_EQ(got->size(), want->size());
    for (std::size_t k = 0; k < want->size(); ++k) {
      const CameraImage &a = (*want)[k], &b = (*got)[k];
      EXPECT_EQ(b.width, a.width);
      EXPECT_EQ(b.height, a.height);
      EXPECT_EQ(b.bit_depth, a.bit_depth);
      ASSERT_EQ(b.pixels.size(), a.pixels.size());
      EXPECT_EQ(std::memcmp(a.pixels.data(), b.pixels.data(), a.pixels.size() * sizeof(float)), 0)
          << "round " << round << " frame " << k;
    }
  }
  EXPECT_TRUE(remote->Release("t").ok());
}

TEST(RigAgentProtocol, FramesComeInOrderAsCompactIntegersWithMetadata) {
  auto agent = StartAgent(SmallBoard());
  ASSERT_NE(agent, nullptr);
  AgentClient client(PlainChannel(*agent));
  AgentInfo info;
  ASSERT_TRUE(client.Describe(5, true, &info).ok());
  EXPECT_EQ(info.rig.spec, "sim:small-board");
  EXPECT_TRUE(info.is_virtual);
  EXPECT_EQ(info.max_patterns, core::kMaxPatterns);
  EXPECT_EQ(info.instance_id, agent->instance_id());
  EXPECT_EQ(info.holder, "");
  LeaseGrant lease;
  ASSERT_TRUE(client.Acquire("alice", 5, &lease).ok());
  for (int call = 0; call < 2; ++call) {
    std::vector<CameraImage> images;
    std::vector<FrameInfo> frames;
    const RpcStatus status =
        client.Capture(lease.lease_id, RandomPatterns(5, 256, call), {}, 20, info.rig, &images, &frames);
    ASSERT_TRUE(status.ok()) << status.ToString();
    ASSERT_EQ(frames.size(), 5u);
    for (int k = 0; k < 5; ++k) {
      EXPECT_EQ(frames[k].pattern_index, k);
      EXPECT_EQ(frames[k].sequence, static_cast<std::uint64_t>(5 * call + k));  // frames of this agent run
      EXPECT_EQ(frames[k].format, static_cast<int>(FrameFormat::kGray8));       // 8-bit camera: 1 byte per pixel
      EXPECT_GT(frames[k].timestamp_unix_us, 0);
    }
  }
  // Bad requests are INVALID_ARGUMENT naming the field.
  std::vector<CameraImage> images;
  core::PatternSet out_of_range(2, 256, 0.5f);
  out_of_range.at(1, 3) = 1.5f;
  RpcStatus status = client.Capture(lease.lease_id, out_of_range, {}, 20, info.rig, &images);
  EXPECT_EQ(status.code, RpcCode::kInvalidArgument);
  EXPECT_TRUE(Contains(status.message, "pattern 1 column 3 is 1.5")) << status.ToString();
  status = client.Capture(lease.lease_id, core::PatternSet(2, 128), {}, 20, info.rig, &images);
  EXPECT_EQ(status.code, RpcCode::kInvalidArgument);
  EXPECT_TRUE(Contains(status.message, "projector_columns (256)")) << status.ToString();
  status = client.Capture("", core::PatternSet(2, 256), {}, 20, info.rig, &images);
  EXPECT_EQ(status.code, RpcCode::kInvalidArgument);
  // Health checking is on and needs no lease.
  bool serving = false;
  ASSERT_TRUE(client.CheckHealth("sltune.v1.RigAgent", 5, &serving).ok());
  EXPECT_TRUE(serving);
}

// ---- leases --------------------------------------------------------------------------

TEST(RigAgentProtocol, OneLeaseAtATimeUntilReleasedOrExpired) {
  auto agent = StartAgent(SmallBoard(), /*ttl_s=*/0.3);
  ASSERT_NE(agent, nullptr);
  AgentClient alice(PlainChannel(*agent)), bob(PlainChannel(*agent));
  LeaseGrant a, b;
  ASSERT_TRUE(alice.Acquire("alice", 5, &a).ok());
  EXPECT_EQ(a.ttl_s, 0.3);
  EXPECT_EQ(a.lease_id.size(), 32u);
  RpcStatus refused = bob.Acquire("bob", 5, &b);
  EXPECT_EQ(refused.code, RpcCode::kFailedPrecondition);
  EXPECT_TRUE(Contains(refused.message, "leased by 'alice'")) << refused.ToString();
  // Not re-entrant either: the same holder name gets no second lease.
  EXPECT_EQ(alice.Acquire("alice", 5, &b).code, RpcCode::kFailedPrecondition);
  // Released: free at once.
  ASSERT_TRUE(alice.Release(a.lease_id, 5).ok());
  EXPECT_EQ(alice.Release(a.lease_id, 5).code, RpcCode::kNotFound);
  ASSERT_TRUE(bob.Acquire("bob", 5, &b).ok());
  // Bob vanishes (no Renew): his lease expires after its TTL and alice gets the rig.
  EXPECT_TRUE(Eventually([&] { return alice.Acquire("alice", 5, &a).ok(); }));
  const RpcStatus stale = bob.Renew(b.lease_id, 5, &b);
  EXPECT_EQ(stale.code, RpcCode::kNotFound);
  EXPECT_TRUE(Contains(stale.message, "expired")) << stale.ToString();
  std::vector<CameraImage> images;
  AgentInfo info;
  ASSERT_TRUE(bob.Describe(5, false, &info).ok());
  EXPECT_EQ(info.holder, "alice");
  EXPECT_EQ(bob.Capture(b.lease_id, core::PatternSet(2, 256), {}, 20, info.rig, &images).code, RpcCode::kNotFound);
  EXPECT_EQ(bob.Capture("0123456789abcdef", core::PatternSet(2, 256), {}, 20, info.rig, &images).code, RpcCode::kNotFound);
  ASSERT_TRUE(alice.Capture(a.lease_id, core::PatternSet(2, 256), {}, 20, info.rig, &images).ok());
}

TEST(RigAgentProtocol, RenewingKeepsALeaseBeyondItsTtl) {
  auto agent = StartAgent(SmallBoard(), /*ttl_s=*/2.0);
  ASSERT_NE(agent, nullptr);
  AgentClient alice(PlainChannel(*agent)), bob(PlainChannel(*agent));
  LeaseGrant a, b;
  ASSERT_TRUE(alice.Acquire("alice", 5, &a).ok());
  const auto until = std::chrono::steady_clock::now() + 3s;  // longer than the TTL
  while (std::chrono::steady_clock::now() < until) {
    ASSERT_TRUE(alice.Renew(a.lease_id, 5, &a).ok());
    std::this_thread::sleep_for(100ms);
  }
  EXPECT_EQ(bob.Acquire("bob", 5, &b).code, RpcCode::kFailedPrecondition);
}

TEST(RemoteRig, AcquireTakesTheAgentsLeaseAndASecondDaemonIsRefusedNamingTheHolder) {
  auto agent = StartAgent(SmallBoard(), /*ttl_s=*/1.0);
  ASSERT_NE(agent, nullptr);
  AgentClient observer(PlainChannel(*agent));
  auto holder = [&] {
    AgentInfo info;
    return observer.Describe(5, false, &info).ok() ? info.holder : std::string("?");
  };
  auto first = MustCreate(SpecFor(*agent));
  // Another daemon's rig on the same agent; a budget far above the TTL, so
  // that its refusal comes from the lease outliving a TTL, not from the budget.
  auto second = MustCreate(SpecFor(*agent, "retry_budget=30&backoff=0.05"));
  ASSERT_NE(first, nullptr);
  ASSERT_NE(second, nullptr);
  // The lease is taken by Acquire itself, before any capture ...
  ASSERT_TRUE(first->Acquire("session-a").ok());
  EXPECT_TRUE(Contains(holder(), "session-a")) << holder();
  // ... and the keeper renews it past its TTL.
  std::this_thread::sleep_for(1500ms);
  EXPECT_TRUE(Contains(holder(), "session-a")) << holder();
  // The other daemon's Acquire fails: FAILED_PRECONDITION naming the holder; its rig stays available.
  const core::Status refused = second->Acquire("session-b");
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.code(), core::StatusCode::kFailedPrecondition);
  EXPECT_TRUE(Contains(refused.message(), "leased by 'session-a")) << refused.message();
  EXPECT_TRUE(Contains(refused.message(), "cannot take the agent's lease")) << refused.message();
  EXPECT_EQ(second->state(), RigState::kAvailable);
  EXPECT_EQ(second->owner(), "");
  EXPECT_TRUE(Contains(holder(), "session-a")) << holder();
  // Releasing the rig returns the lease at once; then the other rig acquires and captures.
  ASSERT_TRUE(first->Release("session-a").ok());
  EXPECT_EQ(holder(), "");
  ASSERT_TRUE(second->Acquire("session-b").ok());
  EXPECT_TRUE(Contains(holder(), "session-b")) << holder();
  auto captured = second->Capture("session-b", core::PatternSet(2, 256));
  EXPECT_TRUE(captured.ok()) << captured.status().ToString();
  // A successful remote capture drops nothing.
  EXPECT_EQ(second->capture_stats().frames, 2);
  EXPECT_EQ(second->capture_stats().dropped, 0);
  EXPECT_EQ(second->capture_stats().retried, 0);
}

TEST(RemoteRig, AcquireWaitsForAHeldLeaseNoLongerThanItsRetryBudget) {
  auto agent = StartAgent(SmallBoard(), /*ttl_s=*/10);
  ASSERT_NE(agent, nullptr);
  AgentClient other_daemon(PlainChannel(*agent));
  LeaseGrant lease;
  ASSERT_TRUE(other_daemon.Acquire("other daemon", 5, &lease).ok());
  auto rig = MustCreate(SpecFor(*agent, "retry_budget=0.5&backoff=0.05"));
  ASSERT_NE(rig, nullptr);
  const core::Status refused = rig->Acquire("s");
  EXPECT_EQ(refused.code(), core::StatusCode::kFailedPrecondition);
  EXPECT_TRUE(Contains(refused.message(), "leased by 'other daemon'")) << refused.message();
  EXPECT_TRUE(Contains(refused.message(), "retry_budget = 0.5 s")) << refused.message();
  EXPECT_EQ(rig->state(), RigState::kAvailable);
  // Once the holder lets go, the same rig acquires.
  ASSERT_TRUE(other_daemon.Release(lease.lease_id, 5).ok());
  EXPECT_TRUE(rig->Acquire("s").ok());
}

TEST(RemoteRig, WaitsWithinItsBudgetForAVanishedHoldersLeaseToExpire) {
  auto agent = StartAgent(SmallBoard(), /*ttl_s=*/0.3);
  ASSERT_NE(agent, nullptr);
  {
    AgentClient crashed_daemon(PlainChannel(*agent));
    LeaseGrant lease;
    ASSERT_TRUE(crashed_daemon.Acquire("crashed daemon", 5, &lease).ok());
  }  // ... and never renews
  auto rig = MustCreate(SpecFor(*agent, "retry_budget=30&backoff=0.05&max_backoff=0.2"));
  ASSERT_NE(rig, nullptr);
  ASSERT_TRUE(rig->Acquire("s").ok());
  auto captured = rig->Capture("s", core::PatternSet(3, 256));
  EXPECT_TRUE(captured.ok()) << captured.status().ToString();
}

// ---- security ------------------------------------------------------------------------

TEST(RigAgentProtocol, TheTokenIsRequiredWhenConfigured) {
  auto agent = StartAgent(SmallBoard(), 10.0, "s3cret-token-0123456789");
  ASSERT_NE(agent, nullptr);
  AgentInfo info;
  AgentClient anonymous(PlainChannel(*agent)), wrong(PlainChannel(*agent, "guess")),
      right(PlainChannel(*agent, "s3cret-token-0123456789"));
  RpcStatus status = anonymous.Describe(5, true, &info);
  EXPECT_EQ(status.code, RpcCode::kUnauthenticated);
  EXPECT_TRUE(Contains(status.message, "authorization: Bearer")) << status.ToString();
  LeaseGrant lease;
  EXPECT_EQ(anonymous.Acquire("x", 5, &lease).code, RpcCode::kUnauthenticated);
  EXPECT_EQ(wrong.Describe(5, true, &info).code, RpcCode::kUnauthenticated);
  EXPECT_TRUE(right.Describe(5, true, &info).ok());
  // The health service answers without a token (load balancers, systemd probes).
  bool serving = false;
  ASSERT_TRUE(anonymous.CheckHealth("", 5, &serving).ok());
  EXPECT_TRUE(serving);

  auto refused = CreateRig(SpecFor(*agent));
  ASSERT_FALSE(refused.ok());
  EXPECT_TRUE(Contains(refused.status().message(), "UNAUTHENTICATED")) << refused.status().message();
  EXPECT_TRUE(Contains(refused.status().message(), "token_file")) << refused.status().message();
  const std::string token_file = WriteTempFile("sltune-remote-token", "s3cret-token-0123456789\n");
  auto rig = MustCreate(SpecFor(*agent, "token_file=" + token_file));
  ASSERT_NE(rig, nullptr);
  ASSERT_TRUE(rig->Acquire("s").ok());
  EXPECT_TRUE(rig->Capture("s", core::PatternSet(2, 256)).ok());
  fs::remove(token_file);
}

TEST(RigAgentProtocol, TlsWithATokenWorksAndAnUnknownCertificateIsRefused) {
  if (std::system("command -v openssl > /dev/null 2>&1") != 0) GTEST_SKIP() << "no openssl to make a certificate";
  const sltune::testing::TempDir temp("sltune-remote-tls");
  const fs::path& dir = temp.path();
  const std::string cert = (dir / "agent.crt").string(), key = (dir / "agent.key").string();
  const std::string make_cert =
      "openssl req -x509 -newkey rsa:2048 -nodes -days 1 -subj /CN=localhost "
      "-addext subjectAltName=DNS:localhost,IP:127.0.0.1 -keyout " +
      key + " -out " + cert + " > /dev/null 2>&1";
  ASSERT_EQ(std::system(make_cert.c_str()), 0);
  const std::string token_file = (dir / "token").string();
  std::ofstream(token_file) << "tls-token-0123456789\n";

  AgentOptions options;
  options.listen = "127.0.0.1:0";
  options.tls_cert_file = cert;
  options.tls_key_file = key;
  options.token = "tls-token-0123456789";
  auto agent = AgentServer::Start(SmallBoard(), options);
  ASSERT_TRUE(agent.ok()) << agent.status().ToString();
  const std::string target = "remote:" + (*agent)->address();
  auto rig = MustCreate(target + "?ca=" + cert + "&token_file=" + token_file);
  ASSERT_NE(rig, nullptr);
  ASSERT_TRUE(rig->Acquire("s").ok());
  EXPECT_TRUE(rig->Capture("s", core::PatternSet(2, 256)).ok());
  // The name checked in the certificate can be overridden (here: its DNS name).
  EXPECT_NE(MustCreate(target + "?ca=" + cert + "&server_name=localhost&token_file=" + token_file), nullptr);
  // The system roots do not know this self-signed certificate.
  auto untrusted = CreateRig(target + "?token_file=" + token_file + "&connect_timeout=1");
  EXPECT_FALSE(untrusted.ok());
  // Plaintext to a TLS port does not work either.
  auto plaintext = CreateRig(target + "?insecure_loopback=1&token_file=" + token_file + "&connect_timeout=1");
  EXPECT_FALSE(plaintext.ok());
  rig.reset();
  agent->reset();
}

// ---- failures ------------------------------------------------------------------------

TEST(RemoteRig, AnAgentThatIsGoneFailsTheCaptureAfterTheRetryBudgetNamingTheReason) {
  auto agent = StartAgent(SmallBoard());
  ASSERT_NE(agent, nullptr);
  auto rig = MustCreate(SpecFor(*agent, "retry_budget=1&backoff=0.05&max_backoff=0.2"));
  ASSERT_NE(rig, nullptr);
  ASSERT_TRUE(rig->Acquire("s").ok());
  ASSERT_TRUE(rig->Capture("s", core::PatternSet(2, 256)).ok());
  const std::string address = agent->address();
  agent.reset();  // shut down: nothing listens any more
  auto failed = rig->Capture("s", core::PatternSet(2, 256));
  ASSERT_FALSE(failed.ok());
  const std::string& message = failed.status().message();
  EXPECT_TRUE(Contains(message, "UNAVAILABLE")) << message;
  EXPECT_TRUE(Contains(message, address)) << message;
  EXPECT_TRUE(Contains(message, "attempts")) << message;
  EXPECT_TRUE(Contains(message, "retry_budget = 1 s")) << message;
  // The failure is clean: the rig is back to Acquired and can be released.
  EXPECT_EQ(rig->state(), RigState::kAcquired);
  EXPECT_TRUE(rig->Release("s").ok());
}

TEST(RemoteRig, AnAgentRestartedWithinTheBudgetIsReacquiredAndTheCaptureSucceeds) {
  auto agent = StartAgent(SmallBoard(), /*ttl_s=*/0.5);
  ASSERT_NE(agent, nullptr);
  const std::string address = agent->address();
  auto rig = MustCreate(SpecFor(*agent, "retry_budget=30&backoff=0.05&max_backoff=0.3"));
  ASSERT_NE(rig, nullptr);
  ASSERT_TRUE(rig->Acquire("s").ok());
  ASSERT_TRUE(rig->Capture("s", core::PatternSet(2, 256)).ok());
  const std::string old_instance = agent->instance_id();
  agent.reset();
  // A new agent process on the same address, a little later; it knows no lease.
  std::unique_ptr<AgentServer> restarted;
  std::thread restart([&] {
    std::this_thread::sleep_for(500ms);
    restarted = StartAgent(SmallBoard(), 0.5, "", address);
  });
  auto captured = rig->Capture("s", core::PatternSet(2, 256));
  restart.join();
  ASSERT_NE(restarted, nullptr);
  EXPECT_NE(restarted->instance_id(), old_instance);
  EXPECT_TRUE(captured.ok()) << captured.status().ToString();
  // The capture counters: the attempts that failed were repeated (K = 2
  // patterns each); they delivered no frame, so none was dropped.
  const CaptureStats stats = rig->capture_stats();
  EXPECT_EQ(stats.frames, 4);
  EXPECT_GE(stats.retried, 2);
  EXPECT_EQ(stats.retried % 2, 0);
  EXPECT_EQ(stats.dropped, 0);
  AgentClient observer(PlainChannel(*restarted));
  AgentInfo info;
  ASSERT_TRUE(observer.Describe(5, false, &info).ok());
  EXPECT_TRUE(Contains(info.holder, "s on ")) << info.holder;
}

TEST(RemoteRig, ASlowAgentHitsTheCaptureDeadline) {
  auto agent = StartAgent(std::make_unique<SlowRig>(SmallBoard(), 2000ms));
  ASSERT_NE(agent, nullptr);
  auto rig = MustCreate(SpecFor(*agent, "capture_timeout=0.3&retry_budget=0.5&backoff=0.1"));
  ASSERT_NE(rig, nullptr);
  ASSERT_TRUE(rig->Acquire("s").ok());
  auto failed = rig->Capture("s", core::PatternSet(2, 256));
  ASSERT_FALSE(failed.ok());
  const std::string& message = failed.status().message();
  EXPECT_TRUE(Contains(message, "DEADLINE_EXCEEDED") || Contains(message, "ABORTED")) << message;
  EXPECT_TRUE(Contains(message, "capture_timeout = 0.3 s")) << message;
  EXPECT_EQ(rig->state(), RigState::kAcquired);
}

// ---- bounds set by whoever opens the rig (the daemon: rig_open_timeout_s, shutdown) ----

TEST(RemoteRig, TheOpenersLimitCutsConnectTimeoutAndACancellationEndsEveryWait) {
  // Port 1 on loopback: nothing listens there; the spec alone would wait a minute.
  const std::string unreachable = "remote:127.0.0.1:1?insecure_loopback=1&connect_timeout=60";
  RigOpenOptions capped;
  capped.max_wait_s = 0.3;
  capped.max_wait_name = "the test's limit";
  const auto start = std::chrono::steady_clock::now();
  auto refused = CreateRig(unreachable, capped);
  ASSERT_FALSE(refused.ok());
  EXPECT_TRUE(Contains(refused.status().message(), "waited 0.3 s, the test's limit, which cuts connect_timeout = 60 s"))
      << refused.status().message();
  EXPECT_LT(std::chrono::steady_clock::now() - start, 30s);

  // An open in progress ends when cancelled; one after that does not start.
  RigOpenOptions cancellable;
  cancellable.cancellation = std::make_shared<Cancellation>();
  auto opening = std::async(std::launch::async, [&] { return CreateRig(unreachable, cancellable); });
  std::this_thread::sleep_for(200ms);
  cancellable.cancellation->Cancel("the test stops");
  ASSERT_EQ(opening.wait_for(30s), std::future_status::ready) << "the open waited for its connect_timeout";
  auto cancelled = opening.get();
  ASSERT_FALSE(cancelled.ok());
  EXPECT_TRUE(Contains(cancelled.status().message(), "the test stops")) << cancelled.status().message();
  auto late = CreateRig(unreachable, cancellable);
  ASSERT_FALSE(late.ok());
  EXPECT_TRUE(Contains(late.status().message(), "not opened: the test stops")) << late.status().message();

  // A capture in flight on a camera that hangs (capture_timeout and the
  // retry budget an hour) ends when cancelled, retries and all.
  auto gate = std::make_shared<Gate>();
  auto agent = StartAgent(std::make_unique<GateRig>(SmallBoard(), gate));
  ASSERT_NE(agent, nullptr);
  RigOpenOptions open;
  open.cancellation = std::make_shared<Cancellation>();
  auto remote = CreateRig(SpecFor(*agent, "capture_timeout=3600&retry_budget=3600"), open);
  ASSERT_TRUE(remote.ok()) << remote.status().ToString();
  Rig& rig = **remote;
  ASSERT_TRUE(rig.Acquire("s").ok());
  auto capturing = std::async(std::launch::async, [&] { return rig.Capture("s", core::PatternSet(2, 256)); });
  ASSERT_TRUE(gate->WaitUntilEntered());
  open.cancellation->Cancel("the test stops");
  const bool ended = capturing.wait_for(30s) == std::future_status::ready;
  gate->Open();  // the agent's own capture may end now
  ASSERT_TRUE(ended) << "the capture waited for its capture_timeout";
  auto captured = capturing.get();
  ASSERT_FALSE(captured.ok());
  EXPECT_EQ(captured.status().code(), core::StatusCode::kFailedPrecondition);
  EXPECT_TRUE(Contains(captured.status().message(), "capture failed after 1 attempt: the wait was cancelled (the test stops)"))
      << captured.status().message();
  EXPECT_EQ(rig.state(), RigState::kAcquired);
  EXPECT_FALSE(rig.Capture("s", core::PatternSet(2, 256)).ok()) << "a cancelled rig captures no more";
  EXPECT_TRUE(rig.Release("s").ok());
}

// ---- the daemon's use: a tuning job ---------------------------------------------------

TEST(RemoteRig, ATuningJobThroughARemoteVirtualRigEqualsTheLocalOne) {
  core::SessionSpec spec;
  spec.decoder = core::DecoderSpec{core::DecoderKind::kZnccNN, 3};
  spec.optimizer.learning_rate = 0.01;
  spec.iterations = 8;
  spec.ground_truth_interval = 5;
  spec.jacobian_interval = 4;
  spec.shift_interval = 3;
  spec.eval_interval = 4;
  spec.minibatch_fraction = 0.3;

  auto agent = StartAgent(SmallBoard());
  ASSERT_NE(agent, nullptr);
  auto remote = MustCreate(SpecFor(*agent));
  auto local = SmallBoard();
  ASSERT_NE(remote, nullptr);
  ASSERT_NE(local, nullptr);
  std::string checkpoints[2];
  long long captures[2] = {0, 0};
  Rig* rigs[2] = {local.get(), remote.get()};
  for (int i = 0; i < 2; ++i) {
    ASSERT_TRUE(rigs[i]->Acquire("session").ok());
    RigImagingSystem system(*rigs[i], "session");
    auto job = core::TuningJob::Create(spec, system);
    ASSERT_TRUE(job.ok()) << job.status().ToString();
    int reports = 0;
    (*job)->SetCallback([&](const core::IterationReport&) { ++reports; });
    const core::Status run = (*job)->Run();
    ASSERT_TRUE(run.ok()) << run.ToString();
    EXPECT_EQ(reports, 8);
    checkpoints[i] = (*job)->Checkpoint();
    captures[i] = system.captures();
    ASSERT_TRUE(rigs[i]->Release("session").ok());
  }
  EXPECT_GT(captures[1], 0);
  EXPECT_EQ(captures[0], captures[1]);
  // Same captures, same numbers: the checkpoints (patterns, weights, optimiser
  // state, ground truth, Jacobian) are identical.
  EXPECT_TRUE(checkpoints[0] == checkpoints[1]) << "the remote job diverged from the local one";
}

}  // namespace
}  // namespace sltune::devices::remote
