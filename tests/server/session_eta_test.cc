// The daemon's ETA (core/eta.h) in a real session: every iteration event
// carries it (IterationEvent.eta_s), the recorded history keeps it across a
// reopen of the state directory, Session.eta_s agrees, and a pause is not
// counted as running time (issue 17).
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <thread>
#include <vector>

#include "event_queue.h"  // WatcherQueue, which the test drains
#include "sltune/server/session_manager.h"
#include "small_sessions.h"

namespace sltune::server {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

class SessionEtaTest : public ::testing::Test {
 protected:
  std::unique_ptr<SessionManager> Open() const { return test_sessions::OpenTestManager(root_ / "state", 1000); }

  // The Jacobian and the ground truth run at iteration 0 only (TinyManagerSpec),
  // so the ETA is known from the first iteration on.
  static v1::CreateSessionRequest Request(int iterations) { return test_sessions::TinyStartRequest(iterations, 5); }

  static v1::Session WaitFor(SessionManager& manager, const std::string& id,
                             const std::function<bool(const v1::Session&)>& done,
                             const char* what) {
    return test_sessions::WaitForSession(manager, id, done, what);
  }

  // The iteration events recorded for the session, by iteration.
  static std::vector<v1::IterationEvent> RecordedIterations(SessionManager& manager,
                                                            const std::string& id) {
    v1::WatchSessionRequest request;
    request.set_session_id(id);
    request.set_from_iteration(0);
    auto queue = manager.Watch(request);
    EXPECT_TRUE(queue.ok()) << queue.status().ToString();
    std::vector<v1::IterationEvent> out;
    if (!queue.ok()) return out;
    v1::SessionEvent event;
    while ((*queue)->TryPop(&event))
      if (event.has_iteration()) out.push_back(event.iteration());
    (*queue)->Cancel();
    return out;
  }

  sltune::testing::TempDir dir_{"sltune-eta"};
  const fs::path root_ = dir_.path();
};

TEST_F(SessionEtaTest, EveryIterationEventCarriesTheEtaAndTheHistoryKeepsIt) {
  constexpr int kIterations = 12;
  std::string id;
  std::vector<v1::IterationEvent> recorded;
  {
    auto manager = Open();
    ASSERT_NE(manager, nullptr);
    auto created = manager->Create(Request(kIterations));
    ASSERT_TRUE(created.ok()) << created.status().ToString();
    id = created->id();
    const v1::Session finished = WaitFor(
        *manager, id, [](const v1::Session& s) { return s.state() == v1::SESSION_STATE_FINISHED; },
        "FINISHED");
    EXPECT_EQ(finished.eta_s(), 0) << "nothing left";
    recorded = RecordedIterations(*manager, id);
  }
  ASSERT_EQ(recorded.size(), static_cast<std::size_t>(kIterations));
  for (int i = 0; i + 1 < kIterations; ++i) {
    const double eta = recorded[static_cast<std::size_t>(i)].eta_s();
    EXPECT_TRUE(std::isfinite(eta) && eta > 0) << "iteration " << i << ": " << eta;
  }
  EXPECT_EQ(recorded.back().eta_s(), 0) << "the last iteration leaves nothing";

  // The progress log on disk keeps the field: a reopened daemon replays it.
  auto reopened = Open();
  ASSERT_NE(reopened, nullptr);
  const std::vector<v1::IterationEvent> replayed = RecordedIterations(*reopened, id);
  ASSERT_EQ(replayed.size(), recorded.size());
  for (std::size_t i = 0; i < replayed.size(); ++i)
    EXPECT_EQ(replayed[i].eta_s(), recorded[i].eta_s()) << "iteration " << i;
}

TEST_F(SessionEtaTest, APauseIsNotRunningTime) {
  auto manager = Open();
  ASSERT_NE(manager, nullptr);
  auto created = manager->Create(Request(60));
  ASSERT_TRUE(created.ok()) << created.status().ToString();
  const std::string id = created->id();
  WaitFor(
      *manager, id, [](const v1::Session& s) { return s.iteration() >= 4; }, "four iterations");
  ASSERT_TRUE(manager->Pause(id).ok());
  // Paused for much longer than an iteration takes: counted, it would make
  // the next iteration's wall time, and the ETA, several times larger.
  std::this_thread::sleep_for(4s);
  const v1::Session paused = *manager->Get(id);
  ASSERT_EQ(paused.state(), v1::SESSION_STATE_PAUSED);
  const int before = paused.iteration() - 1;  // the last iteration before the pause
  ASSERT_TRUE(manager->Resume(id).ok());
  WaitFor(
      *manager, id, [](const v1::Session& s) { return s.state() == v1::SESSION_STATE_FINISHED; },
      "FINISHED");
  const std::vector<v1::IterationEvent> recorded = RecordedIterations(*manager, id);
  ASSERT_GT(recorded.size(), static_cast<std::size_t>(before + 1));
  const double eta_before = recorded[static_cast<std::size_t>(before)].eta_s();
  const double eta_after = recorded[static_cast<std::size_t>(before + 1)].eta_s();
  ASSERT_GT(eta_before, 0);
  // One iteration fewer to go, at about the same rate; a 4 s pause shared by
  // at most 6 iterations would add over 0.6 s to each of the 54 left.
  EXPECT_LT(eta_after, 2 * eta_before)
      << "before the pause " << eta_before << " s, after " << eta_after << " s";
}

}  // namespace
}  // namespace sltune::server
