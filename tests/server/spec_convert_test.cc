// TuningSpec <-> core::SessionSpec: defaults, round trips, and every bad value
// refused naming its field ("spec.tau") and range.
#include "spec_convert.h"

#include <google/protobuf/util/message_differencer.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "sltune/core/presets.h"
#include "sltune/core/tuning.h"
#include "sltune/core/tuning_fields.h"
#include "sltune/server/session_manager.h"
#include "sltune/testing/temp_dir.h"

namespace sltune::server {
namespace {

using google::protobuf::util::MessageDifferencer;

TEST(SpecConvert, EmptySpecResolvesToTheSessionSpecDefaults) {
  auto resolved = ResolveSpec(v1::TuningSpec());
  ASSERT_TRUE(resolved.ok()) << resolved.status().ToString();
  EXPECT_TRUE(MessageDifferencer::Equals(ToProto(*resolved), ToProto(core::SessionSpec())));
  EXPECT_EQ(resolved->num_patterns, 4);
  EXPECT_EQ(resolved->decoder.ToString(), "zncc-nn5");
  EXPECT_EQ(resolved->penalty, "tol:0");
  EXPECT_DOUBLE_EQ(resolved->optimizer.learning_rate, 1e-3);
}

TEST(SpecConvert, ToProtoSetsEveryField) {
  const v1::TuningSpec proto = ToProto(core::SessionSpec());
  const auto* descriptor = proto.GetDescriptor();
  const auto* reflection = proto.GetReflection();
  // The planning inputs are expanded into the schedule fields, not carried on;
  // penalty_table is set with penalty "table" only (PenaltyTablesComeByValueAndRoundTrip).
  const std::set<std::string> inputs = {"preset", "max_captures", "max_rig_minutes", "capture_rate_hz", "penalty_table"};
  for (int i = 0; i < descriptor->field_count(); ++i)
    EXPECT_EQ(reflection->HasField(proto, descriptor->field(i)), !inputs.count(descriptor->field(i)->name()))
        << descriptor->field(i)->name();
}

TEST(SpecConvert, RoundTripsANonDefaultSpec) {
  core::SessionSpec spec;
  spec.num_patterns = 3;
  spec.penalty = "huber:2";
  spec.decoder = core::DecoderSpec{core::DecoderKind::kZncc, 3};
  spec.tau = 50;
  spec.optimizer.kind = core::OptimizerOptions::Kind::kAdam;
  spec.optimizer.learning_rate = 0.02;
  spec.optimizer.decay_every = 7;
  spec.optimizer.decay_factor = 0.9;
  spec.optimizer.rmsprop_initial_mean_square = 0;
  spec.iterations = 12;
  spec.minibatch_fraction = 0.5;
  spec.holdout_fraction = 0.2;
  spec.jacobian = core::JacobianSpec{9, 0.2, 2, true};
  spec.jacobian_interval = 3;
  spec.ground_truth_interval = 4;
  spec.shift_interval = 2;
  spec.circular_shifts = false;
  spec.band_limit = 0.7;
  spec.init_low = 0.2;
  spec.init_high = 0.3;
  spec.refinement_iterations = 5;
  spec.refinement_tau = 300;
  spec.eval_interval = 0;
  spec.seed = 99;
  spec.nonfinite_retries = 3;
  const v1::TuningSpec proto = ToProto(spec);
  auto back = ResolveSpec(proto);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_TRUE(MessageDifferencer::Equals(ToProto(*back), proto));
  EXPECT_EQ(back->decoder.ToString(), "zncc3");
  EXPECT_EQ(back->jacobian.stride, 9);
  EXPECT_TRUE(back->jacobian.hadamard);
  EXPECT_EQ(back->optimizer.kind, core::OptimizerOptions::Kind::kAdam);
  EXPECT_EQ(back->nonfinite_retries, 3);
}

TEST(SpecConvert, UnsetFieldsKeepDefaultsNextToSetOnes) {
  v1::TuningSpec proto;
  proto.set_iterations(7);
  proto.set_decoder("zncc");
  auto spec = ResolveSpec(proto);
  ASSERT_TRUE(spec.ok());
  EXPECT_EQ(spec->iterations, 7);
  EXPECT_EQ(spec->decoder.neighborhood, 1);
  EXPECT_EQ(spec->tau, 200.0);
  EXPECT_EQ(spec->jacobian.stride, 7);
}

// Issue 15, section 1: a client never makes the daemon open a path. A FIFO
// (which would block the reading thread forever), /dev/zero (which would grow
// the daemon without bound) and a planted file whose content must never show
// all get the same prompt refusal, without the path being touched.
TEST(SpecConvert, PenaltyTablePathsAreNeverOpened) {
  const sltune::testing::TempDir temp("sltune-table");
  const std::filesystem::path& dir = temp.path();
  const std::filesystem::path fifo = dir / "fifo.json", planted = dir / "planted.json";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  {
    std::ofstream out(planted);
    out << "{\"offsets\": [0], \"values\": [0], \"secret-key-name\": \"TOP-SECRET-VALUE\"}\n";
  }
  const std::vector<std::string> paths = {fifo.string(), "/dev/zero", planted.string(), "/etc/shadow",
                                         "relative/../table.json"};
  for (const std::string& path : paths) {
    v1::TuningSpec proto;
    proto.set_penalty("table:" + path);
    const auto start = std::chrono::steady_clock::now();
    const auto spec = ResolveSpec(proto);
    EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(5)) << path << ": it blocked";
    ASSERT_FALSE(spec.ok()) << path;
    const std::string& message = spec.status().message();
    EXPECT_NE(message.find("spec.penalty: the daemon never opens a file that a client names"), std::string::npos) << message;
    EXPECT_EQ(message.find("TOP-SECRET"), std::string::npos) << message;
    EXPECT_EQ(message.find("secret-key-name"), std::string::npos) << message;
    EXPECT_EQ(message.find(path), std::string::npos) << "echoes the path: " << message;
  }
}

TEST(SpecConvert, PenaltyTablesComeByValueAndRoundTrip) {
  v1::TuningSpec proto;
  proto.set_penalty("table");
  for (int d = -2; d <= 2; ++d) {
    proto.mutable_penalty_table()->add_offsets(d);
    proto.mutable_penalty_table()->add_values(d == 0 ? 0.0 : 0.25 * std::abs(d));
  }
  proto.mutable_penalty_table()->set_default_(2.0);
  const auto spec = ResolveSpec(proto);
  ASSERT_TRUE(spec.ok()) << spec.status().message();
  ASSERT_TRUE(spec->penalty_table.has_value());
  EXPECT_EQ(spec->penalty_table->offsets, (std::vector<int>{-2, -1, 0, 1, 2}));
  EXPECT_EQ(spec->penalty_table->default_value, 2.0);
  const auto penalty = core::MakeSessionPenalty(*spec);
  ASSERT_TRUE(penalty.ok()) << penalty.status().message();
  EXPECT_EQ((*penalty)(1.0), 0.25);
  EXPECT_EQ((*penalty)(7.0), 2.0);
  // The resolved spec says the same again.
  const auto again = ResolveSpec(ToProto(*spec));
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->penalty_table, spec->penalty_table);

