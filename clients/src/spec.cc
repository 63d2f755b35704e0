#include "sltune/client/spec.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cstdio>
#include <cstdlib>

#include <google/protobuf/util/json_util.h>

#include "sltune/client/exit_codes.h"
#include "printed.h"

namespace sltune::client {

void FromJson(const std::string& text, const std::string& source, google::protobuf::Message* message) {
  google::protobuf::util::JsonParseOptions options;
  options.ignore_unknown_fields = false;  // a misspelt field is an error, not a silent default
  const auto status = google::protobuf::util::JsonStringToMessage(text, message, options);
  if (!status.ok())
    throw CommandError(ExitCode::kInvalid, source + ": not a valid " + message->GetDescriptor()->full_name() +
                                               ": " + std::string(status.message()));
}

std::vector<std::string> TuningSpecFieldNames() {
  std::vector<std::string> names;
  const auto* descriptor = v1::TuningSpec::descriptor();
  for (int i = 0; i < descriptor->field_count(); ++i) names.push_back(descriptor->field(i)->name());
  return names;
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

}  // namespace sltune::client
