// Every limit of the tuning API, each in one named constant.
//
// The TuningSpec fields' rows (tuning_fields.h) name them, and core checks
// against those rows (SessionSpec::Check, CaptureBudget::Check); the server's
// other messages (tuner_service.cc, config.cc) use them directly; a test
// (tests/clients/spec_limits_test.cc) compares the rows with the ranges that
// tuner.proto's comments state, so the documentation cannot drift either.
//
// Header-only and dependency-free: the clients, which link only the API,
// include it through sltune::base (core/base). Range checks that return
// a Status are in range_check.h.
#pragma once

#include <cmath>
#include <cstdint>
#include <string>

#include "sltune/core/format_number.h"

namespace sltune::core {

// A closed range of integers, [lo, hi].
struct IntRange {
  long long lo = 0, hi = 0;

  constexpr bool Contains(long long value) const { return value >= lo && value <= hi; }
  // "[1, 1000000]": integers as integers, the way a user types them.
  std::string Text() const {
    // Appended piece by piece: the operator+ chain trips GCC 12's -Wrestrict false positive.
    std::string text("[");
    text += std::to_string(lo);
    text += ", ";
    text += std::to_string(hi);
    text += "]";
    return text;
  }
};

// A range of reals, each end open or closed. NaN and infinities are never in it.
struct RealRange {
  double lo = 0, hi = 0;
  bool lo_open = false, hi_open = false;

  constexpr bool Contains(double value) const {
    // Written so that NaN fails every comparison.
    return (lo_open ? value > lo : value >= lo) && (hi_open ? value < hi : value <= hi) && value - value == 0.0;
  }
  // "(0, 1e+06]", with FormatNumber's shortest round-trip numbers.
  std::string Text() const {
    // Appended piece by piece: the operator+ chain trips GCC 12's -Wrestrict false positive.
    std::string text(lo_open ? "(" : "[");
    text += FormatNumber(lo);
    text += ", ";
    text += FormatNumber(hi);
    text += hi_open ? ")" : "]";
    return text;
  }
};

constexpr RealRange Closed(double lo, double hi) { return {lo, hi, false, false}; }
constexpr RealRange OpenClosed(double lo, double hi) { return {lo, hi, true, false}; }

// ---- patterns and the projector --------------------------------------------
inline constexpr int kMinPatterns = 1;      // any PatternSet
inline constexpr int kMaxPatterns = 32;
inline constexpr int kMinColumns = 8;       // N, the projector's columns
inline constexpr int kMaxColumns = 8192;
inline constexpr IntRange kColumnsRange{kMinColumns, kMaxColumns};

// ---- TuningSpec (core::SessionSpec) ----------------------------------------
// Iteration counts and intervals: one bound for all of them.
inline constexpr int kMaxIterations = 1000000;

inline constexpr IntRange kSessionPatternsRange{2, kMaxPatterns};  // K of a session: ZNCC needs two
inline constexpr RealRange kTauRange = OpenClosed(0, 1e6);         // tau and refinement_tau
inline constexpr RealRange kLearningRateRange = OpenClosed(0, 1);
inline constexpr IntRange kLearningRateDecayEveryRange{1, INT32_MAX};
inline constexpr RealRange kLearningRateDecayFactorRange = OpenClosed(0, 1);
inline constexpr RealRange kRmspropInitialMeanSquareRange = Closed(0, 1e30);
inline constexpr IntRange kIterationsRange{0, kMaxIterations};     // iterations and refinement_iterations
inline constexpr IntRange kIntervalRange{1, kMaxIterations};       // jacobian, ground truth, shift, checkpoint
inline constexpr IntRange kEvalIntervalRange{0, kMaxIterations};   // 0 = never
inline constexpr RealRange kMinibatchFractionRange = OpenClosed(0, 1);
inline constexpr RealRange kHoldoutFractionRange = Closed(0, 0.5);
inline constexpr RealRange kBandLimitRange = OpenClosed(0, 1);
inline constexpr RealRange kInitialPatternRange = Closed(0, 1);    // init_low; init_high in [init_low, 1]
inline constexpr IntRange kNonfiniteRetriesRange{0, 64};
inline constexpr IntRange kConvergenceWindowRange{1, kMaxIterations};  // until_converged (convergence.h)
inline constexpr RealRange kConvergenceMarginRange = Closed(0, 1);     // of the exact fraction
// Adaptive probing: RMS change of the pattern values since the last probe
// that re-measures the Jacobian (tuning.h), 0 = off (every jacobian_interval).
inline constexpr RealRange kJacobianChangeRange = Closed(0, 1);

// The Jacobian's probes (jacobian.h).
inline constexpr int kMinJacobianStride = 2;
inline constexpr int kMaxJacobianStride = 64;
inline constexpr IntRange kJacobianStrideRange{kMinJacobianStride, kMaxJacobianStride};
inline constexpr double kMinJacobianStep = 1e-4;
inline constexpr double kMaxJacobianStep = 0.5;
inline constexpr RealRange kJacobianStepRange = Closed(kMinJacobianStep, kMaxJacobianStep);
inline constexpr int kMaxJacobianSamples = 16;
inline constexpr IntRange kJacobianSamplesRange{1, kMaxJacobianSamples};

// The decoder's neighbourhood p (odd, decoder.h).
inline constexpr int kMinNeighborhood = 1;
inline constexpr int kMaxNeighborhood = 9;
// The decoder of an Evaluate, Decode or Scan request that names none and whose
// patterns are not a session's (server/src/result_source.h,
// DecoderOrDefault): untrained ZNCC_5, or ZNCC-NN_5 when it is to be tuned,
// or for gray-ps the code's own decoder (own_code.h), named kOwnDecoderSpec.
inline constexpr char kDefaultDecoderSpec[] = "zncc5";
inline constexpr char kDefaultTunedDecoderSpec[] = "zncc-nn5";
inline constexpr char kOwnDecoderSpec[] = "own";

// ---- the budget (cost.h) ---------------------------------------------------
inline constexpr double kDefaultCaptureRateHz = 15.0;
inline constexpr double kMaxCaptureRateHz = 100000.0;
inline constexpr RealRange kCaptureRateRange = OpenClosed(0, kMaxCaptureRateHz);
inline constexpr IntRange kMaxCapturesRange{1, 1000000000000000LL};
inline constexpr RealRange kMaxRigMinutesRange = OpenClosed(0, 1e9);

// ---- a scan's lit mask (lit_mask.h): its options' defaults and ranges -------
inline constexpr double kDefaultLitNoiseSigmas = 5.0;
inline constexpr RealRange kLitNoiseSigmasRange = Closed(0.0, 100.0);
inline constexpr double kDefaultLitContrastFraction = 0.25;
inline constexpr RealRange kLitContrastFractionRange = Closed(0.0, 1.0);
inline constexpr RealRange kLitNoiseRange = Closed(0.0, 1.0);  // 0 = measured

// ---- a scan's neighbourhood check (column_consistency.h) ---------------------
inline constexpr int kDefaultConsistencyWindow = 5;
inline constexpr IntRange kConsistencyWindowRange{3, 15};  // odd
inline constexpr double kDefaultConsistencySteps = 3.0;  // x the columns per camera pixel
inline constexpr RealRange kConsistencyJumpRange = Closed(0.0, 65536.0);  // 0 = the default

}  // namespace sltune::core
