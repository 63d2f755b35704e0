#include "sltune/core/decoder.h"

#include <charconv>
#include <cmath>

#include "response.h"
#include "split_rng.h"
#include "sltune/core/pattern_set.h"
#include "sltune/core/shown.h"

namespace sltune::core {

Status DecoderSpec::Check() const {
  if (neighborhood < kMinNeighborhood || neighborhood > kMaxNeighborhood || neighborhood % 2 == 0)
    return InvalidArgument("decoder neighborhood p must be odd and in [" + std::to_string(kMinNeighborhood) +
                           ", " + std::to_string(kMaxNeighborhood) + "], got " + std::to_string(neighborhood));
  if (kind != DecoderKind::kZncc && kind != DecoderKind::kZnccNN)
    return InvalidArgument("decoder kind must be zncc or zncc-nn");
  return Status::Ok();
}

std::string DecoderSpec::ToString() const {
  std::string base = kind == DecoderKind::kZnccNN ? "zncc-nn" : "zncc";
  if (kind == DecoderKind::kZncc && neighborhood == 1) return base;
  return base + std::to_string(neighborhood);
}

StatusOr<DecoderSpec> DecoderSpec::Parse(std::string_view text) {
  const std::string original(text);
  DecoderSpec spec;
  if (text.rfind("zncc-nn", 0) == 0) {
    spec.kind = DecoderKind::kZnccNN;
    text.remove_prefix(7);
  } else if (text.rfind("zncc", 0) == 0) {
    spec.kind = DecoderKind::kZncc;
    text.remove_prefix(4);
  } else {
    return InvalidArgument("decoder " + Shown(original) + ": expected zncc, znccP or zncc-nnP (P odd in [1, 9])");
  }
  if (!text.empty() && text.front() == '_') text.remove_prefix(1);
  if (text.empty()) {
    if (spec.kind == DecoderKind::kZnccNN)
      return InvalidArgument("decoder " + Shown(original) + ": zncc-nn needs a neighborhood, e.g. zncc-nn5");
    spec.neighborhood = 1;
  } else {
    int p = 0;
    auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), p);
    if (ec != std::errc() || ptr != text.data() + text.size())
      return InvalidArgument("decoder " + Shown(original) + ": neighborhood must be an odd integer in [1, 9]");
    spec.neighborhood = p;
  }
  SLTUNE_RETURN_IF_ERROR(spec.Check());
  return spec;
}

template <typename T>
StatusOr<DecoderT<T>> DecoderT<T>::Create(const DecoderSpec& spec, int num_patterns, std::uint64_t seed) {
  SLTUNE_RETURN_IF_ERROR(spec.Check());
  if (num_patterns < kMinPatterns || num_patterns > kMaxPatterns)
    return InvalidArgument("decoder num_patterns K must be in [" + std::to_string(kMinPatterns) + ", " +
                           std::to_string(kMaxPatterns) + "], got " + std::to_string(num_patterns));
  DecoderT d;
  d.spec_ = spec;
  d.k_ = num_patterns;
  const int dim = spec.neighborhood * num_patterns;
  d.layout_.feature_dim = dim;
  if (spec.kind == DecoderKind::kZnccNN) {
    const std::size_t pp = static_cast<std::size_t>(dim) * dim;
    std::size_t off = 0;
    auto take = [&off](std::size_t n) { const std::size_t at = off; off += n; return at; };
    d.layout_.response = take(kResponseSegments);
    d.layout_.pixel_w1 = take(pp);
    d.layout_.pixel_b1 = take(dim);
    d.layout_.pixel_w2 = take(pp);
    d.layout_.pixel_b2 = take(dim);
    d.layout_.column_w1 = take(pp);
    d.layout_.column_b1 = take(dim);
    d.layout_.column_w2 = take(pp);
    d.layout_.column_b2 = take(dim);
    d.layout_.total = off;
    d.params_.assign(off, T(0));
    for (int s = 0; s < kResponseSegments; ++s) d.params_[d.layout_.response + s] = internal::IdentityRawSlope<T>();
    // W1 ~ N(0, 2/P) (He); W2 = 0 keeps each residual branch exactly zero at the start.
    internal::SplitRng rng(seed);  // portable draws (split_rng.h)
    const double sigma = std::sqrt(2.0 / dim);
    for (std::size_t i = 0; i < pp; ++i) d.params_[d.layout_.pixel_w1 + i] = static_cast<T>(sigma * rng.Normal());
    for (std::size_t i = 0; i < pp; ++i) d.params_[d.layout_.column_w1 + i] = static_cast<T>(sigma * rng.Normal());
  }
  return d;
}

template <typename T>
Status DecoderT<T>::SetParams(std::span<const T> values) {
  if (values.size() != params_.size())
    return InvalidArgument("decoder params: expected " + std::to_string(params_.size()) + " values for " +
                           spec_.ToString() + " with K=" + std::to_string(k_) + ", got " +
                           std::to_string(values.size()));
  for (std::size_t i = 0; i < values.size(); ++i)
    if (!std::isfinite(values[i])) return InvalidArgument("decoder params[" + std::to_string(i) + "] is not finite");
  params_.assign(values.begin(), values.end());
  return Status::Ok();
}

template <typename T>
T DecoderT<T>::Response(T x) const {
  if (!learnable()) return x;
  return internal::ResponseCurve<T>(params_.data() + layout_.response).Value(x);
}

template <typename T>
T DecoderT<T>::ResponseSlope(T x) const {
  if (!learnable()) return T(1);
  return internal::ResponseCurve<T>(params_.data() + layout_.response).Slope(x);
}

template <typename T>
template <typename U>
DecoderT<U> DecoderT<T>::Cast() const {
  DecoderT<U> out;
  out.spec_ = spec_;
  out.k_ = k_;
  out.layout_ = layout_;
  out.params_.assign(params_.begin(), params_.end());
  return out;
}

template class DecoderT<float>;
template class DecoderT<double>;
template DecoderT<double> DecoderT<float>::Cast<double>() const;
template DecoderT<float> DecoderT<double>::Cast<float>() const;
template DecoderT<float> DecoderT<float>::Cast<float>() const;
template DecoderT<double> DecoderT<double>::Cast<double>() const;

}  // namespace sltune::core
