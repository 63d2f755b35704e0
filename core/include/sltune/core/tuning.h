// Optical SGD: the tuning job (paper Fig. 3 right, Sections 3-4).
//
// A controller in the COLMAP sense: Run() does the whole session on the
// caller's thread, checking for Pause()/Stop() between iterations and calling
// the per-iteration callback. It touches the rig only through ImagingSystem
// (project, capture): ground truth, Jacobian probes and training images all
// come from captures.
//
// One iteration i:
//   - i % ground_truth_interval == 0: ground truth through the rig (two
//     cross-validated many-pattern schemes, ground_truth.h);
//   - i % shift_interval == 0: a new random circular shift s, shared by all K
//     patterns; the ground truth follows numerically, g' = (g - s) mod N;
//   - project and capture the K shifted patterns;
//   - i % jacobian_interval == 0 (or, with adaptive probing, when the
//     patterns have moved by jacobian_change RMS since the last probe, and at
//     the latest jacobian_interval iterations after it): the image Jacobian at
//     the projected patterns, by strided probes (jacobian.h), with this
//     capture as their base image; the first one also checks the column
//     support against the stride B;
//   - a random minibatch of
//     training rows; loss and gradients (loss.h); pattern gradient = direct term
//     + image gradient chained with the measured Jacobian; optimiser steps;
//     constraints (band limit, clamp);
//   - every eval_interval iterations: metrics on held-out rows (never trained
//     on); with until_converged, they decide when the session has converged
//     (convergence.h) and the job finishes there, before `iterations`.
// After `iterations`, an optional refinement stage of refinement_iterations at
// temperature refinement_tau continues with the same optimiser state.
//
// Checkpoint() captures everything the next iteration depends on (patterns,
// decoder parameters, both optimisers, the RNG, the iteration, the shift, the
// current ground truth and Jacobian), so a job restored from it and driven by
// the same rig makes exactly the calls, and computes exactly the numbers, the
// uninterrupted job would have.
#pragma once

#include <atomic>
#include <concepts>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <random>
#include <span>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "sltune/core/convergence.h"
#include "sltune/core/decoder.h"
#include "sltune/core/ground_truth.h"
#include "sltune/core/imaging.h"
#include "sltune/core/jacobian.h"
#include "sltune/core/metrics.h"
#include "sltune/core/optimizer.h"
#include "sltune/core/pattern_set.h"
#include "sltune/core/penalty.h"
#include "sltune/core/tuning_fields.h"

namespace sltune::core {

// The tuning job's settings: TuningSpec's fields (tuning_fields.h, whose rows
// hold each one's range and default) where core keeps them.
struct SessionSpec {
  int num_patterns = TuningDefault<int>("num_patterns");  // K, at most kMaxPatterns
  // ParsePenalty spec, or "table" with penalty_table.
  std::string penalty{TuningFieldNamed("penalty").default_value.text};
  std::optional<PenaltyTableValues> penalty_table;  // the table of penalty "table", by value
  DecoderSpec decoder{DecoderKind::kZnccNN, 5};     // the row's "zncc-nn5"
  double tau = TuningDefault<double>("tau");        // softmax temperature
  // learning_rate, lr_decay_every, lr_decay_factor, rmsprop_initial_mean_square
  // (RMSprop, lr 1e-3 halved every 350 iterations).
  OptimizerOptions optimizer;
  int iterations = TuningDefault<int>("iterations");
  double minibatch_fraction = TuningDefault<double>("minibatch_fraction");  // of the training rows
  double holdout_fraction = TuningDefault<double>("holdout_fraction");      // rows kept out of training for metrics
  JacobianSpec jacobian;  // jacobian_stride (B = 7), jacobian_step, jacobian_samples, jacobian_hadamard
  int jacobian_interval = TuningDefault<int>("jacobian_interval");
  int ground_truth_interval = TuningDefault<int>("ground_truth_interval");
  int shift_interval = TuningDefault<int>("shift_interval");         // iterations between circular shifts
  bool circular_shifts = TuningDefault<bool>("circular_shifts");     // off: shift 0 always
  double band_limit = TuningDefault<double>("band_limit");           // fraction of Nyquist
  // Uniform initial patterns, 0 <= low <= high <= 1.
  double init_low = TuningDefault<double>("init_low"), init_high = TuningDefault<double>("init_high");
  int refinement_iterations = TuningDefault<int>("refinement_iterations");  // extra iterations at refinement_tau
  double refinement_tau = TuningDefault<double>("refinement_tau");
  int eval_interval = TuningDefault<int>("eval_interval");  // held-out metrics every E iterations, 0 = never
  std::uint64_t seed = TuningDefault<std::uint64_t>("seed");
  // Non-finite guard (a NaN/Inf pixel, loss or gradient in a step).
  // 0: the session stops with FAILED_PRECONDITION and the reason. n > 0: the
  // step is rolled back instead (patterns, weights and optimiser moments
  // untouched, the Jacobian re-measured) and the iteration retried with both
  // learning rates halved; after n consecutive roll-backs the session stops
  // with the reason. Halvings persist (and are checkpointed).
  int nonfinite_retries = TuningDefault<int>("nonfinite_retries");
  // Stop when converged (convergence.h) instead of after every iteration;
  // `iterations` stays the most it runs. Needs eval_interval > 0, a held-out
  // share and convergence.window >= eval_interval. The refinement stage, if
  // any, is skipped once converged.
  bool until_converged = TuningDefault<bool>("until_converged");
  ConvergenceRule convergence;  // convergence_window, convergence_margin
  // Adaptive probing: > 0 re-measures the Jacobian as soon as the RMS change
  // of the K x N pattern values since the last probe reaches it, and at the
  // latest jacobian_interval iterations after that probe; 0 (the paper's)
  // probes every jacobian_interval iterations.
  double jacobian_change = TuningDefault<double>("jacobian_change");

