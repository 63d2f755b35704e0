// Small synthetic worlds shared by the core tests (test-only).
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "sltune/core/decoder.h"
#include "sltune/core/imaging.h"
#include "sltune/core/loss.h"
#include "sltune/core/pattern_set.h"

namespace sltune::testing {

// Images of a textured plane under `patterns`: pixel (r, x) sees sub-column
// g = offset + slope * x + 0.37 r, intensity = albedo * c_k(round g) + ambient + noise.
template <typename T>
struct SyntheticBatch {
  int rows = 0, width = 0, k = 0;
  std::vector<T> images, truth;
  core::TrainingBatchT<T> View() const { return {k, rows, width, images, truth}; }
};

template <typename T>
SyntheticBatch<T> MakeBatch(const core::PatternSetT<T>& pats, int rows, int width, double offset, double slope,
                            double noise, std::uint64_t seed) {
  SyntheticBatch<T> b;
  b.rows = rows;
  b.width = width;
  b.k = pats.num_patterns();
  b.images.resize(static_cast<std::size_t>(b.k) * rows * width);
  b.truth.resize(static_cast<std::size_t>(rows) * width);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> albedo(0.3, 1.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  for (int r = 0; r < rows; ++r)
    for (int x = 0; x < width; ++x) {
      const double g = offset + slope * x + 0.37 * r;
      b.truth[static_cast<std::size_t>(r) * width + x] = static_cast<T>(g);
      const int col = std::clamp(static_cast<int>(std::lround(g)), 0, pats.num_columns() - 1);
      const double a = albedo(rng);
      for (int k = 0; k < b.k; ++k)
        b.images[(static_cast<std::size_t>(k) * rows + r) * width + x] =
            static_cast<T>(a * pats.at(k, col) + 0.05 + noise * gauss(rng));
    }
  return b;
}

template <typename T>
core::PatternSetT<T> RandomPatterns(int k, int n, std::uint64_t seed, double lo = 0.05, double hi = 0.95) {
  core::PatternSetT<T> pats(k, n);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(lo, hi);
  for (auto& v : pats.values()) v = static_cast<T>(u(rng));
  return pats;
}

// A ZNCC-NN decoder moved away from its identity start so every block matters.
inline core::DecoderD PerturbedDecoder(const core::DecoderSpec& spec, int k, std::uint64_t seed) {
  auto d = core::DecoderD::Create(spec, k, seed).value();
  if (!d.learnable()) return d;
  std::mt19937_64 rng(seed + 99);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::vector<double> p(d.params().begin(), d.params().end());
  const auto& l = d.layout();
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (i < l.response + core::kResponseSegments) p[i] += 0.5 * gauss(rng);   // uneven response
    else p[i] = 0.3 * gauss(rng);                                             // non-zero branches
  }
  if (!d.SetParams(p).ok()) std::abort();
  return d;
}

// A plane seen by a linear camera: pixel (x, y) sees sub-column
// u = 0.6 + slope x + 0.37 y and reads albedo * lerp(c, u) + 0.05, optionally
// with optional camera noise, quantised to `bits`, or a constant level (black /
// saturated rig). A NaN or
// Inf can be injected into one pixel of the Capture call number `poison_call`.
class PlaneSystem final : public core::ImagingSystem {
 public:
  PlaneSystem(int width, int height, int columns) : w_(width), h_(height), n_(columns) {
    slope_ = (columns - 2.5 - 0.37 * (height - 1)) / width;
  }
  int num_columns() const override { return n_; }
  int width() const override { return w_; }
  int height() const override { return h_; }
  core::Status Capture(const core::PatternSet& pats, std::vector<float>* images) override {
    const std::size_t plane = static_cast<std::size_t>(w_) * h_;
    images->resize(plane * pats.num_patterns());
    for (int k = 0; k < pats.num_patterns(); ++k)
      for (int y = 0; y < h_; ++y)
        for (int x = 0; x < w_; ++x) {
          const double u = 0.6 + slope_ * x + 0.37 * y;
          const int n0 = static_cast<int>(std::floor(u));
          const double f = u - n0;
          const double albedo = 0.55 + 0.4 * std::abs(std::sin(1.3 * x + 2.1 * y));
          double v = albedo * ((1 - f) * pats.at(k, n0) + f * pats.at(k, n0 + 1)) + 0.05;
          if (noise > 0) v += noise * gauss_(rng_);
          if (constant >= 0) v = constant;
          if (bits > 0) {
            const double levels = std::ldexp(1.0, bits) - 1;
            v = std::round(std::clamp(v, 0.0, 1.0) * levels) / levels;
          }
          (*images)[k * plane + static_cast<std::size_t>(y) * w_ + x] = static_cast<float>(v);
        }
    if (calls_++ == poison_call) (*images)[images->size() / 2] = poison;
    return core::Status::Ok();
  }
  int calls() const { return calls_; }

  double noise = 0;      // > 0: Gaussian camera noise of this standard deviation
  double constant = -1;  // >= 0: every pixel reads this
  int bits = 0;          // > 0: quantise to 2^bits - 1 levels
  int poison_call = -1;
  float poison = std::numeric_limits<float>::quiet_NaN();

 private:
  int w_, h_, n_;
  double slope_;
  int calls_ = 0;
  std::mt19937_64 rng_{5};
  std::normal_distribution<double> gauss_{0.0, 1.0};
};

}  // namespace sltune::testing
