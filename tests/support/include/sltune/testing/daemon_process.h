// sltuned as a child process of a test, on a unix socket in a test folder.
#pragma once

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "sltune/client/process.h"

namespace sltune::testing {

// build/bin, where sltuned and sltune are built.
std::filesystem::path BinDir();

// One private sltuned on DIR/sltuned.sock with its state in DIR/state, scenes
// allowed from DIR, the ready file DIR/ready.json and a log per start
// (DIR/sltuned-N.log); `extra` flags are appended. The Daemon owns the process:
// it is started by Start (again after a Kill, on the same state) and never
// outlives the object (the destructor kills it with SIGKILL). DIR is the
// caller's (a TempDir) and must outlive the Daemon.
class Daemon {
 public:
  explicit Daemon(const std::filesystem::path& dir, std::vector<std::string> extra = {});
  ~Daemon();
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  std::string socket_address() const { return "unix:" + (dir_ / "sltuned.sock").string(); }
  // The addresses of the ready file of the last Start.
  const std::vector<std::string>& addresses() const { return addresses_; }
  // The log of the last Start.
  std::filesystem::path log() const {
    return dir_ / ("sltuned-" + std::to_string(starts_) + ".log");
  }

  // Starts and waits for its ready file; false, with the reason and the log in
  // `why`, when it exits or is not ready within timeout_s.
  bool Start(std::string* why, double timeout_s = 60);

  // Sends a signal without waiting (Kill waits).
  void Signal(int signal_number);
  // The exit status as Kill gives it; nullopt while it still runs after timeout_s.
  std::optional<int> Wait(double timeout_s);
  // Signals and waits (SIGKILL after timeout_s): the exit status (128 + signal
  // when killed), or -1 when not running.
  int Kill(int signal_number, double timeout_s = 30);

 private:
  std::filesystem::path dir_;
  std::vector<std::string> extra_;
  std::vector<std::string> addresses_;
  std::unique_ptr<client::Subprocess> process_;
  int starts_ = 0;
};

}  // namespace sltune::testing