  // Every field in its row's range, in the rows' order, then the rules that
  // tie fields together; messages name the API's field ("spec.tau must be in
  // (0, 1e+06], got -1"), as CheckTuningField writes them.
  Status Check() const;
  int total_iterations() const { return iterations + refinement_iterations; }
  // "" unless until_converged can never end this session early: a stop at
  // iteration i needs an evaluation at i - convergence.window or before (the
  // first is at 0), so the last evaluation before the refinement stage must
  // be at window or later. Then the warning says so and what would do (the
  // dry run's note and the session's warning at its creation show it).
  std::string UntilConvergedWarning() const;
};

// SessionSpec's number and bool fields by their row's name (tuning_fields.h),
// in proto order: the one line per field that SessionSpec::Check, the
// server's copy from the wire (ResolveSpec) and to it (ToProto) all walk.
// `visit(name, member)` gets a reference to an int, std::int64_t,
// std::uint64_t, double or bool; Spec is SessionSpec or const SessionSpec.
// Not here: the text, choice and message fields (penalty, penalty_table,
// decoder, optimizer, preset), which have their own parsers, and the
// capture budget's fields (CaptureBudget). tests/server/spec_convert_test.cc
// fails when a row of kind integer, real or bool is in neither place.
template <typename Spec, typename Visit>
  requires std::same_as<std::remove_const_t<Spec>, SessionSpec>
void VisitPlainTuningFields(Spec& spec, Visit&& visit) {
  visit("num_patterns", spec.num_patterns);
  visit("tau", spec.tau);
  visit("learning_rate", spec.optimizer.learning_rate);
  visit("lr_decay_every", spec.optimizer.decay_every);
  visit("lr_decay_factor", spec.optimizer.decay_factor);
  visit("iterations", spec.iterations);
  visit("minibatch_fraction", spec.minibatch_fraction);
  visit("holdout_fraction", spec.holdout_fraction);
  visit("jacobian_stride", spec.jacobian.stride);
  visit("jacobian_step", spec.jacobian.step);
  visit("jacobian_samples", spec.jacobian.samples);
  visit("jacobian_hadamard", spec.jacobian.hadamard);
  visit("jacobian_interval", spec.jacobian_interval);
  visit("ground_truth_interval", spec.ground_truth_interval);
  visit("shift_interval", spec.shift_interval);
  visit("circular_shifts", spec.circular_shifts);
  visit("band_limit", spec.band_limit);
  visit("init_low", spec.init_low);
  visit("init_high", spec.init_high);
  visit("refinement_iterations", spec.refinement_iterations);
  visit("refinement_tau", spec.refinement_tau);
  visit("eval_interval", spec.eval_interval);
  visit("seed", spec.seed);
  visit("rmsprop_initial_mean_square", spec.optimizer.rmsprop_initial_mean_square);
  visit("nonfinite_retries", spec.nonfinite_retries);
  visit("until_converged", spec.until_converged);
  visit("convergence_window", spec.convergence.window);
  visit("convergence_margin", spec.convergence.margin);
  visit("jacobian_change", spec.jacobian_change);
}

// A TuningSpec field's range check (tuning_fields.h): "spec.NAME must be in
// RANGE, got VALUE", core's one range check (range_check.h) with the row's
// name and range. A row without an integer (or real) range refuses every
// value with INTERNAL: a test of the rows catches that.
Status CheckTuningField(const TuningField& field, long long value);
Status CheckTuningField(const TuningField& field, double value);
template <std::integral T>  // int, std::int64_t: no ambiguity between the two above
Status CheckTuningField(const TuningField& field, T value) {
  return CheckTuningField(field, static_cast<long long>(value));
}
// The same for init_high and the like, whose low end is another field's value.
Status CheckTuningField(const TuningField& field, double value, double low_field_value);

// The session's penalty: "table" from penalty_table (refused without one),
// any other spec through ParsePenalty (a "table:PATH" spec needs `reader`;
// the daemon passes none, so it never opens a file a client names).
StatusOr<Penalty> MakeSessionPenalty(const SessionSpec& spec, const TextFileReader& reader = {});

// Seconds spent per phase in one iteration.
struct PhaseTimes {
  double capture = 0, jacobian = 0, ground_truth = 0, compute = 0;
};

struct IterationReport {
  int iteration = 0;                     // 0-based, counts the refinement stage too
  double loss = 0.0;                     // training loss of this minibatch (loss.h)
  double learning_rate = 0.0;
  double tau = 0.0;
  int shift = 0;
  PhaseTimes times;
  long long captures = 0;                // images captured so far in this job (all phases)
  bool has_metrics = false;              // held-out metrics computed this iteration
  CorrespondenceMetrics heldout;
  std::int64_t ground_truth_pixels = 0;  // valid pixels of the current ground truth
  std::string warning;                   // e.g. the auto-stride check of the first Jacobian; "" = none
  int rollbacks = 0;                     // non-finite attempts of this iteration rolled back (guard)
  bool jacobian_probed = false;          // the Jacobian was measured in this iteration
  bool converged = false;                // this iteration's evaluation ended the session (until_converged)
};

class TuningJob {
 public:
  using Callback = std::function<void(const IterationReport&)>;

