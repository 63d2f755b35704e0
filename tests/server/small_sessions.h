// A quarter-size board scene, a tiny tuning spec and a session poller for
// the session manager's tests (test-only).
#pragma once

#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "sltune/devices/sim/virtual_rig.h"
#include "sltune/server/session_manager.h"
#include "sltune/v1/tuner.pb.h"

namespace sltune::server::test_sessions {

// The board preset at a quarter of its size (160 x 120 camera, N = 256).
inline nlohmann::json QuarterBoardScene() {
  auto text = devices::sim::PresetText("board");
  auto scene = nlohmann::json::parse(text.ok() ? *text : std::string("{}"));
  scene["camera"]["width"] = 160;
  scene["camera"]["height"] = 120;
  scene["camera"]["fx"] = 150;
  scene["camera"]["fy"] = 150;
  scene["projector"]["columns"] = 256;
  scene["projector"]["rows"] = 192;
  scene["projector"]["fx"] = 212.5;
  scene["projector"]["fy"] = 212.5;
  return scene;
}

// Where the server tests write their scene files (the temporary folder): the
// daemons they start let clients name scenes there (DaemonOptions::scene_dirs).
inline std::vector<std::filesystem::path> TestSceneDirs() { return {std::filesystem::temp_directory_path()}; }

// The board preset at a quarter of its size, as a scene file ("sim:PATH"),
// removed when the test program ends.
struct SmallBoardFile {
  std::filesystem::path path = std::filesystem::temp_directory_path() /
                               ("sltune-small-board-" + std::to_string(::getpid()) + ".json");
  ~SmallBoardFile() {
    std::error_code ignored;
    std::filesystem::remove(path, ignored);
  }
};

inline std::string SmallBoardSpec() {
  static const SmallBoardFile file;
  static const std::string spec = [] {
    const std::filesystem::path& path = file.path;
    const nlohmann::json scene = QuarterBoardScene();
    std::ofstream(path) << scene.dump(2);
    return "sim:" + path.string();
  }();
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