  v1::TuningSpec bad = proto;
  bad.mutable_penalty_table()->add_offsets(9);  // 6 offsets, 5 values
  EXPECT_EQ(ResolveSpec(bad).status().message(),
            "spec.penalty_table: offsets and values must have the same length, got 6 and 5");
  bad = proto;
  bad.mutable_penalty_table()->set_offsets(0, 9000);
  EXPECT_NE(ResolveSpec(bad).status().message().find("spec.penalty_table: penalty table:"), std::string::npos);
  bad = proto;
  bad.set_penalty("l1");
  EXPECT_NE(ResolveSpec(bad).status().message().find("spec.penalty must be \"table\""), std::string::npos);
  bad = proto;
  bad.clear_penalty_table();
  EXPECT_EQ(ResolveSpec(bad).status().message(), "spec.penalty \"table\" needs spec.penalty_table (the table by value)");
  // A huge penalty string is echoed by a short prefix only.
  bad.set_penalty(std::string(1 << 20, 'q'));
  EXPECT_LT(ResolveSpec(bad).status().message().size(), 300u);
}

TEST(SpecConvert, BadValuesNameTheFieldAndItsRange) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  struct Case {
    const char* field;
    const char* range;  // part of the message
    std::function<void(v1::TuningSpec&)> set;
  } cases[] = {
      {"spec.num_patterns", "[2, 32]", [](auto& s) { s.set_num_patterns(1); }},
      {"spec.num_patterns", "[2, 32]", [](auto& s) { s.set_num_patterns(33); }},
      {"spec.penalty", "tol:E", [](auto& s) { s.set_penalty("quadratic"); }},
      {"spec.penalty", "never opens a file",
       [](auto& s) { s.set_penalty("table:/no/such/table.json"); }},
      {"spec.decoder", "zncc", [](auto& s) { s.set_decoder("nn5"); }},
      {"spec.decoder", "odd", [](auto& s) { s.set_decoder("zncc-nn4"); }},
      {"spec.tau", "(0, 1e+06]", [](auto& s) { s.set_tau(0); }},
      {"spec.tau", "(0, 1e+06]", [nan](auto& s) { s.set_tau(nan); }},
      {"spec.optimizer", "ADAM",
       [](auto& s) { s.set_optimizer(static_cast<v1::OptimizerKind>(7)); }},
      {"spec.learning_rate", "(0, 1]", [](auto& s) { s.set_learning_rate(1.5); }},
      {"spec.learning_rate", "(0, 1]", [](auto& s) { s.set_learning_rate(-1); }},
      {"spec.lr_decay_every", "[1, ", [](auto& s) { s.set_lr_decay_every(0); }},
      {"spec.lr_decay_factor", "(0, 1]", [](auto& s) { s.set_lr_decay_factor(0); }},
      {"spec.iterations", "[0, 1000000]", [](auto& s) { s.set_iterations(-1); }},
      {"spec.iterations", "[0, 1000000]", [](auto& s) { s.set_iterations(1000001); }},
      {"spec.minibatch_fraction", "(0, 1]", [](auto& s) { s.set_minibatch_fraction(0); }},
      {"spec.holdout_fraction", "[0, 0.5]", [](auto& s) { s.set_holdout_fraction(0.6); }},
      {"spec.jacobian_stride", "[2, 64]", [](auto& s) { s.set_jacobian_stride(1); }},
      {"spec.jacobian_step", "[1e-04, 0.5]", [](auto& s) { s.set_jacobian_step(0.9); }},
      {"spec.jacobian_samples", "[1, 16]", [](auto& s) { s.set_jacobian_samples(17); }},
      {"spec.jacobian_interval", "[1, 1000000]", [](auto& s) { s.set_jacobian_interval(0); }},
      {"spec.ground_truth_interval", "[1, 1000000]",
       [](auto& s) { s.set_ground_truth_interval(0); }},
      {"spec.shift_interval", "[1, 1000000]", [](auto& s) { s.set_shift_interval(-3); }},
      {"spec.band_limit", "(0, 1]", [](auto& s) { s.set_band_limit(0); }},
      {"spec.init_low", "[0, 1]", [](auto& s) { s.set_init_low(-0.1); }},
      {"spec.init_high", "[0.4, 1]", [](auto& s) { s.set_init_low(0.4), s.set_init_high(0.3); }},
      {"spec.init_high", "[0.9, 1], got 0.55",
       [](auto& s) { s.set_init_low(0.9); }},  // the default init_high
      {"spec.refinement_iterations", "[0, 1000000]",
       [](auto& s) { s.set_refinement_iterations(-1); }},
      {"spec.refinement_tau", "(0, 1e+06]", [](auto& s) { s.set_refinement_tau(2e6); }},
      {"spec.eval_interval", "[0, 1000000]", [](auto& s) { s.set_eval_interval(-1); }},
      {"spec.rmsprop_initial_mean_square", "[0, 1e+30]",
       [](auto& s) { s.set_rmsprop_initial_mean_square(-1); }},
      {"spec.nonfinite_retries", "[0, 64]", [](auto& s) { s.set_nonfinite_retries(65); }},
      {"spec.preset", "fast, balanced, accurate, paper", [](auto& s) { s.set_preset("quick"); }},
      {"spec.preset", "got \"\"", [](auto& s) { s.set_preset(""); }},
      {"spec.max_captures", "[1, 1000000000000000]", [](auto& s) { s.set_max_captures(0); }},
      {"spec.max_rig_minutes", "(0, 1e+09]", [](auto& s) { s.set_max_rig_minutes(-2); }},
      {"spec.max_rig_minutes", "(0, 1e+09]", [nan](auto& s) { s.set_max_rig_minutes(nan); }},
      {"spec.capture_rate_hz", "(0, 1e+05]", [](auto& s) { s.set_capture_rate_hz(0); }},
  };
  for (const Case& c : cases) {
    v1::TuningSpec proto;
    c.set(proto);
    auto spec = ResolveSpec(proto);
    ASSERT_FALSE(spec.ok()) << c.field;
    EXPECT_EQ(spec.status().code(), core::StatusCode::kInvalidArgument) << c.field;
    const std::string& message = spec.status().message();
    EXPECT_EQ(message.rfind(c.field, 0), 0u) << "message should start with the field: " << message;
    EXPECT_NE(message.find(c.range), std::string::npos) << message;
  }
}

