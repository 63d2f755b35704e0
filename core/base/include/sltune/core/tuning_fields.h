// One row per TuningSpec field (tuner.proto): its name, kind, help, range and
// default, written once. Everything else reads the row:
//   - core: SessionSpec's defaults and SessionSpec::Check / CaptureBudget::Check,
//     whose messages name the API's field ("spec.tau must be in (0, 1e+06],
//     got -1"), so the server passes them on as they are;
//   - the server: ResolveSpec copies the fields and calls Check, nothing more;
//     VisitPlainTuningFields (tuning.h) is the copy's one line per field;
//   - the CLI: one flag per row (`sltune start --tau`), its help formatted from
//     the row ("softmax temperature, default 200, (0, 1e+06]");
//   - the tests: the proto's comments state each row's range and default
//     (tests/clients/spec_limits_test.cc), every proto field has a row and
//     every row a proto field, every range is refused outside itself
//     (tests/server/spec_convert_test.cc).
//
// Adding a field: its row here, in proto order, and its line in tuner.proto:
//     {.name = "shift_amplitude", .kind = TuningFieldKind::kReal,
//      .help = "fraction of N a shift may move", .range = Closed(0, 1), .default_value = 1.0},
//     optional double shift_amplitude = 38;  // fraction of N a shift may move, default 1, [0, 1]
// then the core member that holds it (initialised with TuningDefault) and,
// for a number or a bool, its line in core::VisitPlainTuningFields (tuning.h),
// from which SessionSpec::Check checks it against the row and the server
// copies it from and to the wire by the row's name (protobuf reflection);
// the tests above fail until all of them are there. A text, choice or message
// field has a parser of its own (ResolveSpec's ResolvePenalty and the like).
//
// Header-only and dependency-free (limits.h): the CLI, which links only the
// API and core's header-only parts, builds its flags from it.
#pragma once

#include <array>
#include <cstddef>
#include <string>
#include <string_view>

#include "sltune/core/format_number.h"
#include "sltune/core/limits.h"

namespace sltune::core {

// The proto type of a field, as far as people and checks care.
enum class TuningFieldKind {
  kInteger,  // int32, int64, uint64
  kReal,     // double
  kBool,
  kText,     // a string with its own syntax (penalty, decoder, preset)
  kChoice,   // an enum (optimizer): its short names
  kMessage,  // penalty_table: no flag of its own
};

// Where a field's value must lie: an integer or a real range, or none.
struct TuningFieldRange {
  enum class Kind { kNone, kInteger, kReal };
  Kind kind = Kind::kNone;
  IntRange integer{};
  RealRange real{};
  // Not empty: the range's low end is that field's value (init_high is in
  // [init_low, 1]); real.lo is then the lowest that field can be.
  std::string_view low_field{};
  // Not empty: the range is of a part of the value (the decoder's p), which
  // the field's own parser checks; the row only states it.
  std::string_view part{};

  constexpr TuningFieldRange() = default;
  constexpr TuningFieldRange(IntRange range) : kind(Kind::kInteger), integer(range) {}
  constexpr TuningFieldRange(RealRange range) : kind(Kind::kReal), real(range) {}

  // "[2, 32]", "(0, 1e+06]", "[init_low, 1]", "p odd in [1, 9]".
  std::string Text() const {
    std::string text;
    if (!part.empty()) text = std::string(part) + " in ";
    if (kind == Kind::kInteger) return text + integer.Text();
    if (kind == Kind::kNone) return text;
    if (low_field.empty()) return text + real.Text();
    text += "[";
    text += low_field;
    text += ", ";
    text += FormatNumber(real.hi);
    text += real.hi_open ? ")" : "]";
    return text;
  }
};

// [low_field, range.hi]: the low end is another field's value.
constexpr TuningFieldRange AtLeastField(std::string_view low_field, RealRange range) {
  TuningFieldRange out(range);
  out.low_field = low_field;
  return out;
}
// A range of a part of a text value ("p odd" of the decoder).
constexpr TuningFieldRange OfPart(std::string_view part, IntRange range) {
  TuningFieldRange out(range);
  out.part = part;
  return out;
}

// A field's default: a number (bools as 0 / 1), a text, or none (unset means
// "no limit" or "no preset").
struct TuningFieldDefault {
  enum class Kind { kNone, kNumber, kText };
  Kind kind = Kind::kNone;
  double number = 0.0;
  std::string_view text{};

  constexpr TuningFieldDefault() = default;
  constexpr TuningFieldDefault(double value) : kind(Kind::kNumber), number(value) {}
  // A literal only, so that 0 can never mean a null text.
  template <std::size_t N>
  constexpr TuningFieldDefault(const char (&value)[N]) : kind(Kind::kText), text(value, N - 1) {}
};

struct TuningField {
  std::string_view name{};  // TuningSpec.NAME; the flag is --NAME with '-' for '_'
  TuningFieldKind kind = TuningFieldKind::kInteger;
  std::string_view help{};  // what it is, for people; the default and range are added from the row
  TuningFieldRange range{};
  TuningFieldDefault default_value{};
  std::string_view flag_alias{};  // a shorter second flag ("capture-rate"), or none

