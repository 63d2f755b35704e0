// Termination signals with cleanups (issue 15): a client that started
// something (a private daemon and its temporary folder) takes it down when it
// is told to stop, instead of leaving it running.
//
// InstallTerminationHandler (sltune/client/cli.h), first in main(), blocks
// SIGINT, SIGTERM and SIGHUP in every thread (threads inherit the mask) and
// starts one thread that waits for them (a handler passes on to it those the
// kernel hands to threads a library started before main()). On one, it runs the registered
// cleanups, newest first, then ends the process as that signal would have
// (its default action, re-raised). Without the handler (tests that run the
// CLI in-process), registrations do nothing.
#pragma once

#include <functional>

namespace sltune::client {

// Registers `cleanup` for the lifetime of this object. `cleanup` must be
// safe to call concurrently with the owner's own teardown (e.g. through
// std::call_once); the object stays registered, so alive, until its
// destructor has run, which waits for a cleanup that is running.
class TerminationCleanup {
 public:
  explicit TerminationCleanup(std::function<void()> cleanup);
  ~TerminationCleanup();
  TerminationCleanup(const TerminationCleanup&) = delete;
  TerminationCleanup& operator=(const TerminationCleanup&) = delete;

 private:
  int id_;
};

// True from the moment a termination signal arrived (its cleanups are
// running or about to): work still in flight should stop quietly instead of
// reporting the failures the cleanups cause (a private daemon going away).
bool TerminationUnderway();

}  // namespace sltune::client
