#include "sltune/devices/rig.h"

#include <chrono>
#include <cmath>

#include "sltune/core/range_check.h"
#include "sltune/core/shown.h"
#include "sltune/devices/setup_frame.h"

namespace sltune::devices {

const char* RigStateName(RigState state) {
  switch (state) {
    case RigState::kAvailable: return "available";
    case RigState::kAcquired: return "acquired";
    case RigState::kCapturing: return "capturing";
  }
  return "unknown";
}

const char* PatternAxisName(PatternAxis axis) {
  switch (axis) {
    case PatternAxis::kColumns: return "columns";
    case PatternAxis::kRows: return "rows";
  }
  return "unknown";
}

namespace {

// What the base class checks of a capture's options and patterns before the
// device is touched; `desc` is the rig's description.
core::Status CheckCaptureRequest(const RigDescription& desc, const core::PatternSet& patterns,
                                 const CaptureOptions& options) {
  const bool rows = options.axis == PatternAxis::kRows;
  if (options.axis != PatternAxis::kColumns && !rows)
    return core::InvalidArgument("capture options: axis " + std::to_string(static_cast<int>(options.axis)) +
                                 " is neither columns nor rows");
  if (rows && !desc.supports_rows)
    return core::FailedPrecondition("rig " + core::Shown(desc.spec, core::kMaxShownRigSpecBytes) +
                                    " cannot project row patterns (capture options: axis = rows; the rig "
                                    "describes supports_rows = false)");
  if (options.pose < -1 || options.pose > desc.scripted_poses - 1)
    return core::InvalidArgument(
        "capture options: pose must be in [-1, " + std::to_string(desc.scripted_poses - 1) + "] (-1 = the scene as " +
        "it stands; rig " + core::Shown(desc.spec, core::kMaxShownRigSpecBytes) + " has " +
        std::to_string(desc.scripted_poses) + " scripted poses), got " + std::to_string(options.pose));
  const int expected = rows ? desc.projector_rows : desc.projector_columns;
  if (patterns.num_columns() != expected)
    return core::InvalidArgument("patterns have " + std::to_string(patterns.num_columns()) + " values; along " +
                                 PatternAxisName(options.axis) + " this rig's projector has " +
                                 (rows ? "projector_rows = " : "N = ") + std::to_string(expected));
  SLTUNE_RETURN_IF_ERROR(core::PatternSet::Check(patterns.num_patterns(), patterns.num_columns()));
  const char* unit = rows ? " row " : " column ";
  for (int k = 0; k < patterns.num_patterns(); ++k)
    for (int n = 0; n < patterns.num_columns(); ++n) {
      const float v = patterns.at(k, n);
      if (!(v >= 0.0f && v <= 1.0f))
        return core::InvalidArgument("pattern " + std::to_string(k) + unit + std::to_string(n) + " is " +
                                     core::FormatNumber(v) + "; values must be in [0, 1]");
    }
  return core::Status::Ok();
}

}  // namespace

CaptureStats CaptureStats::Since(const CaptureStats& earlier) const {
  CaptureStats delta;
  delta.frames = frames - earlier.frames;
  delta.dropped = dropped - earlier.dropped;
  delta.retried = retried - earlier.retried;
  delta.reconnects = reconnects - earlier.reconnects;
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

core::StatusOr<std::vector<CameraImage>> Rig::Capture(std::string_view owner, const core::PatternSet& patterns,
                                                      const CaptureOptions& options) {
  SLTUNE_RETURN_IF_ERROR(DoCheckCaptureOptions(options));
  SLTUNE_RETURN_IF_ERROR(CheckCaptureRequest(DoDescribe(), patterns, options));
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
  auto images = DoCapture(patterns, options);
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

// ---- set-up operations ------------------------------------------------------

namespace {

core::Status CannotSetUp(const RigDescription& desc, const char* what, const char* flag) {
  return core::FailedPrecondition("rig " + core::Shown(desc.spec, core::kMaxShownRigSpecBytes) + " cannot " + what +
                                  " (the rig describes " + flag + " = false)");
}

}  // namespace

core::Status Rig::Enter(std::string_view owner, const char* what) {
  std::lock_guard lock(mutex_);
  if (state_ != RigState::kAcquired)
    return core::FailedPrecondition(std::string(what) + " needs an acquired rig; it is " + RigStateName(state_));
  if (owner_ != owner)
    return core::FailedPrecondition("rig is held by '" + owner_ + "', not '" + std::string(owner) + "'");
  if (in_hook_) return core::FailedPrecondition("rig is being acquired or released by '" + owner_ + "'");
  state_ = RigState::kCapturing;
  return core::Status::Ok();
}

void Rig::Leave() {
  std::lock_guard lock(mutex_);
  state_ = RigState::kAcquired;
}

core::Status Rig::Show(std::string_view owner, const SetupFrame& frame) {
  SLTUNE_RETURN_IF_ERROR(DoCheckSetup(/*exposure=*/false));
  const RigDescription desc = DoDescribe();
  if (!desc.supports_setup_frames) return CannotSetUp(desc, "show set-up frames", "supports_setup_frames");
  SLTUNE_RETURN_IF_ERROR(frame.Check(desc.projector_columns, desc.projector_rows));
  SLTUNE_RETURN_IF_ERROR(Enter(owner, "showing a frame"));
  core::Status shown = DoShow(frame);
  Leave();
  return shown;
}

core::StatusOr<CameraImage> Rig::Grab(std::string_view owner) {
  SLTUNE_RETURN_IF_ERROR(DoCheckSetup(/*exposure=*/false));
  const RigDescription desc = DoDescribe();
  if (!desc.supports_setup_frames) return CannotSetUp(desc, "grab a preview frame", "supports_setup_frames");
  SLTUNE_RETURN_IF_ERROR(Enter(owner, "grabbing a frame"));
  auto image = DoGrab();
  Leave();
  return image;
}

core::StatusOr<ExposureSetting> Rig::Exposure(std::string_view owner) {
  SLTUNE_RETURN_IF_ERROR(DoCheckSetup(/*exposure=*/true));
  const RigDescription desc = DoDescribe();
  if (!desc.supports_exposure) return CannotSetUp(desc, "report its camera's exposure", "supports_exposure");
  SLTUNE_RETURN_IF_ERROR(Enter(owner, "reading the exposure"));
  auto setting = DoExposure();
  Leave();
  return setting;
}

core::Status Rig::SetExposure(std::string_view owner, double exposure_us) {
  SLTUNE_RETURN_IF_ERROR(DoCheckSetup(/*exposure=*/true));
  const RigDescription desc = DoDescribe();
  if (!desc.supports_exposure) return CannotSetUp(desc, "set its camera's exposure", "supports_exposure");
  SLTUNE_RETURN_IF_ERROR(core::CheckInRange("exposure_us", exposure_us, core::kExposureUsRange));
  SLTUNE_RETURN_IF_ERROR(Enter(owner, "setting the exposure"));
  core::Status set = [&]() -> core::Status {
    auto now = DoExposure();
    if (!now.ok()) return now.status();
    if (!(exposure_us >= now->min_us && exposure_us <= now->max_us))
      return core::InvalidArgument("exposure_us must be in [" + core::FormatNumber(now->min_us) + ", " +
                                   core::FormatNumber(now->max_us) + "] microseconds (the camera's range), got " +
                                   core::FormatNumber(exposure_us));
    return DoSetExposure(exposure_us);
  }();
  Leave();
  return set;
}

// Never reached for a rig whose description does not allow them.
core::Status Rig::DoShow(const SetupFrame& /*frame*/) {
  return core::FailedPrecondition("rig " + core::Shown(DoDescribe().spec, core::kMaxShownRigSpecBytes) +
                                  " shows no set-up frames");
}
core::StatusOr<CameraImage> Rig::DoGrab() {
  return core::FailedPrecondition("rig " + core::Shown(DoDescribe().spec, core::kMaxShownRigSpecBytes) +
                                  " grabs no preview frames");
}
core::StatusOr<ExposureSetting> Rig::DoExposure() {
  return core::FailedPrecondition("rig " + core::Shown(DoDescribe().spec, core::kMaxShownRigSpecBytes) +
                                  " does not report its exposure");
}
core::Status Rig::DoSetExposure(double /*exposure_us*/) {
  return core::FailedPrecondition("rig " + core::Shown(DoDescribe().spec, core::kMaxShownRigSpecBytes) +
                                  " cannot set its exposure");
}

}  // namespace sltune::devices
