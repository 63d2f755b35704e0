// Named session presets (issue 7 section 2, issue 18): `fast`, `balanced`,
// `accurate` (the tuned schedule) and `paper` (the paper's schedule, which is
// also the defaults).
//
// A preset is a set of SessionSpec field values for the schedule and the
// optimiser (how many iterations, how often the Jacobian and the ground truth
// are re-measured, the refinement stage, the optimiser and its learning
// rate). It sets nothing else: the penalty, decoder, K ... stay the defaults
// (or what the user gives). Where a session names a
// preset, the server starts from the defaults, applies the preset, then every
// field the user set explicitly: explicit fields always win.
//
// The definitions live here, in one place, so the docs (docs/presets.md), the
// server, the tests and the sweep that measures them (docs/tradeoffs.md) all
// use the same numbers.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "sltune/core/status.h"
#include "sltune/core/tuning.h"

namespace sltune::core {

struct SessionPreset {
  std::string name;     // "fast", "balanced", "accurate", "paper"
  std::string summary;  // one line for people
  // The fields it sets; unset = the field keeps its value.
  std::optional<int> iterations;
  std::optional<int> jacobian_interval;
  std::optional<int> ground_truth_interval;
  std::optional<int> refinement_iterations;
  std::optional<double> refinement_tau;
  std::optional<OptimizerOptions::Kind> optimizer;
  std::optional<double> learning_rate;

  // Sets every field the preset has on *spec (which the caller then overrides
  // with its explicit fields).
  void ApplyTo(SessionSpec* spec) const;
  // The defaults with this preset applied.
  SessionSpec Spec() const;
  // "optimizer adam, learning_rate 0.01, iterations 300, jacobian_interval 30, ground_truth_interval 100".
  std::string Describe() const;
};

// The presets, in order of increasing cost: fast, balanced, accurate, paper.
const std::vector<SessionPreset>& SessionPresets();
// "fast, balanced, accurate, paper".
std::string SessionPresetNames();
// A preset by name, in any case ("Balanced"). Unknown: INVALID_ARGUMENT
// naming the allowed names.
StatusOr<SessionPreset> FindSessionPreset(std::string_view name);

}  // namespace sltune::core
