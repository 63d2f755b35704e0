// TuningSpec <-> core::SessionSpec and the other message conversions.
//
// ResolveSpec copies the fields and leaves every range to core's checks
// (SessionSpec::Check, CaptureBudget::Check), whose messages name the API's
// field ("spec.lr_decay_every") from its row in sltune/core/tuning_fields.h.
#include "spec_convert.h"

#include <bit>
#include <cmath>
#include <cstdint>
#include <string_view>
#include <type_traits>

#include <google/protobuf/descriptor.h>

#include "shown.h"
#include "sltune/core/cost.h"
#include "sltune/core/jacobian.h"
#include "sltune/core/pattern_set.h"
#include "sltune/core/presets.h"
#include "sltune/core/range_check.h"
#include "sltune/server/session_manager.h"

namespace sltune::server {
namespace {

std::string Field(const char* name) { return std::string("spec.") + name; }

}  // namespace

namespace {

// spec.penalty and spec.penalty_table. The daemon never opens a file that a
// client names: a table comes by value (docs/daemon.md, "What a client may name").
core::Status ResolvePenalty(const v1::TuningSpec& in, core::SessionSpec* spec) {
  if (in.has_penalty_table()) {
    if (in.penalty() != "table")
      return core::InvalidArgument(Field("penalty_table") + " is given, so " + Field("penalty") +
                                   " must be \"table\", got " + Shown(in.penalty()));
    const v1::PenaltyTable& table = in.penalty_table();
    if (table.offsets_size() != table.values_size())
      return core::InvalidArgument(Field("penalty_table") + ": offsets and values must have the same length, got " +
                                   std::to_string(table.offsets_size()) + " and " + std::to_string(table.values_size()));
    core::PenaltyTableValues values;
    values.offsets.assign(table.offsets().begin(), table.offsets().end());
    values.values.assign(table.values().begin(), table.values().end());
    if (table.has_default_()) values.default_value = table.default_();
    // Penalty::Table bounds every entry (offsets in [-8192, 8192], distinct: at most 16385 of them).
    if (auto penalty = core::Penalty::Table(values.offsets, values.values, values.default_value); !penalty.ok())
      return core::InvalidArgument(Field("penalty_table") + ": " + penalty.status().message());
    spec->penalty = "table";
    spec->penalty_table = std::move(values);
    return core::Status::Ok();
  }
  if (!in.has_penalty()) return core::Status::Ok();
  if (in.penalty() == "table")
    return core::InvalidArgument(Field("penalty") + " \"table\" needs " + Field("penalty_table") +
                                 " (the table by value)");
  if (in.penalty().rfind("table:", 0) == 0)
    return core::InvalidArgument(Field("penalty") +
                                 ": the daemon never opens a file that a client names; send the table by value in " +
                                 Field("penalty_table") + " with penalty \"table\" (`sltune start --penalty "
                                 "table:FILE.json` reads FILE on your side and does this)");
  auto penalty = core::ParsePenalty(in.penalty());  // no reader: no file is ever read
  if (!penalty.ok())
    return core::InvalidArgument(Field("penalty") + " must be one of tol:E, l1, l2, huber[:D], cauchy[:C], tukey[:C] "
                                 "or table (with penalty_table), got " + Shown(in.penalty()));
  spec->penalty = in.penalty();
  return core::Status::Ok();
}

// spec.decoder and spec.optimizer: text and enum values, parsed here; a
// number is checked only by core (SessionSpec::Check).
core::Status ResolveDecoderAndOptimizer(const v1::TuningSpec& in, core::SessionSpec* spec) {
  if (in.has_decoder()) {
    auto decoder = core::DecoderSpec::Parse(in.decoder());
    if (!decoder.ok())
      return core::InvalidArgument(Field("decoder") + ": " + decoder.status().message());
    spec->decoder = *decoder;
  }
  if (!in.has_optimizer()) return core::Status::Ok();
  switch (in.optimizer()) {
    case v1::OPTIMIZER_KIND_UNSPECIFIED:
    case v1::OPTIMIZER_KIND_RMSPROP:
      spec->optimizer.kind = core::OptimizerOptions::Kind::kRmsprop;
      break;
    case v1::OPTIMIZER_KIND_ADAM:
      spec->optimizer.kind = core::OptimizerOptions::Kind::kAdam;
      break;
    default:
      return core::InvalidArgument(
          Field("optimizer") +
          " must be OPTIMIZER_KIND_RMSPROP (1) or OPTIMIZER_KIND_ADAM (2), got " +
          std::to_string(static_cast<int>(in.optimizer())));
  }
  return core::Status::Ok();
}

using google::protobuf::FieldDescriptor;

// The protobuf type that holds a SessionSpec member of type T.
template <typename T>
constexpr FieldDescriptor::CppType WireTypeOf() {
  if constexpr (std::is_same_v<T, bool>) return FieldDescriptor::CPPTYPE_BOOL;
  else if constexpr (std::is_same_v<T, double>) return FieldDescriptor::CPPTYPE_DOUBLE;
  else if constexpr (std::is_same_v<T, std::uint64_t>) return FieldDescriptor::CPPTYPE_UINT64;
  else if constexpr (std::is_same_v<T, std::int64_t>) return FieldDescriptor::CPPTYPE_INT64;
  else {
    static_assert(std::is_same_v<T, int>, "a SessionSpec field is an int, int64, uint64, double or bool");
    return FieldDescriptor::CPPTYPE_INT32;
  }
}

// The TuningSpec field of a SessionSpec member of type T, by the row's name:
// INTERNAL when the proto has no such field or holds another type (a
// mistake in VisitPlainTuningFields, which spec_convert_test catches).
template <typename T>
core::StatusOr<const FieldDescriptor*> WireFieldOf(std::string_view name) {
  const FieldDescriptor* field = v1::TuningSpec::descriptor()->FindFieldByName(std::string(name));
  if (field == nullptr)
    return core::Internal("SessionSpec field " + std::string(name) + " is not in TuningSpec");
  if (field->cpp_type() != WireTypeOf<T>() || field->is_repeated())
    return core::Internal("TuningSpec." + std::string(name) + " is a " + field->cpp_type_name() +
                          ", not SessionSpec's type");
  return field;
}

template <typename T>
T ReadWireField(const v1::TuningSpec& in, const FieldDescriptor& field) {
  const auto* reflection = in.GetReflection();
  if constexpr (std::is_same_v<T, bool>) return reflection->GetBool(in, &field);
  else if constexpr (std::is_same_v<T, double>) return reflection->GetDouble(in, &field);
  else if constexpr (std::is_same_v<T, std::uint64_t>) return reflection->GetUInt64(in, &field);
  else if constexpr (std::is_same_v<T, std::int64_t>) return reflection->GetInt64(in, &field);
  else return reflection->GetInt32(in, &field);
}

template <typename T>
void WriteWireField(const FieldDescriptor& field, T value, v1::TuningSpec* out) {
  const auto* reflection = out->GetReflection();
  if constexpr (std::is_same_v<T, bool>) reflection->SetBool(out, &field, value);
  else if constexpr (std::is_same_v<T, double>) reflection->SetDouble(out, &field, value);
  else if constexpr (std::is_same_v<T, std::uint64_t>) reflection->SetUInt64(out, &field, value);
  else if constexpr (std::is_same_v<T, std::int64_t>) reflection->SetInt64(out, &field, value);
  else reflection->SetInt32(out, &field, value);
}

// The number and bool fields given, copied as they are (core checks them),
// by core::VisitPlainTuningFields' one line per field.
core::Status CopyNumbers(const v1::TuningSpec& in, core::SessionSpec* spec) {
  core::Status first = core::Status::Ok();
  core::VisitPlainTuningFields(*spec, [&](std::string_view name, auto& value) {
    using T = std::decay_t<decltype(value)>;
    auto field = WireFieldOf<T>(name);
    if (!field.ok()) first = field.status();
    if (!first.ok()) return;
    if (in.GetReflection()->HasField(in, *field))
      value = ReadWireField<T>(in, **field);
  });
  return first;
}

}  // namespace

// The preset, then every field given (explicit fields win over it), then
// core's checks, whose messages already name the API's fields
// (tuning_fields.h): nothing to map.
core::StatusOr<core::SessionSpec> ResolveSpec(const v1::TuningSpec& in) {
  core::SessionSpec spec;  // its defaults are the paper's, as documented in the proto
  if (in.has_preset()) {
    auto preset = core::FindSessionPreset(in.preset());
    if (!preset.ok())
      return core::InvalidArgument(Field("preset") + " must be one of " + core::SessionPresetNames() + ", got " +
                                   Shown(in.preset()));
    preset->ApplyTo(&spec);
  }
  SLTUNE_RETURN_IF_ERROR(ResolvePenalty(in, &spec));
  SLTUNE_RETURN_IF_ERROR(ResolveDecoderAndOptimizer(in, &spec));
  SLTUNE_RETURN_IF_ERROR(CopyNumbers(in, &spec));
  // The budget's fields; the budget itself needs the rig's N (FitSpecToRig).
  SLTUNE_RETURN_IF_ERROR(BudgetOf(in).Check());
  SLTUNE_RETURN_IF_ERROR(spec.Check());
  return spec;
}

core::CaptureBudget BudgetOf(const v1::TuningSpec& in) {
  core::CaptureBudget budget;
  if (in.has_max_captures()) budget.max_captures = in.max_captures();
  if (in.has_max_rig_minutes()) budget.max_rig_minutes = in.max_rig_minutes();
  if (in.has_capture_rate_hz()) budget.capture_rate_hz = in.capture_rate_hz();
  budget.fixed_jacobian_interval = in.has_jacobian_interval();
  budget.fixed_ground_truth_interval = in.has_ground_truth_interval();
  return budget;
}

core::Status RigArgumentError(const core::Status& lookup) {
  if (lookup.ok() || lookup.code() == core::StatusCode::kFailedPrecondition ||
      lookup.code() == core::StatusCode::kNotFound)
    return lookup;
  return core::Status(core::StatusCode::kInvalidArgument, lookup.message());
}

core::StatusOr<SpecForRig> FitSpecToRig(const core::SessionSpec& spec, const core::CaptureBudget& budget,
                                        const v1::RigInfo& rig) {
  if (core::Status s = core::PatternSet::Check(spec.num_patterns, rig.projector_columns()); !s.ok())
    return core::InvalidArgument(Field("num_patterns") + " with " + RigPrefix(rig.spec()) + s.message());
  auto fit = core::FitToBudget(spec, rig.projector_columns(), budget);
  if (!fit.ok()) {
    if (!budget.active()) return core::InvalidArgument("spec with " + RigPrefix(rig.spec()) + fit.status().message());
    // Name the limit that binds.
    const bool by_captures = budget.max_captures > 0 && budget.max_captures == budget.limit();
    return core::InvalidArgument(Field(by_captures ? "max_captures" : "max_rig_minutes") + " with " + RigPrefix(rig.spec()) +
                                 fit.status().message());
  }
  // Captures need only N; without a usable camera size (a stored folder's) there is no compute estimate.
  auto compute = core::EstimateComputeSeconds(fit->spec, rig.projector_columns(), rig.camera_width(), rig.camera_height());
  SpecForRig out;
  out.spec = fit->spec;
  const core::CaptureCount& c = fit->captures;
  v1::CostEstimate& cost = out.cost;
  cost.set_captures(c.total());
  cost.set_training_captures(c.training);
  cost.set_jacobian_captures(c.jacobian);
  cost.set_ground_truth_captures(c.ground_truth);
  cost.set_jacobian_acquisitions(c.jacobian_acquisitions);
  cost.set_ground_truth_acquisitions(c.ground_truth_acquisitions);
  cost.set_iterations(c.iterations);
  cost.set_capture_rate_hz(budget.capture_rate_hz);
  cost.set_rig_s(static_cast<double>(c.total()) / budget.capture_rate_hz);
  cost.set_compute_s(compute.ok() ? *compute : 0.0);
  cost.set_compute_basis(compute.ok() ? core::ComputeEstimateBasis() : "no estimate: " + compute.status().message());
  cost.set_budget_captures(fit->limit);
  cost.set_budget_note(fit->note);
  cost.set_captures_note(core::CaptureCountNote(fit->spec));
  return out;
}

v1::EstimateCostResponse EstimateCostResponseFor(const SpecForRig& fitted, const v1::RigInfo& rig) {
  v1::EstimateCostResponse out;
  *out.mutable_cost() = fitted.cost;
  *out.mutable_resolved_spec() = ToProto(fitted.spec);
  *out.mutable_rig() = rig;
  return out;
}

core::StatusOr<SpecForRig> ResolveStoredSpec(const v1::TuningSpec& in, const std::string& rig, int projector_columns,
                                             int camera_width, int camera_height) {
  auto spec = ResolveSpec(in);
  if (!spec.ok()) return spec.status();
  if (projector_columns <= 0 && !BudgetOf(in).active()) {
    SpecForRig out;
    out.spec = *spec;
    return out;
  }
  v1::RigInfo info;
  info.set_spec(rig);
  info.set_projector_columns(projector_columns);
  info.set_camera_width(camera_width);
  info.set_camera_height(camera_height);
  return FitSpecToRig(*spec, BudgetOf(in), info);
}

v1::TuningSpec ToProto(const core::SessionSpec& spec) {
  v1::TuningSpec out;
  out.set_penalty(spec.penalty);
  if (spec.penalty_table) {
    v1::PenaltyTable& table = *out.mutable_penalty_table();
    table.mutable_offsets()->Assign(spec.penalty_table->offsets.begin(), spec.penalty_table->offsets.end());
    table.mutable_values()->Assign(spec.penalty_table->values.begin(), spec.penalty_table->values.end());
    table.set_default_(spec.penalty_table->default_value);
  }
  out.set_decoder(spec.decoder.ToString());
  out.set_optimizer(spec.optimizer.kind == core::OptimizerOptions::Kind::kAdam ? v1::OPTIMIZER_KIND_ADAM
                                                                                : v1::OPTIMIZER_KIND_RMSPROP);
  core::VisitPlainTuningFields(spec, [&](std::string_view name, const auto& value) {
    // ResolveSpec refused the spec of a field without its wire field.
    using T = std::decay_t<decltype(value)>;
    if (auto field = WireFieldOf<T>(name); field.ok()) WriteWireField(**field, value, &out);
  });
  return out;
}

v1::Metrics ToProto(const core::CorrespondenceMetrics& m) {
  v1::Metrics out;
  out.set_valid_pixels(m.valid_pixels);
  out.set_decided_pixels(m.decided_pixels);
  out.set_exact(m.exact);
  out.set_within1(m.within1);
  out.set_within2(m.within2);
  out.set_mean_abs_error(m.mean_abs_error);
  out.set_rms_error(m.rms_error);
  out.set_undecided(m.undecided_fraction);
  return out;
}

v1::IterationEvent ToIterationEvent(const core::IterationReport& r) {
  v1::IterationEvent out;
  out.set_iteration(r.iteration);
  out.set_loss(r.loss);
  out.set_learning_rate(r.learning_rate);
  out.set_tau(r.tau);
  out.set_shift(r.shift);
  out.mutable_times()->set_capture_s(r.times.capture);
  out.mutable_times()->set_jacobian_s(r.times.jacobian);
  out.mutable_times()->set_ground_truth_s(r.times.ground_truth);
  out.mutable_times()->set_compute_s(r.times.compute);
  out.set_captures(r.captures);
  out.set_rollbacks(r.rollbacks);
  return out;
}

v1::DecoderWeights ToProto(const core::Decoder& decoder) {
  v1::DecoderWeights out;
  out.set_kind(decoder.spec().ToString());
  out.set_num_patterns(decoder.num_patterns());
  out.set_neighborhood(decoder.neighborhood());
  const auto params = decoder.params();
  out.mutable_params()->Assign(params.begin(), params.end());
  if (decoder.learnable()) {
    const core::DecoderParamLayout& l = decoder.layout();
    auto& layout = *out.mutable_layout();
    layout["response"] = l.response;
    layout["pixel_w1"] = l.pixel_w1;
    layout["pixel_b1"] = l.pixel_b1;
    layout["pixel_w2"] = l.pixel_w2;
    layout["pixel_b2"] = l.pixel_b2;
    layout["column_w1"] = l.column_w1;
    layout["column_b1"] = l.column_b1;
    layout["column_w2"] = l.column_w2;
    layout["column_b2"] = l.column_b2;
  }
  return out;
}

v1::DecoderWeights ToProto(const core::ColumnDecoder& decoder) {
  if (const core::Decoder* zncc = decoder.zncc()) return ToProto(*zncc);
  v1::DecoderWeights out;  // a code's own decoder has no weights
  out.set_kind(decoder.Name());
  out.set_num_patterns(decoder.num_patterns());
  out.set_neighborhood(1);
  return out;
}

core::StatusOr<core::Decoder> FromProto(const v1::DecoderWeights& weights, int num_patterns, const std::string& field) {
  auto spec = core::DecoderSpec::Parse(weights.kind());
  if (!spec.ok()) return core::InvalidArgument(field + ".kind: " + spec.status().message());
  if (weights.num_patterns() != 0 && weights.num_patterns() != num_patterns)
    return core::InvalidArgument(field + ".num_patterns must equal the patterns' K = " + std::to_string(num_patterns) +
                                 ", got " + std::to_string(weights.num_patterns()));
  if (weights.neighborhood() != 0 && weights.neighborhood() != spec->neighborhood)
    return core::InvalidArgument(field + ".neighborhood must match kind " + Shown(weights.kind()) + " (p = " +
                                 std::to_string(spec->neighborhood) + "), got " + std::to_string(weights.neighborhood()));
  auto decoder = core::Decoder::Create(*spec, num_patterns);
  if (!decoder.ok()) return core::InvalidArgument(field + ": " + decoder.status().message());
  const std::size_t expected = decoder->params().size();
  if (static_cast<std::size_t>(weights.params_size()) != expected)
    return core::InvalidArgument(field + ".params must hold " + std::to_string(expected) + " values for " +
                                 spec->ToString() + " with K = " + std::to_string(num_patterns) + ", got " +
                                 std::to_string(weights.params_size()));
  if (expected > 0) {
    if (core::Status s = decoder->SetParams(std::span<const float>(weights.params().data(), expected)); !s.ok())
      return core::InvalidArgument(field + ".params: " + s.message());
  }
  return decoder;
}

const char* SessionStateName(v1::SessionState state) {
  switch (state) {
    case v1::SESSION_STATE_CREATED: return "CREATED";
    case v1::SESSION_STATE_QUEUED: return "QUEUED";
    case v1::SESSION_STATE_RUNNING: return "RUNNING";
    case v1::SESSION_STATE_PAUSED: return "PAUSED";
    case v1::SESSION_STATE_STOPPED: return "STOPPED";
    case v1::SESSION_STATE_FINISHED: return "FINISHED";
    case v1::SESSION_STATE_FAILED: return "FAILED";
    case v1::SESSION_STATE_INTERRUPTED: return "INTERRUPTED";
    default: return "UNSPECIFIED";
  }
}

// ---- request checks shared by the service and the manager ------------------

core::Status CheckDecoderRequest(const std::string& field, const v1::DecoderSource& source,
                                 DecoderUse use) {
  // No source is allowed: each use has its default (DecoderOrDefault, and a
  // warm start's rule in session_results.cc).
  const int iterations = source.tune_iterations();
  const char* without_tuning = use == DecoderUse::kDecode      ? "Decode"
                               : use == DecoderUse::kScan      ? "Scan"
                               : use == DecoderUse::kWarmStart ? "a warm start"
                                                               : nullptr;
  if (without_tuning != nullptr && iterations != 0)
    return core::InvalidArgument(
        field + ".tune_iterations must be 0 for " + without_tuning +
        " (tuning needs a rig and its ground truth: use Evaluate or a session), got " +
        std::to_string(iterations));
  return core::CheckInRange(field + ".tune_iterations", iterations,
                            core::IntRange{0, kMaxTuneIterations});
}

core::StatusOr<scan::BoardSpec> BoardOfRequest(const v1::CalibrationBoard& in) {
  const bool square_set = std::bit_cast<std::uint64_t>(in.square_m()) != 0;  // +0.0: proto3's unset
  scan::BoardSpec board;
  if (in.inner_columns() != 0) board.inner_columns = in.inner_columns();
  if (in.inner_rows() != 0) board.inner_rows = in.inner_rows();
  if (square_set) board.square_m = in.square_m();
  SLTUNE_RETURN_IF_ERROR(board.Check());
  return board;
}

}  // namespace sltune::server
