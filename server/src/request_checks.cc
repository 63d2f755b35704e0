// The service's checks of each request's fields, before it queues any work
// (request_checks.h).
#include "request_checks.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "event_queue.h"
#include "session_name.h"
#include "sltune/core/pattern_set.h"
#include "sltune/core/penalty.h"
#include "sltune/core/range_check.h"
#include "sltune/core/setup_limits.h"
#include "sltune/devices/hw/rig_check.h"
#include "spec_convert.h"

namespace sltune::server {
namespace {

// Messages are "FIELD: what is allowed, got VALUE" with FIELD the request's
// field path, so a client can point at its own mistake.
core::Status Invalid(const std::string& field, const std::string& what) {
  return core::InvalidArgument(field + ": " + what);
}

core::Status CheckRange(const std::string& field, long long value, long long low, long long high) {
  if (value >= low && value <= high) return core::Status::Ok();
  return Invalid(field, "must be in [" + std::to_string(low) + ", " + std::to_string(high) +
                            "], got " + std::to_string(value));
}

core::Status CheckResultRequest(const std::string& field, const v1::GetResultRequest& request) {
  return Required(field + ".session_id", request.session_id());
}

// Evaluate and Decode: the manager checks the values against the rig and the
// patterns (K, N, frame sizes and formats, decode options, weight layout), so
// the service only checks what needs no such knowledge: that sources are
// given, and ids and texts well formed.
core::Status CheckPatternSource(const std::string& field, const v1::PatternSource& source) {
  switch (source.source_case()) {
    case v1::PatternSource::kPatterns:
      return core::Status::Ok();
    case v1::PatternSource::kSession:
      return CheckResultRequest(field + ".session", source.session());
    case v1::PatternSource::kCode:
      return Required(field + ".code", source.code());
    case v1::PatternSource::SOURCE_NOT_SET:
      break;
  }
  return Invalid(field, "required: one of patterns, session or code");
}

// The decoder rules are spec_convert's CheckDecoderRequest, which the
// manager applies too: the answer does not depend on the layer.
core::Status CheckDecoderSource(const std::string& field, const v1::DecoderSource& source,
                                DecoderUse use) {
  SLTUNE_RETURN_IF_ERROR(CheckDecoderRequest(field, source, use));
  if (source.has_session()) return CheckResultRequest(field + ".session", source.session());
  if (source.source_case() == v1::DecoderSource::kSpec)
    return Required(field + ".spec", source.spec());
  return core::Status::Ok();
}

}  // namespace

// Sizes and id formats are CheckRequestStrings' (request_limits.h), which
// Serve runs first; these checks add what the API's options cannot say.
core::Status Required(const std::string& field, const std::string& value) {
  return value.empty() ? Invalid(field, "required") : core::Status::Ok();
}

core::Status CheckSessionId(const std::string& id) { return Required("session_id", id); }

core::Status CheckEvaluateRequest(const v1::EvaluateRequest& request) {
  SLTUNE_RETURN_IF_ERROR(Required("rig", request.rig()));
  SLTUNE_RETURN_IF_ERROR(CheckPatternSource("patterns", request.patterns()));
  return CheckDecoderSource("decoder", request.decoder(), DecoderUse::kEvaluate);
}

// The board here, on the gRPC thread: a calibration worker flushes
// subnormals to zero, which would read a 5e-324 square as unset.
core::Status CheckCalibrateRequest(const v1::CalibrateRequest& request) {
  SLTUNE_RETURN_IF_ERROR(Required("rig", request.rig()));
  return BoardOfRequest(request.board()).status();
}

core::Status CheckScanRequest(const v1::ScanRequest& request) {
  SLTUNE_RETURN_IF_ERROR(Required("rig", request.rig()));
  SLTUNE_RETURN_IF_ERROR(CheckPatternSource("patterns", request.patterns()));
  if (request.has_decoder())
    SLTUNE_RETURN_IF_ERROR(CheckDecoderSource("decoder", request.decoder(), DecoderUse::kScan));
  return core::Status::Ok();
}

core::Status CheckDecodeRequest(const v1::DecodeRequest& request) {
  SLTUNE_RETURN_IF_ERROR(CheckPatternSource("patterns", request.patterns()));
  SLTUNE_RETURN_IF_ERROR(CheckDecoderSource("decoder", request.decoder(), DecoderUse::kDecode));
  if (request.images_size() == 0) return Invalid("images", "required: one frame per pattern");
  if (request.images_size() > core::kMaxPatterns) {
    return Invalid("images", "at most " + std::to_string(core::kMaxPatterns) +
                                 " frames (one per pattern), got " +
                                 std::to_string(request.images_size()));
  }
  return core::Status::Ok();
}

// A TuningSpec's penalty table, before anything reads it: at most one entry
// per column offset (its strings are CheckRequestStrings').
core::Status CheckPenaltyTableSize(const v1::TuningSpec& spec) {
  constexpr int kMaxTableEntries = 2 * core::kMaxPenaltyTableOffset + 1;
  const v1::PenaltyTable& table = spec.penalty_table();
  if (table.offsets_size() > kMaxTableEntries || table.values_size() > kMaxTableEntries)
    return Invalid("spec.penalty_table",
                   "at most " + std::to_string(kMaxTableEntries) + " entries, got " +
                       std::to_string(std::max(table.offsets_size(), table.values_size())));
  return core::Status::Ok();
}

namespace {

// What a session's creation and its cost estimate share: the rig, the warm
// start's decoder source and the penalty table's size.
core::Status CheckRigSpecAndWarmStart(const std::string& rig, const v1::TuningSpec& spec,
                                      const v1::WarmStart& warm_start) {
  SLTUNE_RETURN_IF_ERROR(Required("rig", rig));
  if (warm_start.has_decoder())
    SLTUNE_RETURN_IF_ERROR(
        CheckDecoderSource("warm_start.decoder", warm_start.decoder(), DecoderUse::kWarmStart));
  return CheckPenaltyTableSize(spec);
}

}  // namespace

// The request's shape only. Its values (checkpoint_interval, the spec, K
// against the rig) are the manager's to check, once: it resolves the spec.
core::Status CheckCreateRequest(const v1::CreateSessionRequest& request) {
  SLTUNE_RETURN_IF_ERROR(CheckSessionName(request.name()));
  return CheckRigSpecAndWarmStart(request.rig(), request.spec(), request.warm_start());
}

core::Status CheckEstimateCostRequest(const v1::EstimateCostRequest& request) {
  return CheckRigSpecAndWarmStart(request.rig(), request.spec(), request.warm_start());
}

core::Status CheckListSessionsRequest(const v1::ListSessionsRequest& request) {
  for (int i = 0; i < request.states_size(); ++i) {
    const int state = request.states(i);
    if (state == v1::SESSION_STATE_UNSPECIFIED || !v1::SessionState_IsValid(state)) {
      return Invalid("states[" + std::to_string(i) + "]",
                     "must be a SessionState in [1, 8] (SESSION_STATE_CREATED .. "
                     "SESSION_STATE_INTERRUPTED), got " +
                         std::to_string(state));
    }
  }
  return core::Status::Ok();
}

core::Status CheckWatchRequest(const v1::WatchSessionRequest& request) {
  SLTUNE_RETURN_IF_ERROR(CheckSessionId(request.session_id()));
  if (request.from_iteration() < -1) {
    return Invalid("from_iteration", "must be -1 (live events only) or an iteration >= 0, got " +
                                         std::to_string(request.from_iteration()));
  }
  if (request.max_queue() != 0) {  // 0: unset, the default
    SLTUNE_RETURN_IF_ERROR(
        CheckRange("max_queue", request.max_queue(), 1, WatcherQueue::kMaxMaxQueue));
  }
  if (request.has_max_iteration_rate_hz()) {
    const double rate = request.max_iteration_rate_hz();
    // Written so that NaN fails too.
    if (rate != 0 && !(rate >= WatcherQueue::kMinMaxIterationRateHz &&
                       rate <= WatcherQueue::kMaxMaxIterationRateHz)) {
      return Invalid(
          "max_iteration_rate_hz",
          "must be 0 (every iteration) or in [" +
              core::FormatNumber(WatcherQueue::kMinMaxIterationRateHz) + ", " +
              core::FormatNumber(WatcherQueue::kMaxMaxIterationRateHz) +
              "] Hz (unset: " + core::FormatNumber(WatcherQueue::kDefaultMaxIterationRateHz) +
              "), got " + core::FormatNumber(rate));
    }
  }
  return core::Status::Ok();
}

// CheckRig: the options' ranges are the check engine's (devices/hw/rig_check.h).
core::Status CheckRigCheckRequest(const v1::CheckRigRequest& request) {
  SLTUNE_RETURN_IF_ERROR(Required("spec", request.spec()));
  if (request.has_noise_frames()) {
    SLTUNE_RETURN_IF_ERROR(CheckRange("noise_frames", request.noise_frames(),
                                      devices::hw::kMinCheckNoiseFrames,
                                      devices::hw::kMaxCheckNoiseFrames));
  }
  if (request.has_stride()) {
    SLTUNE_RETURN_IF_ERROR(CheckRange("stride", request.stride(), devices::hw::kMinCheckStride,
                                      devices::hw::kMaxCheckStride));
  }
  return core::Status::Ok();
}

namespace {

// The frame's kind is one the API names; its other fields are checked by the
// rig (devices::SetupFrame::Check), which knows the projector's size.
core::Status CheckSetupFrameKind(const v1::SetupFrame& frame) {
  if (!v1::SetupFrameKind_IsValid(frame.kind()))
    return core::InvalidArgument("frame.kind: not a SetupFrameKind, got " + std::to_string(frame.kind()));
  return core::Status::Ok();
}

}  // namespace

core::Status CheckShowOnRigRequest(const v1::ShowOnRigRequest& request) {
  SLTUNE_RETURN_IF_ERROR(Required("rig", request.rig()));
  SLTUNE_RETURN_IF_ERROR(CheckSetupFrameKind(request.frame()));
  // Exactly +0 is unset (the default); -0 is a value, and refused.
  if (request.timeout_s() != 0.0 || std::signbit(request.timeout_s()))
    SLTUNE_RETURN_IF_ERROR(core::CheckInRange("timeout_s", request.timeout_s(), core::kShowTimeoutRange));
  return core::Status::Ok();
}

core::Status CheckPreviewRigRequest(const v1::PreviewRigRequest& request) {
  SLTUNE_RETURN_IF_ERROR(Required("rig", request.rig()));
  return CheckSetupFrameKind(request.frame());
}

core::Status CheckRigExposureRequest(const v1::RigExposureRequest& request) {
  SLTUNE_RETURN_IF_ERROR(Required("rig", request.rig()));
  if (request.find() && request.has_exposure_us())
    return core::InvalidArgument("exposure_us: give either find or exposure_us, not both");
  if (request.has_exposure_us())
    SLTUNE_RETURN_IF_ERROR(core::CheckInRange("exposure_us", request.exposure_us(), core::kExposureUsRange));
  if (request.has_max_steps()) {
    if (!request.find()) return core::InvalidArgument("max_steps: only with find");
    SLTUNE_RETURN_IF_ERROR(
        core::CheckInRange("max_steps", static_cast<long long>(request.max_steps()), core::kExposureStepsRange));
  }
  return core::Status::Ok();
}

}  // namespace sltune::server
