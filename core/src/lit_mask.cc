#include "sltune/core/lit_mask.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "sltune/core/quantile.h"
#include "sltune/core/range_check.h"

namespace sltune::core {
namespace {

// The median of `values` (reordered); 0 when empty.
double MedianOf(std::vector<float>& values) { return QuantileInPlace(std::span<float>(values), 0.5); }

}  // namespace

Status LitOptions::Check() const {
  SLTUNE_RETURN_IF_ERROR(CheckInRange("lit.noise_sigmas", noise_sigmas, kLitNoiseSigmasRange));
  SLTUNE_RETURN_IF_ERROR(CheckInRange("lit.min_contrast_fraction", min_contrast_fraction, kLitContrastFractionRange));
  return CheckInRange("lit.noise", noise, kLitNoiseRange);
}

double FrameNoise(std::span<const float> frame, int width, int height) {
  std::vector<float> differences;
  differences.reserve(frame.size());
  for (int y = 0; y < height; ++y) {
    const float* row = frame.data() + static_cast<std::size_t>(y) * width;
    for (int x = 0; x + 1 < width; ++x)
      if (std::isfinite(row[x]) && std::isfinite(row[x + 1])) differences.push_back(row[x + 1] - row[x]);
  }
  if (differences.empty()) return 0;
  const double centre = MedianOf(differences);
  for (float& d : differences) d = static_cast<float>(std::abs(d - centre));
  return 1.4826 * MedianOf(differences) / std::sqrt(2.0);
}

StatusOr<LitMeasurement> MeasureLit(std::span<const float> black, std::span<const float> white, int width,
                                    int height, int camera_bits, const LitOptions& options) {
  SLTUNE_RETURN_IF_ERROR(options.Check());
  if (width < 1 || height < 1)
    return InvalidArgument("lit: width and height must be >= 1, got " + std::to_string(width) + " x " +
                           std::to_string(height));
  const std::size_t plane = static_cast<std::size_t>(width) * height;
  if (black.size() != plane || white.size() != plane)
    return InvalidArgument("lit: the black and white frames must hold width x height = " + std::to_string(plane) +
                           " values, got " + std::to_string(black.size()) + " and " + std::to_string(white.size()));
  if (camera_bits < 0 || camera_bits > 32)
    return InvalidArgument("lit: camera_bits must be in [0, 32], got " + std::to_string(camera_bits));

  LitMeasurement out;
  out.noise_measured = options.noise == 0.0;
  double noise = out.noise_measured ? FrameNoise(black, width, height) : options.noise;
  if (camera_bits > 0) noise = std::max(noise, 1.0 / (std::ldexp(1.0, camera_bits) - 1.0) / std::sqrt(12.0));
  out.noise = noise;
  const double noise_term = options.noise_sigmas * std::sqrt(2.0) * noise;

  std::vector<float> contrast(plane);
  std::vector<float> above_noise;
  above_noise.reserve(plane);
  for (std::size_t i = 0; i < plane; ++i) {
    contrast[i] = white[i] - black[i];  // NaN when either is
    if (contrast[i] > noise_term) above_noise.push_back(contrast[i]);
  }
  out.contrast = MedianOf(above_noise);
  out.threshold = std::max(noise_term, options.min_contrast_fraction * out.contrast);
  out.lit.assign(plane, 0);
  for (std::size_t i = 0; i < plane; ++i) {
    out.lit[i] = contrast[i] > out.threshold;  // false for NaN
    out.unlit += !out.lit[i];
  }
  return out;
}

}  // namespace sltune::core
