// A set of K one-dimensional projection patterns of N columns each.
// Values are projector control values in [0, 1]; a pattern is constant down
// each projector column, so one row of N values describes a whole frame.
#pragma once

#include <cstddef>
#include <span>
#include <vector>

#include "sltune/core/limits.h"  // kMin/kMaxPatterns, kMin/kMaxColumns
#include "sltune/core/status.h"

namespace sltune::core {

template <typename T>
class PatternSetT {
 public:
  PatternSetT() = default;
  // K x N patterns, all set to `fill`. Precondition: Check(K, N) is OK.
  PatternSetT(int num_patterns, int num_columns, T fill = T(0.5))
      : k_(num_patterns), n_(num_columns),
        values_(static_cast<std::size_t>(num_patterns) * num_columns, fill) {}

  // Validates K in [kMinPatterns, kMaxPatterns] and N in [kMinColumns, kMaxColumns].
  static Status Check(int num_patterns, int num_columns);
  // Refuses NaN or infinite values, naming the pattern and column.
  Status CheckFinite() const;

  int num_patterns() const { return k_; }
  int num_columns() const { return n_; }
  T& at(int k, int n) { return values_[static_cast<std::size_t>(k) * n_ + n]; }
  T at(int k, int n) const { return values_[static_cast<std::size_t>(k) * n_ + n]; }
  // Row-major K x N.
  std::span<T> values() { return values_; }
  std::span<const T> values() const { return values_; }
  std::span<T> pattern(int k) { return std::span<T>(values_).subspan(static_cast<std::size_t>(k) * n_, n_); }
  std::span<const T> pattern(int k) const {
    return std::span<const T>(values_).subspan(static_cast<std::size_t>(k) * n_, n_);
  }

 private:
  int k_ = 0;
  int n_ = 0;
  std::vector<T> values_;
};

using PatternSet = PatternSetT<float>;
using PatternSetD = PatternSetT<double>;

// Constraint projection applied after every optimiser step.
struct PatternConstraints {
  // Fraction of the projector's Nyquist frequency (N/2 cycles per pattern)
  // kept by the band limit, in (0, 1]; 1 disables band-limiting.
  double band_limit = 0.5;
  Status Check() const;
};

// The patterns as projected with a circular shift (paper 4.1): projected
// column n shows pattern column (n - shift) mod N, for any integer shift.
template <typename T>
PatternSetT<T> CircularlyShifted(const PatternSetT<T>& patterns, int shift);

// A correspondence g in projected columns, seen in pattern columns under that
// shift: (g - shift) mod N, kept in [-0.5, N - 0.5) so that round() names the
// pattern column. Non-finite g passes through unchanged.
float ShiftedCorrespondence(float g, int shift, int num_columns);

// Clamps every value to [0, 1] (NaN becomes 0.5 so it can never propagate).
template <typename T>
void ClampPatterns(PatternSetT<T>& patterns);

// Removes every frequency component above band_limit * Nyquist from each
// pattern (pattern treated as periodic, matching circular shifts) by a real
// DFT; keeps DC and all bins f <= floor(band_limit * N / 2) unchanged.
template <typename T>
Status BandLimit(PatternSetT<T>& patterns, double band_limit);

// Band-limit, then clamp: the projection onto the constraint set used after
// every step (clamping last guarantees values stay in [0, 1]).
template <typename T>
Status ApplyConstraints(PatternSetT<T>& patterns, const PatternConstraints& constraints);

}  // namespace sltune::core
