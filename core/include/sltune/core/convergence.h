// Stopping a tuning session when it has converged (TuningSpec.until_converged).
//
// The rule, on the held-out exact fraction that the job measures every
// eval_interval iterations (tuning.h): after an evaluation at iteration i,
//   best_before = the best exact fraction of the evaluations at iterations <= i - window,
//   best_recent = the best of those in (i - window, i];
// the session has converged when best_recent <= best_before + margin, that is
// when the last `window` iterations did not beat the best before them by more
// than `margin`. Nothing is decided before an evaluation at i - window or
// earlier exists, so the earliest stop is at the first evaluation at or after
// iteration `window`. Using the best (not the latest) value on both sides
// makes one noisy evaluation neither stop a session nor keep it going.
#pragma once

#include <string>
#include <vector>

#include "sltune/core/limits.h"
#include "sltune/core/status.h"

namespace sltune::core {

struct ConvergenceRule {
  int window = 200;       // iterations, kConvergenceWindowRange
  double margin = 0.005;  // of the exact fraction (0.005 = half a point), kConvergenceMarginRange
  Status Check() const;
};

class ConvergenceMonitor {
 public:
  struct Evaluation {
    int iteration = 0;
    double exact = 0.0;
  };
  explicit ConvergenceMonitor(ConvergenceRule rule = {}) : rule_(rule) {}

  // One held-out evaluation, at increasing iterations (an evaluation at an
  // iteration not after the last one replaces nothing and is ignored).
  // Returns converged().
  bool Add(int iteration, double exact);
  bool converged() const { return converged_at_ >= 0; }
  // The iteration of the evaluation that decided it; -1 before.
  int converged_at() const { return converged_at_; }
  // "converged at iteration 650: the held-out exact fraction's best in the last
  // 200 iterations (91.3%) is within 0.5 points of its best before them (91.1%)".
  const std::string& reason() const { return reason_; }

  const std::vector<Evaluation>& history() const { return history_; }
  // Replays a history (a checkpoint's); Add's rules apply.
  void Restore(const std::vector<Evaluation>& history);

 private:
  ConvergenceRule rule_;
  std::vector<Evaluation> history_;
  int converged_at_ = -1;
  std::string reason_;
};

}  // namespace sltune::core
