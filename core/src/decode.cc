#include "sltune/core/decode.h"

#include <algorithm>
#include <cmath>
#include <cstring>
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

// ---------------------------------------------------------------------------
// Sub-column refinement. Kept out of Decode's fused loop on purpose: Decode's
// cost is the N-column argmax, and a map that is only needed as integers (the
// tuning loop's ground truth, the metrics) should not pay for this pass.

namespace {

// The pixel's scores against three consecutive columns (v: 3 x dim,
// row-major), u read once. Summed in double: products of two floats are exact
// there, and both methods take differences of scores that agree to ~1e-4 when
// adjacent columns are alike (a Hamiltonian K = 4 edge spans ~85 columns),
// where float sums would move t by ~3e-4 column. Four lanes: a serial sum
// would wait on every addition.
inline void SubcolumnDot3(const float* u, const float* v, int dim, double* z) {
  using F4 = float __attribute__((vector_size(16)));
  using D4 = double __attribute__((vector_size(32)));
  auto load = [](const float* p) {
    F4 x;
    std::memcpy(&x, p, sizeof x);
    return __builtin_convertvector(x, D4);
  };
  D4 a0{}, a1{}, a2{};
  int i = 0;
  for (; i + 4 <= dim; i += 4) {
    const D4 x = load(u + i);
    a0 += x * load(v + i);
    a1 += x * load(v + dim + i);
    a2 += x * load(v + 2 * dim + i);
  }
  double t0 = (a0[0] + a0[1]) + (a0[2] + a0[3]);
  double t1 = (a1[0] + a1[1]) + (a1[2] + a1[3]);
  double t2 = (a2[0] + a2[1]) + (a2[2] + a2[3]);
  for (; i < dim; ++i) {
    const double x = u[i];
    t0 += x * v[i];
    t1 += x * v[dim + i];
    t2 += x * v[2 * dim + i];
  }
  z[0] = t0;
  z[1] = t1;
  z[2] = t2;
}

// Vertex offset of the parabola through (-1, zm), (0, z0), (1, zp); 0 when it
// is not concave (a flat or convex triple has no maximum to move towards).
inline double SubcolumnParabolaOffset(double zm, double z0, double zp) {
  const double curvature = zm - 2.0 * z0 + zp;
  if (!(curvature < 0.0)) return 0.0;
  return std::clamp(0.5 * (zm - zp) / curvature, -0.5, 0.5);
}

// One side of c under kInterpolated. With a0 = s0 v_c and a1 = s1 v_n the
// centred features (before normalisation) of column c and its neighbour n,
// the feature at fraction f towards n is a0 + f (a1 - a0), and its score is
//   z(f) = L / sqrt(Q),  L = A + D f,  Q = q0 + 2 q1 f + q2 f^2,
// A = s0 z0, D = s1 z1 - s0 z0 (z0, z1 the pixel's scores at c and n),
// q0 = |a0|^2 + eps = s0^2, q1 = <a0, a1 - a0>, q2 = |a1 - a0|^2.
// z' Q^(3/2) = D Q - L Q'/2 = (D q0 - A q1) + (D q1 - A q2) f is linear, so
// its signs at f = 0 and f = 0.5 say where the maximum over [0, 0.5] is:
// f = 0.5 if z still rises there (rising throughout, or falling then rising:
// then the end may beat c), the stationary point if z rises then falls, else
// 0. So z is evaluated once per side (its division and square root are most
// of this method's cost over kParabola's). Writes the best f and returns its
// score; c (f = 0, score z0) wins ties.
inline double SubcolumnBestOnSide(double z0, double s0, double z1, double s1, double q1, double q2, double* f_best) {
  const double a = s0 * z0, d = s1 * z1 - s0 * z0, q0 = s0 * s0;
  const double n0 = d * q0 - a * q1, n1 = d * q1 - a * q2;
  const double n_half = n0 + 0.5 * n1;
  // Needed only where n0 > 0 >= n_half, i.e. n1 < 0, and then in (0, 0.5];
  // the guard keeps the unused lanes from dividing by zero.
  const double stationary = n1 < 0.0 ? -n0 / n1 : 0.5;
  const double f = n_half > 0.0 ? 0.5 : n0 > 0.0 ? stationary : 0.0;
  // Q >= eps exactly; the bound only guards rounding.
  const double q = std::max(q0 + f * (2.0 * q1 + q2 * f), 0.5 * kZnccEpsilon);
  const double z = (a + d * f) / std::sqrt(q);
  const bool better = z > z0;
  *f_best = better ? f : 0.0;
  return better ? z : z0;
}

}  // namespace