// A value of `field` just outside `range` on one side, if the proto type can hold one.
std::optional<double> JustOutside(const core::TuningFieldRange& range, bool below) {
  if (range.kind == core::TuningFieldRange::Kind::kInteger)
    return below ? static_cast<double>(range.integer.lo) - 1
                 : static_cast<double>(range.integer.hi) + 1;
  const core::RealRange& r = range.real;
  if (below)
    return r.lo_open ? r.lo : std::nextafter(r.lo, -std::numeric_limits<double>::infinity());
  return r.hi_open ? r.hi : std::nextafter(r.hi, std::numeric_limits<double>::infinity());
}

// Sets a numeric field by its row's name; false when the type cannot hold `value`.
bool SetNumber(v1::TuningSpec* proto, const std::string& name, double value) {
  using google::protobuf::FieldDescriptor;
  const FieldDescriptor* field = proto->GetDescriptor()->FindFieldByName(name);
  const auto* reflection = proto->GetReflection();
  switch (field->cpp_type()) {
    case FieldDescriptor::CPPTYPE_INT32:
      if (value < INT32_MIN || value > INT32_MAX) return false;
      reflection->SetInt32(proto, field, static_cast<std::int32_t>(value));
      return true;
    case FieldDescriptor::CPPTYPE_INT64:
      reflection->SetInt64(proto, field, static_cast<std::int64_t>(value));
      return true;
    case FieldDescriptor::CPPTYPE_DOUBLE:
      reflection->SetDouble(proto, field, value);
      return true;
    default:
      return false;
  }
}

