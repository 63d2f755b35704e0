#include "sltune/core/tuning.h"

#include <algorithm>
#include <chrono>
#include <cstring>
#include <cmath>
#include <numeric>
#include <sstream>

#include "binary_io.h"
#include "split_rng.h"
#include "sltune/core/decode.h"
#include "sltune/core/float_environment.h"
#include "sltune/core/loss.h"
#include "sltune/core/range_check.h"
#include "sltune/core/shown.h"

namespace sltune::core {
namespace {

constexpr char kCheckpointMagic[8] = {'S', 'L', 'T', 'C', 'K', 'P', 'T', '1'};
// Version 2 appends the guard's learning-rate halvings; version 3 the probe
// count, adaptive probing's last probe and the convergence history. Versions
// 1 and 2 are still read.
constexpr std::uint32_t kCheckpointVersion = 3;
constexpr std::int32_t kMaxConvergenceHistory = kMaxIterations + 1;

using Clock = std::chrono::steady_clock;
double SecondsSince(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

bool AllFinite(const std::vector<float>& v) {
  return std::all_of(v.begin(), v.end(), [](float x) { return std::isfinite(x); });
}

// Root mean square of a - b over all K x N values (same shape).
double RmsChange(const PatternSet& a, const PatternSet& b) {
  double sum = 0.0;
  const auto av = a.values(), bv = b.values();
  for (std::size_t i = 0; i < av.size(); ++i) {
    const double d = static_cast<double>(av[i]) - bv[i];
    sum += d * d;
  }
  return av.empty() ? 0.0 : std::sqrt(sum / static_cast<double>(av.size()));
}

}  // namespace

Status CheckTuningField(const TuningField& field, long long value) {
  if (field.range.kind != TuningFieldRange::Kind::kInteger)
    return Internal(field.Path() + " has no integer range in kTuningFields");
  return CheckInRange(field.Path(), value, field.range.integer);
}

Status CheckTuningField(const TuningField& field, double value) {
  if (field.range.kind != TuningFieldRange::Kind::kReal || !field.range.low_field.empty())
    return Internal(field.Path() + " has no fixed real range in kTuningFields");
  return CheckInRange(field.Path(), value, field.range.real);
}

Status CheckTuningField(const TuningField& field, double value, double low_field_value) {
  if (field.range.kind != TuningFieldRange::Kind::kReal || field.range.low_field.empty())
    return Internal(field.Path() + " has no range from another field in kTuningFields");
  RealRange range = field.range.real;
  range.lo = low_field_value;
  return CheckInRange(field.Path(), value, range);
}

namespace {

// The value of a real field by its row's name (init_high's low end, init_low).
double PlainRealField(const SessionSpec& spec, std::string_view name) {
  double found = 0.0;
  VisitPlainTuningFields(spec, [&](std::string_view field, const auto& value) {
    if constexpr (std::is_same_v<std::decay_t<decltype(value)>, double>)
      if (field == name) found = value;
  });
  return found;
}

}  // namespace

// Every plain field with a range, in kTuningFields' order (as Ceres'
// OPTION_GT: the row names the field in its own message); bools and the seed
// have none.
Status SessionSpec::Check() const {
  SLTUNE_RETURN_IF_ERROR(decoder.Check());
  Status first = Status::Ok();
  VisitPlainTuningFields(*this, [&](std::string_view name, const auto& value) {
    if (!first.ok()) return;
    const TuningField* row = FindTuningField(name);
    if (row == nullptr) {
      first = Internal("SessionSpec field " + std::string(name) + " has no row in kTuningFields");
      return;
    }
    using T = std::decay_t<decltype(value)>;
    if (row->range.kind == TuningFieldRange::Kind::kNone || std::is_same_v<T, bool>) return;
    if constexpr (std::is_same_v<T, double>) {
      first = row->range.low_field.empty()
                  ? CheckTuningField(*row, value)
                  : CheckTuningField(*row, value, PlainRealField(*this, row->range.low_field));
    } else if constexpr (!std::is_same_v<T, bool>) {
      first = CheckTuningField(*row, value);
    }
  });
  SLTUNE_RETURN_IF_ERROR(first);
  // What no row holds: the optimiser's kind and its own constants.
  SLTUNE_RETURN_IF_ERROR(optimizer.Check());
  if (until_converged) {
    if (eval_interval <= 0 || holdout_fraction <= 0.0)
      return InvalidArgument(
          TuningFieldNamed("until_converged").Path() +
          " needs held-out evaluations: eval_interval > 0 and holdout_fraction > 0, got " +
          std::to_string(eval_interval) + " and " + FormatNumber(holdout_fraction));
    if (convergence.window < eval_interval)
      return InvalidArgument(TuningFieldNamed("convergence_window").Path() +
                             " must be >= eval_interval (" + std::to_string(eval_interval) +
                             ") so that it holds an evaluation, got " +
                             std::to_string(convergence.window));
  }
  return Status::Ok();
}

std::string SessionSpec::UntilConvergedWarning() const {
  if (!until_converged || eval_interval <= 0 || iterations <= 0) return "";
  // The last held-out evaluation that the rule sees (TuningJob::EvaluateHeldOut):
  // a multiple of eval_interval below `iterations`, or the very last
  // iteration when there is no refinement stage.
  const int last = refinement_iterations == 0 ? iterations - 1 : ((iterations - 1) / eval_interval) * eval_interval;
  if (last >= convergence.window) return "";
  const std::string why = "until_converged cannot end this session early: " +
                          TuningFieldNamed("convergence_window").Path() + " (" + std::to_string(convergence.window) +
                          ") needs a held-out evaluation at iteration " + std::to_string(convergence.window) +
                          " or later, and the last one before the end of the " + std::to_string(iterations) +
                          " iterations is at " + std::to_string(last);
  // Check() keeps the window at eval_interval or more: below that, only more iterations help.
  if (last < eval_interval)
    return why + "; no window of at least eval_interval (" + std::to_string(eval_interval) +
           ") can stop it: give it more iterations";
  const int suggested = std::max(eval_interval, (iterations / 2 / eval_interval) * eval_interval);
  return why + "; a window of at most " + std::to_string(last) + " (e.g. " + std::to_string(suggested) +
         ") can stop it";
}

StatusOr<Penalty> MakeSessionPenalty(const SessionSpec& spec, const TextFileReader& reader) {
  if (spec.penalty == "table") {
    if (!spec.penalty_table) return InvalidArgument("session penalty \"table\" needs its penalty_table");
    const PenaltyTableValues& t = *spec.penalty_table;
    return Penalty::Table(t.offsets, t.values, t.default_value);
  }
  if (spec.penalty_table)
    return InvalidArgument("session penalty_table is set, so the penalty must be \"table\", got '" +
                           spec.penalty.substr(0, 64) + "'");
  return ParsePenalty(spec.penalty, reader);
}

TuningJob::TuningJob(const SessionSpec& spec, ImagingSystem& system, Penalty penalty, Decoder decoder)
    : spec_(spec),
      system_(system),
      penalty_(std::move(penalty)),
      decoder_(std::move(decoder)),
      patterns_(spec.num_patterns, system.num_columns()),
      pattern_optimizer_(spec.optimizer, static_cast<std::size_t>(spec.num_patterns) * system.num_columns()),
      decoder_optimizer_(spec.optimizer, decoder_.params().size()),
      rng_(spec.seed),
      convergence_(spec.convergence) {}

StatusOr<std::unique_ptr<TuningJob>> TuningJob::Create(const SessionSpec& spec, ImagingSystem& system,
                                                       const TextFileReader& reader) {
  SLTUNE_RETURN_IF_ERROR(spec.Check());
  SLTUNE_RETURN_IF_ERROR(PatternSet::Check(spec.num_patterns, system.num_columns()));
  if (system.width() < 1 || system.height() < 2)
    return InvalidArgument("the rig's camera must be at least 1 x 2 pixels, got " + std::to_string(system.width()) +
                           " x " + std::to_string(system.height()));
  auto penalty = MakeSessionPenalty(spec, reader);
  if (!penalty.ok()) return penalty.status();
  auto decoder = Decoder::Create(spec.decoder, spec.num_patterns, spec.seed);
  if (!decoder.ok()) return decoder.status();
  std::unique_ptr<TuningJob> job(new TuningJob(spec, system, std::move(*penalty), std::move(*decoder)));
  SLTUNE_RETURN_IF_ERROR(job->Init());
  return job;
}

StatusOr<std::unique_ptr<TuningJob>> TuningJob::Restore(const SessionSpec& spec, ImagingSystem& system,
                                                        std::string_view checkpoint, const TextFileReader& reader) {
  auto job = Create(spec, system, reader);
  if (!job.ok()) return job.status();
  SLTUNE_RETURN_IF_ERROR((*job)->RestoreFrom(checkpoint));
  return job;
}

Status TuningJob::Init() {
  for (float& v : patterns_.values()) v = static_cast<float>(internal::UniformReal(rng_, spec_.init_low, spec_.init_high));
  SLTUNE_RETURN_IF_ERROR(ApplyConstraints(patterns_, PatternConstraints{spec_.band_limit}));
  // Held-out rows come from their own generator: they are part of the spec,
  // not of the optimisation state.
  std::vector<int> rows(system_.height());
  std::iota(rows.begin(), rows.end(), 0);
  std::mt19937_64 split_rng(spec_.seed ^ 0x5eed5eed5eedull);
  internal::Shuffle(rows, split_rng);
  const int holdout = std::min(system_.height() - 1, static_cast<int>(std::lround(spec_.holdout_fraction * rows.size())));
  holdout_rows_.assign(rows.begin(), rows.begin() + holdout);
  train_rows_.assign(rows.begin() + holdout, rows.end());
  std::sort(holdout_rows_.begin(), holdout_rows_.end());
  std::sort(train_rows_.begin(), train_rows_.end());
  return Status::Ok();
}

Status TuningJob::StartFrom(const PatternSet& patterns, std::span<const float> decoder_params) {
  if (iteration_ != 0 || captures_ != 0)
    return FailedPrecondition("a warm start replaces the initial patterns: the job is at iteration " +
                              std::to_string(iteration_));
  if (patterns.num_patterns() != spec_.num_patterns)
    return InvalidArgument("warm start: the patterns are K = " + std::to_string(patterns.num_patterns()) +
                           ", but num_patterns is " + std::to_string(spec_.num_patterns));
  if (patterns.num_columns() != patterns_.num_columns())
    return InvalidArgument("warm start: the patterns have N = " + std::to_string(patterns.num_columns()) +
                           " columns, but the rig's projector has " + std::to_string(patterns_.num_columns()));
  SLTUNE_RETURN_IF_ERROR(patterns.CheckFinite());
  if (!decoder_params.empty() && decoder_params.size() != decoder_.params().size())
    return InvalidArgument("warm start: the decoder weights are " + std::to_string(decoder_params.size()) +
                           " values, but decoder " + spec_.decoder.ToString() + " with K = " +
                           std::to_string(spec_.num_patterns) + " has " + std::to_string(decoder_.params().size()));
  for (float v : patterns.values())
    if (!(v >= 0.0f && v <= 1.0f))
      return InvalidArgument("warm start: pattern values must be in [0, 1], got " + FormatNumber(v));
  // Loaded as they are, bit for bit: the band limit (a DFT round trip, not
  // idempotent in float) applies after the first step, as after every step.
  if (!decoder_params.empty()) SLTUNE_RETURN_IF_ERROR(decoder_.SetParams(decoder_params));
  std::copy(patterns.values().begin(), patterns.values().end(), patterns_.values().begin());
  return Status::Ok();
}

Status TuningJob::Capture(const PatternSet& patterns, std::vector<float>* images) {
  SLTUNE_RETURN_IF_ERROR(system_.Capture(patterns, images));
  captures_ += patterns.num_patterns();
  const std::size_t expected = static_cast<std::size_t>(patterns.num_patterns()) * system_.width() * system_.height();
  if (images->size() != expected)
    return Internal("rig returned " + std::to_string(images->size()) + " values for " +
                    std::to_string(patterns.num_patterns()) + " images of " + std::to_string(system_.width()) + " x " +
                    std::to_string(system_.height()));
  return Status::Ok();
}

// One iteration, in the order of the file comment of tuning.h. The random
// draws (shift, then minibatch) keep their order: a seed and a checkpoint
// mean the same run.
Status TuningJob::Step() {
  const int it = iteration_;
  IterationReport report;
  report.iteration = it;
  SLTUNE_RETURN_IF_ERROR(RefreshGroundTruth(&report));
  if (spec_.circular_shifts && it % spec_.shift_interval == 0)
    shift_ = internal::UniformInt(rng_, 0, patterns_.num_columns() - 1);
  const PatternSet projected = CircularlyShifted(patterns_, shift_);
  std::vector<float> images;
  SLTUNE_RETURN_IF_ERROR(CaptureTraining(projected, &images, &report));
  SLTUNE_RETURN_IF_ERROR(RefreshJacobian(projected, images, &report));

  const auto t = Clock::now();
  const std::vector<int> rows = DrawMinibatch();
  const double tau = it < spec_.iterations ? spec_.tau : spec_.refinement_tau;
  auto gradients = ComputeGradients(images, rows, tau);
  if (!gradients.ok()) return gradients.status();
  // Held-out metrics on this iteration's images, before the update.
  SLTUNE_RETURN_IF_ERROR(EvaluateHeldOut(images, &report));
  SLTUNE_RETURN_IF_ERROR(CheckGradientsFinite(*gradients));
  report.learning_rate = pattern_optimizer_.current_learning_rate();
  SLTUNE_RETURN_IF_ERROR(Update(*gradients));
  report.times.compute = SecondsSince(t);

  report.loss = gradients->loss;
  report.tau = tau;
  NoteStateAndRollbacks(&report);
  ++iteration_;
  if (callback_) callback_(report);
  return Status::Ok();
}

Status TuningJob::RefreshGroundTruth(IterationReport* report) {
  const int it = iteration_;
  if (it % spec_.ground_truth_interval != 0 && !ground_truth_.column.empty()) return Status::Ok();
  const auto t = Clock::now();
  const GroundTruthSpec gt_spec = GroundTruthSpec::Default(patterns_.num_columns());
  auto gt = AcquireGroundTruth(system_, gt_spec);
  if (!gt.ok()) return Status(gt.status().code(), "ground truth at iteration " + std::to_string(it) + ": " + gt.status().message());
  captures_ += gt_spec.num_patterns();
  ground_truth_ = std::move(*gt);
  report->times.ground_truth = SecondsSince(t);
  return Status::Ok();
}

Status TuningJob::CaptureTraining(const PatternSet& projected, std::vector<float>* images, IterationReport* report) {
  const auto t = Clock::now();
  SLTUNE_RETURN_IF_ERROR(Capture(projected, images));
  report->times.capture = SecondsSince(t);
  // The guard, first gate: a non-finite pixel from the rig (a driver glitch)
  // is a non-finite event (rolled back or stopped), not a malformed batch.
  const int width = system_.width();
  const std::size_t plane = static_cast<std::size_t>(width) * system_.height();
  for (std::size_t i = 0; i < images->size(); ++i)
    if (!std::isfinite((*images)[i])) {
      nonfinite_ = true;
      const std::size_t pix = i % plane;
      return FailedPrecondition("iteration " + std::to_string(iteration_) + ": the rig returned a non-finite pixel (" +
                                FormatNumber((*images)[i]) + " in image " + std::to_string(i / plane) + " at x=" +
                                std::to_string(pix % width) + ", y=" + std::to_string(pix / width) + ")");
    }
  return Status::Ok();
}

bool TuningJob::JacobianDue() const {
  const int it = iteration_;
  if (jacobian_.first.empty()) return true;
  if (spec_.jacobian_change <= 0.0) return it % spec_.jacobian_interval == 0;
  // Adaptive: the Jacobian is a linearisation at the probed patterns; re-measure
  // once they have moved far enough from there, and at the latest after the interval.
  if (last_probe_iteration_ < 0 || it - last_probe_iteration_ >= spec_.jacobian_interval) return true;
  return probe_patterns_.num_patterns() != patterns_.num_patterns() ||
         RmsChange(patterns_, probe_patterns_) >= spec_.jacobian_change;
}

Status TuningJob::RefreshJacobian(const PatternSet& projected, const std::vector<float>& images, IterationReport* report) {
  const int it = iteration_;
  if (!JacobianDue()) return Status::Ok();
  const auto t = Clock::now();
  const bool first_probe = jacobian_.first.empty();
  Status jac_status;
  if (jacobian_source_) {
    auto jac = jacobian_source_(projected, ground_truth_.column);
    jac_status = jac.status();
    if (jac.ok()) jacobian_ = std::move(*jac);
  } else {
    // This iteration's own capture is the probes' base image: K captures saved.
    jac_status = AcquireJacobianInto(system_, projected, ground_truth_.column, spec_.jacobian, images, &jacobian_);
    if (jac_status.ok()) captures_ += spec_.jacobian.CapturesFor(spec_.num_patterns, /*reuse_base=*/true);
  }
  if (!jac_status.ok())
    return Status(jac_status.code(), "Jacobian at iteration " + std::to_string(it) + ": " + jac_status.message());
  // Second gate: the Jacobian is checkpointed and chained into every
  // gradient until the next refresh, so a non-finite entry (even of a pixel
  // outside this minibatch) must not be kept.
  if (!AllFinite(jacobian_.values)) {
    nonfinite_ = true;
    jacobian_ = SparseJacobian{};
    return FailedPrecondition("iteration " + std::to_string(it) +
                              ": the measured Jacobian holds a non-finite value (a non-finite probe image)");
  }
  // Auto stride check: the strided recovery is exact only while each pixel
  // responds to fewer than B columns.
  if (first_probe) {
    const int support = MeasureColumnSupport(jacobian_);
    if (support >= spec_.jacobian.stride)
      report->warning = "the rig's column support (" + std::to_string(support) + " columns) reaches the Jacobian stride B = " +
                        std::to_string(spec_.jacobian.stride) +
                        ": the strided Jacobian is no longer exact. A stride-B probe sees at most B columns, so the "
                        "support may be wider still: `sltune rig check RIG` measures it with wider strides and names the "
                        "stride to use";
  }
  ++jacobian_probes_;
  last_probe_iteration_ = it;
  probe_patterns_ = patterns_;
  report->jacobian_probed = true;
  report->times.jacobian = SecondsSince(t);
  return Status::Ok();
}

std::vector<int> TuningJob::DrawMinibatch() {
  // A random subset of the training rows (partial Fisher-Yates), sorted.
  std::vector<int> pool = train_rows_;
  const int count = std::max(1, static_cast<int>(std::lround(spec_.minibatch_fraction * pool.size())));
  for (int i = 0; i < count; ++i) {
    const int j = internal::UniformInt(rng_, i, static_cast<int>(pool.size()) - 1);
    std::swap(pool[i], pool[j]);
  }
  std::vector<int> rows(pool.begin(), pool.begin() + count);
  std::sort(rows.begin(), rows.end());
  return rows;
}

void TuningJob::GatherRows(const std::vector<float>& images, const std::vector<int>& which,
                           std::vector<float>* rows_images, std::vector<float>* rows_truth) const {
  const int width = system_.width(), kp = spec_.num_patterns, n_cols = patterns_.num_columns();
  const std::size_t plane = static_cast<std::size_t>(width) * system_.height();
  const std::size_t n_rows = which.size();
  rows_images->resize(static_cast<std::size_t>(kp) * n_rows * width);
  rows_truth->resize(n_rows * width);
  for (std::size_t r = 0; r < n_rows; ++r) {
    const std::size_t src = static_cast<std::size_t>(which[r]) * width;
    for (int k = 0; k < kp; ++k)
      std::copy_n(images.begin() + k * plane + src, width, rows_images->begin() + (k * n_rows + r) * width);
    for (int x = 0; x < width; ++x)
      (*rows_truth)[r * width + x] = ShiftedCorrespondence(ground_truth_.column[src + x], shift_, n_cols);
  }
}

StatusOr<TuningJob::StepGradients> TuningJob::ComputeGradients(const std::vector<float>& images,
                                                               const std::vector<int>& rows, double tau) {
  std::vector<float> batch_images, batch_truth;
  GatherRows(images, rows, &batch_images, &batch_truth);
  LossOptions loss_options;
  loss_options.tau = tau;
  const int count = static_cast<int>(rows.size());
  auto grads = ComputeLossAndGradients(decoder_, patterns_, penalty_,
                                       TrainingBatch{spec_.num_patterns, count, system_.width(), batch_images, batch_truth},
                                       loss_options);
  if (!grads.ok()) return grads.status();
  StepGradients out;
  out.loss = grads->loss;
  out.d_patterns = std::move(grads->d_patterns);
  out.d_params = std::move(grads->d_params);
  // Pattern gradient = direct term + image gradient chained with the measured Jacobian.
  SLTUNE_RETURN_IF_ERROR(ChainImageGradient(jacobian_, rows, grads->d_images, shift_, out.d_patterns));
  return out;
}

Status TuningJob::EvaluateHeldOut(const std::vector<float>& images, IterationReport* report) {
  const int it = iteration_;
  if (spec_.eval_interval <= 0 || holdout_rows_.empty() ||
      (it % spec_.eval_interval != 0 && it + 1 != spec_.total_iterations()))
    return Status::Ok();
  const int hr = static_cast<int>(holdout_rows_.size());
  std::vector<float> held, held_truth;
  GatherRows(images, holdout_rows_, &held, &held_truth);
  auto map = Decode(decoder_, patterns_, ImageStack{spec_.num_patterns, hr, system_.width(), held}, DecodeOptions{});
  if (!map.ok()) return map.status();
  auto metrics = ComputeMetrics(map->column, held_truth);
  if (!metrics.ok()) return metrics.status();
  report->has_metrics = true;
  report->heldout = *metrics;
  if (spec_.until_converged && it < spec_.iterations) report->converged = convergence_.Add(it, metrics->exact);
  return Status::Ok();
}

// The guard: nothing non-finite may reach the patterns or the weights.
Status TuningJob::CheckGradientsFinite(const StepGradients& gradients) {
  if (std::isfinite(gradients.loss) && AllFinite(gradients.d_patterns) && AllFinite(gradients.d_params))
    return Status::Ok();
  nonfinite_ = true;
  const char* what = !std::isfinite(gradients.loss)        ? "loss"
                     : !AllFinite(gradients.d_params)      ? "decoder gradient"
                                                           : "pattern gradient";
  return FailedPrecondition("iteration " + std::to_string(iteration_) + ": the " + what +
                            " is not finite; it never reaches the patterns or the decoder weights");
}

// Optimiser steps and constraints (band limit, clamp).
Status TuningJob::Update(const StepGradients& gradients) {
  SLTUNE_RETURN_IF_ERROR(pattern_optimizer_.Step(patterns_.values(), gradients.d_patterns));
  SLTUNE_RETURN_IF_ERROR(ApplyConstraints(patterns_, PatternConstraints{spec_.band_limit}));
  if (decoder_.learnable()) {
    std::vector<float> params(decoder_.params().begin(), decoder_.params().end());
    SLTUNE_RETURN_IF_ERROR(decoder_optimizer_.Step(params, gradients.d_params));
    SLTUNE_RETURN_IF_ERROR(decoder_.SetParams(params));
  }
  return Status::Ok();
}

void TuningJob::NoteStateAndRollbacks(IterationReport* report) {
  report->shift = shift_;
  report->captures = captures_;
  report->ground_truth_pixels = ground_truth_.valid_pixels;
  if (rollbacks_ > 0) {
    report->rollbacks = rollbacks_;
    const std::string note = "non-finite guard: " + std::to_string(rollbacks_) +
                             " attempt(s) of this iteration rolled back, learning rates now x" +
                             FormatNumber(std::ldexp(1.0, -lr_halvings_)) + " (" + rollback_reason_ + ")";
    report->warning = report->warning.empty() ? note : report->warning + "; " + note;
    rollbacks_ = 0;
  }
}

bool TuningJob::WaitWhilePaused() {
  std::unique_lock lock(pause_mutex_);
  if (paused_ && !stop_.load() && paused_callback_) {
    // Outside the lock: the callback may call Resume() or Stop().
    lock.unlock();
    paused_callback_(iteration_);
    lock.lock();
  }
  pause_cv_.wait(lock, [this] { return !paused_ || stop_.load(); });
  return !stop_.load();
}

Status TuningJob::RunIterations(int count) {
  // The optimiser's squared gradients and the chained image gradients run on
  // this (the caller's) thread: no subnormal there either.
  const ScopedDenormalFlush flush;
  for (int i = 0; i < count && !finished(); ++i) {
    if (!WaitWhilePaused()) return Status::Ok();
    SLTUNE_RETURN_IF_ERROR(StepGuarded());
  }
  return Status::Ok();
}

// The guard's roll-back. Every non-finite gate in Step() sits before the
// first update, so a refused attempt has not touched the patterns, the
// weights or the optimiser moments: rolling back is halving the learning
// rates, dropping the Jacobian (re-measured on the retry) and stepping again.
Status TuningJob::StepGuarded() {
  for (;;) {
    nonfinite_ = false;
    Status status = Step();
    if (status.ok() || !nonfinite_) return status;
    if (rollbacks_ >= spec_.nonfinite_retries) {
      const std::string why = spec_.nonfinite_retries == 0
                                  ? "; the session stops (nonfinite_retries = 0)"
                                  : "; the session stops after " + std::to_string(rollbacks_) +
                                        " roll-back(s) with halved learning rates (nonfinite_retries = " +
                                        std::to_string(spec_.nonfinite_retries) + ")";
      rollbacks_ = 0;
      return Status(status.code(), status.message() + why);
    }
    ++rollbacks_;
    ++lr_halvings_;
    rollback_reason_ = status.message();
    pattern_optimizer_.ScaleLearningRate(0.5);
    decoder_optimizer_.ScaleLearningRate(0.5);
    jacobian_ = SparseJacobian{};
    if (stop_.load()) return Status::Ok();
  }
}

Status TuningJob::Run() { return RunIterations(spec_.total_iterations() - iteration_); }

void TuningJob::Pause() {
  std::lock_guard lock(pause_mutex_);
  paused_ = true;
}

void TuningJob::Resume() {
  {
    std::lock_guard lock(pause_mutex_);
    paused_ = false;
  }
  pause_cv_.notify_all();
}

void TuningJob::Stop() {
  stop_.store(true);
  pause_cv_.notify_all();
}

std::string TuningJob::Checkpoint() const {
  internal::ByteWriter w;
  for (char c : kCheckpointMagic) w.Put(c);
  w.Put(kCheckpointVersion);
  w.Put<std::int32_t>(spec_.num_patterns);
  w.Put<std::int32_t>(patterns_.num_columns());
  w.Put<std::int32_t>(system_.width());
  w.Put<std::int32_t>(system_.height());
  w.PutString(spec_.decoder.ToString());
  w.Put<std::int32_t>(iteration_);
  w.Put<std::int32_t>(shift_);
  w.Put<std::int64_t>(captures_);
  std::ostringstream rng_text;
  rng_text << rng_;
  w.PutString(rng_text.str());
  w.PutVector(std::vector<float>(patterns_.values().begin(), patterns_.values().end()));
  w.PutVector(std::vector<float>(decoder_.params().begin(), decoder_.params().end()));
  w.PutString(pattern_optimizer_.SerializeState());
  w.PutString(decoder_optimizer_.SerializeState());
  w.Put<std::int32_t>(ground_truth_.height);
  w.Put<std::int32_t>(ground_truth_.width);
  w.PutVector(ground_truth_.column);
  w.PutVector(ground_truth_.valid);
  w.PutVector(ground_truth_.flags);
  w.Put<std::int64_t>(ground_truth_.valid_pixels);
  w.Put<double>(ground_truth_.mean_disagreement);
  w.Put<std::int32_t>(jacobian_.stride);
  w.PutVector(jacobian_.first);
  w.PutVector(jacobian_.values);
  w.Put<std::int32_t>(lr_halvings_);
  w.Put<std::int32_t>(jacobian_probes_);
  w.Put<std::int32_t>(last_probe_iteration_);
  w.PutVector(std::vector<float>(probe_patterns_.values().begin(), probe_patterns_.values().end()));
  w.Put<std::int32_t>(static_cast<std::int32_t>(convergence_.history().size()));
  for (const ConvergenceMonitor::Evaluation& e : convergence_.history()) {
    w.Put<std::int32_t>(e.iteration);
    w.Put<double>(e.exact);
  }
  return w.Finish();
}

Status TuningJob::RestoreFrom(std::string_view checkpoint) {
  internal::ByteReader r(checkpoint);
  auto corrupt = [](const std::string& what) { return InvalidArgument("checkpoint refused: " + what); };
  if (!r.ok()) return corrupt("checksum mismatch or truncated (" + std::to_string(checkpoint.size()) + " bytes)");
  char magic[8];
  for (char& c : magic) r.Get(&c);
  std::uint32_t version = 0;
  r.Get(&version);
  if (!r.ok() || std::memcmp(magic, kCheckpointMagic, 8) != 0) return corrupt("not a tuning checkpoint");
  if (version != 1 && version != kCheckpointVersion) return corrupt("version " + std::to_string(version) + " is not supported");
  std::int32_t k = 0, n = 0, w = 0, h = 0;
  r.Get(&k), r.Get(&n), r.Get(&w), r.Get(&h);
  std::string decoder_name;
  r.GetString(&decoder_name, 64);
  if (!r.ok()) return corrupt("truncated header");
  if (k != spec_.num_patterns || n != patterns_.num_columns() || w != system_.width() || h != system_.height() ||
      decoder_name != spec_.decoder.ToString())
    return corrupt("made for K=" + std::to_string(k) + ", N=" + std::to_string(n) + ", " + std::to_string(w) + "x" +
                   std::to_string(h) + ", " + ShownBare(decoder_name) + "; this session is K=" + std::to_string(spec_.num_patterns) +
                   ", N=" + std::to_string(patterns_.num_columns()) + ", " + std::to_string(system_.width()) + "x" +
                   std::to_string(system_.height()) + ", " + spec_.decoder.ToString());
  std::int32_t iteration = 0, shift = 0;
  std::int64_t captures = 0;
  std::string rng_text, pattern_state, decoder_state;
  std::vector<float> pattern_values, params;
  r.Get(&iteration), r.Get(&shift), r.Get(&captures);
  r.GetString(&rng_text, 1 << 16);
  r.GetVector(&pattern_values, static_cast<std::size_t>(k) * n);
  r.GetVector(&params, decoder_.params().size());
  r.GetString(&pattern_state, std::size_t(1) << 30);
  r.GetString(&decoder_state, std::size_t(1) << 30);
  GroundTruth gt;
  r.Get(&gt.height), r.Get(&gt.width);
  const std::size_t plane = static_cast<std::size_t>(w) * h;
  // Ground truth and Jacobian are empty before the first iteration.
  r.GetVector(&gt.column, plane, true);
  r.GetVector(&gt.valid, plane, true);
  r.GetVector(&gt.flags, plane, true);
  r.Get(&gt.valid_pixels), r.Get(&gt.mean_disagreement);
  SparseJacobian jac;
  std::int32_t stride = 0;
  r.Get(&stride);
  if (!r.ok() || stride < 0 || stride > 64) return corrupt("truncated or inconsistent body");
  r.GetVector(&jac.first, plane, true);
  r.GetVector(&jac.values, static_cast<std::size_t>(k) * plane * stride, true);
  std::int32_t halvings = 0;
  if (version >= 2) r.Get(&halvings);
  std::int32_t probes = 0, last_probe = -1, history_size = 0;
  std::vector<float> probe_values;
  std::vector<ConvergenceMonitor::Evaluation> history;
  if (version >= 3) {
    r.Get(&probes), r.Get(&last_probe);
    r.GetVector(&probe_values, static_cast<std::size_t>(k) * n, true);
    r.Get(&history_size);
    if (!r.ok() || history_size < 0 || history_size > kMaxConvergenceHistory) return corrupt("truncated or inconsistent body");
    for (std::int32_t i = 0; i < history_size && r.ok(); ++i) {
      ConvergenceMonitor::Evaluation e;
      r.Get(&e.iteration), r.Get(&e.exact);
      history.push_back(e);
    }
  }
  if (!r.ok() || !r.at_end() || halvings < 0 || halvings > 1 << 20 || probes < 0 || last_probe < -1 ||
      last_probe > iteration || !AllFinite(probe_values))
    return corrupt("truncated or inconsistent body");
  if (iteration < 0 || iteration > spec_.total_iterations() || shift < 0 || shift >= n)
    return corrupt("iteration " + std::to_string(iteration) + " or shift " + std::to_string(shift) + " out of range");
  if (!AllFinite(pattern_values) || !AllFinite(params) || !AllFinite(jac.values))
    return corrupt("non-finite patterns, decoder weights or Jacobian");

  std::istringstream rng_in(rng_text);
  std::mt19937_64 rng;
  rng_in >> rng;
  if (rng_in.fail()) return corrupt("unreadable random generator state");
  Optimizer pattern_optimizer(spec_.optimizer, pattern_values.size());
  Optimizer decoder_optimizer(spec_.optimizer, params.size());
  SLTUNE_RETURN_IF_ERROR(pattern_optimizer.RestoreState(pattern_state));
  SLTUNE_RETURN_IF_ERROR(decoder_optimizer.RestoreState(decoder_state));
  for (int i = 0; i < halvings; ++i) {  // exact: halving a double is exact
    pattern_optimizer.ScaleLearningRate(0.5);
    decoder_optimizer.ScaleLearningRate(0.5);
  }
  SLTUNE_RETURN_IF_ERROR(decoder_.SetParams(params));

  std::copy(pattern_values.begin(), pattern_values.end(), patterns_.values().begin());
  pattern_optimizer_ = std::move(pattern_optimizer);
  decoder_optimizer_ = std::move(decoder_optimizer);
  rng_ = rng;
  iteration_ = iteration;
  lr_halvings_ = halvings;
  shift_ = shift;
  captures_ = captures;
  ground_truth_ = std::move(gt);
  jac.num_patterns = k;
  jac.num_columns = n;
  jac.width = w;
  jac.height = h;
  jac.stride = stride;
  jacobian_ = std::move(jac);
  jacobian_probes_ = probes;
  last_probe_iteration_ = last_probe;
  probe_patterns_ = PatternSet();
  if (!probe_values.empty()) {
    probe_patterns_ = PatternSet(k, n);
    std::copy(probe_values.begin(), probe_values.end(), probe_patterns_.values().begin());
  }
  convergence_.Restore(history);
  return Status::Ok();
}

}  // namespace sltune::core
