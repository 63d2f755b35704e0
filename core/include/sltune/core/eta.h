// The time a tuning session has left, from the rates it has measured (issue 17).
//
// The one ETA of sltune: the daemon feeds it each finished iteration and sends
// its answer in IterationEvent.eta_s and Session.eta_s; clients show that.
//
// An iteration's cost is not steady: a Jacobian probe every jacobian_interval
// iterations, the ground truth every ground_truth_interval, the held-out
// evaluation every eval_interval and a checkpoint every checkpoint_interval
// cost several times a plain iteration, so the last few iterations say little.
// The model: seconds left for iterations [done, total) =
//     (total - done) x base
//   + (Jacobians scheduled in [done, total)) x t_jacobian
//   + (ground truths scheduled in [done, total)) x t_ground_truth,
// where
//   - t_jacobian, t_ground_truth: the mean phase time (PhaseTimes) of the
//     iterations within the window below that ran the phase (their index a
//     multiple of its interval, or a nonzero time: a re-measured Jacobian);
//     each mean keeps at least its latest sample when the window has none;
//   - base: the mean over the window of wall - jacobian_s - ground_truth_s,
//     which holds everything else (capture, compute, evaluation, checkpoints,
//     the daemon's bookkeeping);
//   - the window: the iterations with an index in the last W, W the smallest
//     multiple of the evaluation and checkpoint periods (their LCM) that is
//     at least max(32, 2 x the longer period), so that it holds each spike an
//     integral number of times; when that exceeds kMaxWindow,
//     min(max(32, 2 x the longer period), kMaxWindow).
// A change of rate is followed within W iterations. The counts of phases
// still to run are exact (as in cost.h), not (total - done) / interval, so for
// a steady rig the error is what a window leaves out of the spikes to come
// (e.g. a session's extra evaluation at its last iteration).
//
// Domain: an iteration with a non-finite, negative or absurd (> kMaxSeconds)
// time gives no timing (its index still counts as done); an index below 0,
// at or above total, or not above the previous one is ignored; intervals <= 0
// mean "never". The answer is finite and >= 0: 0 means unknown (no timing yet,
// or a phase that is still to run has not been timed: e.g. the Jacobian after a
// restore from a checkpoint, which carries it) or nothing left.
//
// Wall time is the caller's to measure and must leave out what is not running
// time: the daemon restarts its tick when a session resumes from a pause and
// when a run (a restart from a checkpoint) begins, and uses one estimator per
// run.
#pragma once

#include <deque>
#include <utility>

namespace sltune::core {

struct EtaSchedule {
  int jacobian_interval = 15;
  int ground_truth_interval = 50;
  int eval_interval = 50;        // 0 = never
  int checkpoint_interval = 50;  // 0 = never
  int total_iterations = 0;      // the session's, the refinement stage included
};

class EtaEstimator {
 public:
  static constexpr int kMaxWindow = 4096;     // iterations
  static constexpr double kMaxSeconds = 1e7;  // per iteration or phase (116 days)

  explicit EtaEstimator(const EtaSchedule& schedule);

  // Iteration `index` (0-based) finished, `wall_s` after the previous one did
  // (or after the run began), of which its Jacobian took `jacobian_s` and its
  // ground truth `ground_truth_s` (0 when the phase did not run).
  void Add(int index, double wall_s, double jacobian_s, double ground_truth_s);

  // Seconds to finish the iterations after the last one added; 0 = unknown.
  double SecondsLeft() const;

  int window() const { return window_; }

 private:
  // (index, seconds) of the samples in the window, oldest first.
  using Samples = std::deque<std::pair<int, double>>;
  void Trim(Samples& samples, bool keep_latest) const;

  EtaSchedule schedule_;
  int window_ = 32;
  int last_index_ = -1;  // the last iteration added
  Samples base_, jacobian_, ground_truth_;
};

}  // namespace sltune::core