// Every row's range is core's check: a value just outside it, on either side,
// is refused with the row's field and range, and the ends themselves pass. A
// row whose field ResolveSpec does not copy, or SessionSpec::Check does not
// check, fails here.
TEST(SpecConvert, EveryRowsRangeIsRefusedJustOutsideItAndItsEndsPass) {
  int refused = 0;
  for (const core::TuningField& row : core::kTuningFields) {
    if (row.range.kind == core::TuningFieldRange::Kind::kNone || !row.range.part.empty()) continue;
    const std::string name(row.name);
    for (const bool below : {true, false}) {
      const std::optional<double> outside = JustOutside(row.range, below);
      v1::TuningSpec proto;
      if (!outside || !SetNumber(&proto, name, *outside))
        continue;  // lr_decay_every's INT32_MAX + 1
      const auto spec = ResolveSpec(proto);
      ASSERT_FALSE(spec.ok()) << name << " = " << *outside;
      const std::string range_text =
          row.range.low_field.empty() ? row.range.Text() : "[0.45, 1]";  // init_low's default
      EXPECT_EQ(
          spec.status().message().rfind("spec." + name + " must be in " + range_text + ", got ", 0),
          0u)
          << spec.status().message();
      ++refused;
    }
    if (!row.range.low_field.empty()) continue;
    for (const bool low : {true, false}) {
      const core::RealRange r = row.range.kind == core::TuningFieldRange::Kind::kReal
                                    ? row.range.real
                                    : core::Closed(static_cast<double>(row.range.integer.lo),
                                                   static_cast<double>(row.range.integer.hi));
      if (low ? r.lo_open : r.hi_open) continue;
      v1::TuningSpec proto;
      ASSERT_TRUE(SetNumber(&proto, name, low ? r.lo : r.hi)) << name;
      if (name == "init_low") proto.set_init_high(1.0);
      EXPECT_TRUE(ResolveSpec(proto).ok())
          << name << " at its end: " << ResolveSpec(proto).status().message();
    }
  }
  EXPECT_GE(refused, 50);
}

