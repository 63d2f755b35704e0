// Per-row kernels of the fused tiles: row maximum, softmax-penalty and argmax
// (internal). The float versions use GCC/Clang vector extensions (8 lanes)
// so they vectorise without -ffast-math; the lane layout fixes the order of
// every sum, so results do not depend on the compiler's choices. The double
// versions are plain loops (used by gradient checks, not on hot paths).
#pragma once

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

namespace sltune::core::internal {

inline constexpr int kLanes = 8;
using F8 = float __attribute__((vector_size(32)));
using I8 = std::int32_t __attribute__((vector_size(32)));

inline F8 Load8(const float* p) {
  F8 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
inline void Store8(float* p, F8 v) { std::memcpy(p, &v, sizeof v); }
inline F8 Splat8(float x) { return F8{} + x; }

// Terms smaller than this are exactly 0 in the float kernels: probabilities
// exp(tau (s - max)) and the row's gradient terms p_n (r_n - L) (docs/numerics.md,
// "Subnormals"). 2^-64 is 40 binades below float's resolution against the
// row's largest term (exp(0) = 1, so z >= 1 and one ulp of z is 2^-23): such a
// term cannot change any sum it enters. It is also 62 binades above FLT_MIN
// (2^-126), so the products each kept term meets on its way to the gradients
// (the tile's coefficient tau / (V z), a feature entry, a decoder weight, a
// 1/norm) stay normal: no subnormal reaches the matrix products, where Intel
// cores would take a microcode assist per operation. The old floor, exp(-87)
// ~ 1.6e-38, was just above FLT_MIN, and any product of it was subnormal.
inline constexpr float kNegligibleTerm = 0x1p-64f;
inline constexpr float kExpFlushBelow = -44.3614195558365f;  // ln(2^-64), rounded to float

// exp(x) for x <= 0, relative error < 2e-7 down to ln(2^-64); below that (and
// for -inf) exactly 0, so the result is 0 or in [2^-64, 1], never subnormal.
// Branch-free so it runs 8 lanes at a time.
inline F8 ExpNonPositive8(F8 x) {
  const auto negligible = x < Splat8(kExpFlushBelow);
  x = negligible ? Splat8(kExpFlushBelow) : x;  // keeps the exponent bits below in range
  const F8 round = Splat8(12582912.0f);         // 1.5 * 2^23: adding it rounds to an integer
  const F8 k = (x * 1.44269504088896341f + round) - round;
  const F8 r = (x - k * 0.693145751953125f) - k * 1.428606765330187045e-6f;
  F8 p = Splat8(1.0f / 5040.0f);
  p = p * r + 1.0f / 720.0f;
  p = p * r + 1.0f / 120.0f;
  p = p * r + 1.0f / 24.0f;
  p = p * r + 1.0f / 6.0f;
  p = p * r + 0.5f;
  p = p * r + 1.0f;
  p = p * r + 1.0f;
  const I8 bits = (__builtin_convertvector(k, I8) + 127) << 23;
  return negligible ? F8{} : p * std::bit_cast<F8>(bits);
}

// t, or 0 when |t| < floor (lane-wise).
inline F8 FlushBelow8(F8 t, F8 floor) {
  const F8 magnitude = t < F8{} ? -t : t;
  return magnitude < floor ? F8{} : t;
}
inline float FlushBelow(float t, float floor) { return std::abs(t) < floor ? 0.0f : t; }

inline float ExpNonPositive(float x) {
  float lanes[kLanes] = {x};
  Store8(lanes, ExpNonPositive8(Load8(lanes)));
  return lanes[0];
}
inline double ExpNonPositive(double x) { return std::exp(x); }

inline float HorizontalMax(F8 v) {
  float l[kLanes];
  Store8(l, v);
  float m = l[0];
  for (int j = 1; j < kLanes; ++j) m = l[j] > m ? l[j] : m;
  return m;
}

inline float HorizontalSum(F8 v) {
  float l[kLanes];
  Store8(l, v);
  return ((l[0] + l[1]) + (l[2] + l[3])) + ((l[4] + l[5]) + (l[6] + l[7]));
}

inline float RowMax(const float* s, int n) {
  F8 m = Splat8(-std::numeric_limits<float>::infinity());
  int i = 0;
  for (; i + kLanes <= n; i += kLanes) {
    const F8 v = Load8(s + i);
    m = v > m ? v : m;
  }
  float r = HorizontalMax(m);
  for (; i < n; ++i) r = s[i] > r ? s[i] : r;
  return r;
}

inline double RowMax(const double* s, int n) {
  double r = -std::numeric_limits<double>::infinity();
  for (int i = 0; i < n; ++i) r = s[i] > r ? s[i] : r;
  return r;
}

// Row of scores s (in) -> s := weight * dL_row/ds (out); r[n] = rho(n - g).
// Returns the row's expected penalty L = softmax(tau s) . r, using
//   p = softmax(tau s) (max-subtracted), dL/ds_n = tau p_n (r_n - L).
// The float version drops negligible terms (kNegligibleTerm); the double one,
// the reference of the gradient checks, keeps every term.
inline float SoftmaxPenaltyRow(float* s, const float* r, int n, float tau, float weight) {
  const float smax = RowMax(s, n);
  const F8 vmax = Splat8(smax);
  F8 z8 = F8{}, l8 = F8{};
  int i = 0;
  for (; i + kLanes <= n; i += kLanes) {
    const F8 e = ExpNonPositive8((Load8(s + i) - vmax) * tau);
    Store8(s + i, e);
    z8 += e;
    l8 += e * Load8(r + i);
  }
  float z = HorizontalSum(z8), l = HorizontalSum(l8);
  for (; i < n; ++i) {
    const float e = ExpNonPositive((s[i] - smax) * tau);
    s[i] = e;
    z += e;
    l += e * r[i];
  }
  // z >= 1: the maximum contributes exp(0) = 1.
  const float expected = l / z;
  const float coef = tau * weight / z;
  const F8 c8 = Splat8(coef), e8 = Splat8(expected);
  // Each term p_n (r_n - L), relative to the row's largest probability (1),
  // below kNegligibleTerm is 0: the scaled term below coef * kNegligibleTerm.
  // (The product keeps its old order, (coef p_n) (r_n - L): results are the
  // old ones bit for bit wherever no term is dropped.)
  const F8 floor8 = Splat8(coef * kNegligibleTerm);
  i = 0;
  for (; i + kLanes <= n; i += kLanes)
    Store8(s + i, FlushBelow8(c8 * Load8(s + i) * (Load8(r + i) - e8), floor8));
  for (; i < n; ++i) s[i] = FlushBelow(coef * s[i] * (r[i] - expected), coef * kNegligibleTerm);
  return expected;
}

inline double SoftmaxPenaltyRow(double* s, const double* r, int n, double tau, double weight) {
  const double smax = RowMax(s, n);
  double z = 0, l = 0;
  for (int i = 0; i < n; ++i) {
    const double e = std::exp((s[i] - smax) * tau);
    s[i] = e;
    z += e;
    l += e * r[i];
  }
  const double expected = l / z;
  const double coef = tau * weight / z;
  for (int i = 0; i < n; ++i) s[i] = coef * s[i] * (r[i] - expected);
  return expected;
}

// Index of the first maximum of s[0..n) (n >= 1); *best receives it.
inline int RowArgmax(const float* s, int n, float* best) {
  F8 bv = Splat8(-std::numeric_limits<float>::infinity());
  I8 bi = I8{} - 1;
  I8 idx = {0, 1, 2, 3, 4, 5, 6, 7};
  int i = 0;
  for (; i + kLanes <= n; i += kLanes, idx += kLanes) {
    const F8 v = Load8(s + i);
    const auto better = v > bv;  // strict: each lane keeps its first maximum
    bv = better ? v : bv;
    bi = better ? idx : bi;
  }
  float lv[kLanes];
  std::int32_t li[kLanes];
  Store8(lv, bv);
  std::memcpy(li, &bi, sizeof li);
  float m = -std::numeric_limits<float>::infinity();
  int arg = -1;
  for (int j = 0; j < kLanes; ++j)
    if (li[j] >= 0 && (lv[j] > m || (lv[j] == m && li[j] < arg))) {
      m = lv[j];
      arg = li[j];
    }
  for (; i < n; ++i)
    if (s[i] > m || arg < 0) {
      m = s[i];
      arg = i;
    }
  *best = m;
  return arg < 0 ? 0 : arg;
}

}  // namespace sltune::core::internal
