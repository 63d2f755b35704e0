#include "sltune/core/cost.h"

#include <algorithm>
#include <cmath>

#include "sltune/core/ground_truth.h"
#include "sltune/core/pattern_set.h"
#include "sltune/core/range_check.h"
#include "numbers.h"

namespace sltune::core {
namespace {

// Calibration of the compute estimate (docs/presets.md, "Compute time"): a
// least-squares fit of seconds per iteration = minibatch pixels x (kPerPixel +
// kPerPixelColumnFeature x N x pK) to the compute time the issue-7 sweep
// measured, 2026-12-13, on this 2-core AMD EPYC while it was shared (load
// about 10, two sessions at once): 23 sessions of 400 iterations on sim:board,
// K = 3..8, ZNCC / ZNCC_p / ZNCC-NN_p, p = 1..7, held-out metrics every 50
// iterations included. The fit is within 0.65x-1.36x of every one of them. An
// idle machine is several times faster: the score products alone take 60.2 ms
// per step of 46080 pixels x 1024 x 20 there (docs/performance.md), 6.8x less
// than this fit's product term.
constexpr double kPerPixel = 6.5e-6;
constexpr double kPerPixelColumnFeature = 4.3e-10;

Status CheckProjectorColumns(int num_columns) {
  if (num_columns < kMinColumns || num_columns > kMaxColumns)
    return InvalidArgument("projector columns N must be in [" + std::to_string(kMinColumns) + ", " +
                           std::to_string(kMaxColumns) + "], got " + std::to_string(num_columns));
  return Status::Ok();
}

SessionSpec WithTotal(const SessionSpec& spec, int total) {
  SessionSpec out = spec;
  const int t = spec.total_iterations();
  const int refinement =
      t > 0 ? static_cast<int>(static_cast<std::int64_t>(total) * spec.refinement_iterations / t) : 0;
  out.refinement_iterations = refinement;
  out.iterations = total - refinement;
  return out;
}

std::string Minutes(double seconds) { return FormatNumber(std::round(seconds / 6.0) / 10.0); }

}  // namespace

StatusOr<int> GroundTruthCaptures(int num_columns) {
  SLTUNE_RETURN_IF_ERROR(CheckProjectorColumns(num_columns));
  const GroundTruthSpec gt = GroundTruthSpec::Default(num_columns);
  if (Status s = gt.Check(); !s.ok())
    return InvalidArgument("no ground truth for N = " + std::to_string(num_columns) + " columns: " + s.message());
  return gt.num_patterns();
}

StatusOr<CaptureCount> PredictCaptures(const SessionSpec& spec, int num_columns, int begin, int end) {
  SLTUNE_RETURN_IF_ERROR(spec.Check());
  auto gt = GroundTruthCaptures(num_columns);
  if (!gt.ok()) return gt.status();
  if (begin < 0 || begin > end || end > spec.total_iterations())
    return InvalidArgument("iteration range must satisfy 0 <= begin <= end <= total_iterations (" +
                           std::to_string(spec.total_iterations()) + "), got [" + std::to_string(begin) + ", " +
                           std::to_string(end) + ")");
  CaptureCount c;
  c.iterations = end - begin;
  c.training = static_cast<std::int64_t>(c.iterations) * spec.num_patterns;
  c.jacobian_acquisitions = static_cast<int>(Multiples(begin, end, spec.jacobian_interval));
  c.ground_truth_acquisitions = static_cast<int>(Multiples(begin, end, spec.ground_truth_interval));
  c.jacobian = static_cast<std::int64_t>(c.jacobian_acquisitions) *
               spec.jacobian.CapturesFor(spec.num_patterns, /*reuse_base=*/true);
  c.ground_truth = static_cast<std::int64_t>(c.ground_truth_acquisitions) * *gt;
  return c;
}

std::string CaptureCountNote(const SessionSpec& spec) {
  std::string note;
  if (spec.jacobian_change > 0)
    note += "adaptive probing: the Jacobian counts are the least, one every " + std::to_string(spec.jacobian_interval) +
            " iterations; it is re-measured sooner whenever the patterns move by " + FormatNumber(spec.jacobian_change) +
            " RMS";
  if (spec.until_converged) {
    const std::string cannot_stop = spec.UntilConvergedWarning();
    note += std::string(note.empty() ? "" : "; ") +
            (cannot_stop.empty() ? "until_converged: the counts are the most; the session stops earlier once "
                                   "converged (window " +
                                       std::to_string(spec.convergence.window) + ", margin " +
                                       FormatNumber(spec.convergence.margin) + ")"
                                 : "warning: " + cannot_stop);
  }
  return note;
}

StatusOr<CaptureCount> PredictCaptures(const SessionSpec& spec, int num_columns) {
  return PredictCaptures(spec, num_columns, 0, std::max(0, spec.total_iterations()));
}

StatusOr<double> EstimateComputeSeconds(const SessionSpec& spec, int num_columns, int width, int height) {
  SLTUNE_RETURN_IF_ERROR(spec.Check());
  SLTUNE_RETURN_IF_ERROR(CheckProjectorColumns(num_columns));
  if (width < 1 || height < 2)
    return InvalidArgument("the camera must be at least 1 x 2 pixels, got " + std::to_string(width) + " x " +
                           std::to_string(height));
  // The job's own row split (TuningJob::Init, Step).
  const int holdout = std::min(height - 1, static_cast<int>(std::lround(spec.holdout_fraction * height)));
  const int train = height - holdout;
  const int batch_rows = std::max(1, static_cast<int>(std::lround(spec.minibatch_fraction * train)));
  const double features = static_cast<double>(spec.decoder.neighborhood) * spec.num_patterns;
  const double pixels = static_cast<double>(batch_rows) * width;
  const double per_iteration = pixels * (kPerPixel + kPerPixelColumnFeature * num_columns * features);
  return per_iteration * spec.total_iterations();
}

std::string ComputeEstimateBasis() {
  return "estimate: minibatch pixels x (6.5e-6 s + 4.3e-10 s x N x pK) per iteration, fitted to the compute time of "
         "23 sweep sessions on a shared 2-core AMD EPYC (2026-12-13, within 0.65x-1.36x of each); excludes the Jacobian "
         "and ground-truth phases; an idle or faster machine takes several times less";
}

Status CaptureBudget::Check() const {
  if (max_captures)
    SLTUNE_RETURN_IF_ERROR(CheckTuningField(TuningFieldNamed("max_captures"), *max_captures));
  if (max_rig_minutes)
    SLTUNE_RETURN_IF_ERROR(CheckTuningField(TuningFieldNamed("max_rig_minutes"), *max_rig_minutes));
  return CheckTuningField(TuningFieldNamed("capture_rate_hz"), capture_rate_hz);
}

std::int64_t CaptureBudget::limit() const {
  std::int64_t out = max_captures.value_or(INT64_MAX);
  if (max_rig_minutes) {
    // The small relative slack keeps 0.1 min x 60 x 15 Hz = 90 from rounding to 89.
    const double frames = std::floor(*max_rig_minutes * 60.0 * capture_rate_hz * (1.0 + 1e-12));
    out = std::min<std::int64_t>(out, frames >= 9.0e18 ? INT64_MAX : static_cast<std::int64_t>(frames));
  }
  return out;
}

StatusOr<BudgetFit> FitToBudget(const SessionSpec& spec, int num_columns, const CaptureBudget& budget) {
  auto full = PredictCaptures(spec, num_columns);
  if (!full.ok()) return full.status();
  SLTUNE_RETURN_IF_ERROR(budget.Check());
  BudgetFit fit;
  fit.spec = spec;
  fit.captures = *full;
  if (!budget.active()) return fit;
  const std::int64_t limit = budget.limit();
  fit.limit = limit;
  if (full->total() <= limit) return fit;  // rule 1

  const int total = spec.total_iterations();
  const int min_total = std::min(total, kBudgetMinIterations);
  SessionSpec candidate = spec;
  for (;;) {
    // Rule 2: the largest T' in [0, T] that fits; captures are non-decreasing in T'.
    int lo = 0, hi = total;  // invariant: captures(lo) <= limit (0 iterations capture nothing) or lo == 0
    while (lo < hi) {
      const int mid = lo + (hi - lo + 1) / 2;
      auto c = PredictCaptures(WithTotal(candidate, mid), num_columns);
      if (!c.ok()) return c.status();
      if (c->total() <= limit) lo = mid; else hi = mid - 1;
    }
    if (lo >= min_total) {
      fit.spec = WithTotal(candidate, lo);
      auto c = PredictCaptures(fit.spec, num_columns);
      if (!c.ok()) return c.status();
      fit.captures = *c;
      fit.changed = true;
      fit.note = "budget " + std::to_string(limit) + " captures: " + std::to_string(lo) + " of " +
                 std::to_string(total) + " iterations";
      if (fit.spec.refinement_iterations > 0 || spec.refinement_iterations > 0)
        fit.note += " (" + std::to_string(fit.spec.refinement_iterations) + " refinement)";
      if (candidate.jacobian_interval != spec.jacobian_interval ||
          candidate.ground_truth_interval != spec.ground_truth_interval)
        fit.note += ", jacobian_interval " + std::to_string(candidate.jacobian_interval) +
                    ", ground_truth_interval " + std::to_string(candidate.ground_truth_interval);
      return fit;
    }
    // Rule 3: lengthen the free intervals together.
    const int jac_cap = std::max(spec.jacobian_interval, kBudgetMaxJacobianInterval);
    const int gt_cap = std::max(spec.ground_truth_interval, kBudgetMaxGroundTruthInterval);
    const int next_jac = budget.fixed_jacobian_interval ? candidate.jacobian_interval
                                                        : std::min(2 * candidate.jacobian_interval, jac_cap);
    const int next_gt = budget.fixed_ground_truth_interval ? candidate.ground_truth_interval
                                                           : std::min(2 * candidate.ground_truth_interval, gt_cap);
    if (next_jac == candidate.jacobian_interval && next_gt == candidate.ground_truth_interval) {
      // Rule 4: the minimal schedule does not fit.
      auto minimal = PredictCaptures(WithTotal(candidate, min_total), num_columns);
      if (!minimal.ok()) return minimal.status();
      const std::int64_t need = minimal->total();
      return InvalidArgument(
          "the budget of " + std::to_string(limit) + " captures (" + Minutes(limit / budget.capture_rate_hz) +
          " rig minutes at " + FormatNumber(budget.capture_rate_hz) + " Hz) is below the minimal schedule: " +
          std::to_string(min_total) + " iterations at jacobian_interval " + std::to_string(candidate.jacobian_interval) +
          ", ground_truth_interval " + std::to_string(candidate.ground_truth_interval) + " need " +
          std::to_string(need) + " captures (" + Minutes(need / budget.capture_rate_hz) + " rig minutes) with K = " +
          std::to_string(spec.num_patterns) + " and N = " + std::to_string(num_columns));
    }
    candidate.jacobian_interval = next_jac;
    candidate.ground_truth_interval = next_gt;
  }
}

}  // namespace sltune::core