// Each plain row (a number or a bool that SessionSpec holds) has one line in
// core::VisitPlainTuningFields, in the rows' order, and that line is all a new
// field needs for its copy both ways: set alone to a value other than its
// default, every such field comes back from ResolveSpec and ToProto with it.
TEST(SpecConvert, EveryPlainRowIsVisitedOnceAndCopiedBothWays) {
  using google::protobuf::FieldDescriptor;
  const std::set<std::string> budget = {"max_captures", "max_rig_minutes", "capture_rate_hz"};
  std::vector<std::string> plain_rows;
  for (const core::TuningField& row : core::kTuningFields) {
    const bool plain = row.kind == core::TuningFieldKind::kInteger || row.kind == core::TuningFieldKind::kReal ||
                       row.kind == core::TuningFieldKind::kBool;
    if (plain && !budget.count(std::string(row.name))) plain_rows.emplace_back(row.name);
  }
  std::vector<std::string> visited;
  const core::SessionSpec defaults;
  core::VisitPlainTuningFields(defaults, [&](std::string_view name, const auto&) { visited.emplace_back(name); });
  EXPECT_EQ(visited, plain_rows);

  for (const std::string& name : plain_rows) {
    const core::TuningField& row = *core::FindTuningField(name);
    v1::TuningSpec proto;
    const FieldDescriptor* field = proto.GetDescriptor()->FindFieldByName(name);
    ASSERT_NE(field, nullptr) << name;
    const double fallback = row.default_value.number;
    double value = 0;
    if (field->cpp_type() == FieldDescriptor::CPPTYPE_BOOL) {
      proto.GetReflection()->SetBool(&proto, field, fallback == 0.0);
      value = fallback == 0.0 ? 1 : 0;
    } else if (field->cpp_type() == FieldDescriptor::CPPTYPE_UINT64) {
      value = fallback + 1;
      proto.GetReflection()->SetUInt64(&proto, field, static_cast<std::uint64_t>(value));
    } else {
      const bool integer = row.range.kind == core::TuningFieldRange::Kind::kInteger;
      const double step = integer ? 1.0 : (fallback != 0.0 ? fallback * 0.01 : 0.01);
      const auto inside = [&](double v) {
        return integer ? row.range.integer.Contains(static_cast<long long>(v)) : row.range.real.Contains(v);
      };
      value = inside(fallback + step) ? fallback + step : fallback - step;
      ASSERT_TRUE(inside(value)) << name;
      ASSERT_TRUE(SetNumber(&proto, name, value)) << name;
    }
    const auto resolved = ResolveSpec(proto);
    ASSERT_TRUE(resolved.ok()) << name << ": " << resolved.status().message();
    const v1::TuningSpec back = ToProto(*resolved);
    double got = 0;
    switch (field->cpp_type()) {
      case FieldDescriptor::CPPTYPE_INT32: got = back.GetReflection()->GetInt32(back, field); break;
      case FieldDescriptor::CPPTYPE_INT64: got = static_cast<double>(back.GetReflection()->GetInt64(back, field)); break;
      case FieldDescriptor::CPPTYPE_UINT64: got = static_cast<double>(back.GetReflection()->GetUInt64(back, field)); break;
      case FieldDescriptor::CPPTYPE_DOUBLE: got = back.GetReflection()->GetDouble(back, field); break;
      case FieldDescriptor::CPPTYPE_BOOL: got = back.GetReflection()->GetBool(back, field) ? 1 : 0; break;
      default: ADD_FAILURE() << name << ": an unexpected type";
    }
    EXPECT_EQ(got, value) << name;
    EXPECT_NE(got, fallback) << name;
  }
}

