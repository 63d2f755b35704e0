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
  // End as the signal would have: default action, delivered to this thread.
  struct sigaction default_action {};
  default_action.sa_handler = SIG_DFL;
  sigaction(signal_number, &default_action, nullptr);
  sigset_t only;
  sigemptyset(&only);
  sigaddset(&only, signal_number);
  pthread_sigmask(SIG_UNBLOCK, &only, nullptr);
  raise(signal_number);
}

}  // namespace

bool TerminationUnderway() { return termination_underway.load(); }

void InstallTerminationHandler() {
  const sigset_t set = TerminationSignals();
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
  std::thread(WaitForTermination, set).detach();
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
