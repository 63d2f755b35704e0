#include "sltune/client/spec.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include <google/protobuf/util/json_util.h>

#include "sltune/client/exit_codes.h"
#include "sltune/client/formats.h"
#include "printed.h"
#include "sltune/core/checkpoint_id.h"
#include "sltune/core/json_input.h"
#include "sltune/core/limits.h"

namespace sltune::client {

void FromJson(const std::string& text, const std::string& source, google::protobuf::Message* message) {
  google::protobuf::util::JsonParseOptions options;
  options.ignore_unknown_fields = false;  // a misspelt field is an error, not a silent default
  if (const core::Status nesting = core::CheckJsonNesting(text); !nesting.ok())  // protobuf recurses per level
    throw CommandError(ExitCode::kInvalid, source + ": " + nesting.message());
  const auto status = google::protobuf::util::JsonStringToMessage(text, message, options);
  if (!status.ok())
    throw CommandError(ExitCode::kInvalid, source + ": not a valid " + message->GetDescriptor()->full_name() +
                                               ": " + core::ShownBare(std::string(status.message()), 200));  // it may quote the input
}

std::vector<std::string> TuningSpecFieldNames() {
  std::vector<std::string> names;
  const auto* descriptor = v1::TuningSpec::descriptor();
  for (int i = 0; i < descriptor->field_count(); ++i)
    // A message field (penalty_table) has no flag of its own: --penalty table:FILE fills it.
    if (descriptor->field(i)->cpp_type() != google::protobuf::FieldDescriptor::CPPTYPE_MESSAGE)
      names.push_back(descriptor->field(i)->name());
  return names;
}

bool IsBoolSpecField(const std::string& field) {
  const auto* descriptor = v1::TuningSpec::descriptor()->FindFieldByName(field);
  return descriptor && descriptor->cpp_type() == google::protobuf::FieldDescriptor::CPPTYPE_BOOL;
}

v1::WarmStart WarmStartFrom(const std::string& from) {
  v1::WarmStart warm;
  std::error_code error;
  if (std::filesystem::is_regular_file(from, error)) {
    *warm.mutable_patterns()->mutable_patterns() = PatternsFromJson(ReadFile(from), from);
    return warm;
  }
  const std::size_t colon = from.find(':');
  const std::string session = from.substr(0, colon);
  std::string checkpoint = colon == std::string::npos ? "" : from.substr(colon + 1);
  if (session.empty() || (colon != std::string::npos && checkpoint.empty()))
    throw CommandError(ExitCode::kUsage, "--from: expected SESSION[:CHECKPOINT] or an existing pattern file, got '" +
                                             from.substr(0, 64) + "'");
  // An iteration names its checkpoint (core::CheckpointId).
  if (!checkpoint.empty() && std::all_of(checkpoint.begin(), checkpoint.end(), [](char c) { return c >= '0' && c <= '9'; })) {
    if (checkpoint.size() > 8)
      throw CommandError(ExitCode::kUsage, "--from: checkpoint iteration '" + checkpoint.substr(0, 16) + "' has more than 8 digits");
    checkpoint = core::CheckpointId(std::stoi(checkpoint));  // at most 8 digits: fits an int
  }
  warm.mutable_patterns()->mutable_session()->set_session_id(session);
  warm.mutable_patterns()->mutable_session()->set_checkpoint_id(checkpoint);
  return warm;
}

void ReadLocalPenaltyTable(v1::TuningSpec* spec) {
  constexpr std::string_view kTable = "table:";
  if (spec->penalty().rfind(kTable, 0) != 0) return;
  const std::string path = spec->penalty().substr(kTable.size());
  if (path.empty()) throw CommandError(ExitCode::kUsage, "--penalty table:FILE.json: FILE is missing");
  FromJson(ReadFile(path), path, spec->mutable_penalty_table());
  spec->set_penalty("table");
}

void SetTuningSpecField(v1::TuningSpec* spec, const std::string& field, const std::string& value) {
  using google::protobuf::FieldDescriptor;
  const FieldDescriptor* descriptor = v1::TuningSpec::descriptor()->FindFieldByName(field);
  std::string flag = "--" + field;
  std::replace(flag.begin(), flag.end(), '_', '-');
  if (!descriptor) throw CommandError(ExitCode::kUsage, flag + ": no such TuningSpec field");
  auto bad = [&](const std::string& expected) {
    throw CommandError(ExitCode::kUsage, flag + " " + value + ": expected " + expected);
  };
  const google::protobuf::Reflection* reflection = spec->GetReflection();
  // Whole-string parses: "12abc" is refused, not read as 12.
  auto parse_integer = [&](auto* out) {
    const auto [end, error] = std::from_chars(value.data(), value.data() + value.size(), *out);
    if (error != std::errc() || end != value.data() + value.size()) bad("an integer");
  };
  switch (descriptor->cpp_type()) {
    case FieldDescriptor::CPPTYPE_INT32: {
      std::int32_t v = 0;
      parse_integer(&v);
      reflection->SetInt32(spec, descriptor, v);
      break;
    }
    case FieldDescriptor::CPPTYPE_INT64: {
      std::int64_t v = 0;
      parse_integer(&v);
      reflection->SetInt64(spec, descriptor, v);
      break;
    }
    case FieldDescriptor::CPPTYPE_UINT32: {
      std::uint32_t v = 0;
      parse_integer(&v);
      reflection->SetUInt32(spec, descriptor, v);
      break;
    }
    case FieldDescriptor::CPPTYPE_UINT64: {
      std::uint64_t v = 0;
      parse_integer(&v);
      reflection->SetUInt64(spec, descriptor, v);
      break;
    }
    case FieldDescriptor::CPPTYPE_DOUBLE:
    case FieldDescriptor::CPPTYPE_FLOAT: {
      char* end = nullptr;
      const double v = std::strtod(value.c_str(), &end);
      if (value.empty() || *end != '\0') bad("a number");
      if (descriptor->cpp_type() == FieldDescriptor::CPPTYPE_DOUBLE) {
        reflection->SetDouble(spec, descriptor, v);
      } else {
        reflection->SetFloat(spec, descriptor, static_cast<float>(v));
      }
      break;
    }
    case FieldDescriptor::CPPTYPE_BOOL: {
      if (value == "true" || value == "1" || value == "on" || value == "yes") {
        reflection->SetBool(spec, descriptor, true);
      } else if (value == "false" || value == "0" || value == "off" || value == "no") {
        reflection->SetBool(spec, descriptor, false);
      } else {
        bad("true or false");
      }
      break;
    }
    case FieldDescriptor::CPPTYPE_STRING:
      reflection->SetString(spec, descriptor, value);
      if (field == "penalty") ReadLocalPenaltyTable(spec);
      break;
    case FieldDescriptor::CPPTYPE_ENUM: {
      // "adam" -> OPTIMIZER_KIND_ADAM: the enum's values share the prefix of
      // its UNSPECIFIED value.
      const google::protobuf::EnumDescriptor* type = descriptor->enum_type();
      std::string prefix = type->value(0)->name();
      prefix = prefix.substr(0, prefix.rfind("UNSPECIFIED"));
      std::string upper = value;
      std::transform(upper.begin(), upper.end(), upper.begin(), [](unsigned char c) { return std::toupper(c); });
      const google::protobuf::EnumValueDescriptor* chosen = type->FindValueByName(upper);
      if (!chosen) chosen = type->FindValueByName(prefix + upper);
      if (!chosen) {
        std::string names;
        for (int i = 1; i < type->value_count(); ++i) {
          std::string name = type->value(i)->name().substr(prefix.size());
          std::transform(name.begin(), name.end(), name.begin(), [](unsigned char c) { return std::tolower(c); });
          names += (names.empty() ? "" : ", ") + name;
        }
        bad("one of " + names);
      }
      reflection->SetEnum(spec, descriptor, chosen);
      break;
    }
    case FieldDescriptor::CPPTYPE_MESSAGE:
      bad("(a message field has no flag)");
  }
}

std::string SpecFlagNames(const std::string& field) {
  std::string flag = "--" + field;
  std::replace(flag.begin(), flag.end(), '_', '-');
  if (field == "capture_rate_hz") flag += ",--capture-rate";
  return flag;
}

std::string FormatCostEstimate(const v1::CostEstimate& cost) {
  const double compute_min = cost.compute_s() / 60.0;
  // Appended piece by piece: one long operator+ chain trips GCC 12's -Wrestrict false positive.
  std::string out = "expected: ";
  out += std::to_string(cost.captures());
  out += " captures (training ";
  out += std::to_string(cost.training_captures());
  out += ", Jacobian ";
  out += std::to_string(cost.jacobian_captures());
  out += ", ground truth ";
  out += std::to_string(cost.ground_truth_captures());
  out += "), ";
  out += Printed("%.1f", cost.rig_s() / 60.0);
  out += " rig minutes at ";
  out += Printed("%g", cost.capture_rate_hz());
  out += " Hz, ";
  out += compute_min < 0.05 ? std::string("<0.1") : Printed("~%.1f", compute_min);
  out += " min compute (estimate)";
  if (!cost.budget_note().empty()) out += "\nbudget: " + cost.budget_note();
  if (!cost.captures_note().empty()) out += "\nnote: " + cost.captures_note();
  return out;
}

v1::TuningSpec ParseTuningSpecJson(const std::string& text, const std::string& source) {
  v1::TuningSpec spec;
  FromJson(text, source, &spec);
  return spec;
}

std::string ToJson(const google::protobuf::Message& message, bool pretty) {
  google::protobuf::util::JsonPrintOptions options;
  options.add_whitespace = pretty;
  options.always_print_primitive_fields = true;
  options.preserve_proto_field_names = true;
  std::string out;
  const auto status = google::protobuf::util::MessageToJsonString(message, &out, options);
  if (!status.ok()) throw CommandError(ExitCode::kServerError, "cannot print JSON: " + std::string(status.message()));
  return out;
}

// Help of the spec flags: what and default as tuner.proto's comments say, each
// range from core's limits (tests/server/spec_limits_test.cc keeps the three agreeing).
const std::map<std::string, std::string>& SpecFlagHelp() {
  using namespace core;  // the ranges of limits.h
  const auto in = [](const std::string& what, const auto& range) { return what + ", " + range.Text(); };
  static const std::map<std::string, std::string> help = {
      {"num_patterns", in("K, default 4", kSessionPatternsRange)},
      {"penalty", "tol:0 (default), tol:E, l1, l2, huber[:D], cauchy[:C], tukey[:C], table:FILE.json (read here, sent by value)"},
      {"decoder", "zncc-nn5 (default), zncc, zncc3, ..., zncc-nn9; p odd in " +
                      IntRange{kMinNeighborhood, kMaxNeighborhood}.Text()},
      {"tau", in("softmax temperature, default 200", kTauRange)},
      {"optimizer", "rmsprop (default) or adam"},
      {"learning_rate", in("default 1e-3", kLearningRateRange)},
      {"lr_decay_every", in("iterations, default 350", kLearningRateDecayEveryRange)},
      {"lr_decay_factor", in("default 0.5", kLearningRateDecayFactorRange)},
      {"iterations", in("default 1000", kIterationsRange)},
      {"minibatch_fraction", in("of the training rows, default 0.15", kMinibatchFractionRange)},
      {"holdout_fraction", in("rows never trained on, default 0.1", kHoldoutFractionRange)},
      {"jacobian_stride", in("B, default 7", kJacobianStrideRange)},
      {"jacobian_step", in("h, default 0.1", kJacobianStepRange)},
      {"jacobian_samples", in("captures per probe, default 1", kJacobianSamplesRange)},
      {"jacobian_hadamard", "multiplexed probes, true/false, default false"},
      {"jacobian_interval", in("iterations, default 15", kIntervalRange)},
      {"ground_truth_interval", in("iterations, default 50", kIntervalRange)},
      {"shift_interval", in("iterations, default 5", kIntervalRange)},
      {"circular_shifts", "true/false, default true"},
      {"band_limit", in("fraction of Nyquist, default 0.5", kBandLimitRange)},
      {"init_low", in("initial patterns U[low, high], default 0.45", kInitialPatternRange)},
      {"init_high", "default 0.55, [init_low, " + FormatNumber(kInitialPatternRange.hi) + "]"},
      {"refinement_iterations", in("extra iterations at refinement_tau, default 0", kIterationsRange)},
      {"refinement_tau", in("default 1000", kTauRange)},
      {"eval_interval", in("held-out metrics every E iterations, 0 = never, default 50", kEvalIntervalRange)},
      {"seed", "default 1"},
      {"rmsprop_initial_mean_square", in("default 1 (TensorFlow 1)", kRmspropInitialMeanSquareRange)},
      {"nonfinite_retries", in("roll-backs of a non-finite step before the session fails, default 0", kNonfiniteRetriesRange)},
      {"preset", "fast, balanced, accurate (Adam, a third of the paper's captures or fewer) or paper (the defaults) (docs/presets.md); explicit flags win"},
      {"until_converged", "stop when the held-out exact fraction has stopped improving (docs/presets.md), true/false, default false"},
      {"convergence_window", in("iterations without progress before it stops, default 200", kConvergenceWindowRange)},
      {"convergence_margin", in("least progress of the exact fraction over the window, default 0.005", kConvergenceMarginRange)},
      {"jacobian_change", in("adaptive probing: re-measure at this RMS pattern change, 0 = off, default 0", kJacobianChangeRange)},
      {"max_captures", in("budget: at most this many captures; fewer iterations if needed", kMaxCapturesRange)},
      {"max_rig_minutes", in("budget: at most this many rig minutes at --capture-rate", kMaxRigMinutesRange)},
      {"capture_rate_hz", in("frames per second the rig sustains, for rig minutes; default 15", kCaptureRateRange)},
  };
  return help;
}

}  // namespace sltune::client
