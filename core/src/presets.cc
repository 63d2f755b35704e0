#include "sltune/core/presets.h"

namespace sltune::core {

void SessionPreset::ApplyTo(SessionSpec* spec) const {
  if (iterations) spec->iterations = *iterations;
  if (jacobian_interval) spec->jacobian_interval = *jacobian_interval;
  if (ground_truth_interval) spec->ground_truth_interval = *ground_truth_interval;
  if (refinement_iterations) spec->refinement_iterations = *refinement_iterations;
  if (refinement_tau) spec->refinement_tau = *refinement_tau;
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
  if (iterations) add("iterations", std::to_string(*iterations));
  if (jacobian_interval) add("jacobian_interval", std::to_string(*jacobian_interval));
  if (ground_truth_interval) add("ground_truth_interval", std::to_string(*ground_truth_interval));
  if (refinement_iterations) add("refinement_iterations", std::to_string(*refinement_iterations));
  if (refinement_tau) add("refinement_tau", FormatNumber(*refinement_tau));
  return out;
}

const std::vector<SessionPreset>& SessionPresets() {
  // The schedule fields only; see docs/presets.md for what each costs and
  // what it measured. balanced states the defaults (the paper's schedule), so
  // naming it changes nothing but documents the choice.
  static const std::vector<SessionPreset> presets = [] {
    std::vector<SessionPreset> p(3);
    p[0].name = "fast";
    p[0].summary = "a third of the iterations, Jacobian and ground truth refreshed half as often";
    p[0].iterations = 300;
    p[0].jacobian_interval = 30;
    p[0].ground_truth_interval = 100;
    p[0].refinement_iterations = 0;
    p[1].name = "balanced";
    p[1].summary = "the paper's schedule (the defaults): 1000 iterations, Jacobian every 15, ground truth every 50";
    p[1].iterations = 1000;
    p[1].jacobian_interval = 15;
    p[1].ground_truth_interval = 50;
    p[1].refinement_iterations = 0;
    p[2].name = "accurate";
    p[2].summary = "1500 iterations, a fresher Jacobian (every 10), then 300 refinement iterations at tau 1000";
    p[2].iterations = 1500;
    p[2].jacobian_interval = 10;
    p[2].ground_truth_interval = 50;
    p[2].refinement_iterations = 300;
    p[2].refinement_tau = 1000.0;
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
  for (const SessionPreset& p : SessionPresets())
    if (p.name == name) return p;
  return InvalidArgument("preset must be one of " + SessionPresetNames() + ", got '" + std::string(name) + "'");
}

}  // namespace sltune::core
