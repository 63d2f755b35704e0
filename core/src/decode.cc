#include "sltune/core/decode.h"

#include <cmath>
#include <limits>
#include <string>

#include "gemm.h"
#include "sltune/core/parallel.h"
#include "zncc_features.h"
#include "kernels.h"

namespace sltune::core {

Status ImageStack::Check() const {
  if (num_patterns < kMinPatterns || num_patterns > kMaxPatterns)
    return InvalidArgument("images num_patterns must be in [" + std::to_string(kMinPatterns) + ", " +
                           std::to_string(kMaxPatterns) + "], got " + std::to_string(num_patterns));
  if (height < 1 || width < 1)
    return InvalidArgument("images height and width must be >= 1, got " + std::to_string(height) + " x " +
                           std::to_string(width));
  const std::size_t expected = static_cast<std::size_t>(num_patterns) * height * width;
  if (data.size() != expected)
    return InvalidArgument("images data must hold K*height*width = " + std::to_string(expected) + " values, got " +
                           std::to_string(data.size()));
  return Status::Ok();
}

Status DecodeOptions::Check(int num_columns) const {
  const std::string range = "[-1, " + std::to_string(num_columns - 1) + "]";
  if (min_column < -1 || min_column >= num_columns)
    return InvalidArgument("min_column must be in " + range + ", got " + std::to_string(min_column));
  if (max_column < -1 || max_column >= num_columns)
    return InvalidArgument("max_column must be in " + range + ", got " + std::to_string(max_column));
  if (min_column >= 0 && max_column >= 0 && min_column > max_column)
    return InvalidArgument("min_column (" + std::to_string(min_column) + ") must be <= max_column (" +
                           std::to_string(max_column) + ")");
  if (band_half_width < -1 || band_half_width > 65536)
    return InvalidArgument("band_half_width must be -1 (off) or in [0, 65536], got " + std::to_string(band_half_width));
  if (!std::isfinite(expected_disparity) || std::abs(expected_disparity) > 1e6)
    return InvalidArgument("expected_disparity must be finite with |value| <= 1e6");
  if (!(min_feature_std >= 0.0 && min_feature_std <= 1e3))
    return InvalidArgument("min_feature_std must be in [0, 1000], got " + std::to_string(min_feature_std));
  if (!(min_score >= -1.0 && min_score <= 1.0))
    return InvalidArgument("min_score must be in [-1, 1], got " + std::to_string(min_score));
  if (tile_pixels < 1 || tile_pixels > 65536)
    return InvalidArgument("tile_pixels must be in [1, 65536], got " + std::to_string(tile_pixels));
  return Status::Ok();
}

StatusOr<CorrespondenceMap> Decode(const Decoder& decoder, const PatternSet& patterns, const ImageStack& images,
                                   const DecodeOptions& options) {
  const ScopedDenormalFlush flush;  // the column side runs here, the rows on ParallelFor's workers
  SLTUNE_RETURN_IF_ERROR(images.Check());
  SLTUNE_RETURN_IF_ERROR(PatternSet::Check(patterns.num_patterns(), patterns.num_columns()));
  SLTUNE_RETURN_IF_ERROR(patterns.CheckFinite());
  SLTUNE_RETURN_IF_ERROR(options.Check(patterns.num_columns()));
  const int kp = decoder.num_patterns();
  if (patterns.num_patterns() != kp || images.num_patterns != kp)
    return InvalidArgument("num_patterns mismatch: decoder K=" + std::to_string(kp) + ", patterns K=" +
                           std::to_string(patterns.num_patterns()) + ", images K=" + std::to_string(images.num_patterns));

  const int n_cols = patterns.num_columns();
  const int dim = decoder.feature_dim();
  const int p = decoder.neighborhood();
  const int width = images.width;
  const std::size_t pattern_stride = static_cast<std::size_t>(images.height) * width;
  const bool nn = decoder.learnable();
  const int lo_global = options.min_column >= 0 ? options.min_column : 0;
  const int hi_global = options.max_column >= 0 ? options.max_column : n_cols - 1;
  // Feature variance threshold: sum of squares over dim values of the centred feature.
  const double min_ss = options.min_feature_std * options.min_feature_std * dim;

  internal::ColumnSide<float> cs;
  internal::ComputeColumnSide(decoder, patterns, cs);

  CorrespondenceMap map;
  map.height = images.height;
  map.width = width;
  map.column.assign(pattern_stride, -1);
  map.score.assign(pattern_stride, std::numeric_limits<float>::quiet_NaN());

  const int tile = std::min(options.tile_pixels, width);
  const internal::ResidualWeights<float> pixel_block =
      nn ? internal::PixelBlock(decoder) : internal::ResidualWeights<float>{};

  // Rows are decoded in parallel; each pixel is written by exactly one worker.
  // Tiles never cross a row, so a band window's union over a tile stays narrow.
  auto decode_rows = [&](const cv::Range& rows) {
    const std::size_t tp = static_cast<std::size_t>(tile) * dim;
    std::vector<float> feat(tp), pre(nn ? tp : 0), act(nn ? tp : 0), y(nn ? tp : 0), u(tp);
    std::vector<float> scores(static_cast<std::size_t>(tile) * (hi_global - lo_global + 1));
    std::vector<unsigned char> decidable(tile);
    std::vector<int> lo(tile), hi(tile);
    for (int row = rows.start; row < rows.end; ++row) {
      const float* row0 = images.data.data() + static_cast<std::size_t>(row) * width;
      for (int x0 = 0; x0 < width; x0 += tile) {
        const int count = std::min(tile, width - x0);
        int tile_lo = hi_global + 1, tile_hi = lo_global - 1;
        for (int i = 0; i < count; ++i) {
          const int x = x0 + i;
          float* f = feat.data() + static_cast<std::size_t>(i) * dim;
          internal::ExtractPixelFeature(row0, pattern_stride, width, x, kp, p, f);
          bool finite = true;
          for (int j = 0; j < dim; ++j) finite = finite && std::isfinite(f[j]);
          if (!finite) std::fill(f, f + dim, 0.0f);
          int l = lo_global, h = hi_global;
          if (options.band_half_width >= 0) {
            const double centre = std::round(x + options.expected_disparity);
            l = static_cast<int>(std::max<double>(l, centre - options.band_half_width));
            h = static_cast<int>(std::min<double>(h, centre + options.band_half_width));
          }
          lo[i] = l;
          hi[i] = h;
          // Contrast is judged on the camera's own intensities, before F().
          const double ss = internal::CentredSumOfSquares(f, dim);
          decidable[i] = finite && l <= h && ss > min_ss && ss > 0.0;
          if (decidable[i]) {
            tile_lo = std::min(tile_lo, l);
            tile_hi = std::max(tile_hi, h);
          }
        }
        if (tile_lo > tile_hi) continue;  // nothing to search in this tile
        const float* yfeat = feat.data();
        if (nn) {
          internal::ResidualForward(pixel_block, count, dim, feat.data(), pre.data(), act.data(), y.data());
          yfeat = y.data();
        }
        for (int i = 0; i < count; ++i)
          internal::NormalizeFeature(yfeat + static_cast<std::size_t>(i) * dim, dim,
                                     u.data() + static_cast<std::size_t>(i) * dim);
        const int span = tile_hi - tile_lo + 1;
        internal::Gemm(false, true, count, span, dim, 1.0f, u.data(), dim,
                       cs.v.data() + static_cast<std::size_t>(tile_lo) * dim, dim, 0.0f, scores.data(), span);
        for (int i = 0; i < count; ++i) {
          if (!decidable[i]) continue;
          float best = 0.0f;
          const float* s = scores.data() + static_cast<std::size_t>(i) * span + (lo[i] - tile_lo);
          const int arg = internal::RowArgmax(s, hi[i] - lo[i] + 1, &best);
          if (best < options.min_score) continue;
          const std::size_t pix = static_cast<std::size_t>(row) * width + x0 + i;
          map.column[pix] = lo[i] + arg;
          map.score[pix] = best;
        }
      }
    }
  };
  ParallelFor(cv::Range(0, images.height), decode_rows, std::min(images.height, 64));
  return map;
}

}  // namespace sltune::core