// The rows' defaults are core's: an empty spec resolves to them.
TEST(SpecConvert, TheRowsDefaultsAreTheResolvedDefaults) {
  using google::protobuf::FieldDescriptor;
  const v1::TuningSpec resolved = ToProto(ResolveSpec(v1::TuningSpec()).value());
  const auto* reflection = resolved.GetReflection();
  for (const core::TuningField& row : core::kTuningFields) {
    const std::string name(row.name);
    const FieldDescriptor* field = resolved.GetDescriptor()->FindFieldByName(name);
    ASSERT_NE(field, nullptr) << name;
    if (!reflection->HasField(resolved, field)) {  // planning inputs: not in a resolved spec
      EXPECT_TRUE(name == "preset" || name == "penalty_table" || name.rfind("max_", 0) == 0 ||
                  name == "capture_rate_hz")
          << name << " is not resolved";
      continue;
    }
    ASSERT_NE(row.default_value.kind, core::TuningFieldDefault::Kind::kNone)
        << name << " has no default in its row";
    switch (field->cpp_type()) {
      case FieldDescriptor::CPPTYPE_INT32:
        EXPECT_EQ(reflection->GetInt32(resolved, field), row.default_value.number) << name;
        break;
      case FieldDescriptor::CPPTYPE_UINT64:
        EXPECT_EQ(static_cast<double>(reflection->GetUInt64(resolved, field)),
                  row.default_value.number)
            << name;
        break;
      case FieldDescriptor::CPPTYPE_DOUBLE:
        EXPECT_EQ(reflection->GetDouble(resolved, field), row.default_value.number) << name;
        break;
      case FieldDescriptor::CPPTYPE_BOOL:
        EXPECT_EQ(reflection->GetBool(resolved, field), row.default_value.number != 0.0) << name;
        break;
      case FieldDescriptor::CPPTYPE_STRING:
        EXPECT_EQ(reflection->GetString(resolved, field), row.DefaultText()) << name;
        break;
      case FieldDescriptor::CPPTYPE_ENUM: {  // "rmsprop": OPTIMIZER_KIND_RMSPROP
        std::string upper = row.DefaultText();
        std::transform(upper.begin(), upper.end(), upper.begin(),
                       [](unsigned char c) { return std::toupper(c); });
        EXPECT_EQ(reflection->GetEnum(resolved, field)->name(), "OPTIMIZER_KIND_" + upper) << name;
        break;
      }
      default:
        ADD_FAILURE() << name << ": an unexpected type";
    }
  }
  EXPECT_EQ(core::CaptureBudget().capture_rate_hz,
            core::TuningFieldNamed("capture_rate_hz").default_value.number);
}

TEST(SpecConvert, PresetsFillTheFieldsNotSetExplicitly) {
  for (const core::SessionPreset& preset : core::SessionPresets()) {
    v1::TuningSpec proto;
    proto.set_preset(preset.name);
    auto spec = ResolveSpec(proto);
    ASSERT_TRUE(spec.ok()) << spec.status().ToString();
    EXPECT_TRUE(MessageDifferencer::Equals(ToProto(*spec), ToProto(preset.Spec()))) << preset.name;
  }
  v1::TuningSpec proto;
  proto.set_preset("accurate");
  proto.set_iterations(77);             // explicit wins
  proto.set_refinement_iterations(0);   // explicit 0 wins too
  proto.set_learning_rate(0.004);       // a preset field set explicitly: wins
  proto.set_lr_decay_every(99);         // not a preset field: untouched by it
  auto spec = ResolveSpec(proto);
  ASSERT_TRUE(spec.ok()) << spec.status().ToString();
  const core::SessionSpec accurate = core::FindSessionPreset("accurate").value().Spec();
  EXPECT_EQ(spec->iterations, 77);
  EXPECT_EQ(spec->refinement_iterations, 0);
  EXPECT_EQ(spec->jacobian_interval, accurate.jacobian_interval);
  EXPECT_EQ(spec->ground_truth_interval, accurate.ground_truth_interval);
  EXPECT_DOUBLE_EQ(spec->optimizer.learning_rate, 0.004);
  EXPECT_EQ(spec->optimizer.kind, accurate.optimizer.kind);
  EXPECT_EQ(spec->optimizer.decay_every, 99);
  // paper changes nothing.
  proto.Clear();
  proto.set_preset("paper");
  EXPECT_TRUE(MessageDifferencer::Equals(ToProto(ResolveSpec(proto).value()), ToProto(core::SessionSpec())));
}

// CreateSession's path: one resolution, then the fit to the rig.
core::StatusOr<SpecForRig> ResolveAndFit(const v1::TuningSpec& proto, const v1::RigInfo& rig) {
  auto spec = ResolveSpec(proto);
  if (!spec.ok()) return spec.status();
  return FitSpecToRig(*spec, BudgetOf(proto), rig);
}