  // The field as requests name it (a request carries its TuningSpec as
  // `spec`): "spec.tau". Every message about a field starts with it.
  std::string Path() const { return "spec." + std::string(name); }

  // "200", "0.001", "true", "tol:0"; "" without a default.
  std::string DefaultText() const {
    switch (default_value.kind) {
      case TuningFieldDefault::Kind::kNone: return "";
      case TuningFieldDefault::Kind::kText: return std::string(default_value.text);
      case TuningFieldDefault::Kind::kNumber: break;
    }
    if (kind == TuningFieldKind::kBool) return default_value.number != 0.0 ? "true" : "false";
    return FormatNumber(default_value.number);
  }

  // The CLI's help: "softmax temperature, default 200, (0, 1e+06]", the parts
  // a row has, in that order ("true/false" for a bool before its default).
  std::string HelpText() const {
    std::string text(help);
    const auto add = [&text](const std::string& part) {
      if (part.empty()) return;
      if (!text.empty()) text += ", ";
      text += part;
    };
    if (kind == TuningFieldKind::kBool) add("true/false");
    if (default_value.kind != TuningFieldDefault::Kind::kNone) add("default " + DefaultText());
    add(range.Text());
    return text;
  }
};

// Every TuningSpec field, in tuner.proto's order.
inline constexpr std::array kTuningFields = {
    TuningField{.name = "num_patterns", .kind = TuningFieldKind::kInteger, .help = "K",
                .range = kSessionPatternsRange, .default_value = 4.0},
    TuningField{.name = "penalty", .kind = TuningFieldKind::kText,
                .help = "tol:E, l1, l2, huber[:D], cauchy[:C], tukey[:C], table:FILE.json (read here, sent by value)",
                .default_value = "tol:0"},
    TuningField{.name = "decoder", .kind = TuningFieldKind::kText, .help = "zncc, zncc3, ..., zncc-nn9",
                .range = OfPart("p odd", IntRange{kMinNeighborhood, kMaxNeighborhood}), .default_value = "zncc-nn5"},
    TuningField{.name = "tau", .kind = TuningFieldKind::kReal, .help = "softmax temperature", .range = kTauRange,
                .default_value = 200.0},
    TuningField{.name = "optimizer", .kind = TuningFieldKind::kChoice, .help = "rmsprop or adam",
                .default_value = "rmsprop"},
    TuningField{.name = "learning_rate", .kind = TuningFieldKind::kReal, .help = "the optimiser's step size",
                .range = kLearningRateRange, .default_value = 1e-3},
    TuningField{.name = "lr_decay_every", .kind = TuningFieldKind::kInteger,
                .help = "iterations between learning-rate decays", .range = kLearningRateDecayEveryRange,
                .default_value = 350.0},
    TuningField{.name = "lr_decay_factor", .kind = TuningFieldKind::kReal,
                .help = "learning-rate factor at each decay", .range = kLearningRateDecayFactorRange,
                .default_value = 0.5},
    TuningField{.name = "iterations", .kind = TuningFieldKind::kInteger, .help = "training iterations",
                .range = kIterationsRange, .default_value = 1000.0},
    TuningField{.name = "minibatch_fraction", .kind = TuningFieldKind::kReal, .help = "of the training rows",
                .range = kMinibatchFractionRange, .default_value = 0.15},
    TuningField{.name = "holdout_fraction", .kind = TuningFieldKind::kReal, .help = "rows never trained on",
                .range = kHoldoutFractionRange, .default_value = 0.1},
    TuningField{.name = "jacobian_stride", .kind = TuningFieldKind::kInteger, .help = "B",
                .range = kJacobianStrideRange, .default_value = 7.0},
    TuningField{.name = "jacobian_step", .kind = TuningFieldKind::kReal, .help = "h", .range = kJacobianStepRange,
                .default_value = 0.1},
    TuningField{.name = "jacobian_samples", .kind = TuningFieldKind::kInteger, .help = "captures per probe",
                .range = kJacobianSamplesRange, .default_value = 1.0},
    TuningField{.name = "jacobian_hadamard", .kind = TuningFieldKind::kBool, .help = "multiplexed probes",
                .default_value = false},
    TuningField{.name = "jacobian_interval", .kind = TuningFieldKind::kInteger,
                .help = "iterations between Jacobian probes", .range = kIntervalRange, .default_value = 15.0},
    TuningField{.name = "ground_truth_interval", .kind = TuningFieldKind::kInteger,
                .help = "iterations between ground truths", .range = kIntervalRange, .default_value = 50.0},
    TuningField{.name = "shift_interval", .kind = TuningFieldKind::kInteger,
                .help = "iterations between circular shifts", .range = kIntervalRange, .default_value = 5.0},
    TuningField{.name = "circular_shifts", .kind = TuningFieldKind::kBool,
                .help = "shift the patterns circularly (off: shift 0 always)", .default_value = true},
    TuningField{.name = "band_limit", .kind = TuningFieldKind::kReal, .help = "fraction of Nyquist",
                .range = kBandLimitRange, .default_value = 0.5},
    TuningField{.name = "init_low", .kind = TuningFieldKind::kReal, .help = "initial patterns U[low, high]",
                .range = kInitialPatternRange, .default_value = 0.45},
    TuningField{.name = "init_high", .kind = TuningFieldKind::kReal, .help = "",
                .range = AtLeastField("init_low", kInitialPatternRange), .default_value = 0.55},
    TuningField{.name = "refinement_iterations", .kind = TuningFieldKind::kInteger,
                .help = "extra iterations at refinement_tau", .range = kIterationsRange, .default_value = 0.0},
    TuningField{.name = "refinement_tau", .kind = TuningFieldKind::kReal,
                .help = "softmax temperature of the refinement stage", .range = kTauRange, .default_value = 1000.0},
    TuningField{.name = "eval_interval", .kind = TuningFieldKind::kInteger,
                .help = "held-out metrics every E iterations, 0 = never", .range = kEvalIntervalRange,
                .default_value = 50.0},
    TuningField{.name = "seed", .kind = TuningFieldKind::kInteger, .help = "of the random generator",
                .default_value = 1.0},
    TuningField{.name = "rmsprop_initial_mean_square", .kind = TuningFieldKind::kReal,
                .help = "RMSprop's starting mean square (1 as TensorFlow 1)", .range = kRmspropInitialMeanSquareRange,
                .default_value = 1.0},
    TuningField{.name = "nonfinite_retries", .kind = TuningFieldKind::kInteger,
                .help = "roll-backs of a non-finite step before the session fails", .range = kNonfiniteRetriesRange,
                .default_value = 0.0},
    TuningField{.name = "preset", .kind = TuningFieldKind::kText,
                .help = "fast, balanced, accurate (Adam, a third of the paper's captures or fewer) or paper (the "
                        "defaults) (docs/presets.md); explicit flags win"},
    TuningField{.name = "max_captures", .kind = TuningFieldKind::kInteger,
                .help = "budget: at most this many captures; fewer iterations if needed; unset = no limit",
                .range = kMaxCapturesRange},
    TuningField{.name = "max_rig_minutes", .kind = TuningFieldKind::kReal,
                .help = "budget: at most this many rig minutes at --capture-rate; unset = no limit",
                .range = kMaxRigMinutesRange},
    TuningField{.name = "capture_rate_hz", .kind = TuningFieldKind::kReal,
                .help = "frames per second the rig sustains, for rig minutes", .range = kCaptureRateRange,
                .default_value = kDefaultCaptureRateHz, .flag_alias = "capture-rate"},
    TuningField{.name = "penalty_table", .kind = TuningFieldKind::kMessage,
                .help = "the table of penalty \"table\", by value (--penalty table:FILE.json fills it)"},
    TuningField{.name = "until_converged", .kind = TuningFieldKind::kBool,
                .help = "stop when the held-out exact fraction has stopped improving (docs/presets.md)",
                .default_value = false},
    TuningField{.name = "convergence_window", .kind = TuningFieldKind::kInteger,
                .help = "iterations without progress before it stops", .range = kConvergenceWindowRange,
                .default_value = 200.0},
    TuningField{.name = "convergence_margin", .kind = TuningFieldKind::kReal,
                .help = "least progress of the exact fraction over the window", .range = kConvergenceMarginRange,
                .default_value = 0.005},
    TuningField{.name = "jacobian_change", .kind = TuningFieldKind::kReal,
                .help = "adaptive probing: re-measure at this RMS pattern change, 0 = off",
                .range = kJacobianChangeRange, .default_value = 0.0},
};

// The row of a field, at compile time: a name with no row does not compile.
consteval const TuningField& TuningFieldNamed(std::string_view name) {
  for (const TuningField& field : kTuningFields)
    if (field.name == name) return field;
  throw "no TuningSpec field of that name in kTuningFields";
}

// A field's default as core holds it (SessionSpec's initialisers).
template <class T>
consteval T TuningDefault(std::string_view name) {
  return static_cast<T>(TuningFieldNamed(name).default_value.number);
}

// The row of a field at run time (the CLI's flags by name); nullptr without one.
inline const TuningField* FindTuningField(std::string_view name) {
  for (const TuningField& field : kTuningFields)
    if (field.name == name) return &field;
  return nullptr;
}

}  // namespace sltune::core
