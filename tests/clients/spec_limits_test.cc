// Each TuningSpec field is one row of core::kTuningFields
// (sltune/core/tuning_fields.h); the places that state a row to people must
// agree with it: tuner.proto's comments (the API's documentation) and the
// CLI's flag help. Every proto field has a row and every row a proto field.
// A range or default edited in one place and not the other fails here.
#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <sstream>
#include <string>

#include "sltune/client/spec.h"
#include "sltune/core/tuning_fields.h"

// A named namespace: the client tests compile as one unity source.
namespace sltune::client::spec_limits_test {

using core::TuningField;
using core::TuningFieldKind;
using core::TuningFieldRange;

// One field of a proto message: its type and the comment that documents it
// (the trailing comment, or the block of comment lines just above it).
struct ProtoField {
  std::string type, trailing, above;
};

std::string ReadProto() {
  std::ifstream in(std::string(SLTUNE_SOURCE_DIR) + "/proto/sltune/v1/tuner.proto");
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

std::string Trimmed(const std::string& text) {
  const auto first = text.find_first_not_of(" \t");
  if (first == std::string::npos) return "";
  return text.substr(first, text.find_last_not_of(" \t") - first + 1);
}

bool IsIdentifier(const std::string& word) {
  return !word.empty() && std::all_of(word.begin(), word.end(), [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_'; });
}

// The fields of `message` (no std::regex: GCC 12 warns inside it under -O0).
std::map<std::string, ProtoField> MessageFields(const std::string& proto, const std::string& message) {
  std::map<std::string, ProtoField> fields;
  std::istringstream in(proto);
  std::string line, above;
  bool inside = false;
  while (std::getline(in, line)) {
    if (!inside) {
      inside = line.rfind("message " + message + " {", 0) == 0;
      continue;
    }
    if (line.rfind("}", 0) == 0) break;
    const std::string text = Trimmed(line);
    if (text.rfind("//", 0) == 0) {
      above += Trimmed(text.substr(2)) + " ";
      continue;
    }
    // [optional] TYPE NAME = N;  // comment
    const auto semicolon = text.find(';'), equals = text.find('=');
    std::istringstream words(text.substr(0, equals == std::string::npos ? 0 : equals));
    std::vector<std::string> parts;
    for (std::string word; words >> word;) parts.push_back(word);
    if (!parts.empty() && parts.front() == "optional") parts.erase(parts.begin());
    if (semicolon == std::string::npos || parts.size() != 2 || !IsIdentifier(parts[0]) || !IsIdentifier(parts[1])) {
      above.clear();
      continue;
    }
    const auto comment = text.find("//", semicolon);
    fields[parts[1]] = {parts[0], comment == std::string::npos ? "" : Trimmed(text.substr(comment + 2)), above};
    above.clear();
  }
  return fields;
}

// Where a field's default and range are stated: its trailing comment first.
std::string CommentOf(const ProtoField& field) { return field.trailing + " | " + field.above; }

// A number as the comments write it ("1e6", "0.45", "inf"); nullopt when it is not one.
std::optional<double> NumberOf(const std::string& token) {
  const std::string t = Trimmed(token);
  if (t == "inf") return std::numeric_limits<double>::infinity();
  if (t.empty() || t.find_first_not_of("+-0123456789.eE") != std::string::npos) return std::nullopt;
  char* end = nullptr;
  const double value = std::strtod(t.c_str(), &end);
  if (end != t.c_str() + t.size()) return std::nullopt;
  return value;
}

// The last "[a, b]", "(a, b]", ... in `text` with numeric ends, as a RealRange (integers too).
std::optional<core::RealRange> LastRange(const std::string& text) {
  std::optional<core::RealRange> last;
  for (std::size_t open = text.find_first_of("[("); open != std::string::npos;
       open = text.find_first_of("[(", open + 1)) {
    const auto comma = text.find(',', open), close = text.find_first_of("])", open);
    if (comma == std::string::npos || close == std::string::npos || comma > close) continue;
    const auto lo = NumberOf(text.substr(open + 1, comma - open - 1));
    const auto hi = NumberOf(text.substr(comma + 1, close - comma - 1));
    if (lo && hi) last = core::RealRange{*lo, *hi, text[open] == '(', text[close] == ')'};
  }
  return last;
}

std::optional<double> StatedDefault(const std::string& text) {
  const auto at = text.find("default ");
  if (at == std::string::npos) return std::nullopt;
  const auto start = at + 8;
  auto end = text.find_first_not_of("+-0123456789.eE", start);
  std::string number = text.substr(start, end == std::string::npos ? std::string::npos : end - start);
  while (!number.empty() && number.back() == '.') number.pop_back();  // "default 15." ends a sentence
  return NumberOf(number);
}

core::RealRange AsReal(const TuningFieldRange& range) {
  if (range.kind == TuningFieldRange::Kind::kReal) return range.real;
  return core::RealRange{static_cast<double>(range.integer.lo),
                         static_cast<double>(range.integer.hi), false, false};
}

std::string Describe(const core::RealRange& r) {
  std::ostringstream out;
  out << (r.lo_open ? "(" : "[") << r.lo << ", " << r.hi << (r.hi_open ? ")" : "]");
  return out.str();
}

void ExpectSameRange(const std::string& where, const core::RealRange& stated,
                     const TuningFieldRange& row) {
  const core::RealRange expected = AsReal(row);
  EXPECT_TRUE(stated.lo == expected.lo && stated.hi == expected.hi &&
              stated.lo_open == expected.lo_open && stated.hi_open == expected.hi_open)
      << where << " states " << Describe(stated) << ", the row has " << row.Text();
}

// A plain range: a number's, not a part's and not from another field.
bool HasPlainRange(const TuningField& field) {
  return field.range.kind != TuningFieldRange::Kind::kNone && field.range.part.empty() &&
         field.range.low_field.empty();
}

std::string Lower(std::string text) {
  std::transform(text.begin(), text.end(), text.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  return text;
}

// What a row's kind is in the proto.
bool KindMatches(TuningFieldKind kind, const google::protobuf::FieldDescriptor& field) {
  using google::protobuf::FieldDescriptor;
  switch (field.cpp_type()) {
    case FieldDescriptor::CPPTYPE_INT32:
    case FieldDescriptor::CPPTYPE_INT64:
    case FieldDescriptor::CPPTYPE_UINT32:
    case FieldDescriptor::CPPTYPE_UINT64:
      return kind == TuningFieldKind::kInteger;
    case FieldDescriptor::CPPTYPE_DOUBLE:
    case FieldDescriptor::CPPTYPE_FLOAT:
      return kind == TuningFieldKind::kReal;
    case FieldDescriptor::CPPTYPE_BOOL:
      return kind == TuningFieldKind::kBool;
    case FieldDescriptor::CPPTYPE_STRING:
      return kind == TuningFieldKind::kText;
    case FieldDescriptor::CPPTYPE_ENUM:
      return kind == TuningFieldKind::kChoice;
    case FieldDescriptor::CPPTYPE_MESSAGE:
      return kind == TuningFieldKind::kMessage;
  }
  return false;
}

// Adding a field to tuner.proto without its row (or the reverse) fails here.
TEST(SpecLimits, EveryProtoFieldHasARowInProtoOrderAndEveryRowAProtoField) {
  const auto* descriptor = v1::TuningSpec::descriptor();
  ASSERT_EQ(static_cast<std::size_t>(descriptor->field_count()), core::kTuningFields.size())
      << "TuningSpec has " << descriptor->field_count() << " fields, kTuningFields "
      << core::kTuningFields.size() << " rows";
  for (int i = 0; i < descriptor->field_count(); ++i) {
    const google::protobuf::FieldDescriptor& field = *descriptor->field(i);
    const TuningField& row = core::kTuningFields[static_cast<std::size_t>(i)];
    EXPECT_EQ(row.name, field.name()) << "row " << i << " is not the proto's field " << i;
    EXPECT_TRUE(KindMatches(row.kind, field))
        << field.name() << ": the row's kind is not the proto's type";
    EXPECT_EQ(core::FindTuningField(field.name()), &row) << field.name();
  }
  EXPECT_EQ(core::FindTuningField("no_such_field"), nullptr);
}

TEST(SpecLimits, ProtoCommentsStateTheRowsRanges) {
  const auto fields = MessageFields(ReadProto(), "TuningSpec");
  ASSERT_EQ(fields.size(), core::kTuningFields.size())
      << "the TuningSpec message was not read from tuner.proto";
  int plain = 0;
  for (const TuningField& row : core::kTuningFields) {
    const std::string name(row.name);
    ASSERT_TRUE(fields.count(name)) << "tuner.proto has no TuningSpec." << name;
    const ProtoField& field = fields.at(name);
    if (row.range.kind == TuningFieldRange::Kind::kNone) continue;
    if (!HasPlainRange(row)) {  // "[init_low, 1]", "p odd in [1, 9]": stated as the row writes them
      EXPECT_NE(CommentOf(field).find(row.range.Text()), std::string::npos)
          << "tuner.proto, TuningSpec." << name << " does not state " << row.range.Text();
      continue;
    }
    auto stated = LastRange(field.trailing);
    if (!stated) stated = LastRange(field.above);
    ASSERT_TRUE(stated.has_value()) << "tuner.proto states no range for TuningSpec." << name;
    ExpectSameRange("tuner.proto, TuningSpec." + name, *stated, row.range);
    ++plain;
  }
  EXPECT_GE(plain, 25) << "most rows have a range";
  // Only the seed is a number without a range.
  for (const TuningField& row : core::kTuningFields) {
    const bool number = row.kind == TuningFieldKind::kInteger || row.kind == TuningFieldKind::kReal;
    if (number && row.range.kind == TuningFieldRange::Kind::kNone) {
      EXPECT_EQ(row.name, "seed") << "a number without a range";
    }
  }

  const auto create = MessageFields(ReadProto(), "CreateSessionRequest");
  ASSERT_TRUE(create.count("checkpoint_interval"));
  const auto stated = LastRange(create.at("checkpoint_interval").above);
  ASSERT_TRUE(stated.has_value());
  ExpectSameRange("tuner.proto, CreateSessionRequest.checkpoint_interval", *stated, core::kIntervalRange);
}

TEST(SpecLimits, ProtoCommentsStateTheRowsDefaults) {
  const auto fields = MessageFields(ReadProto(), "TuningSpec");
  int numbers = 0;
  for (const TuningField& row : core::kTuningFields) {
    if (row.default_value.kind == core::TuningFieldDefault::Kind::kNone) continue;
    const std::string name(row.name);
    ASSERT_TRUE(fields.count(name)) << name;
    const std::string comment = CommentOf(fields.at(name));
    if (row.kind == TuningFieldKind::kInteger || row.kind == TuningFieldKind::kReal) {
      const auto stated = StatedDefault(comment);
      ASSERT_TRUE(stated.has_value()) << "tuner.proto states no default for TuningSpec." << name;
      EXPECT_EQ(*stated, row.default_value.number) << "tuner.proto, TuningSpec." << name;
      ++numbers;
    } else if (row.kind == TuningFieldKind::kBool) {
      EXPECT_NE(comment.find("default " + row.DefaultText()), std::string::npos)
          << name << ": " << comment;
    } else {  // "tol:0" (default), default RMSPROP
      EXPECT_NE(Lower(comment).find(Lower(row.DefaultText())), std::string::npos)
          << name << ": " << comment;
      EXPECT_NE(comment.find("default"), std::string::npos) << name << ": " << comment;
    }
  }
  EXPECT_GE(numbers, 25);
}

// The help is formatted from the row: it states the row's range and default
// the way the parsers above read them, and every flag has it.
TEST(SpecLimits, CliHelpStatesEachRowsRangeAndDefault) {
  for (const TuningField& row : core::kTuningFields) {
    const std::string name(row.name);
    const auto help = SpecFlagHelp().find(name);
    if (row.kind == TuningFieldKind::kMessage) {
      EXPECT_EQ(help, SpecFlagHelp().end()) << name << " has no flag";
      continue;
    }
    ASSERT_NE(help, SpecFlagHelp().end()) << "no help for --" << name;
    if (HasPlainRange(row)) {
      const auto stated = LastRange(help->second);
      ASSERT_TRUE(stated.has_value()) << "--" << name << ": " << help->second;
      ExpectSameRange("the help of --" + name, *stated, row.range);
    } else if (row.range.kind != TuningFieldRange::Kind::kNone) {
      EXPECT_NE(help->second.find(row.range.Text()), std::string::npos) << help->second;
    }
    if (row.default_value.kind == core::TuningFieldDefault::Kind::kNumber &&
        row.kind != TuningFieldKind::kBool) {
      const auto stated_default = StatedDefault(help->second);
      ASSERT_TRUE(stated_default.has_value()) << "--" << name << ": " << help->second;
      EXPECT_EQ(*stated_default, row.default_value.number) << "the help of --" << name;
    }
  }
  EXPECT_EQ(SpecFlagHelp().at("num_patterns"), "K, default 4, [2, 32]");
  EXPECT_EQ(SpecFlagHelp().at("init_high"), "default 0.55, [init_low, 1]");
  EXPECT_EQ(SpecFlagHelp().at("until_converged").rfind("stop when"), 0u);
  EXPECT_NE(SpecFlagHelp().at("until_converged").find(", true/false, default false"),
            std::string::npos);
  EXPECT_EQ(SpecFlagHelp().at("penalty").find("default tol:0"),
            SpecFlagHelp().at("penalty").size() - 13);
  EXPECT_NE(SpecFlagHelp().at("decoder").find("default zncc-nn5, p odd in [1, 9]"),
            std::string::npos);
  EXPECT_EQ(SpecFlagHelp().at("max_captures").find("default"), std::string::npos)
      << "unset = no limit";
  // Every spec flag has help.
  for (const std::string& field : TuningSpecFieldNames()) EXPECT_TRUE(SpecFlagHelp().count(field)) << field;
}

// The helpers themselves, so the comparisons above cannot pass vacuously.
TEST(SpecLimits, RangeParsingSeesWhatIsWritten) {
  const auto r = LastRange("K, default 4, U[low, high], (0, 1e6]");
  ASSERT_TRUE(r.has_value());
  EXPECT_TRUE(r->lo_open && !r->hi_open);
  EXPECT_EQ(r->lo, 0.0);
  EXPECT_EQ(r->hi, 1e6);
  EXPECT_FALSE(LastRange("default 1").has_value());
  EXPECT_EQ(StatedDefault("default 15 (the paper's), (0, 1e5].").value(), 15.0);
  EXPECT_EQ(StatedDefault("default 1e-3, (0, 1]").value(), 1e-3);
  // A drifted comment is caught: [1, 1e5] is not [1, 1e6].
  const core::RealRange drifted = LastRange("iterations, default 15, [1, 1e5]").value();
  const core::RealRange constant = AsReal(core::kIntervalRange);  // through TuningFieldRange
  EXPECT_NE(drifted.hi, constant.hi);
}

}  // namespace sltune::client::spec_limits_test
