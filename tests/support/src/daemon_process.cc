#include "sltune/testing/daemon_process.h"

#include <signal.h>

#include <chrono>
#include <nlohmann/json.hpp>
#include <thread>

#include "sltune/testing/files.h"

namespace sltune::testing {

std::filesystem::path BinDir() { return SLTUNE_BIN_DIR; }

Daemon::Daemon(const std::filesystem::path& dir, std::vector<std::string> extra)
    : dir_(dir), extra_(std::move(extra)) {}

Daemon::~Daemon() { Kill(SIGKILL); }

bool Daemon::Start(std::string* why, double timeout_s) {
  const auto ready = dir_ / "ready.json";
  std::filesystem::remove(ready);  // a daemon killed with -9 leaves its ready file behind
  ++starts_;
  std::vector<std::string> argv = {(BinDir() / "sltuned").string(),
                                   "--listen",
                                   (dir_ / "sltuned.sock").string(),
                                   "--state-dir",
                                   (dir_ / "state").string(),
                                   "--ready-file",
                                   ready.string(),
                                   "--log-format",
                                   "plain",
                                   "--scene-dir",
                                   dir_.string()};
  argv.insert(argv.end(), extra_.begin(), extra_.end());
  process_ = client::Subprocess::Spawn(argv, {}, log());
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (!std::filesystem::exists(ready)) {
    if (!process_->Running()) {
      *why = "sltuned exited before it was ready; log:\n" + ReadText(log());
      return false;
    }
    if (std::chrono::steady_clock::now() > deadline) {
      *why = "sltuned was not ready after " + std::to_string(timeout_s) + " s; log:\n" +
             ReadText(log());
      return false;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  addresses_.clear();
  try {
    const nlohmann::json info =
        nlohmann::json::parse(ReadText(ready));  // named: the loop must not outlive it
    for (const auto& address : info.at("addresses"))
      addresses_.push_back(address.get<std::string>());
  } catch (const nlohmann::json::exception& e) {
    *why = std::string("bad ready file: ") + e.what();
    return false;
  }
  return true;
}

void Daemon::Signal(int signal_number) {
  if (process_) process_->Signal(signal_number);
}

std::optional<int> Daemon::Wait(double timeout_s) {
  if (!process_) return -1;
  auto status = process_->Wait(timeout_s);
  if (status) process_.reset();
  return status;
}

int Daemon::Kill(int signal_number, double timeout_s) {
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

}  // namespace sltune::testing
