#include "sltune/devices/rig.h"

#include <chrono>
#include <cmath>

namespace sltune::devices {

const char* RigStateName(RigState state) {
  switch (state) {
    case RigState::kAvailable: return "available";
    case RigState::kAcquired: return "acquired";
    case RigState::kCapturing: return "capturing";
  }
  return "unknown";
}

CaptureStats CaptureStats::Since(const CaptureStats& earlier) const {
  CaptureStats delta;
  delta.frames = frames - earlier.frames;
  delta.dropped = dropped - earlier.dropped;
  delta.retried = retried - earlier.retried;
  delta.seconds = seconds - earlier.seconds;
  return delta;
}

RigDescription Rig::Describe() const { return DoDescribe(); }

RigState Rig::state() const {
  std::lock_guard lock(mutex_);
  return state_;
}

std::string Rig::owner() const {
  std::lock_guard lock(mutex_);
  return owner_;
}

core::Status Rig::Acquire(std::string_view owner) {
  if (owner.empty()) return core::InvalidArgument("rig owner must be a non-empty name");
  {
    std::lock_guard lock(mutex_);
    if (state_ != RigState::kAvailable)
      return core::FailedPrecondition("rig is " + std::string(RigStateName(state_)) + " by '" + owner_ +
                                      "'; release it first");
    state_ = RigState::kAcquired;
    owner_ = owner;
    in_hook_ = true;
  }
  core::Status taken = DoAcquire(owner);
  std::lock_guard lock(mutex_);
  in_hook_ = false;
  if (!taken.ok()) {
    state_ = RigState::kAvailable;
    owner_.clear();
  }
  return taken;
}

core::Status Rig::Release(std::string_view owner) {
  {
    std::lock_guard lock(mutex_);
    if (state_ == RigState::kAvailable) return core::FailedPrecondition("rig is not acquired");
    if (owner_ != owner)
      return core::FailedPrecondition("rig is held by '" + owner_ + "', not '" + std::string(owner) + "'");
    if (state_ == RigState::kCapturing) return core::FailedPrecondition("rig is capturing; release after the capture");
    if (in_hook_) return core::FailedPrecondition("rig is being acquired or released by '" + owner_ + "'");
    in_hook_ = true;
  }
  DoRelease(owner);
  std::lock_guard lock(mutex_);
  in_hook_ = false;
  state_ = RigState::kAvailable;
  owner_.clear();
  return core::Status::Ok();
}

core::StatusOr<std::vector<CameraImage>> Rig::Capture(std::string_view owner, const core::PatternSet& patterns) {
  const RigDescription desc = DoDescribe();
  if (patterns.num_columns() != desc.projector_columns)
    return core::InvalidArgument("patterns have " + std::to_string(patterns.num_columns()) +
                                 " columns; this rig's projector has N = " + std::to_string(desc.projector_columns));
  SLTUNE_RETURN_IF_ERROR(core::PatternSet::Check(patterns.num_patterns(), patterns.num_columns()));
  for (int k = 0; k < patterns.num_patterns(); ++k)
    for (int n = 0; n < patterns.num_columns(); ++n) {
      const float v = patterns.at(k, n);
      if (!(v >= 0.0f && v <= 1.0f))
        return core::InvalidArgument("pattern " + std::to_string(k) + " column " + std::to_string(n) + " is " +
                                     core::FormatNumber(v) + "; values must be in [0, 1]");
    }
  {
    std::lock_guard lock(mutex_);
    if (state_ != RigState::kAcquired)
      return core::FailedPrecondition("capture needs an acquired rig; it is " + std::string(RigStateName(state_)));
    if (owner_ != owner)
      return core::FailedPrecondition("rig is held by '" + owner_ + "', not '" + std::string(owner) + "'");
    if (in_hook_) return core::FailedPrecondition("rig is being acquired or released by '" + owner_ + "'");
    state_ = RigState::kCapturing;
  }
  const auto start = std::chrono::steady_clock::now();
  auto images = DoCapture(patterns);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  {
    std::lock_guard lock(mutex_);
    state_ = RigState::kAcquired;
    counted_.seconds += seconds;
    if (images.ok() && static_cast<int>(images->size()) == patterns.num_patterns())
      counted_.frames += static_cast<long long>(images->size());
  }
  if (images.ok() && static_cast<int>(images->size()) != patterns.num_patterns())
    return core::Internal("rig returned " + std::to_string(images->size()) + " images for " +
                          std::to_string(patterns.num_patterns()) + " patterns");
  return images;
}

CaptureStats Rig::capture_stats() const {
  CaptureStats counted;
  {
    std::lock_guard lock(mutex_);
    counted = counted_;
  }
  return DoCaptureStats(counted);
}

}  // namespace sltune::devices
