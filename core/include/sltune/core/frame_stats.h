// What a camera frame says about a rig being set up (issue 29): its
// histogram, black and white levels, the saturated and lit fractions and a
// focus measure that rises as the image of the projection sharpens. The
// preview (PreviewRig) and the exposure search (devices::FindExposure) read
// it; the percentiles and thresholds are named in setup_limits.h.
//
// Domain: pixel values are fractions of the camera's full scale, [0, 1]
// (raw / (2^bits - 1)). Values outside [0, 1] or not finite are counted as
// invalid and left out of every statistic; a frame with no valid pixel has
// zero levels and focus (never NaN).
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "sltune/core/setup_limits.h"
#include "sltune/core/status.h"

namespace sltune::core {

struct FrameStats {
  int width = 0, height = 0, bit_depth = 8;
  // kFrameHistogramBins equal bins over [0, 1]; 1.0 falls in the last bin.
  std::vector<std::int64_t> histogram;
  std::int64_t valid_pixels = 0;
  std::int64_t invalid_pixels = 0;  // not finite or outside [0, 1]
  double mean = 0;
  double black_level = 0;          // kBlackPercentile of the valid pixels
  double white_level = 0;          // kWhitePercentile
  double saturated_fraction = 0;   // valid pixels at full scale (IsSaturated), of the valid pixels
  double lit_fraction = 0;         // pixels above black + kLitThreshold (white - black), of the valid pixels
  // Variance of the 4-neighbour Laplacian over the lit pixels and their
  // neighbours (interior pixels with four valid neighbours), in (full scale)^2;
  // 0 when nothing is lit. Sharper edges, larger values.
  double focus = 0;
};

// A value at full scale: within half a count of 1 at `bit_depth` bits.
bool IsSaturated(float value, int bit_depth);

// INVALID_ARGUMENT when the size is not width x height (both >= 1) or
// bit_depth is outside [1, 32].
StatusOr<FrameStats> ComputeFrameStats(int width, int height, int bit_depth, std::span<const float> pixels);

}  // namespace sltune::core
