// The Rig base class: state machine, exclusive ownership, pattern validation,
// the acquire/release hooks and the capture counters.
#include <gtest/gtest.h>

#include <atomic>
#include <future>
#include <thread>

#include "sltune/devices/rig.h"

namespace sltune::devices {
namespace {

// A rig that records what it was asked to project (the base class is what is
// under test here).
class FakeRig final : public Rig {
 public:
  explicit FakeRig(bool fail = false) : fail_(fail) {}
  int captures = 0;
  RigState state_seen_in_capture = RigState::kAvailable;

 protected:
  RigDescription DoDescribe() const override { return {"fake", "fake", 16, 4, 3, 2, 8}; }
  core::StatusOr<std::vector<CameraImage>> DoCapture(const core::PatternSet& patterns) override {
    ++captures;
    state_seen_in_capture = state();
    if (fail_) return core::Internal("device unplugged");
    std::vector<CameraImage> out;
    for (int k = 0; k < patterns.num_patterns(); ++k) out.push_back({3, 2, 8, std::vector<float>(6, patterns.at(k, 0))});
    return out;
  }

 private:
  bool fail_;
};

TEST(Rig, StateMachineAndOwnership) {
  FakeRig rig;
  const core::PatternSet pats(2, 16, 0.25f);
  EXPECT_EQ(rig.state(), RigState::kAvailable);
  // Capture before Acquire is refused and reaches no device.
  auto r = rig.Capture("alice", pats);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), core::StatusCode::kFailedPrecondition);
  EXPECT_EQ(rig.captures, 0);

  ASSERT_TRUE(rig.Acquire("alice").ok());
  EXPECT_EQ(rig.state(), RigState::kAcquired);
  EXPECT_EQ(rig.owner(), "alice");
  const core::Status second = rig.Acquire("bob");
  ASSERT_FALSE(second.ok());
  EXPECT_EQ(second.code(), core::StatusCode::kFailedPrecondition);
  EXPECT_NE(second.message().find("alice"), std::string::npos) << second.message();
  EXPECT_FALSE(rig.Capture("bob", pats).ok());
  EXPECT_FALSE(rig.Release("bob").ok());

  r = rig.Capture("alice", pats);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ASSERT_EQ(r->size(), 2u);
  EXPECT_EQ((*r)[1].pixels[0], 0.25f);
  EXPECT_EQ(rig.state_seen_in_capture, RigState::kCapturing);
  EXPECT_EQ(rig.state(), RigState::kAcquired);

  ASSERT_TRUE(rig.Release("alice").ok());
  EXPECT_EQ(rig.state(), RigState::kAvailable);
  EXPECT_EQ(rig.owner(), "");
  EXPECT_FALSE(rig.Release("alice").ok());
  EXPECT_FALSE(rig.Acquire("").ok());
  ASSERT_TRUE(rig.Acquire("bob").ok());
}

TEST(Rig, BadPatternsAreRefusedBeforeTheDevice) {
  FakeRig rig;
  ASSERT_TRUE(rig.Acquire("a").ok());
  core::PatternSet wrong_n(2, 32, 0.5f);
  auto r = rig.Capture("a", wrong_n);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("N = 16"), std::string::npos) << r.status().message();
  core::PatternSet out_of_range(2, 16, 0.5f);
  out_of_range.at(1, 7) = 1.5f;
  r = rig.Capture("a", out_of_range);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("pattern 1 column 7"), std::string::npos) << r.status().message();
  out_of_range.at(1, 7) = std::numeric_limits<float>::quiet_NaN();
  EXPECT_FALSE(rig.Capture("a", out_of_range).ok());
  EXPECT_EQ(rig.captures, 0);
  EXPECT_EQ(rig.state(), RigState::kAcquired);
}

TEST(Rig, AFailingDeviceLeavesTheRigAcquired) {
  FakeRig rig(/*fail=*/true);
  ASSERT_TRUE(rig.Acquire("a").ok());
  auto r = rig.Capture("a", core::PatternSet(1, 16, 0.5f));
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("unplugged"), std::string::npos);
  EXPECT_EQ(rig.state(), RigState::kAcquired);
  EXPECT_TRUE(rig.Release("a").ok());
}

TEST(Rig, ConcurrentAcquirersGetExactlyOneWinner) {
  FakeRig rig;
  std::atomic<int> winners{0};
  std::vector<std::thread> threads;
  for (int i = 0; i < 8; ++i)
    threads.emplace_back([&, i] {
      // (Appending instead of "t" + to_string(i) dodges GCC 12's false -Wrestrict.)
      std::string name = "t";
      name += std::to_string(i);
      if (rig.Acquire(name).ok()) ++winners;
    });
  for (auto& t : threads) t.join();
  EXPECT_EQ(winners.load(), 1);
}

// A rig with a device that must be taken and given back (like a remote
// agent's lease): DoAcquire can refuse, and can be held up until the test lets
// it go, so that the rig's state during the hook can be observed.
class HookRig final : public Rig {
 public:
  std::string refuse;  // non-empty: DoAcquire fails naming this holder
  std::promise<void> entered_acquire;
  std::shared_future<void> let_acquire_go;  // valid: DoAcquire waits for it
  std::vector<std::string> calls;           // "acquire OWNER", "release OWNER (STATE)"
  int captures = 0;

