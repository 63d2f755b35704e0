#include "sltune/core/presets.h"

#include <algorithm>
#include <cctype>

#include "sltune/core/shown.h"

namespace sltune::core {

void SessionPreset::ApplyTo(SessionSpec* spec) const {
  if (iterations) spec->iterations = *iterations;
  if (jacobian_interval) spec->jacobian_interval = *jacobian_interval;
  if (ground_truth_interval) spec->ground_truth_interval = *ground_truth_interval;
  if (refinement_iterations) spec->refinement_iterations = *refinement_iterations;
  if (refinement_tau) spec->refinement_tau = *refinement_tau;
  if (optimizer) spec->optimizer.kind = *optimizer;
  if (learning_rate) spec->optimizer.learning_rate = *learning_rate;
}

SessionSpec SessionPreset::Spec() const {
  SessionSpec spec;
  ApplyTo(&spec);
  return spec;
}

std::string SessionPreset::Describe() const {
  std::string out;
  auto add = [&out](const char* field, const std::string& value) {
    out += (out.empty() ? "" : ", ") + std::string(field) + " " + value;
  };
  if (optimizer) add("optimizer", OptimizerKindName(*optimizer));
  if (learning_rate) add("learning_rate", FormatNumber(*learning_rate));
  if (iterations) add("iterations", std::to_string(*iterations));
  if (jacobian_interval) add("jacobian_interval", std::to_string(*jacobian_interval));
  if (ground_truth_interval) add("ground_truth_interval", std::to_string(*ground_truth_interval));
  if (refinement_iterations) add("refinement_iterations", std::to_string(*refinement_iterations));
  if (refinement_tau) add("refinement_tau", FormatNumber(*refinement_tau));
  return out;
}

const std::vector<SessionPreset>& SessionPresets() {
  // See docs/presets.md for what each costs and what it measured, and
  // docs/tradeoffs.md for the sweep that chose them (issue 18): Adam at a
  // learning rate of 0.01 reaches in 150 iterations what the paper's RMSprop
  // (1e-3, initial mean square 1) reaches in 1000, and re-measuring the
  // Jacobian every 30 and the ground truth every 100 iterations costs nothing
  // measurable. `paper` states the defaults, so naming it changes nothing.
  static const std::vector<SessionPreset> presets = [] {
    using Kind = OptimizerOptions::Kind;
    auto tuned = [](const char* name, const char* summary, int iterations) {
      SessionPreset p;
      p.name = name;
      p.summary = summary;
      p.optimizer = Kind::kAdam;
      p.learning_rate = 0.01;
      p.iterations = iterations;
      p.jacobian_interval = 30;
      p.ground_truth_interval = 100;
      p.refinement_iterations = 0;
      return p;
    };
    std::vector<SessionPreset> p;
    p.push_back(tuned("fast", "Adam at 0.01, 150 iterations, Jacobian every 30, ground truth every 100", 150));
    p.push_back(tuned("balanced", "Adam at 0.01, 300 iterations, Jacobian every 30, ground truth every 100", 300));
    p.push_back(tuned("accurate", "Adam at 0.01, 600 iterations, Jacobian every 30, ground truth every 100", 600));
    SessionPreset paper;
    paper.name = "paper";
    paper.summary = "the paper's schedule (the defaults): RMSprop at 1e-3, 1000 iterations, Jacobian every 15, ground truth every 50";
    paper.optimizer = Kind::kRmsprop;
    paper.learning_rate = 1e-3;
    paper.iterations = 1000;
    paper.jacobian_interval = 15;
    paper.ground_truth_interval = 50;
    paper.refinement_iterations = 0;
    p.push_back(paper);
    return p;
  }();
  return presets;
}

std::string SessionPresetNames() {
  std::string names;
  for (const SessionPreset& p : SessionPresets()) names += (names.empty() ? "" : ", ") + p.name;
  return names;
}

StatusOr<SessionPreset> FindSessionPreset(std::string_view name) {
  // Any case: "Balanced" is balanced (the names differ in more than case).
  const auto same = [](std::string_view a, std::string_view b) {
    return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
             return std::tolower(static_cast<unsigned char>(x)) == std::tolower(static_cast<unsigned char>(y));
           });
  };
  for (const SessionPreset& p : SessionPresets())
    if (same(p.name, name)) return p;
  return InvalidArgument("preset must be one of " + SessionPresetNames() + ", got " + Shown(name));
}

}  // namespace sltune::core
