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
  {
    std::lock_guard lock(mutex_);
    if (cancelled_) return FinishWhenWritten(grpc::Status::CANCELLED);
  }
  const core::Status status = Guarded("ShowOnRig", [&] {
    return operations_.ShowOnRig(
        request_, [this](const v1::ShowOnRigEvent& event) { Emit(event); },
        [this](double seconds) { return WaitForStop(seconds); });
  });
  bool cancelled = false;
  {
    std::lock_guard lock(mutex_);
    cancelled = cancelled_;
  }
  if (cancelled) return FinishWhenWritten(grpc::Status::CANCELLED);
  if (shutting_down_()) return FinishWhenWritten(kShuttingDown);
  FinishWhenWritten(Logged("ShowOnRig", status));
}

bool ShowReactor::WaitForStop(double seconds) {
  const auto end = std::chrono::steady_clock::now() +
                   std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(seconds));
  std::unique_lock lock(mutex_);
  while (!cancelled_ && !shutting_down_()) {
    const auto now = std::chrono::steady_clock::now();
    if (now >= end) return false;
    stop_.wait_for(lock, std::min<std::chrono::steady_clock::duration>(end - now, kShutdownPoll));
  }
  return true;
}

void ShowReactor::Emit(const v1::ShowOnRigEvent& event) {
  const v1::ShowOnRigEvent* first = nullptr;
  {
    std::lock_guard lock(mutex_);
    if (broken_ || finished_) return;
    pending_.push_back(event);
    if (writing_) return;
    writing_ = true;
    first = &pending_.front();
  }
  StartWrite(first);  // the front stays in pending_ (a deque keeps its address) until OnWriteDone
}

void ShowReactor::OnWriteDone(bool ok) {
  const v1::ShowOnRigEvent* next = nullptr;
  bool finish = false;
  grpc::Status status;
  {
    std::lock_guard lock(mutex_);
    pending_.pop_front();
    if (!ok) {
      broken_ = true;  // the client is gone; OnCancel follows or has run
      pending_.clear();
    }
    if (!pending_.empty()) {
      next = &pending_.front();
    } else {
      writing_ = false;
      if (job_done_ && !finished_) {
        finished_ = true;
        finish = true;
        status = final_status_;
      }
    }
  }
  if (next) StartWrite(next);
  if (finish) Finish(status);
}

void ShowReactor::OnCancel() {
  {
    std::lock_guard lock(mutex_);
    cancelled_ = true;
  }
  stop_.notify_all();
}

void ShowReactor::OnDone() {
  on_done_();
  delete this;
}

void ShowReactor::FinishWhenWritten(const grpc::Status& status) {
  {
    std::lock_guard lock(mutex_);
    job_done_ = true;
    final_status_ = status;
    if (writing_ || finished_) return;  // OnWriteDone finishes after the last write
    finished_ = true;
  }
  Finish(status);
}

}  // namespace sltune::server