 protected:
  RigDescription DoDescribe() const override { return {"hook", "fake", 16, 4, 3, 2, 8}; }
  core::Status DoAcquire(std::string_view owner) override {
    calls.push_back("acquire " + std::string(owner));
    if (let_acquire_go.valid()) {
      entered_acquire.set_value();
      let_acquire_go.wait();
    }
    if (!refuse.empty()) return core::FailedPrecondition("the device is leased by '" + refuse + "'");
    return core::Status::Ok();
  }
  void DoRelease(std::string_view owner) override {
    calls.push_back("release " + std::string(owner) + " (" + RigStateName(state()) + ")");
  }
  core::StatusOr<std::vector<CameraImage>> DoCapture(const core::PatternSet& patterns) override {
    ++captures;
    std::vector<CameraImage> out;
    for (int k = 0; k < patterns.num_patterns(); ++k) out.push_back({3, 2, 8, std::vector<float>(6, 0.5f)});
    return out;
  }
  // As if each capture had dropped two frames and grabbed one pattern again.
  CaptureStats DoCaptureStats(CaptureStats counted) const override {
    counted.dropped = 2 * captures;
    counted.retried = captures;
    return counted;
  }
};

TEST(Rig, HooksRunInsideTheStateMachine) {
  HookRig rig;
  ASSERT_TRUE(rig.Acquire("alice").ok());
  ASSERT_TRUE(rig.Release("alice").ok());
  // A second Release is refused by the state machine before any hook runs.
  EXPECT_FALSE(rig.Release("alice").ok());
  const std::vector<std::string> expected = {"acquire alice", "release alice (acquired)"};
  EXPECT_EQ(rig.calls, expected);

  // The device refuses: Acquire returns its error and the rig stays Available.
  rig.refuse = "another daemon";
  const core::Status refused = rig.Acquire("bob");
  EXPECT_EQ(refused.code(), core::StatusCode::kFailedPrecondition);
  EXPECT_NE(refused.message().find("another daemon"), std::string::npos) << refused.message();
  EXPECT_EQ(rig.state(), RigState::kAvailable);
  EXPECT_EQ(rig.owner(), "");
  EXPECT_EQ(rig.calls.size(), 3u);  // no release of what was never taken
  rig.refuse.clear();
  EXPECT_TRUE(rig.Acquire("bob").ok());
  EXPECT_TRUE(rig.Release("bob").ok());
}

TEST(Rig, WhileDoAcquireRunsTheRigIsTakenButNotUsable) {
  HookRig rig;
  std::promise<void> go;
  rig.let_acquire_go = go.get_future().share();
  std::future<void> entered = rig.entered_acquire.get_future();
  std::thread acquirer([&] { EXPECT_TRUE(rig.Acquire("alice").ok()); });
  entered.wait();
  // state() and owner() answer while the hook runs (it is outside the rig's mutex).
  EXPECT_EQ(rig.state(), RigState::kAcquired);
  EXPECT_EQ(rig.owner(), "alice");
  const core::Status second = rig.Acquire("bob");
  EXPECT_EQ(second.code(), core::StatusCode::kFailedPrecondition);
  EXPECT_NE(second.message().find("alice"), std::string::npos) << second.message();
  EXPECT_EQ(rig.Capture("alice", core::PatternSet(2, 16, 0.5f)).status().code(), core::StatusCode::kFailedPrecondition);
  EXPECT_EQ(rig.Release("alice").code(), core::StatusCode::kFailedPrecondition);
  go.set_value();
  acquirer.join();
  EXPECT_TRUE(rig.Capture("alice", core::PatternSet(2, 16, 0.5f)).ok());
  EXPECT_TRUE(rig.Release("alice").ok());
  EXPECT_EQ(rig.captures, 1);
}

TEST(Rig, CaptureStatsCountWhatTheBaseAndTheDeviceSee) {
  FakeRig plain;
  EXPECT_EQ(plain.capture_stats().frames, 0);
  EXPECT_EQ(plain.capture_stats().rate_hz(), 0.0);
  ASSERT_TRUE(plain.Acquire("a").ok());
  ASSERT_TRUE(plain.Capture("a", core::PatternSet(3, 16, 0.5f)).ok());
  const CaptureStats first = plain.capture_stats();
  ASSERT_TRUE(plain.Capture("a", core::PatternSet(2, 16, 0.5f)).ok());
  EXPECT_FALSE(plain.Capture("a", core::PatternSet(2, 8, 0.5f)).ok());  // refused: not a capture
  const CaptureStats second = plain.capture_stats();
  EXPECT_EQ(first.frames, 3);
  EXPECT_EQ(second.frames, 5);
  EXPECT_EQ(second.dropped, 0);  // the base class cannot know of drops
  EXPECT_EQ(second.retried, 0);
  EXPECT_GE(second.seconds, first.seconds);
  EXPECT_EQ(second.Since(first).frames, 2);
  ASSERT_GT(second.seconds, 0);
  EXPECT_DOUBLE_EQ(second.rate_hz(), 5 / second.seconds);

  // A failing device: the time counts, the frames do not.
  FakeRig failing(/*fail=*/true);
  ASSERT_TRUE(failing.Acquire("a").ok());
  EXPECT_FALSE(failing.Capture("a", core::PatternSet(2, 16, 0.5f)).ok());
  EXPECT_EQ(failing.capture_stats().frames, 0);

  // The device's own counters join the base's.
  HookRig device;
  ASSERT_TRUE(device.Acquire("a").ok());
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(device.Capture("a", core::PatternSet(4, 16, 0.5f)).ok());
  const CaptureStats stats = device.capture_stats();
  EXPECT_EQ(stats.frames, 12);
  EXPECT_EQ(stats.dropped, 6);
  EXPECT_EQ(stats.retried, 3);
}

}  // namespace
}  // namespace sltune::devices
