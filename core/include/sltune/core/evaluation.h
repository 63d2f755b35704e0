// Evaluation of any pattern set with any decoder on any imaging system, and
// decoder-only tuning for fixed patterns (so baselines get their best decoder
// too, as in paper Fig. 9).
//
// Ground truth is always the caller's: the simulator's own truth for the
// virtual rig (sim::TruthOf, evaluation only), the through-the-rig truth of
// AcquireGroundTruth otherwise. TuneDecoder must be given the latter: it is
// part of optimisation and never sees a simulator's truth unless handed it.
#pragma once

#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include "sltune/core/column_decoder.h"
#include "sltune/core/decode.h"
#include "sltune/core/decoder.h"
#include "sltune/core/imaging.h"
#include "sltune/core/metrics.h"
#include "sltune/core/optimizer.h"
#include "sltune/core/pattern_set.h"
#include "sltune/core/status.h"

namespace sltune::core {

struct EvaluationResult {
  // Over the evaluated rows only.
  CorrespondenceMetrics metrics;
  // Full frame (width x height). Pixels of rows that were not evaluated are
  // -1 / NaN like undecided ones; `rows` says which were.
  CorrespondenceMap decoded;
  // |d - g| per pixel, NaN where no truth or undecided (or row not evaluated).
  std::vector<float> error;
  // d - x per pixel (decoded column minus the pixel's x), NaN where undecided
  // (or row not evaluated).
  std::vector<float> disparity;
  // The rows evaluated, ascending.
  std::vector<int> rows;
};

// Captures `patterns` through `system`, decodes them with `decoder`
// (core::Decode with `options`) and compares with `truth_column` (width x
// height sub-columns; NaN, inf or < 0 = no truth). `rows`: the camera rows to
// evaluate (distinct, in [0, height)); empty = all. Only those rows are
// decoded.
StatusOr<EvaluationResult> Evaluate(ImagingSystem& system, const PatternSet& patterns, const Decoder& decoder,
                                    std::span<const float> truth_column, const DecodeOptions& options = {},
                                    std::span<const int> rows = {});
// The same with either decoder family (column_decoder.h); an own decoder's
// columns are rounded (its sub-column is in DecodeColumns' result).
StatusOr<EvaluationResult> Evaluate(ImagingSystem& system, const PatternSet& patterns, const ColumnDecoder& decoder,
                                    std::span<const float> truth_column, const ColumnDecodeOptions& options,
                                    std::span<const int> rows = {});

// ---------------------------------------------------------------------------
// Decoder-only tuning: the patterns stay frozen, only the ZNCC-NN parameters
// are learned (loss.h with pattern and image gradients off).
//
// The fixed patterns are captured num_captures times (fresh noise each time).
// With circular_shifts, every capture but the first projects the patterns
// circularly shifted by a random s (projected column n shows pattern column
// (n - s) mod N), and the truth follows: g' = (g - s) mod N in pattern columns;
// this trains the column branch on every column, as optical SGD does. Each
// iteration takes one capture (in turn) and a random minibatch_fraction of the
// training rows.
struct DecoderTuningSpec {
  DecoderSpec decoder{DecoderKind::kZnccNN, 5};  // must be ZNCC-NN_p
  std::string penalty = "tol:0";  // ParsePenalty form (table files are not read here)
  double tau = 200.0;             // (0, 1e6]
  // The paper's schedule. Measured on sim:board, Hamiltonian K = 4, ZNCC-NN_5,
  // 10% of every 4th row: exact 0.8% -> 22% (mean error 16 -> 3.8 columns) in
  // 1000 iterations, ~17 s on 2 cores; lr 1e-2 gets 12% in 200.
  int iterations = 1000;          // [1, 1000000]
  double minibatch_fraction = 0.15;  // of the training rows, (0, 1]
  OptimizerOptions optimizer = DefaultOptimizer();
  int num_captures = 4;           // distinct captures trained on, [1, 64]
  bool circular_shifts = true;
  std::vector<int> train_rows;    // camera rows to train on (distinct, in [0, height)); empty = all
  std::uint64_t seed = 1;         // decoder initialisation, shifts and minibatches

  // RMSprop, lr 1e-3 halved every 350 iterations (the paper's settings).
  static OptimizerOptions DefaultOptimizer();
  Status Check() const;
};

// Called after each iteration with its index (from 0) and training loss.
using DecoderTuningCallback = std::function<void(int iteration, double loss)>;

// Returns the trained decoder (identity-initialised from spec.seed first).
// truth_column: width x height, the through-the-rig ground truth of the
// unshifted projector (NaN = none).
StatusOr<Decoder> TuneDecoder(ImagingSystem& system, const PatternSet& patterns, std::span<const float> truth_column,
                              const DecoderTuningSpec& spec, const DecoderTuningCallback& callback = {});

}  // namespace sltune::core
