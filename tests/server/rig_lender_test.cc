// The rig lender (server/src/rig_lender.h) and a call's reads of session
// results (server/src/result_source.h).
#include "rig_lender.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <thread>

#include "result_source.h"
#include "rig_pool.h"
#include "sltune/devices/rig.h"

namespace sltune::server {
namespace {

using ::testing::HasSubstr;

constexpr const char* kLentRig = "sim:board";

// What the lender asked its factory for.
struct FactoryCalls {
  std::atomic<int> opens{0};
  std::atomic<bool> waiting{false};
  devices::RigOpenOptions last_limits;  // written before `opens` is incremented
};

// Opens virtual rigs, counting; with `block`, waits until the open's
// cancellation ends the wait (a remote agent that never answers).
RigFactory CountingFactory(FactoryCalls& calls, bool block = false) {
  return [&calls, block](const std::string& spec, const devices::RigOpenOptions& limits)
             -> core::StatusOr<std::unique_ptr<devices::Rig>> {
    calls.last_limits = limits;
    ++calls.opens;
    if (block) {
      calls.waiting = true;
      if (!limits.cancellation->SleepFor(std::chrono::seconds(60)))
        return core::FailedPrecondition("open cancelled: " + limits.cancellation->reason());
      return core::Internal("the open was never cancelled");
    }
    return devices::CreateRig(spec, limits);
  };
}

DaemonOptions LenderOptions(bool exclusive) {
  DaemonOptions options;
  options.state_dir = "/nonexistent";  // the lender never writes
  if (exclusive) options.exclusive_rigs = {kLentRig};
  options.rig_open_timeout_s = 7;
  return options;
}

TEST(RigLender, AHeldRigIsReleasedAndLetGoWhenItGoesOutOfScope) {
  const DaemonOptions options = LenderOptions(/*exclusive=*/true);
  FactoryCalls calls;
  int let_go = 0;
  RigLender lender(options, CountingFactory(calls), [&] { ++let_go; });
  devices::Rig* lent = nullptr;
  {
    auto held = lender.Hold(kLentRig, "evaluate");
    ASSERT_TRUE(held.ok()) << held.status().message();
    EXPECT_EQ(held->owner(), "evaluate-1");
    ASSERT_TRUE(held->Acquire().ok());
    lent = &held->rig();
    EXPECT_EQ(lent->state(), devices::RigState::kAcquired);
    {
      MutexLock lock(lender.mutex());
      EXPECT_EQ(lender.pool().Holder(kLentRig), "evaluate-1");
    }
    // A second hold does not wait: it is refused at once, naming the holder.
    auto second = lender.Hold(kLentRig, "scan");
    ASSERT_FALSE(second.ok());
    EXPECT_EQ(second.status().code(), core::StatusCode::kFailedPrecondition);
    EXPECT_THAT(second.status().message(), HasSubstr("is held by an evaluation (evaluate-1)"));
    EXPECT_EQ(let_go, 0);
  }
  EXPECT_EQ(let_go, 1);  // sessions waiting for the rig are scheduled
  EXPECT_EQ(lent->state(), devices::RigState::kAvailable);
  {
    MutexLock lock(lender.mutex());
    EXPECT_EQ(lender.pool().Holder(kLentRig), "");
  }
  // The exclusive rig is opened once and lent again, now free.
  auto again = lender.Hold(kLentRig, "scan");
  ASSERT_TRUE(again.ok()) << again.status().message();
  EXPECT_EQ(&again->rig(), lent);
  EXPECT_TRUE(again->Acquire().ok());
  EXPECT_EQ(calls.opens.load(), 1);
  // Returned early (as Calibrate does before it computes): once only.
  again->Return();
  again->Return();
  EXPECT_EQ(let_go, 2);
  EXPECT_EQ(lent->state(), devices::RigState::kAvailable);
}

TEST(RigLender, OpensWithinTheDaemonsTimeoutAndAVirtualRigPerHold) {
  const DaemonOptions options = LenderOptions(/*exclusive=*/false);
  FactoryCalls calls;
  int let_go = 0;
  RigLender lender(options, CountingFactory(calls), [&] { ++let_go; });
  auto first = lender.Hold(kLentRig, "evaluate");
  auto second = lender.Hold(kLentRig, "evaluate");
  ASSERT_TRUE(first.ok() && second.ok());
  EXPECT_NE(&first->rig(), &second->rig());  // each its own, used at once
  EXPECT_TRUE(first->Acquire().ok());
  EXPECT_TRUE(second->Acquire().ok());
  EXPECT_EQ(calls.opens.load(), 2);
  EXPECT_EQ(calls.last_limits.max_wait_s, 7);
  EXPECT_EQ(calls.last_limits.max_wait_name, "the daemon's rig_open_timeout_s");
  ASSERT_NE(calls.last_limits.cancellation, nullptr);
  first->Return();
  second->Return();
  EXPECT_EQ(let_go, 0);  // nothing pooled, nothing to schedule
}

TEST(RigLender, CancelEndsAHoldWaitingForItsOpenAndRefusesNewOnes) {
  const DaemonOptions options = LenderOptions(/*exclusive=*/true);
  FactoryCalls calls;
  int let_go = 0;
  RigLender lender(options, CountingFactory(calls, /*block=*/true), [&] { ++let_go; });
  core::Status waited = core::Status::Ok();
  const auto start = std::chrono::steady_clock::now();
  std::thread holder([&] {
    auto held = lender.Hold(kLentRig, "evaluate");
    waited = held.status();
  });
  while (!calls.waiting.load()) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  lender.Cancel();
  holder.join();
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(30));
  EXPECT_EQ(waited.code(), core::StatusCode::kFailedPrecondition);
  EXPECT_THAT(waited.message(), HasSubstr("the daemon is shutting down"));
  EXPECT_EQ(let_go, 1);  // the failed hold let go of the rig
  {
    MutexLock lock(lender.mutex());
    EXPECT_EQ(lender.pool().Holder(kLentRig), "");
  }
  EXPECT_TRUE(lender.cancelled());
  auto after = lender.Hold(kLentRig, "scan");
  ASSERT_FALSE(after.ok());
  EXPECT_EQ(after.status().message(), "the daemon is shutting down");
  auto opened = lender.Open(kLentRig);
  ASSERT_FALSE(opened.ok());
  EXPECT_THAT(opened.status().message(), HasSubstr("not opened: the daemon is shutting down"));
  EXPECT_EQ(calls.opens.load(), 1);
}

// ---- ResultSource

SessionResult SmallResult(int iteration) {
  SessionResult result{core::PatternSet(4, 64),
                       *core::Decoder::Create(*core::DecoderSpec::Parse("zncc5"), 4), iteration, "",
                       "sim:board"};
  for (float& value : result.patterns.values()) value = 0.5f;
  return result;
}

v1::GetResultRequest ResultOf(const std::string& session, const std::string& checkpoint = "") {
  v1::GetResultRequest request;
  request.set_session_id(session);
  request.set_checkpoint_id(checkpoint);
  return request;
}

// A rig as a remote agent serving a simulator describes itself (RemoteRig).
class AgentServedSimulator final : public devices::Rig {
 protected:
  devices::RigDescription DoDescribe() const override {
    devices::RigDescription d;
    d.spec = "remote:127.0.0.1:7300";
    d.kind = "remote";
    d.projector_columns = 64;
    d.projector_rows = 48;
    d.camera_width = 32;
    d.camera_height = 24;
    d.simulated = true;
    return d;
  }
  core::StatusOr<std::vector<devices::CameraImage>> DoCapture(const core::PatternSet&,
                                                              const devices::CaptureOptions&) override {
    return core::Internal("not used");
  }
};

// Issue 30: an agent that advertises is_virtual was listed with nothing that
// said so. RigInfo.simulated carries it; is_virtual stays the scheduling
// class (a remote rig runs one session at a time, whatever it serves).
TEST(DescribeSpec, ARemoteRigServingASimulatorIsSimulatedButNotRunConcurrently) {
  AgentServedSimulator rig;
  auto info = DescribeSpec("remote:127.0.0.1:7300", &rig);
  ASSERT_TRUE(info.ok()) << info.status().ToString();
  EXPECT_TRUE(info->simulated());
  EXPECT_FALSE(info->is_virtual());
  auto preset = DescribeSpec("sim:board", nullptr);
  ASSERT_TRUE(preset.ok()) << preset.status().ToString();
  EXPECT_TRUE(preset->simulated());
  EXPECT_TRUE(preset->is_virtual());
}

TEST(ResultSource, ReadsEachSessionResultOnceForPatternsAndDecoder) {
  int loads = 0;
  ResultSource results([&](const v1::GetResultRequest& request) -> core::StatusOr<SessionResult> {
    ++loads;
    if (request.session_id() == "s-gone") return core::NotFound("session s-gone not found");
    return SmallResult(request.checkpoint_id().empty() ? 7 : 3);
  });
  v1::PatternSource patterns;
  *patterns.mutable_session() = ResultOf("s-a");
  v1::DecoderSource decoder;
  *decoder.mutable_session() = ResultOf("s-a");
  auto resolved = ResolvePatterns(patterns, 64, results);
  ASSERT_TRUE(resolved.ok()) << resolved.status().message();
  EXPECT_EQ(resolved->proto.session_id(), "s-a");
  EXPECT_EQ(resolved->proto.iteration(), 7);
  auto resolved_decoder = ResolveDecoder(decoder, 4, results);
  ASSERT_TRUE(resolved_decoder.ok()) << resolved_decoder.status().message();
  EXPECT_EQ(loads, 1);  // one read for both (a warm start, Evaluate, Scan)
  // Another checkpoint of the same session is another read.
  auto checkpoint = results.Decoder(ResultOf("s-a", "c-00000003"));
  ASSERT_TRUE(checkpoint.ok());
  EXPECT_EQ(checkpoint->iteration(), 3);
  EXPECT_EQ(loads, 2);
  // A failed read is the call's error, prefixed with the field.
  *patterns.mutable_session() = ResultOf("s-gone");
  auto gone = ResolvePatterns(patterns, 64, results);
  ASSERT_FALSE(gone.ok());
  EXPECT_EQ(gone.status().message(), "patterns.session: session s-gone not found");
  // ... and the session's N must be the rig's.
  *patterns.mutable_session() = ResultOf("s-a");
  auto other_rig = ResolvePatterns(patterns, 128, results);
  ASSERT_FALSE(other_rig.ok());
  EXPECT_THAT(other_rig.status().message(), HasSubstr("N = 64 columns, the rig 128"));
  EXPECT_EQ(loads, 3);
}

}  // namespace
}  // namespace sltune::server
