// Lending rigs (rig_lender.h).
#include "rig_lender.h"

#include <utility>

#include "shown.h"

namespace sltune::server {

// ---- HeldRig ---------------------------------------------------------------

HeldRig::HeldRig(RigLender* lender, std::string spec, std::string owner, devices::Rig* rig,
                 std::unique_ptr<devices::Rig> own_rig)
    : lender_(lender),
      spec_(std::move(spec)),
      owner_(std::move(owner)),
      rig_(rig),
      own_rig_(std::move(own_rig)) {}

HeldRig::HeldRig(HeldRig&& other) noexcept
    : lender_(std::exchange(other.lender_, nullptr)),
      spec_(std::move(other.spec_)),
      owner_(std::move(other.owner_)),
      rig_(other.rig_),
      own_rig_(std::move(other.own_rig_)),
      acquired_(std::exchange(other.acquired_, false)) {}

core::Status HeldRig::Acquire() {
  core::Status acquired = rig_->Acquire(owner_);
  if (!acquired.ok()) return WithPrefix(acquired, RigPrefix(spec_));
  acquired_ = true;
  return core::Status::Ok();
}

void HeldRig::Return() {
  if (acquired_) (void)rig_->Release(owner_);
  acquired_ = false;
  if (lender_ != nullptr) std::exchange(lender_, nullptr)->LetGo(spec_, owner_);
}

// ---- RigLender -------------------------------------------------------------

std::string HolderInWords(const std::string& holder) {
  // One-off holders are "KIND-N" (RigLender::Hold); anything else is a session.
  static const std::pair<const char*, const char*> kKinds[] = {
      {"evaluate-", "an evaluation"}, {"rig-check-", "a rig check"},   {"rig-show-", "a rig show"},
      {"rig-preview-", "a preview"},  {"rig-exposure-", "an exposure search"}};
  for (const auto& [prefix, words] : kKinds)
    if (holder.rfind(prefix, 0) == 0) return std::string(words) + " (" + holder + ")";
  return "session " + holder;
}

RigLender::RigLender(const DaemonOptions& options, RigFactory factory,
                     std::function<void()> on_let_go)
    : options_(options),
      factory_(std::move(factory)),
      on_let_go_(std::move(on_let_go)),
      pool_(options.rigs, options.exclusive_rigs, options.max_running_virtual) {}

core::StatusOr<CheckedSource> RigLender::CheckAllowed(const std::string& spec) const {
  std::vector<std::string> configured = options_.rigs;
  configured.insert(configured.end(), options_.exclusive_rigs.begin(),
                    options_.exclusive_rigs.end());
  return AdmitRigSpec(spec, configured, options_.scene_dirs);
}

core::StatusOr<std::unique_ptr<devices::Rig>> RigLender::Open(const std::string& spec) {
  auto checked = CheckAllowed(spec);
  if (!checked.ok()) return checked.status();
  if (cancellation_->cancelled())
    return core::FailedPrecondition(RigPrefix(spec) + "not opened: " + kRigCancelReason);
  // Whoever named the spec, the open waits at most rig_open_timeout_s, and
  // not beyond the start of a shutdown.
  devices::RigOpenOptions limits;
  limits.max_wait_s = options_.rig_open_timeout_s;
  limits.max_wait_name = "the daemon's rig_open_timeout_s";
  limits.cancellation = cancellation_;
  limits.checked = std::move(*checked);  // made from what was checked, not reopened by name
  auto rig = factory_(spec, limits);
  if (!rig.ok()) return WithPrefix(rig.status(), RigPrefix(spec));
  return std::move(*rig);
}

core::StatusOr<devices::Rig*> RigLender::OpenExclusive(const std::string& spec) {
  {
    MutexLock lock(mutex_);
    if (devices::Rig* opened = pool_.OpenedRig(spec)) return opened;
  }
  auto opened = Open(spec);
  if (!opened.ok()) return opened.status();
  MutexLock lock(mutex_);
  // Opened by another caller meanwhile (a GetRig): that one is kept.
  if (!pool_.OpenedRig(spec)) pool_.SetOpenedRig(spec, std::move(*opened));
  return pool_.OpenedRig(spec);
}

core::StatusOr<devices::Rig*> RigLender::OpenForHolder(const std::string& spec,
                                                       std::unique_ptr<devices::Rig>* own_rig) {
  if (IsExclusive(spec)) return OpenExclusive(spec);
  auto opened = Open(spec);
  if (!opened.ok()) return opened.status();
  *own_rig = std::move(*opened);
  return own_rig->get();
}

core::StatusOr<HeldRig> RigLender::Hold(const std::string& spec, const std::string& kind) {
  std::string owner = kind + "-" + std::to_string(++holds_);
  const bool exclusive = IsExclusive(spec);
  if (exclusive) {
    MutexLock lock(mutex_);
    if (cancellation_->cancelled()) return core::FailedPrecondition(kRigCancelReason);
    if (!pool_.TryHold(owner, spec)) return core::FailedPrecondition(BusyReasonLocked(spec));
  }
  std::unique_ptr<devices::Rig> own_rig;
  auto rig = OpenForHolder(spec, &own_rig);
  if (!rig.ok()) {
    if (exclusive) LetGo(spec, owner);
    return rig.status();
  }
  return HeldRig(exclusive ? this : nullptr, spec, std::move(owner), *rig, std::move(own_rig));
}

void RigLender::LetGo(const std::string& spec, const std::string& owner) {
  MutexLock lock(mutex_);
  pool_.Release(owner, spec);
  if (on_let_go_) on_let_go_();  // sessions waiting for the rig
}

bool RigLender::IsExclusive(const std::string& spec) const {
  MutexLock lock(mutex_);
  return pool_.IsExclusive(spec);
}

v1::RigInfo RigLender::WithStateLocked(v1::RigInfo info) const {
  const std::string& spec = info.spec();
  info.set_state(v1::RIG_STATE_AVAILABLE);
  if (pool_.IsExclusive(spec)) {
    info.set_is_virtual(false);  // stands in for a physical rig
    info.set_holder(pool_.Holder(spec));
    if (!info.holder().empty()) {
      const devices::Rig* rig = pool_.OpenedRig(spec);
      info.set_state(rig && rig->state() == devices::RigState::kCapturing ? v1::RIG_STATE_CAPTURING
                                                                          : v1::RIG_STATE_ACQUIRED);
    }
  }
  for (const std::string& id : pool_.Queued(spec)) info.add_queued_sessions(id);
  return info;
}

v1::RigInfo RigLender::WithState(v1::RigInfo info) const {
  MutexLock lock(mutex_);
  return WithStateLocked(std::move(info));
}

std::string RigLender::BusyReasonLocked(const std::string& spec) const {
  if (!pool_.IsExclusive(spec)) return "";
  const std::string holder = pool_.Holder(spec);
  if (!holder.empty())
    return "rig " + ShownRigSpec(spec) + " is held by " + HolderInWords(holder);
  const auto queued = pool_.Queued(spec);
  if (!queued.empty())
    return "rig " + ShownRigSpec(spec) + " has " + std::to_string(queued.size()) +
           " session(s) waiting, first " + queued.front();
  return "";
}

void RigLender::Cancel() { cancellation_->Cancel(kRigCancelReason); }

}  // namespace sltune::server
