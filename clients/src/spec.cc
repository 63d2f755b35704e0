#include "sltune/client/spec.h"

#include <google/protobuf/util/json_util.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include "printed.h"
#include "sltune/client/exit_codes.h"
#include "sltune/client/formats.h"
#include "sltune/core/checkpoint_id.h"
#include "sltune/core/json_input.h"
#include "sltune/core/tuning_fields.h"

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
  for (const core::TuningField& field : core::kTuningFields)
    // A message field (penalty_table) has no flag of its own: --penalty table:FILE fills it.
    if (field.kind != core::TuningFieldKind::kMessage) names.emplace_back(field.name);
  return names;
}

bool IsBoolSpecField(const std::string& field) {
  const core::TuningField* row = core::FindTuningField(field);
  return row != nullptr && row->kind == core::TuningFieldKind::kBool;
}

v1::WarmStart WarmStartFrom(const std::string& from) {
  v1::WarmStart warm;
  std::error_code error;
  if (std::filesystem::is_regular_file(from, error)) {
    try {
      *warm.mutable_patterns()->mutable_patterns() = PatternsFromJson(ReadFile(from), from);
    } catch (const CommandError& refused) {
      throw CommandError(refused.code(), "--from " + std::string(refused.what()) +
                                             " (--from takes SESSION[:CHECKPOINT] or a pattern file in the JSON of "
                                             "docs/pattern-format.md, as `sltune patterns get --format json` writes)");
    }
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
  if (const core::TuningField* row = core::FindTuningField(field);
      row != nullptr && !row->flag_alias.empty())
    flag += ",--" + std::string(row->flag_alias);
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

// Help of the spec flags, each formatted from its row (core/tuning_fields.h).
const std::map<std::string, std::string>& SpecFlagHelp() {
  static const std::map<std::string, std::string> help = [] {
    std::map<std::string, std::string> out;
    for (const core::TuningField& field : core::kTuningFields)
      if (field.kind != core::TuningFieldKind::kMessage) out.emplace(field.name, field.HelpText());
    return out;
  }();
  return help;
}

}  // namespace sltune::client