v1::RigInfo Rig(int columns, int width = 640, int height = 480) {
  v1::RigInfo rig;
  rig.set_spec("sim:test");
  rig.set_projector_columns(columns);
  rig.set_camera_width(width);
  rig.set_camera_height(height);
  return rig;
}

TEST(SpecConvert, ResolveForRigPredictsTheCost) {
  v1::TuningSpec proto;
  proto.set_preset("fast");
  const SpecForRig r = ResolveAndFit(proto, Rig(1024)).value();
  const core::CaptureCount c = core::PredictCaptures(r.spec, 1024).value();
  EXPECT_EQ(r.spec.iterations, 150);
  EXPECT_EQ(r.cost.captures(), c.total());
  EXPECT_EQ(r.cost.training_captures(), 600);
  EXPECT_EQ(r.cost.jacobian_captures(), c.jacobian);
  EXPECT_EQ(r.cost.ground_truth_captures(), c.ground_truth);
  EXPECT_EQ(r.cost.iterations(), 150);
  EXPECT_DOUBLE_EQ(r.cost.capture_rate_hz(), 15.0);
  EXPECT_DOUBLE_EQ(r.cost.rig_s(), c.total() / 15.0);
  EXPECT_NEAR(r.cost.compute_s(), core::EstimateComputeSeconds(r.spec, 1024, 640, 480).value(), 1e-12);
  EXPECT_FALSE(r.cost.compute_basis().empty());
  EXPECT_EQ(r.cost.budget_captures(), 0);
  proto.set_capture_rate_hz(30);
  EXPECT_DOUBLE_EQ(ResolveAndFit(proto, Rig(1024)).value().cost.rig_s(), c.total() / 30.0);
}

TEST(SpecConvert, ABudgetPicksTheSchedule) {
  v1::TuningSpec proto;  // defaults: 6796 captures at N = 1024
  proto.set_max_captures(3000);
  const SpecForRig r = ResolveAndFit(proto, Rig(1024)).value();
  EXPECT_LE(r.cost.captures(), 3000);
  EXPECT_LT(r.spec.iterations, 1000);
  const std::int64_t next =
      core::PredictCaptures(core::SessionSpec{}, 1024, r.spec.iterations, r.spec.iterations + 1).value().total();
  EXPECT_LT(3000 - r.cost.captures(), next);
  EXPECT_EQ(r.cost.budget_captures(), 3000);
  EXPECT_NE(r.cost.budget_note().find("of 1000 iterations"), std::string::npos) << r.cost.budget_note();
  // The same in rig minutes: 3000 captures at 15 Hz = 200 s.
  proto.Clear();
  proto.set_max_rig_minutes(200.0 / 60.0);
  EXPECT_EQ(ResolveAndFit(proto, Rig(1024)).value().spec.iterations, r.spec.iterations);
  // At 30 Hz the same minutes buy twice the captures.
  proto.set_capture_rate_hz(30);
  EXPECT_EQ(ResolveAndFit(proto, Rig(1024)).value().cost.budget_captures(), 6000);
  // A budget that fits changes nothing.
  proto.Clear();
  proto.set_preset("fast");
  proto.set_max_captures(1000000);
  EXPECT_EQ(ResolveAndFit(proto, Rig(1024)).value().spec.iterations, 150);
}

TEST(SpecConvert, ATooSmallBudgetStatesTheMinimum) {
  v1::TuningSpec proto;
  proto.set_max_captures(400);
  auto r = ResolveAndFit(proto, Rig(1024));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), core::StatusCode::kInvalidArgument);
  EXPECT_EQ(r.status().message().rfind("spec.max_captures", 0), 0u) << r.status().message();
  EXPECT_NE(r.status().message().find("need 502 captures"), std::string::npos) << r.status().message();
  proto.Clear();
  proto.set_max_rig_minutes(0.1);
  r = ResolveAndFit(proto, Rig(1024));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().message().rfind("spec.max_rig_minutes", 0), 0u) << r.status().message();
  // Explicit intervals are kept: the minimum rises.
  proto.Clear();
  proto.set_max_captures(600);
  EXPECT_TRUE(ResolveAndFit(proto, Rig(1024)).ok());
  proto.set_jacobian_interval(15);
  proto.set_ground_truth_interval(50);
  r = ResolveAndFit(proto, Rig(1024));
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("need 688 captures"), std::string::npos) << r.status().message();
}

