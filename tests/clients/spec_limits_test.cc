// Each TuningSpec limit is written once (sltune/core/limits.h); the places
// that state it to people must agree with it: tuner.proto's comments (the
// API's documentation) and the CLI's flag help. The defaults they state must
// be core::SessionSpec's. A range or default edited in one place and not the
// other fails here.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <variant>

#include <gtest/gtest.h>

#include "sltune/client/spec.h"
#include "sltune/core/cost.h"
#include "sltune/core/limits.h"
#include "sltune/core/tuning.h"

// A named namespace: the client tests compile as one unity source.
namespace sltune::client::spec_limits_test {

using Range = std::variant<core::IntRange, core::RealRange>;

// Every numeric TuningSpec field with a range, and the constant that holds it.
const std::map<std::string, Range>& FieldRanges() {
  using namespace core;
  static const std::map<std::string, Range> ranges = {
      {"num_patterns", kSessionPatternsRange},
      {"tau", kTauRange},
      {"learning_rate", kLearningRateRange},
      {"lr_decay_every", kLearningRateDecayEveryRange},
      {"lr_decay_factor", kLearningRateDecayFactorRange},
      {"iterations", kIterationsRange},
      {"minibatch_fraction", kMinibatchFractionRange},
      {"holdout_fraction", kHoldoutFractionRange},
      {"jacobian_stride", kJacobianStrideRange},
      {"jacobian_step", kJacobianStepRange},
      {"jacobian_samples", kJacobianSamplesRange},
      {"jacobian_interval", kIntervalRange},
      {"ground_truth_interval", kIntervalRange},
      {"shift_interval", kIntervalRange},
      {"band_limit", kBandLimitRange},
      {"init_low", kInitialPatternRange},
      {"refinement_iterations", kIterationsRange},
      {"refinement_tau", kTauRange},
      {"eval_interval", kEvalIntervalRange},
      {"rmsprop_initial_mean_square", kRmspropInitialMeanSquareRange},
      {"nonfinite_retries", kNonfiniteRetriesRange},
      {"convergence_window", kConvergenceWindowRange},
      {"convergence_margin", kConvergenceMarginRange},
      {"jacobian_change", kJacobianChangeRange},
      {"max_captures", kMaxCapturesRange},
      {"max_rig_minutes", kMaxRigMinutesRange},
      {"capture_rate_hz", kCaptureRateRange},
  };
  return ranges;
}

// Numeric fields whose limit is not a constant range: stated differently on purpose.
const std::set<std::string> kNoConstantRange = {"seed", "init_high"};

// The numeric defaults, from core (what the daemon really uses).
std::map<std::string, double> CoreDefaults() {
  const core::SessionSpec d;
  const core::CaptureBudget budget;
  return {{"num_patterns", d.num_patterns},
          {"tau", d.tau},
          {"learning_rate", d.optimizer.learning_rate},
          {"lr_decay_every", d.optimizer.decay_every},
          {"lr_decay_factor", d.optimizer.decay_factor},
          {"iterations", d.iterations},
          {"minibatch_fraction", d.minibatch_fraction},
          {"holdout_fraction", d.holdout_fraction},
          {"jacobian_stride", d.jacobian.stride},
          {"jacobian_step", d.jacobian.step},
          {"jacobian_samples", d.jacobian.samples},
          {"jacobian_interval", d.jacobian_interval},
          {"ground_truth_interval", d.ground_truth_interval},
          {"shift_interval", d.shift_interval},
          {"band_limit", d.band_limit},
          {"init_low", d.init_low},
          {"init_high", d.init_high},
          {"refinement_iterations", d.refinement_iterations},
          {"refinement_tau", d.refinement_tau},
          {"eval_interval", d.eval_interval},
          {"seed", static_cast<double>(d.seed)},
          {"rmsprop_initial_mean_square", d.optimizer.rmsprop_initial_mean_square},
          {"nonfinite_retries", d.nonfinite_retries},
          {"convergence_window", d.convergence.window},
          {"convergence_margin", d.convergence.margin},
          {"jacobian_change", d.jacobian_change},
          {"capture_rate_hz", budget.capture_rate_hz}};
}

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

core::RealRange AsReal(const Range& range) {
  if (const auto* r = std::get_if<core::RealRange>(&range)) return *r;
  const auto& i = std::get<core::IntRange>(range);
  return core::RealRange{static_cast<double>(i.lo), static_cast<double>(i.hi), false, false};
}

std::string TextOf(const Range& range) {
  return std::visit([](const auto& r) { return r.Text(); }, range);
}

std::string Describe(const core::RealRange& r) {
  std::ostringstream out;
  out << (r.lo_open ? "(" : "[") << r.lo << ", " << r.hi << (r.hi_open ? ")" : "]");
  return out.str();
}

void ExpectSameRange(const std::string& where, const core::RealRange& stated, const Range& constant) {
  const core::RealRange expected = AsReal(constant);
  EXPECT_TRUE(stated.lo == expected.lo && stated.hi == expected.hi && stated.lo_open == expected.lo_open &&
              stated.hi_open == expected.hi_open)
      << where << " states " << Describe(stated) << ", the constant is " << TextOf(constant);
}

bool IsNumeric(const std::string& type) {
  return type == "int32" || type == "int64" || type == "uint64" || type == "double" || type == "float";
}

TEST(SpecLimits, ProtoCommentsStateTheConstantsRanges) {
  const auto fields = MessageFields(ReadProto(), "TuningSpec");
  ASSERT_GE(fields.size(), 30u) << "the TuningSpec message was not found in tuner.proto";
  for (const auto& [name, field] : fields) {
    if (!IsNumeric(field.type) || kNoConstantRange.count(name)) continue;
    const auto constant = FieldRanges().find(name);
    ASSERT_NE(constant, FieldRanges().end()) << "TuningSpec." << name << " is numeric: give it a range in limits.h";
    auto stated = LastRange(field.trailing);
    if (!stated) stated = LastRange(field.above);
    ASSERT_TRUE(stated.has_value()) << "tuner.proto states no range for TuningSpec." << name;
    ExpectSameRange("tuner.proto, TuningSpec." + name, *stated, constant->second);
  }
  EXPECT_NE(fields.at("init_high").trailing.find("[init_low, 1]"), std::string::npos);
  EXPECT_EQ(core::kInitialPatternRange.hi, 1.0);

  const auto create = MessageFields(ReadProto(), "CreateSessionRequest");
  ASSERT_TRUE(create.count("checkpoint_interval"));
  const auto stated = LastRange(create.at("checkpoint_interval").above);
  ASSERT_TRUE(stated.has_value());
  ExpectSameRange("tuner.proto, CreateSessionRequest.checkpoint_interval", *stated, core::kIntervalRange);
}

TEST(SpecLimits, ProtoCommentsStateCoresDefaults) {
  const auto fields = MessageFields(ReadProto(), "TuningSpec");
  for (const auto& [name, value] : CoreDefaults()) {
    ASSERT_TRUE(fields.count(name)) << name;
    const std::string comment = CommentOf(fields.at(name));
    const auto stated = StatedDefault(comment);
    ASSERT_TRUE(stated.has_value()) << "tuner.proto states no default for TuningSpec." << name;
    EXPECT_EQ(*stated, value) << "tuner.proto, TuningSpec." << name;
  }
}

TEST(SpecLimits, CliHelpStatesTheConstantsRangesAndCoresDefaults) {
  const auto defaults = CoreDefaults();
  for (const auto& [name, range] : FieldRanges()) {
    const auto help = SpecFlagHelp().find(name);
    ASSERT_NE(help, SpecFlagHelp().end()) << "no help for --" << name;
    const auto stated = LastRange(help->second);
    ASSERT_TRUE(stated.has_value()) << "--" << name << ": " << help->second;
    ExpectSameRange("the help of --" + name, *stated, range);
    if (defaults.count(name)) {
      const auto stated_default = StatedDefault(help->second);
      ASSERT_TRUE(stated_default.has_value()) << "--" << name << ": " << help->second;
      EXPECT_EQ(*stated_default, defaults.at(name)) << "the help of --" << name;
    }
  }
  EXPECT_NE(SpecFlagHelp().at("init_high").find("[init_low, 1]"), std::string::npos);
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
  const core::RealRange constant = AsReal(core::kIntervalRange);
  EXPECT_NE(drifted.hi, constant.hi);
}

}  // namespace sltune::client::spec_limits_test
