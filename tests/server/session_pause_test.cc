// PauseSession answers at the pause point: the iteration in flight finishes
// first, so the reply's iteration is the one the session shows while paused
// and resumes at (issue 33: "PAUSED at iteration 71", then "72 of 2000"). A
// warm-started session says where its patterns came from, not "resumed from
// checkpoint c-00000000".
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "event_queue.h"  // WatcherQueue, which the tests drain
#include "sltune/server/session_manager.h"
#include "small_sessions.h"

namespace sltune::server {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

class SessionPauseTest : public ::testing::Test {
 protected:
  std::unique_ptr<SessionManager> Open() const { return test_sessions::OpenTestManager(root_ / "state", 100000); }

  static v1::CreateSessionRequest Request(int iterations, int checkpoint_interval = 1000) {
    return test_sessions::TinyStartRequest(iterations, checkpoint_interval);
  }

  static std::vector<v1::SessionEvent> History(SessionManager& manager, const std::string& id) {
    v1::WatchSessionRequest request;
    request.set_session_id(id);
    request.set_from_iteration(0);
    return test_sessions::RecordedEvents(manager, request);
  }

  sltune::testing::TempDir dir_{"sltune-pause"};
  const fs::path root_ = dir_.path();
};

TEST_F(SessionPauseTest, TheReplyIsPausedAtTheIterationTheSessionResumesAt) {
  auto manager = Open();
  ASSERT_NE(manager, nullptr);
  auto created = manager->Create(Request(100000));
  ASSERT_TRUE(created.ok()) << created.status().ToString();
  const std::string id = created->id();
  // The worker is nearly always inside an iteration, so each pause lands
  // while one is in flight.
  std::vector<int> pauses;
  for (int round = 0; round < 5; ++round) {
    const int after = round == 0 ? 1 : pauses.back() + 2;
    test_sessions::WaitForSession(
        *manager, id, [after](const v1::Session& s) { return s.iteration() >= after; }, "progress");
    auto paused = manager->Pause(id);
    ASSERT_TRUE(paused.ok()) << paused.status().ToString();
    ASSERT_EQ(paused->state(), v1::SESSION_STATE_PAUSED) << paused->DebugString();
    EXPECT_EQ(paused->state_reason(), "paused by a client");
    pauses.push_back(paused->iteration());
    std::this_thread::sleep_for(300ms);
    const v1::Session later = *manager->Get(id);
    EXPECT_EQ(later.iteration(), paused->iteration())
        << "round " << round << ": the reply said " << paused->iteration() << ", then " << later.iteration();
    EXPECT_EQ(later.state(), v1::SESSION_STATE_PAUSED);
    auto resumed = manager->Resume(id);
    ASSERT_TRUE(resumed.ok()) << resumed.status().ToString();
  }
  ASSERT_TRUE(manager->Stop(id).ok());

  // In the history each PAUSED state comes after the iteration it paused at,
  // and no iteration comes between it and the next RUNNING.
  const auto events = History(*manager, id);
  int completed = 0;  // iterations recorded so far (an event's iteration is 0-based)
  bool paused = false;
  std::vector<int> paused_at;
  for (const v1::SessionEvent& event : events) {
    if (event.has_iteration()) {
      EXPECT_FALSE(paused) << "iteration " << event.iteration().iteration() << " ran while PAUSED";
      completed = event.iteration().iteration() + 1;
    } else if (event.has_state()) {
      if (event.state().state() == v1::SESSION_STATE_PAUSED) {
        paused = true;
        paused_at.push_back(completed);
      } else {
        paused = false;
      }
    }
  }
  EXPECT_EQ(paused_at, pauses) << "the history's pauses and the replies' iterations";
}

TEST_F(SessionPauseTest, AWarmStartSaysWhereItsPatternsCameFrom) {
  auto manager = Open();
  ASSERT_NE(manager, nullptr);
  auto source = manager->Create(Request(6, 3));
  ASSERT_TRUE(source.ok()) << source.status().ToString();
  test_sessions::WaitForSession(
      *manager, source->id(), [](const v1::Session& s) { return s.state() == v1::SESSION_STATE_FINISHED; },
      "the source FINISHED");

  v1::CreateSessionRequest request = Request(2);
  request.mutable_warm_start()->mutable_patterns()->mutable_session()->set_session_id(source->id());
  request.mutable_warm_start()->mutable_patterns()->mutable_session()->set_checkpoint_id("c-00000003");
  auto warm = manager->Create(request);
  ASSERT_TRUE(warm.ok()) << warm.status().ToString();
  test_sessions::WaitForSession(
      *manager, warm->id(), [](const v1::Session& s) { return s.state() == v1::SESSION_STATE_FINISHED; },
      "the warm start FINISHED");

  const std::string expected = "started from its warm start (session " + source->id() +
                               " checkpoint c-00000003 with its decoder) at iteration 0";
  auto reasons = [](SessionManager& m, const std::string& id) {
    std::vector<std::string> out;
    for (const v1::SessionEvent& event : History(m, id))
      if (event.has_state()) out.push_back(event.state().reason());
    return out;
  };
  const std::vector<std::string> states = reasons(*manager, warm->id());
  EXPECT_NE(std::find(states.begin(), states.end(), expected), states.end()) << ::testing::PrintToString(states);
  for (const std::string& reason : states)
    EXPECT_EQ(reason.find("resumed from checkpoint c-00000000"), std::string::npos) << reason;

  // The source is kept in session.json: a reopened daemon that runs the
  // session again from its iteration-0 checkpoint says the same.
  manager.reset();
  auto reopened = Open();
  ASSERT_NE(reopened, nullptr);
  v1::CreateSessionRequest again = request;
  again.set_start(false);
  auto created = reopened->Create(again);
  ASSERT_TRUE(created.ok()) << created.status().ToString();
  reopened.reset();
  auto third = Open();
  ASSERT_NE(third, nullptr);
  ASSERT_TRUE(third->Start(created->id()).ok());
  test_sessions::WaitForSession(
      *third, created->id(), [](const v1::Session& s) { return s.state() == v1::SESSION_STATE_FINISHED; },
      "the reloaded warm start FINISHED");
  const std::vector<std::string> reloaded = reasons(*third, created->id());
  EXPECT_NE(std::find(reloaded.begin(), reloaded.end(), expected), reloaded.end())
      << ::testing::PrintToString(reloaded);
}

}  // namespace
}  // namespace sltune::server
