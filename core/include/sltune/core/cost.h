// What a tuning session will cost, before it runs (issue 7 section 2).
//
// Captures (exact). TuningJob (tuning.h) captures, in iteration i of the
// session's total_iterations() (the refinement stage included, it captures
// the same):
//   - i % ground_truth_interval == 0: the ground-truth patterns,
//     GroundTruthSpec::Default(N).num_patterns() images (N = 1024: 22 Gray +
//     phase shifting, 24 multi-frequency = 46);
//   - every iteration: the K training patterns;
//   - i % jacobian_interval == 0: the strided probes,
//     JacobianSpec::CapturesFor(K, reuse_base = true) images
//     (K samples (B or L probes) + K (samples - 1); K = 4, B = 7: 28),
//     the iteration's own capture being the probes' base.
// A session makes no other captures (no set-up frames). So over iterations
// [begin, end) the count is a closed form in the numbers of multiples of each
// interval. It is exact for a session run from `begin` to `end`, continued
// from checkpoints or not, with two exceptions the model cannot foresee: an
// iteration rolled back by the non-finite guard repeats its captures and its
// Jacobian (SessionSpec::nonfinite_retries), and after a daemon crash the
// iterations since the last checkpoint are captured again.
//
// Rig time = captures / capture rate: the rate is a stated parameter (default
// 15 Hz, the paper's HDMI projector-camera pair), not a measurement; a real
// rig's rate includes its latency (projector frame, exposure, readout). A
// virtual rig renders at whatever rate this machine's cores allow, which is
// not 15 Hz (docs/presets.md states what was measured).
//
// Compute time: an ESTIMATE only. Seconds per iteration = minibatch pixels x
// (a + b x N x pK): a per-pixel overhead (features, gathering, the Jacobian
// chain, the decoder's layers) and the score products, fitted to the compute
// time measured by the issue-7 sweep on this project's shared 2-core AMD EPYC
// (cost.cc states the fit and its spread). It leaves out the Jacobian and
// ground-truth phases (their processing is timed apart from compute) and the
// rendering of a virtual rig; an idle or a faster machine takes several times
// less. Read it as the order of magnitude.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "sltune/core/limits.h"  // kDefaultCaptureRateHz, the budget ranges
#include "sltune/core/status.h"
#include "sltune/core/tuning.h"

namespace sltune::core {

struct CaptureCount {
  std::int64_t training = 0;      // K per iteration
  std::int64_t jacobian = 0;      // probes
  std::int64_t ground_truth = 0;  // ground-truth patterns
  int jacobian_acquisitions = 0;
  int ground_truth_acquisitions = 0;
  int iterations = 0;             // iterations counted

  std::int64_t total() const { return training + jacobian + ground_truth; }
};

// What the count above cannot foresee for this spec, for people: "" when it
// is exact; else e.g. that until_converged may stop earlier (the count is a
// most) or that adaptive probing re-measures the Jacobian when the patterns
// move (the Jacobian count is a least, every jacobian_interval).
std::string CaptureCountNote(const SessionSpec& spec);

// Ground-truth images one acquisition costs on a projector of N columns
// (GroundTruthSpec::Default(N)). Errors: N outside [kMinColumns, kMaxColumns].
StatusOr<int> GroundTruthCaptures(int num_columns);

// The captures of iterations [begin, end) of a session (0 <= begin <= end <=
// total_iterations()) on a projector of N columns. Errors (INVALID_ARGUMENT):
// a spec refused by Check(), N out of range, a bad range.
StatusOr<CaptureCount> PredictCaptures(const SessionSpec& spec, int num_columns, int begin, int end);
// The whole session, [0, total_iterations()).
StatusOr<CaptureCount> PredictCaptures(const SessionSpec& spec, int num_columns);

// The compute-time estimate above, in seconds, for a camera of width x height
// (the rig's) and N columns. Errors as PredictCaptures', and a camera smaller
// than 1 x 2.
StatusOr<double> EstimateComputeSeconds(const SessionSpec& spec, int num_columns, int width, int height);
// How EstimateComputeSeconds is made, one line for people and API clients.
std::string ComputeEstimateBasis();

// A cost budget: the most captures a session may make, given directly and/or
// as rig minutes at the capture rate. The smaller limit binds.
struct CaptureBudget {
  // TuningSpec's budget fields, ranges and default in their rows (tuning_fields.h).
  std::optional<std::int64_t> max_captures;  // unset = no limit
  std::optional<double> max_rig_minutes;     // unset = no limit
  double capture_rate_hz = TuningDefault<double>("capture_rate_hz");
  // Fields the user set explicitly: the budget never changes them.
  bool fixed_jacobian_interval = false;
  bool fixed_ground_truth_interval = false;

  Status Check() const;
  bool active() const { return max_captures.has_value() || max_rig_minutes.has_value(); }
  // The binding limit in captures: min(max_captures, floor(max_rig_minutes *
  // 60 * capture_rate_hz)) over the limits set. Precondition: active(), Check() OK.
  std::int64_t limit() const;
};

// The budget rule (docs/presets.md), deterministic:
//  1. A spec whose predicted captures fit the limit is kept unchanged (a
//     budget never lengthens a session).
//  2. Otherwise the total iterations T = iterations + refinement_iterations
//     are cut to the largest T' that fits, keeping the refinement stage's
//     share (refinement' = floor(T' * refinement / T)), as long as T' >=
//     min(T, kBudgetMinIterations).
//  3. If that is too few, the Jacobian and ground-truth intervals that were
//     not set explicitly are doubled together, each up to
//     kBudgetMaxJacobianInterval / kBudgetMaxGroundTruthInterval (never
//     shortened: an interval already longer stays), and step 2 is retried at
//     each doubling.
//  4. If even the longest intervals leave fewer than min(T,
//     kBudgetMinIterations) iterations: INVALID_ARGUMENT stating the minimum
//     budget (captures, and minutes at the rate) of that minimal schedule.
// Guarantee when the budget binds (T' < T): limit - captures(T') is less than
// the captures of iteration T' (the next one), so the schedule is within one
// iteration's captures of the limit.
inline constexpr int kBudgetMinIterations = 100;
inline constexpr int kBudgetMaxJacobianInterval = 60;
inline constexpr int kBudgetMaxGroundTruthInterval = 200;

struct BudgetFit {
  SessionSpec spec;           // the schedule chosen
  CaptureCount captures;      // its prediction
  std::int64_t limit = 0;     // the budget in captures (0 = none)
  bool changed = false;       // the budget shortened the session or lengthened an interval
  std::string note;           // what it changed, for people; "" when nothing
};

// Applies the rule. An inactive budget returns the spec unchanged with its
// prediction. Errors: the spec's, the budget's Check(), and step 4.
StatusOr<BudgetFit> FitToBudget(const SessionSpec& spec, int num_columns, const CaptureBudget& budget);

}  // namespace sltune::core
