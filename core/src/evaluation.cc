#include "sltune/core/evaluation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "sltune/core/loss.h"
#include "sltune/core/penalty.h"
#include "sltune/core/range_check.h"
#include "split_rng.h"

namespace sltune::core {

namespace {

constexpr float kNaNf = std::numeric_limits<float>::quiet_NaN();

bool HasTruth(float g) { return std::isfinite(g) && g >= 0.0f; }

// Checks the system, patterns and truth agree.
Status CheckSetup(const ImagingSystem& system, const PatternSet& patterns, std::span<const float> truth) {
  SLTUNE_RETURN_IF_ERROR(PatternSet::Check(patterns.num_patterns(), patterns.num_columns()));
  SLTUNE_RETURN_IF_ERROR(patterns.CheckFinite());
  if (patterns.num_columns() != system.num_columns())
    return InvalidArgument("patterns have " + std::to_string(patterns.num_columns()) +
                           " columns; the imaging system's projector has " + std::to_string(system.num_columns()));
  const std::size_t pixels = static_cast<std::size_t>(system.width()) * system.height();
  if (pixels == 0) return FailedPrecondition("the imaging system has an empty camera image");
  if (truth.size() != pixels)
    return InvalidArgument("truth_column must hold width x height = " + std::to_string(system.width()) + " x " +
                           std::to_string(system.height()) + " = " + std::to_string(pixels) + " values, got " +
                           std::to_string(truth.size()));
  return Status::Ok();
}

// Sorted, distinct, in range; empty = all rows.
StatusOr<std::vector<int>> ResolveRows(std::span<const int> rows, int height, const char* field) {
  std::vector<int> out;
  if (rows.empty()) {
    out.resize(height);
    for (int y = 0; y < height; ++y) out[y] = y;
    return out;
  }
  out.assign(rows.begin(), rows.end());
  for (std::size_t i = 0; i < out.size(); ++i)
    if (out[i] < 0 || out[i] >= height)
      return InvalidArgument(std::string(field) + "[" + std::to_string(i) + "] must be a camera row in [0, " +
                             std::to_string(height - 1) + "], got " + std::to_string(out[i]));
  std::sort(out.begin(), out.end());
  if (auto dup = std::adjacent_find(out.begin(), out.end()); dup != out.end())
    return InvalidArgument(std::string(field) + " must be distinct, row " + std::to_string(*dup) + " appears twice");
  return out;
}

Status CaptureInto(ImagingSystem& system, const PatternSet& patterns, std::vector<float>* images) {
  SLTUNE_RETURN_IF_ERROR(system.Capture(patterns, images));
  const std::size_t expected = static_cast<std::size_t>(patterns.num_patterns()) * system.width() * system.height();
  if (images->size() != expected)
    return Internal("the imaging system returned " + std::to_string(images->size()) + " values for " +
                    std::to_string(patterns.num_patterns()) + " patterns; expected K x width x height = " +
                    std::to_string(expected));
  return Status::Ok();
}

// Copies rows `rows` of a [k][y][x] stack into a compact [k][r][x] one.
void GatherRows(std::span<const float> full, int num_patterns, int width, int height, std::span<const int> rows,
                std::vector<float>* out) {
  out->resize(static_cast<std::size_t>(num_patterns) * rows.size() * width);
  float* dst = out->data();
  for (int k = 0; k < num_patterns; ++k)
    for (int y : rows) {
      const float* src = full.data() + (static_cast<std::size_t>(k) * height + y) * width;
      dst = std::copy(src, src + width, dst);
    }
}

}  // namespace

StatusOr<EvaluationResult> Evaluate(ImagingSystem& system, const PatternSet& patterns, const Decoder& decoder,
                                    std::span<const float> truth_column, const DecodeOptions& options,
                                    std::span<const int> rows) {
  ColumnDecodeOptions column_options;
  column_options.decode = options;
  return Evaluate(system, patterns, ColumnDecoder(decoder), truth_column, column_options, rows);
}

StatusOr<EvaluationResult> Evaluate(ImagingSystem& system, const PatternSet& patterns, const ColumnDecoder& decoder,
                                    std::span<const float> truth_column, const ColumnDecodeOptions& options,
                                    std::span<const int> rows) {
  SLTUNE_RETURN_IF_ERROR(CheckSetup(system, patterns, truth_column));
  if (decoder.num_patterns() != patterns.num_patterns())
    return InvalidArgument("decoder is for K = " + std::to_string(decoder.num_patterns()) +
                           " patterns; the pattern set has K = " + std::to_string(patterns.num_patterns()));
  SLTUNE_RETURN_IF_ERROR(options.Check(patterns.num_columns()));
  const int width = system.width(), height = system.height();
  auto eval_rows = ResolveRows(rows, height, "rows");
  if (!eval_rows.ok()) return eval_rows.status();

  std::vector<float> images;
  SLTUNE_RETURN_IF_ERROR(CaptureInto(system, patterns, &images));
  const int k_count = patterns.num_patterns();
  std::vector<float> compact;
  std::span<const float> stack = images;
  if (static_cast<int>(eval_rows->size()) != height) {
    GatherRows(images, k_count, width, height, *eval_rows, &compact);
    stack = compact;
  }
  const int rows_count = static_cast<int>(eval_rows->size());
  const ImageStack decoded_stack{k_count, rows_count, width, stack};
  // Integer columns only: a ZNCC decoder's refinement would be work unused.
  StatusOr<CorrespondenceMap> map = InvalidArgument("");
  if (const Decoder* zncc = decoder.zncc()) {
    map = Decode(*zncc, patterns, decoded_stack, options.decode);
  } else {
    auto own = DecodeColumns(decoder, patterns, decoded_stack, options);
    if (!own.ok()) return own.status();
    map = std::move(own->map);
  }
  if (!map.ok()) return map.status();

  EvaluationResult result;
  const std::size_t pixels = static_cast<std::size_t>(width) * height;
  result.decoded.width = width;
  result.decoded.height = height;
  result.decoded.column.assign(pixels, -1);
  result.decoded.score.assign(pixels, kNaNf);
  result.error.assign(pixels, kNaNf);
  result.disparity.assign(pixels, kNaNf);
  std::vector<std::int32_t> sub_decoded(static_cast<std::size_t>(rows_count) * width);
  std::vector<float> sub_truth(sub_decoded.size());
  for (int r = 0; r < rows_count; ++r) {
    const int y = (*eval_rows)[r];
    for (int x = 0; x < width; ++x) {
      const std::size_t s = static_cast<std::size_t>(r) * width + x;
      const std::size_t f = static_cast<std::size_t>(y) * width + x;
      const std::int32_t d = map->column[s];
      const float g = truth_column[f];
      sub_decoded[s] = d;
      sub_truth[s] = g;
      result.decoded.column[f] = d;
      result.decoded.score[f] = map->score[s];
      if (d < 0) continue;
      result.disparity[f] = static_cast<float>(d - x);
      if (HasTruth(g)) result.error[f] = std::abs(static_cast<float>(d) - g);
    }
  }
  auto metrics = ComputeMetrics(sub_decoded, sub_truth);
  if (!metrics.ok()) return metrics.status();
  result.metrics = *metrics;
  result.rows = std::move(eval_rows).value();
  return result;
}

// ---------------------------------------------------------------------------

OptimizerOptions DecoderTuningSpec::DefaultOptimizer() {
  OptimizerOptions o;
  o.kind = OptimizerOptions::Kind::kRmsprop;
  o.learning_rate = 1e-3;
  o.decay_every = 350;
  o.decay_factor = 0.5;
  return o;
}

Status DecoderTuningSpec::Check() const {
  SLTUNE_RETURN_IF_ERROR(decoder.Check());
  if (decoder.kind != DecoderKind::kZnccNN)
    return InvalidArgument("decoder must be zncc-nn_p (the only decoder with parameters to tune), got " +
                           decoder.ToString());
  auto rho = ParsePenalty(penalty);
  if (!rho.ok()) return InvalidArgument("penalty: " + rho.status().message());
  SLTUNE_RETURN_IF_ERROR(CheckInRange("tau", tau, kTauRange));
  SLTUNE_RETURN_IF_ERROR(CheckInRange("iterations", iterations, kIntervalRange));  // [1, kMaxIterations]
  SLTUNE_RETURN_IF_ERROR(CheckInRange("minibatch_fraction", minibatch_fraction, kMinibatchFractionRange));
  SLTUNE_RETURN_IF_ERROR(optimizer.Check());
  if (num_captures < 1 || num_captures > 64)
    return InvalidArgument("num_captures must be in [1, 64], got " + std::to_string(num_captures));
  for (std::size_t i = 0; i < train_rows.size(); ++i)
    if (train_rows[i] < 0)
      return InvalidArgument("train_rows[" + std::to_string(i) + "] must be a camera row >= 0, got " +
                             std::to_string(train_rows[i]));
  return Status::Ok();
}

StatusOr<Decoder> TuneDecoder(ImagingSystem& system, const PatternSet& patterns, std::span<const float> truth_column,
                              const DecoderTuningSpec& spec, const DecoderTuningCallback& callback) {
  SLTUNE_RETURN_IF_ERROR(spec.Check());
  SLTUNE_RETURN_IF_ERROR(CheckSetup(system, patterns, truth_column));
  const int width = system.width(), height = system.height();
  const int k_count = patterns.num_patterns();
  const int n_cols = patterns.num_columns();
  auto train_rows = ResolveRows(spec.train_rows, height, "train_rows");
  if (!train_rows.ok()) return train_rows.status();
  const Penalty rho = ParsePenalty(spec.penalty).value();
  auto created = Decoder::Create(spec.decoder, k_count, spec.seed);
  if (!created.ok()) return created.status();
  Decoder decoder = std::move(created).value();

  std::int64_t valid_truth = 0;
  for (int y : *train_rows)
    for (int x = 0; x < width; ++x) valid_truth += HasTruth(truth_column[static_cast<std::size_t>(y) * width + x]);
  if (valid_truth == 0) return FailedPrecondition("truth_column has no valid pixel in the training rows");

  // The captures and their truth in pattern columns.
  internal::SplitRng rng(internal::DeriveSeed(spec.seed, 101));
  const std::size_t pixels = static_cast<std::size_t>(width) * height;
  std::vector<std::vector<float>> captures(spec.num_captures);
  std::vector<std::vector<float>> truths(spec.num_captures);
  for (int c = 0; c < spec.num_captures; ++c) {
    const int shift = (spec.circular_shifts && c > 0) ? rng.Below(n_cols) : 0;
    SLTUNE_RETURN_IF_ERROR(CaptureInto(system, shift == 0 ? patterns : CircularlyShifted(patterns, shift), &captures[c]));
    std::vector<float>& t = truths[c];
    t.assign(pixels, kNaNf);
    for (std::size_t i = 0; i < pixels; ++i) {
      const float g = truth_column[i];
      if (!HasTruth(g)) continue;
      t[i] = ShiftedCorrespondence(g, shift, n_cols);  // the loss masks the few values just outside [0, N - 0.5]
    }
  }

  const int batch_rows = std::max(
      1, static_cast<int>(std::lround(spec.minibatch_fraction * static_cast<double>(train_rows->size()))));
  Optimizer optimizer(spec.optimizer, decoder.params().size());
  LossOptions loss_options;
  loss_options.tau = spec.tau;
  loss_options.pattern_gradient = false;
  loss_options.image_gradient = false;
  loss_options.param_gradient = true;

  std::vector<int> pool = *train_rows, batch(batch_rows);
  std::vector<float> images, truth;
  std::vector<float> params(decoder.params().begin(), decoder.params().end());
  for (int it = 0; it < spec.iterations; ++it) {
    const int c = it % spec.num_captures;
    // Partial Fisher-Yates: the first batch_rows entries of pool are the batch.
    for (int i = 0; i < batch_rows; ++i) {
      const int j = i + rng.Below(static_cast<int>(pool.size()) - i);
      std::swap(pool[i], pool[j]);
      batch[i] = pool[i];
    }
    GatherRows(captures[c], k_count, width, height, batch, &images);
    truth.resize(static_cast<std::size_t>(batch_rows) * width);
    for (int r = 0; r < batch_rows; ++r)
      std::copy_n(truths[c].data() + static_cast<std::size_t>(batch[r]) * width, width,
                  truth.data() + static_cast<std::size_t>(r) * width);
    auto g = ComputeLossAndGradients(decoder, patterns, rho, TrainingBatch{k_count, batch_rows, width, images, truth},
                                     loss_options);
    if (!g.ok())
      return Status(g.status().code(), "decoder tuning iteration " + std::to_string(it) + ": " + g.status().message());
    if (g->valid_pixels > 0) {
      if (Status s = optimizer.Step(params, g->d_params); !s.ok())
        return Status(s.code(), "decoder tuning iteration " + std::to_string(it) + ": " + s.message());
      SLTUNE_RETURN_IF_ERROR(decoder.SetParams(params));
    }
    if (callback) callback(it, g->loss);
  }
  return decoder;
}

}  // namespace sltune::core