  // Borrows `system`, which must outlive the job. Initialises the patterns
  // (uniform [init_low, init_high], constrained) and the decoder (identity).
  static StatusOr<std::unique_ptr<TuningJob>> Create(const SessionSpec& spec, ImagingSystem& system,
                                                     const TextFileReader& reader = {});
  // A job that continues from a checkpoint; the spec must be the one it was made with.
  static StatusOr<std::unique_ptr<TuningJob>> Restore(const SessionSpec& spec, ImagingSystem& system,
                                                      std::string_view checkpoint,
                                                      const TextFileReader& reader = {});

  // A warm start: before the first iteration, replaces the initial patterns
  // (K x N must match the spec's num_patterns and the rig's columns) and,
  // when `decoder_params` is not empty, the decoder's weights (their count
  // must match the spec's decoder). The patterns (values in [0, 1]) are
  // loaded bit for bit; this spec's band limit applies after the first step,
  // as after every step. The optimisers start afresh.
  // Refused after iteration 0, naming what does not match.
  Status StartFrom(const PatternSet& patterns, std::span<const float> decoder_params);

  void SetCallback(Callback callback) { callback_ = std::move(callback); }
  // Test and experiment hook: where the Jacobian comes from instead of the
  // optical probes (e.g. an oracle built on the simulator for the paper's
  // "model-free costs little" comparison). Never set by sessions.
  using JacobianSource =
      std::function<StatusOr<SparseJacobian>(const PatternSet& projected, std::span<const float> correspondence)>;
  void SetJacobianSource(JacobianSource source) { jacobian_source_ = std::move(source); }

