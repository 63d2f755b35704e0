// Full-frame decoding: K camera images -> per-pixel projector column, and its
// sub-column refinement (RefineColumns, below).
//
// Computed tile by tile as matrix products of normalised pixel features
// against normalised column features, with the argmax fused per tile: the
// pixels x N score matrix of a frame is never materialised.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "sltune/core/decoder.h"
#include "sltune/core/pattern_set.h"
#include "sltune/core/status.h"

namespace sltune::core {

// images[(k * height + y) * width + x], intensities nominally in [0, 1].
struct ImageStack {
  int num_patterns = 0;
  int height = 0;
  int width = 0;
  std::span<const float> data;

  Status Check() const;
};

struct DecodeOptions {
  // Search only columns in [min_column, max_column] (-1 = projector's ends).
  int min_column = -1;
  int max_column = -1;
  // Band around an expected disparity: when band_half_width >= 0, pixel x
  // searches columns round(x + expected_disparity) +- band_half_width (then
  // intersected with [min_column, max_column]).
  double expected_disparity = 0.0;
  int band_half_width = -1;
  // A pixel whose feature standard deviation (over its pK intensities) is
  // below this is undecidable (-1): black, saturated or constant pixels.
  double min_feature_std = 1e-6;
  // A pixel whose best ZNCC score is below this is undecidable, in [-1, 1].
  double min_score = -1.0;
  int tile_pixels = 128;  // in [1, 65536]

  Status Check(int num_columns) const;
};

struct CorrespondenceMap {
  int height = 0;
  int width = 0;
  std::vector<std::int32_t> column;  // projector column per pixel, -1 = undecidable
  std::vector<float> score;          // best ZNCC score (NaN where undecidable)
};

StatusOr<CorrespondenceMap> Decode(const Decoder& decoder, const PatternSet& patterns,
                                   const ImageStack& images, const DecodeOptions& options);

// Sub-column refinement (issue 16): a pass after Decode, which decides integer
// columns only (a depth step of z^2 / (f_p b) per column). For each decided
// pixel with column c it computes the decoder's own score (the same pixel and
// column features, ZNCC-NN transforms and normalisation as Decode) against
// columns c-1, c and c+1 and returns a continuous column t in
// [c - 0.5, c + 0.5]: round(t) is still c except at the clamp, t = c +- 0.5
// exactly (where the maximum lies half a column or more away).
enum class SubcolumnMethod {
  // Parabola through the three scores; t = c + its vertex offset, clamped to
  // [-0.5, 0.5]. t = c at the projector's ends (c = 0 or N-1) and where the
  // parabola is not concave (flat scores, e.g. a zero-contrast pixel).
  kParabola,
  // The t in [c - 0.5, c + 0.5] (within [0, N-1]) that maximises the score
  // against column features interpolated linearly between adjacent columns:
  // for ZNCC, exactly the pattern values interpolated (as the virtual rig and
  // a projector with continuous optics render them); for ZNCC-NN the
  // transformed features g, Fbar are interpolated, which equals transforming
  // the interpolated patterns wherever neither the response curve nor a ReLU
  // has a kink between the two columns (both are piecewise linear). Closed
  // form: the score is (linear in t) / sqrt(quadratic in t) on each side of
  // c, with one stationary point. Same three scores as kParabola, plus two
  // products per adjacent column pair computed once per call.
  kInterpolated,
};

struct SubcolumnOptions {
  // kParabola is the default: on the virtual rig's sampling (1.6 projector
  // columns per camera pixel) it is the more accurate for ZNCC_5 and
  // ZNCC-NN_5; kInterpolated is 2-6x more accurate for p = 1 decoders on
  // sharp optics whose response the decoder knows (docs/numerics.md,
  // "Sub-column refinement").
  SubcolumnMethod method = SubcolumnMethod::kParabola;
  int tile_pixels = 128;  // pixels per feature batch, in [1, 65536]

  Status Check() const;
};

// Per pixel of `map` (row-major, map.height x map.width, which must equal the
// images'): the refined column, or NaN where map.column is -1. `map` is
// normally Decode's result for the same decoder, patterns and images; any map
// with columns in [-1, N-1] is accepted. Cost per decided pixel: one pixel
// feature (ZNCC-NN: its residual block, 2 (pK)^2 multiply-adds) and three pK
// dot products, against Decode's pK per searched column; plus the column
// side once (N pK, ZNCC-NN 2 N (pK)^2), as in Decode. Measured: 7-15% of
// Decode's time on a 640 x 480 frame with N = 1024 (docs/numerics.md).
StatusOr<std::vector<float>> RefineColumns(const Decoder& decoder, const PatternSet& patterns,
                                           const ImageStack& images, const CorrespondenceMap& map,
                                           const SubcolumnOptions& options = {});

}  // namespace sltune::core