Status SubcolumnOptions::Check() const {
  if (method != SubcolumnMethod::kParabola && method != SubcolumnMethod::kInterpolated)
    return InvalidArgument("subcolumn method must be kParabola (0) or kInterpolated (1), got " +
                           std::to_string(static_cast<int>(method)));
  if (tile_pixels < 1 || tile_pixels > 65536)
    return InvalidArgument("subcolumn tile_pixels must be in [1, 65536], got " + std::to_string(tile_pixels));
  return Status::Ok();
}

StatusOr<std::vector<float>> RefineColumns(const Decoder& decoder, const PatternSet& patterns,
                                           const ImageStack& images, const CorrespondenceMap& map,
                                           const SubcolumnOptions& options) {
  const ScopedDenormalFlush flush;
  SLTUNE_RETURN_IF_ERROR(images.Check());
  SLTUNE_RETURN_IF_ERROR(PatternSet::Check(patterns.num_patterns(), patterns.num_columns()));
  SLTUNE_RETURN_IF_ERROR(patterns.CheckFinite());
  SLTUNE_RETURN_IF_ERROR(options.Check());
  const int kp = decoder.num_patterns();
  if (patterns.num_patterns() != kp || images.num_patterns != kp)
    return InvalidArgument("num_patterns mismatch: decoder K=" + std::to_string(kp) + ", patterns K=" +
                           std::to_string(patterns.num_patterns()) + ", images K=" + std::to_string(images.num_patterns));
  const int width = images.width;
  const std::size_t pixels = static_cast<std::size_t>(images.height) * width;
  if (map.height != images.height || map.width != width || map.column.size() != pixels)
    return InvalidArgument("map must be images' height x width = " + std::to_string(images.height) + " x " +
                           std::to_string(width) + " with as many columns, got " + std::to_string(map.height) + " x " +
                           std::to_string(map.width) + " with " + std::to_string(map.column.size()));
  const int n_cols = patterns.num_columns();
  for (std::size_t i = 0; i < pixels; ++i)
    if (map.column[i] < -1 || map.column[i] >= n_cols)
      return InvalidArgument("map.column at x=" + std::to_string(i % width) + ", y=" + std::to_string(i / width) +
                             " must be -1 (undecided) or in [0, " + std::to_string(n_cols - 1) + "], got " +
                             std::to_string(map.column[i]));

  const int dim = decoder.feature_dim();
  const int p = decoder.neighborhood();
  const bool nn = decoder.learnable();
  const bool interpolated = options.method == SubcolumnMethod::kInterpolated;
  internal::ColumnSide<float> cs;
  internal::ComputeColumnSide(decoder, patterns, cs);
  // kInterpolated: per adjacent pair (c, c+1), with a_c = s_c v_c, the
  // products <a_c, a_{c+1} - a_c> and |a_{c+1} - a_c|^2 (taken directly, not
  // from dot products of near-equal columns, which would cancel). The other
  // side's q1 follows: <a_{c+1}, a_c - a_{c+1}> = -q2 - <a_c, a_{c+1} - a_c>.
  std::vector<double> pair_q1, pair_q2;
  if (interpolated && n_cols > 1) {
    pair_q1.resize(n_cols - 1);
    pair_q2.resize(n_cols - 1);
    for (int c = 0; c + 1 < n_cols; ++c) {
      const float* v0 = cs.v.data() + static_cast<std::size_t>(c) * dim;
      const float* v1 = v0 + dim;
      const double s0 = cs.norm[c], s1 = cs.norm[c + 1];
      double q1 = 0.0, q2 = 0.0;
      for (int i = 0; i < dim; ++i) {
        const double a0 = s0 * v0[i], diff = s1 * v1[i] - a0;
        q1 += a0 * diff;
        q2 += diff * diff;
      }
      pair_q1[c] = q1;
      pair_q2[c] = q2;
    }
  }

  std::vector<float> refined(pixels, std::numeric_limits<float>::quiet_NaN());
  const std::size_t pattern_stride = pixels;
  const int tile = std::min(options.tile_pixels, width);
  const internal::ResidualWeights<float> pixel_block =
      nn ? internal::PixelBlock(decoder) : internal::ResidualWeights<float>{};

  // The pixel side exactly as Decode computes it: feature, non-finite values
  // zeroed, F() for ZNCC-NN, then normalisation; only decided pixels, batched.
  auto refine_rows = [&](const cv::Range& rows) {
    const std::size_t tp = static_cast<std::size_t>(tile) * dim;
    std::vector<float> feat(tp), pre(nn ? tp : 0), act(nn ? tp : 0), y(nn ? tp : 0), u(tp);
    std::vector<int> xs(tile);
    for (int row = rows.start; row < rows.end; ++row) {
      const float* row0 = images.data.data() + static_cast<std::size_t>(row) * width;
      const std::int32_t* cols = map.column.data() + static_cast<std::size_t>(row) * width;
      for (int next = 0; next < width;) {
        int count = 0;
        for (; next < width && count < tile; ++next)
          if (cols[next] >= 0) xs[count++] = next;
        if (count == 0) break;
        for (int i = 0; i < count; ++i) {
          float* f = feat.data() + static_cast<std::size_t>(i) * dim;
          internal::ExtractPixelFeature(row0, pattern_stride, width, xs[i], kp, p, f);
          bool finite = true;
          for (int j = 0; j < dim; ++j) finite &= std::isfinite(f[j]);
          if (!finite) std::fill(f, f + dim, 0.0f);
        }
        const float* yfeat = feat.data();
        if (nn) {
          internal::ResidualForward(pixel_block, count, dim, feat.data(), pre.data(), act.data(), y.data());
          yfeat = y.data();
        }
        for (int i = 0; i < count; ++i) {
          float* ui = u.data() + static_cast<std::size_t>(i) * dim;
          internal::NormalizeFeature(yfeat + static_cast<std::size_t>(i) * dim, dim, ui);
          const int c = cols[xs[i]];
          // Columns c-1, c, c+1 (clamped at the ends, whose missing side is never used).
          const int first = std::clamp(c - 1, 0, n_cols - 3);
          double z3[3];
          SubcolumnDot3(ui, cs.v.data() + static_cast<std::size_t>(first) * dim, dim, z3);
          const double zm = c > 0 ? z3[c - 1 - first] : 0.0, z0 = z3[c - first];
          const double zp = c + 1 < n_cols ? z3[c + 1 - first] : 0.0;
          double t = c;
          if (!interpolated) {
            if (c > 0 && c + 1 < n_cols) t += SubcolumnParabolaOffset(zm, z0, zp);
          } else {
            double f_up = 0.0, f_down = 0.0, z_up = z0, z_down = z0;
            if (c + 1 < n_cols)
              z_up = SubcolumnBestOnSide(z0, cs.norm[c], zp, cs.norm[c + 1], pair_q1[c], pair_q2[c], &f_up);
            if (c > 0) {
              const double q2 = pair_q2[c - 1];
              z_down = SubcolumnBestOnSide(z0, cs.norm[c], zm, cs.norm[c - 1], -q2 - pair_q1[c - 1], q2, &f_down);
            }
            t += z_down > z_up ? -f_down : f_up;
          }
          refined[static_cast<std::size_t>(row) * width + xs[i]] = static_cast<float>(t);
        }
      }
    }
  };
  ParallelFor(cv::Range(0, images.height), refine_rows, std::min(images.height, 64));
  return refined;
}

}  // namespace sltune::core