  // Runs until every iteration is done, Stop() is called, or an error (a
  // failing capture, a non-finite value about to enter the patterns or
  // weights). Pause() blocks Run() between iterations until Resume() or Stop().
  // Returns OK when finished or stopped. Safe to call Pause/Resume/Stop from
  // other threads, and from the callback.
  Status Run();
  // Runs at most `count` more iterations (for tests and stepping).
  Status RunIterations(int count);
  // Called on Run()'s thread each time a Pause() takes effect: the iteration
  // in flight is done and Run() is about to wait, at iteration(). Not called
  // when Stop() came first. Set it before Run().
  using PausedCallback = std::function<void(int iteration)>;
  void SetPausedCallback(PausedCallback callback) { paused_callback_ = std::move(callback); }
  void Pause();
  void Resume();
  void Stop();
  bool finished() const { return iteration_ >= spec_.total_iterations() || convergence_.converged(); }
  // until_converged: whether, and why, the session converged before its last iteration.
  bool converged() const { return convergence_.converged(); }
  const std::string& converged_reason() const { return convergence_.reason(); }
  // Jacobian probes measured by this job (and the job it was restored from).
  int jacobian_probes() const { return jacobian_probes_; }
  bool stopped() const { return stop_.load(); }
  // Learning-rate halvings done by the non-finite guard so far.
  int learning_rate_halvings() const { return lr_halvings_; }

  int iteration() const { return iteration_; }
  const SessionSpec& spec() const { return spec_; }
  const PatternSet& patterns() const { return patterns_; }
  const Decoder& decoder() const { return decoder_; }
  const GroundTruth& ground_truth() const { return ground_truth_; }
  long long captures() const { return captures_; }

  // Everything needed to continue bit-exactly (binary, checksummed).
  std::string Checkpoint() const;

 private:
  TuningJob(const SessionSpec& spec, ImagingSystem& system, Penalty penalty, Decoder decoder);
  Status Init();
  Status RestoreFrom(std::string_view checkpoint);
  // One iteration (Step), in named phases.
  Status Step();
  Status StepGuarded();
  struct StepGradients {
    double loss = 0.0;
    std::vector<float> d_patterns, d_params;  // the pattern gradient with the image term chained in
  };
  Status RefreshGroundTruth(IterationReport* report);
  Status CaptureTraining(const PatternSet& projected, std::vector<float>* images, IterationReport* report);
  Status RefreshJacobian(const PatternSet& projected, const std::vector<float>& images, IterationReport* report);
  bool JacobianDue() const;
  std::vector<int> DrawMinibatch();
  // The K images and the shifted ground truth of some camera rows, laid out
  // [k][r][x] and [r][x] (the minibatch, or the held-out rows).
  void GatherRows(const std::vector<float>& images, const std::vector<int>& which, std::vector<float>* rows_images,
                  std::vector<float>* rows_truth) const;
  StatusOr<StepGradients> ComputeGradients(const std::vector<float>& images, const std::vector<int>& rows, double tau);
  Status EvaluateHeldOut(const std::vector<float>& images, IterationReport* report);
  Status CheckGradientsFinite(const StepGradients& gradients);
  Status Update(const StepGradients& gradients);
  void NoteStateAndRollbacks(IterationReport* report);
  Status Capture(const PatternSet& patterns, std::vector<float>* images);
  bool WaitWhilePaused();

  SessionSpec spec_;
  ImagingSystem& system_;
  Penalty penalty_;
  Decoder decoder_;
  PatternSet patterns_;
  Optimizer pattern_optimizer_;
  Optimizer decoder_optimizer_;
  std::mt19937_64 rng_;
  int iteration_ = 0;
  int shift_ = 0;
  long long captures_ = 0;
  int lr_halvings_ = 0;       // guard: learning-rate halvings so far (checkpointed)
  int rollbacks_ = 0;         // guard: consecutive roll-backs of the current iteration
  std::string rollback_reason_;
  bool nonfinite_ = false;    // set by Step() when it refuses a non-finite value
  GroundTruth ground_truth_;
  SparseJacobian jacobian_;
  int jacobian_probes_ = 0;         // checkpointed
  int last_probe_iteration_ = -1;   // adaptive probing (checkpointed)
  PatternSet probe_patterns_;       // the (unshifted) patterns at that probe
  ConvergenceMonitor convergence_;  // until_converged (its history is checkpointed)
  std::vector<int> train_rows_, holdout_rows_;
  Callback callback_;
  PausedCallback paused_callback_;
  JacobianSource jacobian_source_;

  std::atomic<bool> stop_{false};
  std::mutex pause_mutex_;
  std::condition_variable pause_cv_;
  bool paused_ = false;
};

}  // namespace sltune::core
