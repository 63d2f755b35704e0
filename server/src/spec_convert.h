// Conversions between the API's messages and core's types (internal to the
// server): tuning specs, metrics and decoder weights.
#pragma once

#include <string>

#include "sltune/core/cost.h"
#include "sltune/core/decoder.h"
#include "sltune/core/metrics.h"
#include "sltune/core/penalty.h"
#include "sltune/core/tuning.h"
#include "sltune/v1/tuner.pb.h"

namespace sltune::server {

// TuningSpec (all fields optional) -> core::SessionSpec with defaults filled,
// checked: INVALID_ARGUMENT names the field ("spec.learning_rate") and range.
core::StatusOr<core::SessionSpec> ResolveSpec(const v1::TuningSpec& spec);
// core::SessionSpec -> TuningSpec with every field set.
v1::TuningSpec ToProto(const core::SessionSpec& spec);

// DecoderSource.tune_iterations at most: one limit for the service's checks
// and the manager's.
inline constexpr int kMaxTuneIterations = 100000;

// A spec resolved for a rig: presets (ResolveSpec), then the budget, which
// needs the rig's N (the ground-truth pattern count depends on it), and the
// predicted cost of the result. CreateSession, session loading and
// EstimateCost all resolve through here, so they agree.
struct SpecForRig {
  core::SessionSpec spec;
  v1::CostEstimate cost;
};
// Errors (INVALID_ARGUMENT): ResolveSpec's; a budget below the minimal
// schedule names the binding field (spec.max_captures or spec.max_rig_minutes)
// and states the minimum; a rig whose N or camera no session can use.
core::StatusOr<SpecForRig> ResolveSpecForRig(const v1::TuningSpec& spec, const v1::RigInfo& rig);
// EstimateCost's answer for a rig already looked up (tuner_service.cc): the
// spec resolved as CreateSession resolves it (same errors, and K checked
// against the rig's N), its cost, the resolved spec and the rig.
core::StatusOr<v1::EstimateCostResponse> EstimateCostFor(const v1::EstimateCostRequest& request, const v1::RigInfo& rig);
// A stored session's spec (session.json) with the rig shape recorded at
// creation. Folders written before the shape was recorded (N = 0) resolve
// without rig (no budget, an empty cost) unless they name a budget.
core::StatusOr<SpecForRig> ResolveStoredSpec(const v1::TuningSpec& spec, const std::string& rig, int projector_columns,
                                             int camera_width, int camera_height);
// The budget fields of a TuningSpec (unset = no limit, 15 Hz), with the
// intervals given explicitly marked fixed.
core::CaptureBudget BudgetOf(const v1::TuningSpec& spec);

// Reads a file on the daemon host (for "table:FILE.json" penalties).
core::TextFileReader DaemonFileReader();

v1::Metrics ToProto(const core::CorrespondenceMetrics& metrics);
v1::IterationEvent ToIterationEvent(const core::IterationReport& report);

// A decoder's kind and weights with their block layout.
v1::DecoderWeights ToProto(const core::Decoder& decoder);
// DecoderWeights -> a decoder for `num_patterns` patterns. `field` prefixes
// error messages ("decoder.weights").
core::StatusOr<core::Decoder> FromProto(const v1::DecoderWeights& weights, int num_patterns, const std::string& field);

const char* SessionStateName(v1::SessionState state);

}  // namespace sltune::server