TEST(SpecConvert, StoredSpecsResolveLikeNewOnes) {
  v1::TuningSpec proto;
  proto.set_preset("accurate");
  proto.set_max_captures(5000);
  const SpecForRig fresh = ResolveAndFit(proto, Rig(1024, 320, 240)).value();
  const SpecForRig stored = ResolveStoredSpec(proto, "sim:test", 1024, 320, 240).value();
  EXPECT_TRUE(MessageDifferencer::Equals(ToProto(fresh.spec), ToProto(stored.spec)));
  EXPECT_TRUE(MessageDifferencer::Equals(fresh.cost, stored.cost));
  // An old folder without the rig's shape and without a budget still loads.
  proto.clear_max_captures();
  EXPECT_EQ(ResolveStoredSpec(proto, "sim:test", 0, 0, 0).value().spec.iterations, 600);
}

TEST(SpecConvert, AnIterationReportBecomesAnIterationEventFieldForField) {
  core::IterationReport report;
  report.iteration = 41;
  report.loss = 0.125;
  report.learning_rate = 5e-4;
  report.tau = 250;
  report.shift = -3;
  report.times.capture = 0.5;
  report.times.jacobian = 1.5;
  report.times.ground_truth = 2.5;
  report.times.compute = 0.25;
  report.captures = 1234;
  report.rollbacks = 2;
  const v1::IterationEvent event = ToIterationEvent(report);
  EXPECT_EQ(event.iteration(), 41);
  EXPECT_EQ(event.loss(), 0.125);
  EXPECT_EQ(event.learning_rate(), 5e-4);
  EXPECT_EQ(event.tau(), 250);
  EXPECT_EQ(event.shift(), -3);
  EXPECT_EQ(event.times().capture_s(), 0.5);
  EXPECT_EQ(event.times().jacobian_s(), 1.5);
  EXPECT_EQ(event.times().ground_truth_s(), 2.5);
  EXPECT_EQ(event.times().compute_s(), 0.25);
  EXPECT_EQ(event.captures(), 1234);
  EXPECT_EQ(event.rollbacks(), 2) << "the guard's roll-backs reach watchers";
}

TEST(SpecConvert, DecoderWeightsRoundTripAndRefuseMismatches) {
  auto decoder = core::Decoder::Create({core::DecoderKind::kZnccNN, 3}, 4, 7);
  ASSERT_TRUE(decoder.ok());
  const v1::DecoderWeights weights = ToProto(*decoder);
  EXPECT_EQ(weights.kind(), "zncc-nn3");
  EXPECT_EQ(weights.num_patterns(), 4);
  EXPECT_EQ(weights.neighborhood(), 3);
  const int p = 12;
  EXPECT_EQ(weights.params_size(), 4 * p * p + 4 * p + 32);
  EXPECT_EQ(weights.layout().at("response"), 0u);
  EXPECT_EQ(weights.layout().size(), 9u);
  auto back = FromProto(weights, 4, "decoder.weights");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_TRUE(std::equal(back->params().begin(), back->params().end(), decoder->params().begin()));

  auto wrong_k = FromProto(weights, 3, "decoder.weights");
  ASSERT_FALSE(wrong_k.ok());
  EXPECT_NE(wrong_k.status().message().find("decoder.weights.num_patterns"), std::string::npos);
  v1::DecoderWeights short_params = weights;
  short_params.mutable_params()->RemoveLast();
  auto wrong_size = FromProto(short_params, 4, "decoder.weights");
  ASSERT_FALSE(wrong_size.ok());
  EXPECT_NE(wrong_size.status().message().find("decoder.weights.params"), std::string::npos);
  v1::DecoderWeights bad_value = weights;
  bad_value.set_params(5, std::numeric_limits<float>::infinity());
  EXPECT_FALSE(FromProto(bad_value, 4, "decoder.weights").ok());
  v1::DecoderWeights zncc;
  zncc.set_kind("zncc5");
  auto plain = FromProto(zncc, 4, "decoder.weights");
  ASSERT_TRUE(plain.ok());
  EXPECT_FALSE(plain->learnable());
}

}  // namespace
}  // namespace sltune::server
