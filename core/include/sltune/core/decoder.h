// Decoders of paper Eq. 12-15: ZNCC_p and ZNCC-NN_p.
//
// Features. A pixel feature is the K intensities of a pixel and of its 1 x p
// row neighbourhood; a column feature is the K pattern values of a projector
// column and of its p neighbouring columns. Both are pK vectors laid out as
// f[j * K + k] for neighbour j = 0..p-1 (offset j - p/2) and pattern k.
// Boundary rule: neighbours beyond an end are replicated from the end column
// (index clamped to [0, W-1] for pixels, [0, N-1] for projector columns).
//
// Similarity. z = <u, v> with u = centre(f_m)/sqrt(|centre(f_m)|^2 + eps) and
// the same for the column, eps = kZnccEpsilon: a zero-variance feature gives
// u = 0 and so z = 0 against every column (finite, never NaN).
//
// ZNCC-NN_p. z = ZNCC(f_m + F(f_m), g(f_n) + Fbar(g(f_n))) where
//   g   is the projector response: monotone piecewise linear on [0, 1] with
//       kResponseSegments segments, g(0) = 0, segment slopes softplus(w_s) > 0
//       (monotone by construction), extended linearly outside [0, 1];
//   F, Fbar are residual blocks x -> x + W2 relu(W1 x + b1) + b2 with
//       pK x pK weights.
// Initialisation is the identity: g(x) = x, W2 = b2 = 0 (W1 random so the
// branches can learn), so ZNCC-NN_p starts equal to ZNCC_p.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "sltune/core/limits.h"  // kMin/kMaxNeighborhood
#include "sltune/core/status.h"

namespace sltune::core {

inline constexpr int kResponseSegments = 32;
inline constexpr double kZnccEpsilon = 1e-8;

enum class DecoderKind { kZncc, kZnccNN };

struct DecoderSpec {
  DecoderKind kind = DecoderKind::kZncc;
  int neighborhood = 1;  // p: odd, in [kMinNeighborhood, kMaxNeighborhood]

  Status Check() const;
  // "zncc", "zncc5", "zncc-nn5".
  std::string ToString() const;
  // Accepts the forms ToString() prints ("zncc" means p = 1; "zncc_5" too).
  static StatusOr<DecoderSpec> Parse(std::string_view text);
};

// Offsets of each learnable block inside DecoderT::params(); P = pK.
struct DecoderParamLayout {
  int feature_dim = 0;  // P
  std::size_t response = 0;          // kResponseSegments raw slopes (softplus^-1)
  std::size_t pixel_w1 = 0, pixel_b1 = 0, pixel_w2 = 0, pixel_b2 = 0;     // F
  std::size_t column_w1 = 0, column_b1 = 0, column_w2 = 0, column_b2 = 0; // Fbar
  std::size_t total = 0;  // 4 P^2 + 4 P + kResponseSegments for ZNCC-NN, 0 for ZNCC
};

template <typename T>
class DecoderT {
 public:
  // Identity-initialised decoder for K patterns (W1 drawn from `seed`).
  static StatusOr<DecoderT> Create(const DecoderSpec& spec, int num_patterns, std::uint64_t seed = 1);

  const DecoderSpec& spec() const { return spec_; }
  int num_patterns() const { return k_; }
  int neighborhood() const { return spec_.neighborhood; }
  int feature_dim() const { return spec_.neighborhood * k_; }
  bool learnable() const { return spec_.kind == DecoderKind::kZnccNN; }
  const DecoderParamLayout& layout() const { return layout_; }

  // Flat parameter vector (empty for ZNCC); layout() tells the blocks apart.
  std::span<T> params() { return params_; }
  std::span<const T> params() const { return params_; }
  // Replaces all parameters; refuses a size mismatch or non-finite values.
  Status SetParams(std::span<const T> values);

  // Projector response g(x) and its derivative dg/dx (identity for ZNCC).
  T Response(T x) const;
  T ResponseSlope(T x) const;

  // Converts between precisions (for gradient checks and float-vs-double tests).
  template <typename U>
  DecoderT<U> Cast() const;

 private:
  template <typename U>
  friend class DecoderT;
  DecoderSpec spec_;
  int k_ = 0;
  DecoderParamLayout layout_;
  std::vector<T> params_;
};

using Decoder = DecoderT<float>;
using DecoderD = DecoderT<double>;

}  // namespace sltune::core
