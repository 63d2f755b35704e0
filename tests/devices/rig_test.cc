// The Rig base class: state machine, exclusive ownership, pattern validation,
// capture options (axis, pose), the acquire/release hooks and the capture
// counters.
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
  RigDescription DoDescribe() const override { return {"fake", "fake", 16, 4, 3, 2, 8, false, 0}; }
  core::StatusOr<std::vector<CameraImage>> DoCapture(const core::PatternSet& patterns,
                                                     const CaptureOptions& /*options*/) override {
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
  RigDescription DoDescribe() const override { return {"hook", "fake", 16, 4, 3, 2, 8, false, 0}; }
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
  core::StatusOr<std::vector<CameraImage>> DoCapture(const core::PatternSet& patterns,
                                                     const CaptureOptions& /*options*/) override {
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

// A rig with row patterns and 3 scripted poses that records the options it was given.
class OptionsRig final : public Rig {
 public:
  int captures = 0;
  CaptureOptions seen;

 protected:
  RigDescription DoDescribe() const override { return {"fake:options", "fake", 16, 12, 3, 2, 8, true, 3}; }
  core::StatusOr<std::vector<CameraImage>> DoCapture(const core::PatternSet& patterns,
                                                     const CaptureOptions& options) override {
    ++captures;
    seen = options;
    return std::vector<CameraImage>(static_cast<std::size_t>(patterns.num_patterns()),
                                    CameraImage{3, 2, 8, std::vector<float>(6, 0.0f)});
  }
};

TEST(RigCaptureOptions, TheAxisSetsThePatternLengthAndReachesTheDevice) {
  OptionsRig rig;
  ASSERT_TRUE(rig.Acquire("a").ok());
  EXPECT_STREQ(PatternAxisName(PatternAxis::kColumns), "columns");
  EXPECT_STREQ(PatternAxisName(PatternAxis::kRows), "rows");
  // Default options: columns, the scene as it stands.
  ASSERT_TRUE(rig.Capture("a", core::PatternSet(1, 16, 0.5f)).ok());
  EXPECT_EQ(rig.seen.axis, PatternAxis::kColumns);
  EXPECT_EQ(rig.seen.pose, -1);
  ASSERT_TRUE(rig.Capture("a", core::PatternSet(2, 12, 0.5f), {PatternAxis::kRows, 2}).ok());
  EXPECT_EQ(rig.seen.axis, PatternAxis::kRows);
  EXPECT_EQ(rig.seen.pose, 2);

  // Each axis wants its own length; the message names the axis and the length.
  auto rows_as_columns = rig.Capture("a", core::PatternSet(1, 12, 0.5f));
  ASSERT_FALSE(rows_as_columns.ok());
  EXPECT_EQ(rows_as_columns.status().code(), core::StatusCode::kInvalidArgument);
  EXPECT_NE(rows_as_columns.status().message().find("along columns this rig's projector has N = 16"),
            std::string::npos)
      << rows_as_columns.status().message();
  auto columns_as_rows = rig.Capture("a", core::PatternSet(1, 16, 0.5f), {PatternAxis::kRows, -1});
  ASSERT_FALSE(columns_as_rows.ok());
  EXPECT_EQ(columns_as_rows.status().code(), core::StatusCode::kInvalidArgument);
  EXPECT_NE(columns_as_rows.status().message().find("along rows this rig's projector has projector_rows = 12"),
            std::string::npos)
      << columns_as_rows.status().message();
  core::PatternSet bad_row(1, 12, 0.5f);
  bad_row.at(0, 4) = -0.25f;
  auto bad_value = rig.Capture("a", bad_row, {PatternAxis::kRows, -1});
  ASSERT_FALSE(bad_value.ok());
  EXPECT_EQ(bad_value.status().message(), "pattern 0 row 4 is -0.25; values must be in [0, 1]");

  // Poses: [-1, scripted_poses - 1].
  for (int pose : {-2, 3}) {
    auto refused = rig.Capture("a", core::PatternSet(1, 16, 0.5f), {PatternAxis::kColumns, pose});
    ASSERT_FALSE(refused.ok());
    EXPECT_EQ(refused.status().code(), core::StatusCode::kInvalidArgument);
    EXPECT_NE(refused.status().message().find("pose must be in [-1, 2]"), std::string::npos)
        << refused.status().message();
    EXPECT_NE(refused.status().message().find("got " + std::to_string(pose)), std::string::npos);
  }
  EXPECT_EQ(rig.captures, 2) << "refused captures never reach the device";
}

TEST(RigCaptureOptions, RowsAndPosesOnARigWithoutThemAreRefusedNamingIt) {
  FakeRig rig;  // columns only, no poses
  ASSERT_TRUE(rig.Acquire("a").ok());
  auto rows = rig.Capture("a", core::PatternSet(1, 8, 0.5f), {PatternAxis::kRows, -1});
  ASSERT_FALSE(rows.ok());
  EXPECT_EQ(rows.status().code(), core::StatusCode::kFailedPrecondition);
  EXPECT_NE(rows.status().message().find("rig \"fake\" cannot project row patterns"), std::string::npos)
      << rows.status().message();
  auto pose = rig.Capture("a", core::PatternSet(1, 16, 0.5f), {PatternAxis::kColumns, 0});
  ASSERT_FALSE(pose.ok());
  EXPECT_EQ(pose.status().code(), core::StatusCode::kInvalidArgument);
  EXPECT_NE(pose.status().message().find("pose must be in [-1, -1]"), std::string::npos) << pose.status().message();
  EXPECT_EQ(rig.captures, 0);
  // Options are checked before the state: refused alike when not acquired.
  FakeRig idle;
  EXPECT_EQ(idle.Capture("a", core::PatternSet(1, 8, 0.5f), {PatternAxis::kRows, -1}).status().code(),
            core::StatusCode::kFailedPrecondition);
}

}  // namespace
}  // namespace sltune::devices
