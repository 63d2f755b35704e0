// The small board as a scene file, a tiny tuning spec, a session's recorded
// events and a session poller for the session manager's tests (test-only).
#pragma once

#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "event_queue.h"
#include "sltune/server/session_manager.h"
#include "sltune/testing/small_board.h"
#include "sltune/testing/temp_dir.h"
#include "sltune/v1/tuner.pb.h"

namespace sltune::server::test_sessions {

// Where the server tests write their scene files (the root of the test
// folders): the daemons they start let clients name scenes there
// (DaemonOptions::scene_dirs).
inline std::vector<std::filesystem::path> TestSceneDirs() { return {sltune::testing::TempRoot()}; }

// The small board as a scene file ("sim:PATH"), removed when the test program ends.
struct SmallBoardFile {
  std::filesystem::path path = sltune::testing::TempRoot() /
                               ("sltune-small-board-" + std::to_string(::getpid()) + ".json");
  ~SmallBoardFile() {
    std::error_code ignored;
    std::filesystem::remove(path, ignored);
  }
};

inline std::string SmallBoardSpec() {
  static const SmallBoardFile file;
  static const std::string spec = sltune::testing::WriteSceneFile(file.path);
  return spec;
}

inline sltune::v1::TuningSpec TinyManagerSpec(int iterations) {
  sltune::v1::TuningSpec spec;
  spec.set_num_patterns(3);
  spec.set_decoder("zncc-nn3");
  spec.set_iterations(iterations);
  spec.set_learning_rate(0.01);
  spec.set_minibatch_fraction(0.3);
  spec.set_ground_truth_interval(1000);  // ground truth and Jacobian once: cheap iterations
  spec.set_jacobian_interval(1000);
  spec.set_shift_interval(3);
  spec.set_eval_interval(4);
  return spec;
}

// A session manager on `state_dir` whose clients may name the test scene
// files; the test fails (and this returns null) when it cannot be opened.
inline std::unique_ptr<SessionManager> OpenTestManager(const std::filesystem::path& state_dir,
                                                       int max_history_events) {
  DaemonOptions options;
  options.state_dir = state_dir;
  options.max_history_events = max_history_events;
  options.scene_dirs = TestSceneDirs();
  auto manager = SessionManager::Open(options);
  EXPECT_TRUE(manager.ok()) << manager.status().ToString();
  return manager.ok() ? std::move(*manager) : nullptr;
}

// A session of TinyManagerSpec on the small board, started at once.
inline sltune::v1::CreateSessionRequest TinyStartRequest(int iterations, int checkpoint_interval) {
  sltune::v1::CreateSessionRequest request;
  request.set_rig(SmallBoardSpec());
  *request.mutable_spec() = TinyManagerSpec(iterations);
  request.set_start(true);
  request.set_checkpoint_interval(checkpoint_interval);
  return request;
}

// Every event the manager has recorded for the watch `request` asks for, up to
// now (a session that has ended: all of them).
inline std::vector<v1::SessionEvent> RecordedEvents(SessionManager& manager, const v1::WatchSessionRequest& request) {
  auto queue = manager.Watch(request);
  EXPECT_TRUE(queue.ok()) << queue.status().ToString();
  std::vector<v1::SessionEvent> events;
  if (!queue.ok()) return events;
  v1::SessionEvent event;
  while ((*queue)->TryPop(&event)) events.push_back(event);
  (*queue)->Cancel();
  return events;
}

// Polls the session until `done` holds and returns it; after `timeout` (generous:
// the test machine is shared) the test fails, naming `what`, with the last state.
inline v1::Session WaitForSession(SessionManager& manager, const std::string& id,
                                  const std::function<bool(const v1::Session&)>& done, const char* what,
                                  std::chrono::seconds timeout = std::chrono::seconds(180)) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  v1::Session session;
  while (std::chrono::steady_clock::now() < deadline) {
    auto got = manager.Get(id);
    if (!got.ok()) {
      ADD_FAILURE() << got.status().ToString();
      return session;
    }
    session = *got;
    if (done(session)) return session;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ADD_FAILURE() << "timed out waiting for " << what << "; session is " << session.DebugString();
  return session;
}

}  // namespace sltune::server::test_sessions
