#include "sltune/core/convergence.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "sltune/core/format_number.h"
#include "sltune/core/range_check.h"

namespace sltune::core {
namespace {

std::string ExactPercent(double fraction) {
  char text[32];
  std::snprintf(text, sizeof(text), "%.1f%%", 100.0 * fraction);
  return text;
}

}  // namespace

Status ConvergenceRule::Check() const {
  SLTUNE_RETURN_IF_ERROR(
      CheckInRange("session convergence_window", window, kConvergenceWindowRange));
  SLTUNE_RETURN_IF_ERROR(
      CheckInRange("session convergence_margin", margin, kConvergenceMarginRange));
  return Status::Ok();
}

bool ConvergenceMonitor::Add(int iteration, double exact) {
  if (converged()) return true;
  if (!history_.empty() && iteration <= history_.back().iteration) return false;
  // A non-finite score (no valid pixel) is no evidence either way.
  if (!std::isfinite(exact)) return false;
  history_.push_back({iteration, exact});
  const int boundary = iteration - rule_.window;
  double best_before = -1.0, best_recent = -1.0;
  for (const Evaluation& e : history_) {
    double& best = e.iteration <= boundary ? best_before : best_recent;
    best = std::max(best, e.exact);
  }
  if (best_before < 0.0 || best_recent < 0.0) return false;
  if (best_recent > best_before + rule_.margin) return false;
  converged_at_ = iteration;
  reason_ = "converged at iteration " + std::to_string(iteration) +
            ": the held-out exact fraction's best in the last " + std::to_string(rule_.window) +
            " iterations (" + ExactPercent(best_recent) + ") is within " +
            FormatNumber(100.0 * rule_.margin) + " points of its best before them (" +
            ExactPercent(best_before) + ")";
  return true;
}

void ConvergenceMonitor::Restore(const std::vector<Evaluation>& history) {
  history_.clear();
  converged_at_ = -1;
  reason_.clear();
  for (const Evaluation& e : history) Add(e.iteration, e.exact);
}

}  // namespace sltune::core
