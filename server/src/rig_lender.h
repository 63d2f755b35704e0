// Lending rigs: the pool of rigs the daemon knows, holding one for a one-off
// operation (Evaluate, CheckRig, Calibrate, Scan) or for a session the pool
// granted it, opening it within the daemon's rig_open_timeout_s, and ending
// every rig wait at shutdown (devices::Cancellation).
//
// Locking. The pool (rig_pool.h) is also the sessions' queue: the session
// manager queues, grants and releases sessions in it, so the lender's mutex
// (mutex()) guards both the pool and every session's state in the manager,
// which locks it as its own (SessionManagerImpl::mutex()): a grant and a
// session's state change stay one step, and clang's thread-safety analysis
// (thread_annotations.h) sees one capability. Opening a rig happens outside it.
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <string>

#include "rig_access.h"
#include "rig_pool.h"
#include "sltune/core/status.h"
#include "sltune/devices/cancellation.h"
#include "sltune/devices/rig.h"
#include "sltune/server/session_manager.h"
#include "sltune/v1/tuner.pb.h"
#include "thread_annotations.h"

namespace sltune::server {

// Why rig waits end at shutdown (devices::Cancellation), and why no hold starts then.
inline constexpr const char* kRigCancelReason = "the daemon is shutting down";

class RigLender;

// How a message names a holder: "a rig show (rig-show-3)", "session s-...".
std::string HolderInWords(const std::string& holder);

// A rig lent for one operation, for its owner ("evaluate-3"): the pool's
// exclusive rig, held (nobody else gets it until it is returned), or a fresh
// virtual rig of its own. Returned (released when acquired, and let go) when
// it goes out of scope, on every path.
class HeldRig {
 public:
  HeldRig(HeldRig&& other) noexcept;
  HeldRig& operator=(HeldRig&&) = delete;
  HeldRig(const HeldRig&) = delete;
  HeldRig& operator=(const HeldRig&) = delete;
  ~HeldRig() { Return(); }

  devices::Rig& rig() const { return *rig_; }
  const std::string& spec() const { return spec_; }
  const std::string& owner() const { return owner_; }

  // Acquires the rig for the owner (devices::Rig::Acquire); the error names
  // the rig. Return() releases it.
  core::Status Acquire();
  // Releases the rig when acquired and lets go of it, so that sessions
  // waiting for it may start. Idempotent.
  void Return();

 private:
  friend class RigLender;
  HeldRig(RigLender* lender, std::string spec, std::string owner, devices::Rig* rig,
          std::unique_ptr<devices::Rig> own_rig);

  RigLender* lender_;  // null once returned or moved from
  std::string spec_, owner_;
  devices::Rig* rig_;
  std::unique_ptr<devices::Rig> own_rig_;  // a virtual rig of this hold's own, else null
  bool acquired_ = false;
};

class RigLender {
 public:
  // `on_let_go` runs with mutex() held each time a one-off holder lets go of
  // an exclusive rig (the manager schedules the sessions waiting for it).
  RigLender(const DaemonOptions& options, RigFactory factory, std::function<void()> on_let_go);

  // Guards the pool, and the session manager's state (the file comment).
  Mutex& mutex() const SLTUNE_RETURN_CAPABILITY(mutex_) { return mutex_; }
  // The pool; only with the mutex held.
  RigPool& pool() SLTUNE_REQUIRES(mutex_) { return pool_; }
  const RigPool& pool() const SLTUNE_REQUIRES(mutex_) { return pool_; }
  // Whether `spec` names an exclusive rig (RigPool::IsExclusive). Takes the mutex.
  bool IsExclusive(const std::string& spec) const SLTUNE_EXCLUDES(mutex_);

  // Every rig spec a client names passes here before it is opened or
  // described (rig_access.h); a client's scene file or replay folder comes
  // back as it was checked, for the rig or the description to be made from.
  core::StatusOr<CheckedSource> CheckAllowed(const std::string& spec) const;
  // A new rig object for `spec`, checked, its open bounded by the daemon's
  // rig_open_timeout_s and ended by Cancel(). Without the mutex.
  core::StatusOr<std::unique_ptr<devices::Rig>> Open(const std::string& spec)
      SLTUNE_EXCLUDES(mutex_);
  // The exclusive rig's one object, opened now (Open) when nobody has yet.
  // Without the mutex.
  core::StatusOr<devices::Rig*> OpenExclusive(const std::string& spec) SLTUNE_EXCLUDES(mutex_);
  // The rig for a holder of `spec` (a session the pool granted it, or a
  // one-off hold): the pool's exclusive one (OpenExclusive), or a fresh
  // virtual rig, owned by *own_rig. Without the mutex.
  core::StatusOr<devices::Rig*> OpenForHolder(const std::string& spec,
                                              std::unique_ptr<devices::Rig>* own_rig)
      SLTUNE_EXCLUDES(mutex_);

  // A rig for a one-off operation of `kind` ("evaluate", "rig-check",
  // "calibrate", "scan"; the owner is "KIND-N"): an exclusive rig is held
  // without queueing, FAILED_PRECONDITION naming its holder when it is busy;
  // any other rig is opened for the operation alone. Not acquired yet
  // (HeldRig::Acquire). Without the mutex.
  core::StatusOr<HeldRig> Hold(const std::string& spec, const std::string& kind)
      SLTUNE_EXCLUDES(mutex_);

  // `info` with the rig's state, holder and queue as they are now (an
  // exclusive virtual rig stands in for a physical one).
  v1::RigInfo WithStateLocked(v1::RigInfo info) const SLTUNE_REQUIRES(mutex_);
  v1::RigInfo WithState(v1::RigInfo info) const SLTUNE_EXCLUDES(mutex_);
  // Why `spec` cannot be taken now ("rig X is held by session s-..."), "" when it can.
  std::string BusyReasonLocked(const std::string& spec) const SLTUNE_REQUIRES(mutex_);

  // Shutdown: every rig wait in progress or to come ends (opens, remote
  // leases and captures), and no hold starts. Idempotent.
  void Cancel();
  bool cancelled() const { return cancellation_->cancelled(); }

 private:
  friend class HeldRig;
  void LetGo(const std::string& spec, const std::string& owner) SLTUNE_EXCLUDES(mutex_);

  const DaemonOptions& options_;  // the manager's, which outlives the lender
  const RigFactory factory_;
  mutable Mutex mutex_;
  const std::function<void()> on_let_go_;
  // Every rig opened gets it (Open); Cancel cancels it.
  const std::shared_ptr<devices::Cancellation> cancellation_ =
      std::make_shared<devices::Cancellation>();
  RigPool pool_ SLTUNE_GUARDED_BY(mutex_);
  std::atomic<long long> holds_{0};  // numbers the one-off owners
};

}  // namespace sltune::server
