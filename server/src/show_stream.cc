#include "show_stream.h"

#include <algorithm>
#include <chrono>
#include <utility>

#include "tuner_service.h"

namespace sltune::server {

namespace {
// How often a waiting show looks whether the daemon stops (OnCancel wakes it at once).
constexpr auto kShutdownPoll = std::chrono::milliseconds(200);
}  // namespace

ShowReactor::ShowReactor(RigOperations& operations, const v1::ShowOnRigRequest& request,
                         std::function<bool()> shutting_down, std::function<void()> on_done)
    : operations_(operations),
      request_(request),
      shutting_down_(std::move(shutting_down)),
      on_done_(std::move(on_done)) {}

void ShowReactor::Run() {
  if (shutting_down_()) return FinishWhenWritten(kShuttingDown);
  if (cancelled()) return FinishWhenWritten(grpc::Status::CANCELLED);
  const core::Status status = Guarded("ShowOnRig", [&] {
    return operations_.ShowOnRig(
        request_, [this](const v1::ShowOnRigEvent& event) { Emit(event); },
        [this](double seconds) { return WaitForStop(seconds); });
  });
  if (cancelled()) return FinishWhenWritten(grpc::Status::CANCELLED);
  if (shutting_down_()) return FinishWhenWritten(kShuttingDown);
  FinishWhenWritten(Logged("ShowOnRig", status));
}

bool ShowReactor::cancelled() {
  MutexLock lock(stop_mutex_);
  return cancelled_;
}

bool ShowReactor::WaitForStop(double seconds) {
  const auto end = std::chrono::steady_clock::now() +
                   std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(seconds));
  MutexLock lock(stop_mutex_);
  while (!cancelled_ && !shutting_down_()) {
    const auto now = std::chrono::steady_clock::now();
    if (now >= end) return false;
    // Woken by OnCancel at once; the daemon's shutdown is looked at every kShutdownPoll.
    const auto wake = now + std::min<std::chrono::steady_clock::duration>(end - now, kShutdownPoll);
    stop_.WaitUntil(lock, wake, [this]() SLTUNE_REQUIRES(stop_mutex_) { return cancelled_; });
  }
  return true;
}

void ShowReactor::OnCancel() {
  {
    MutexLock lock(stop_mutex_);
    cancelled_ = true;
  }
  stop_.NotifyAll();
}

void ShowReactor::OnDone() {
  on_done_();
  delete this;
}

}  // namespace sltune::server
