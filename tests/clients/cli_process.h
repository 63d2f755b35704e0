// Helpers of the end-to-end tests: a temporary directory, sltuned as a child
// process on a socket in it, and the sltune CLI run as a process.
#pragma once

#include <signal.h>
#include <stdlib.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "sltune/client/process.h"

namespace sltune::client::testing {

inline std::filesystem::path BinDir() { return SLTUNE_BIN_DIR; }

inline std::string ReadText(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

// mkdtemp under /tmp (short: a unix socket path has at most 107 bytes).
class TempDir {
 public:
  TempDir() {
    std::string name = "/tmp/sltune-e2e-XXXXXX";
    if (::mkdtemp(name.data())) path_ = name;
  }
  ~TempDir() {
    std::error_code ignored;
    if (!path_.empty() && !std::getenv("SLTUNE_KEEP_TEST_DIR")) std::filesystem::remove_all(path_, ignored);
  }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

struct CliResult {
  int exit_code = -1;
  std::string out, err;
};

// Runs build/bin/sltune with `args` and waits (kills it after timeout_s).
inline CliResult RunSltune(const std::filesystem::path& dir, const std::vector<std::string>& args,
                           double timeout_s = 120) {
  static int counter = 0;
  const std::string tag = std::to_string(::getpid()) + "-" + std::to_string(++counter);
  const auto out = dir / ("cli-" + tag + ".out"), err = dir / ("cli-" + tag + ".err");
  std::vector<std::string> argv = {(BinDir() / "sltune").string()};
  argv.insert(argv.end(), args.begin(), args.end());
  auto child = Subprocess::Spawn(argv, out, err);
  CliResult result;
  const auto status = child->Wait(timeout_s);
  result.exit_code = status ? *status : -1;  // -1: timed out (the destructor kills it)
  child.reset();
  result.out = ReadText(out);
  result.err = ReadText(err);
  return result;
}

// sltuned on DIR/sltuned.sock with state in DIR/state; extra flags appended.
class Daemon {
 public:
  Daemon(const std::filesystem::path& dir, std::vector<std::string> extra = {}) : dir_(dir), extra_(std::move(extra)) {}
  ~Daemon() { Kill(SIGKILL); }

  std::string socket_address() const { return "unix:" + (dir_ / "sltuned.sock").string(); }
  const std::vector<std::string>& addresses() const { return addresses_; }
  std::filesystem::path log() const { return dir_ / ("sltuned-" + std::to_string(starts_) + ".log"); }

  // Starts and waits for its ready file; false (with the log in `why`) when it
  // exits or is not ready in time.
  bool Start(std::string* why, double timeout_s = 60) {
    const auto ready = dir_ / "ready.json";
    std::filesystem::remove(ready);  // a daemon killed with -9 leaves its ready file behind
    ++starts_;
    std::vector<std::string> argv = {(BinDir() / "sltuned").string(), "--listen", (dir_ / "sltuned.sock").string(),
                                     "--state-dir", (dir_ / "state").string(), "--ready-file", ready.string(),
                                     "--log-format", "plain", "--scene-dir", dir_.string()};
    argv.insert(argv.end(), extra_.begin(), extra_.end());
    process_ = Subprocess::Spawn(argv, {}, log());
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (!std::filesystem::exists(ready)) {
      if (!process_->Running() || std::chrono::steady_clock::now() > deadline) {
        *why = "sltuned did not become ready; log:\n" + ReadText(log());
        return false;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    addresses_.clear();
    try {
      const nlohmann::json info = nlohmann::json::parse(ReadText(ready));  // named: the loop must not outlive it
      for (const auto& address : info.at("addresses")) addresses_.push_back(address.get<std::string>());
    } catch (const nlohmann::json::exception& e) {
      *why = std::string("bad ready file: ") + e.what();
      return false;
    }
    return true;
  }

  // Sends a signal without waiting (Kill waits).
  void Signal(int signal_number) {
    if (process_) process_->Signal(signal_number);
  }
  // The exit status as Kill gives it; nullopt while it still runs after timeout_s.
  std::optional<int> Wait(double timeout_s) {
    if (!process_) return -1;
    auto status = process_->Wait(timeout_s);
    if (status) process_.reset();
    return status;
  }

  // The exit status (128 + signal when killed), or -1 when not running.
  int Kill(int signal_number, double timeout_s = 30) {
    if (!process_) return -1;
    process_->Signal(signal_number);
    auto status = process_->Wait(timeout_s);
    if (!status) {
      process_->Signal(SIGKILL);
      status = process_->Wait(-1);
    }
    process_.reset();
    return *status;
  }

 private:
  std::filesystem::path dir_;
  std::vector<std::string> extra_;
  std::vector<std::string> addresses_;
  std::unique_ptr<Subprocess> process_;
  int starts_ = 0;
};

// A quarter-size copy of the board preset (160 x 120 camera, N = 256) for the
// end-to-end tests' sim:PATH rigs: an iteration takes milliseconds and a
// session of hundreds of iterations a few seconds.
inline constexpr const char* kSmallBoard = R"({
  "description": "client test scene: the board preset at a quarter of the size",
  "seed": 1,
  "camera": {
    "width": 160, "height": 120, "fx": 150, "fy": 150, "bits": 8,
    "exposure": 1.0, "gain": 1.0, "gamma": 1.0,
    "full_well": 10000, "shot_noise": true, "read_noise": 4.0
  },
  "projector": {
    "columns": 256, "rows": 192, "fx": 212.5, "fy": 212.5,
    "position": [0.1, 0.0, 0.0], "rotation_deg": [0.0, -5.710593, 0.0],
    "power": 1.0, "bits": 8, "gamma": 2.2, "black_level": 0.01,
    "defocus": 0.6, "focus_distance": 1.0
  },
  "ambient": 0.02,
  "objects": [
    {
      "type": "heightfield", "name": "board",
      "center": [0.0, 0.0, 1.0], "rotation_deg": [4.0, -10.0, 0.0],
      "size": [1.6, 1.2], "amplitude": 0.003, "wavelength": 0.5, "resolution": [64, 48],
      "material": {"albedo": {"type": "random", "low": 0.1, "high": 0.95, "cell": 0.004, "octaves": 2}}
    }
  ]
})";

}  // namespace sltune::client::testing
