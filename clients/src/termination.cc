#include "termination.h"

#include <pthread.h>
#include <signal.h>

#include <atomic>
#include <map>
#include <mutex>
#include <thread>
#include <vector>

#include "sltune/client/cli.h"

namespace sltune::client {
namespace {

std::atomic<bool> termination_underway{false};
pthread_t waiting_thread;  // set before the handlers that use it are installed

struct Registry {
  std::mutex mutex;  // held while cleanups run: a registration cannot go away under them
  std::map<int, std::function<void()>> cleanups;
  int next_id = 0;
};

Registry& TheRegistry() {
  static Registry* registry = new Registry();  // never destroyed: the signal thread may outlive main()
  return *registry;
}

sigset_t TerminationSignals() {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGHUP);
  return set;
}

void WaitForTermination(sigset_t set) {
  int signal_number = 0;
  if (sigwait(&set, &signal_number) != 0) return;
  termination_underway.store(true);
  {
    Registry& registry = TheRegistry();
    std::lock_guard lock(registry.mutex);
    for (auto it = registry.cleanups.rbegin(); it != registry.cleanups.rend(); ++it) it->second();
  }
  // End as the signal would have: default action, delivered to this thread
  // (and to a second signal now, wherever it lands).
  struct sigaction default_action {};
  default_action.sa_handler = SIG_DFL;
  sigaction(signal_number, &default_action, nullptr);
  sigset_t only;
  sigemptyset(&only);
  sigaddset(&only, signal_number);
  pthread_sigmask(SIG_UNBLOCK, &only, nullptr);
  raise(signal_number);
}

// Threads that a library started before main() (OpenBLAS's pool, when it is
// linked) have these signals unblocked: one the kernel hands to them would
// take its default action and end the process without the cleanups. Their
// handler passes it on to the waiting thread. Async-signal-safe: pthread_kill.
void ForwardToWaitingThread(int signal_number) { ::pthread_kill(waiting_thread, signal_number); }

}  // namespace

bool TerminationUnderway() { return termination_underway.load(); }

void InstallTerminationHandler() {
  const sigset_t set = TerminationSignals();
  pthread_sigmask(SIG_BLOCK, &set, nullptr);  // this thread and every one it starts
  std::thread waiter(WaitForTermination, set);
  waiting_thread = waiter.native_handle();
  waiter.detach();
  for (const int signal_number : {SIGINT, SIGTERM, SIGHUP}) {
    struct sigaction previous {};
    sigaction(signal_number, nullptr, &previous);
    if (previous.sa_handler == SIG_IGN) continue;  // ignored when we started (a background job): stays so
    struct sigaction action {};
    action.sa_handler = ForwardToWaitingThread;
    sigfillset(&action.sa_mask);
    action.sa_flags = SA_RESTART;
    sigaction(signal_number, &action, nullptr);
  }
}

TerminationCleanup::TerminationCleanup(std::function<void()> cleanup) {
  Registry& registry = TheRegistry();
  std::lock_guard lock(registry.mutex);
  id_ = registry.next_id++;
  registry.cleanups.emplace(id_, std::move(cleanup));
}

TerminationCleanup::~TerminationCleanup() {
  Registry& registry = TheRegistry();
  std::lock_guard lock(registry.mutex);
  registry.cleanups.erase(id_);
}

}  // namespace sltune::client
