#include "sltune/core/loss.h"

#include <cmath>
#include <string>

#include "gemm.h"
#include "sltune/core/parallel.h"
#include "zncc_features.h"
#include "kernels.h"

namespace sltune::core {

template <typename T>
Status TrainingBatchT<T>::Check() const {
  if (num_patterns < kMinPatterns || num_patterns > kMaxPatterns)
    return InvalidArgument("batch num_patterns must be in [" + std::to_string(kMinPatterns) + ", " +
                           std::to_string(kMaxPatterns) + "], got " + std::to_string(num_patterns));
  if (rows < 1) return InvalidArgument("batch rows must be >= 1, got " + std::to_string(rows));
  if (width < 1) return InvalidArgument("batch width must be >= 1, got " + std::to_string(width));
  const std::size_t pixels = static_cast<std::size_t>(rows) * width;
  if (images.size() != pixels * num_patterns)
    return InvalidArgument("batch images must hold K*rows*width = " + std::to_string(pixels * num_patterns) +
                           " values, got " + std::to_string(images.size()));
  if (ground_truth.size() != pixels)
    return InvalidArgument("batch ground_truth must hold rows*width = " + std::to_string(pixels) +
                           " values, got " + std::to_string(ground_truth.size()));
  for (std::size_t i = 0; i < images.size(); ++i)
    if (!std::isfinite(images[i]))
      return InvalidArgument("batch images[" + std::to_string(i) + "] is not finite");
  return Status::Ok();
}

Status LossOptions::Check() const {
  if (!(tau > 0.0 && tau <= 1e6)) return InvalidArgument("tau must be in (0, 1e6], got " + std::to_string(tau));
  if (tile_pixels < 1 || tile_pixels > 65536)
    return InvalidArgument("tile_pixels must be in [1, 65536], got " + std::to_string(tile_pixels));
  return Status::Ok();
}

namespace {

// Fixed, so that sums (and so results) are the same on any number of cores.
constexpr std::size_t kLossStripes = 8;

bool ValidTruth(double g, int num_columns) { return std::isfinite(g) && g >= 0.0 && g <= num_columns - 1 + 0.5; }

}  // namespace

template <typename T>
StatusOr<LossGradientsT<T>> ComputeLossAndGradients(const DecoderT<T>& decoder, const PatternSetT<T>& patterns,
                                                   const Penalty& penalty, const TrainingBatchT<T>& batch,
                                                   const LossOptions& options) {
  using internal::Gemm;
  // The column side and the merges run on the caller's thread, the tiles on
  // ParallelFor's workers: both with denormals flushed (float_environment.h).
  const ScopedDenormalFlush flush;
  SLTUNE_RETURN_IF_ERROR(options.Check());
  SLTUNE_RETURN_IF_ERROR(batch.Check());
  SLTUNE_RETURN_IF_ERROR(PatternSetT<T>::Check(patterns.num_patterns(), patterns.num_columns()));
  SLTUNE_RETURN_IF_ERROR(patterns.CheckFinite());
  const int kp = decoder.num_patterns();
  if (patterns.num_patterns() != kp || batch.num_patterns != kp)
    return InvalidArgument("num_patterns mismatch: decoder K=" + std::to_string(kp) + ", patterns K=" +
                           std::to_string(patterns.num_patterns()) + ", batch K=" + std::to_string(batch.num_patterns));

  const int n_cols = patterns.num_columns();
  const int dim = decoder.feature_dim();
  const int p = decoder.neighborhood();
  const int width = batch.width;
  const std::size_t pattern_stride = static_cast<std::size_t>(batch.rows) * width;
  const bool nn = decoder.learnable();
  const bool want_dv = options.pattern_gradient || (nn && options.param_gradient);
  const bool want_du = options.image_gradient || (nn && options.param_gradient);

  LossGradientsT<T> out;
  if (options.pattern_gradient) out.d_patterns.assign(static_cast<std::size_t>(kp) * n_cols, T(0));
  if (options.image_gradient) out.d_images.assign(batch.images.size(), T(0));
  if (options.param_gradient) out.d_params.assign(decoder.params().size(), T(0));

  // Valid pixels, in row-major order.
  std::vector<std::int32_t> valid;
  valid.reserve(pattern_stride);
  for (std::size_t i = 0; i < pattern_stride; ++i)
    if (ValidTruth(batch.ground_truth[i], n_cols)) valid.push_back(static_cast<std::int32_t>(i));
  out.valid_pixels = static_cast<std::int64_t>(valid.size());
  if (valid.empty()) return out;

  internal::ColumnSide<T> cs;
  internal::ComputeColumnSide(decoder, patterns, cs);

  // Valid pixels are cut into tiles; tiles into a fixed number of stripes
  // processed in parallel, each with its own accumulators, merged in stripe
  // order afterwards: the result does not depend on the thread count.
  const int tile = std::min<int>(options.tile_pixels, static_cast<int>(valid.size()));
  const std::size_t num_tiles = (valid.size() + tile - 1) / tile;
  const int stripes = static_cast<int>(std::min<std::size_t>(kLossStripes, num_tiles));
  const std::size_t vt_size = static_cast<std::size_t>(dim) * n_cols;
  const T tau = static_cast<T>(options.tau);
  const T weight = T(1) / static_cast<T>(valid.size());
  const internal::ResidualWeights<T> pixel_block = nn ? internal::PixelBlock(decoder) : internal::ResidualWeights<T>{};
  // Per-pixel feature gradients, scattered into d_images after the parallel
  // part (neighbourhoods of different tiles overlap in the image).
  std::vector<T> d_feat_all(options.image_gradient ? valid.size() * dim : 0);
  // dL/dV accumulates transposed (P x N) as dV^T += U^T G: about twice as fast
  // as dV += G^T U for this thin shape (docs/performance.md).
  std::vector<std::vector<T>> d_vt(stripes), d_params(stripes);
  std::vector<double> stripe_loss(stripes, 0.0);
  const std::vector<T>& v = cs.v;  // N x P

  auto run_stripe = [&](int stripe) {
    const std::size_t first_tile = num_tiles * stripe / stripes, last_tile = num_tiles * (stripe + 1) / stripes;
    const std::size_t tp = static_cast<std::size_t>(tile) * dim;
    std::vector<T> feat(tp), pre(nn ? tp : 0), act(nn ? tp : 0), y(nn ? tp : 0), u(tp), norm(tile);
    std::vector<T> du(tp), dy(tp), dfeat(nn ? tp : 0), scratch(nn ? tp : 0);
    std::vector<T> scores(static_cast<std::size_t>(tile) * n_cols), rho(n_cols);
    if (want_dv) d_vt[stripe].assign(vt_size, T(0));
    internal::ResidualGradients<T> pixel_grad{};
    if (nn && options.param_gradient) {
      d_params[stripe].assign(decoder.params().size(), T(0));
      const auto& l = decoder.layout();
      T* g = d_params[stripe].data();
      pixel_grad = {g + l.pixel_w1, g + l.pixel_b1, g + l.pixel_w2, g + l.pixel_b2};
    }
    double loss = 0.0;
    for (std::size_t t = first_tile; t < last_tile; ++t) {
      const std::size_t start = t * tile;
      const int count = static_cast<int>(std::min<std::size_t>(tile, valid.size() - start));
      // Pixel side forward.
      for (int i = 0; i < count; ++i) {
        const std::int32_t pix = valid[start + i];
        const int r = pix / width, x = pix % width;
        internal::ExtractPixelFeature(batch.images.data() + static_cast<std::size_t>(r) * width, pattern_stride,
                                      width, x, kp, p, feat.data() + static_cast<std::size_t>(i) * dim);
      }
      const T* yfeat = feat.data();
      if (nn) {
        internal::ResidualForward(pixel_block, count, dim, feat.data(), pre.data(), act.data(), y.data());
        yfeat = y.data();
      }
      for (int i = 0; i < count; ++i)
        norm[i] = internal::NormalizeFeature(yfeat + static_cast<std::size_t>(i) * dim, dim,
                                             u.data() + static_cast<std::size_t>(i) * dim);

      // Scores, softmax-penalty and its gradient, fused per tile.
      Gemm(false, true, count, n_cols, dim, T(1), u.data(), dim, v.data(), dim, T(0), scores.data(), n_cols);
      for (int i = 0; i < count; ++i) {
        const T g = batch.ground_truth[valid[start + i]];
        penalty.Fill(g, 0, n_cols, rho.data());
        loss += static_cast<double>(internal::SoftmaxPenaltyRow(scores.data() + static_cast<std::size_t>(i) * n_cols,
                                                                rho.data(), n_cols, tau, weight));
      }
      if (want_dv)
        Gemm(true, false, dim, n_cols, count, T(1), u.data(), dim, scores.data(), n_cols, T(1), d_vt[stripe].data(),
             n_cols);
      if (!want_du) continue;
      Gemm(false, false, count, dim, n_cols, T(1), scores.data(), n_cols, v.data(), dim, T(0), du.data(), dim);

      // Pixel side backward.
      for (int i = 0; i < count; ++i) {
        const std::size_t o = static_cast<std::size_t>(i) * dim;
        internal::NormalizeFeatureBackward(u.data() + o, norm[i], du.data() + o, dim, dy.data() + o);
      }
      const T* draw = dy.data();
      if (nn) {
        internal::ResidualBackward(pixel_block, count, dim, feat.data(), pre.data(), act.data(), dy.data(),
                                   scratch.data(), dfeat.data(), options.param_gradient ? &pixel_grad : nullptr);
        draw = dfeat.data();
      }
      if (options.image_gradient)
        std::copy(draw, draw + static_cast<std::size_t>(count) * dim, d_feat_all.begin() + start * dim);
    }
    stripe_loss[stripe] = loss;
  };
  ParallelFor(cv::Range(0, stripes), [&](const cv::Range& range) {
    for (int s = range.start; s < range.end; ++s) run_stripe(s);
  }, stripes);

  double loss = 0.0;
  for (int s = 0; s < stripes; ++s) loss += stripe_loss[s];
  out.loss = loss / static_cast<double>(valid.size());

  if (options.image_gradient) {
    const int half = p / 2;
    for (std::size_t i = 0; i < valid.size(); ++i) {
      const int r = valid[i] / width, x = valid[i] % width;
      T* row0 = out.d_images.data() + static_cast<std::size_t>(r) * width;
      const T* d = d_feat_all.data() + i * dim;
      for (int j = 0; j < p; ++j) {
        const int xs = std::clamp(x + j - half, 0, width - 1);
        for (int k = 0; k < kp; ++k) row0[k * pattern_stride + xs] += d[j * kp + k];
      }
    }
  }
  if (nn && options.param_gradient)
    for (int s = 0; s < stripes; ++s)
      for (std::size_t i = 0; i < out.d_params.size(); ++i) out.d_params[i] += d_params[s][i];
  if (want_dv) {
    std::vector<T> d_v(vt_size, T(0));
    for (int s = 0; s < stripes; ++s)
      for (int d = 0; d < dim; ++d)
        for (int n = 0; n < n_cols; ++n)
          d_v[static_cast<std::size_t>(n) * dim + d] += d_vt[s][static_cast<std::size_t>(d) * n_cols + n];
    internal::ColumnSideBackward(decoder, cs, d_v.data(), options.pattern_gradient ? out.d_patterns.data() : nullptr,
                                 nn && options.param_gradient ? out.d_params.data() : nullptr);
  }
  return out;
}

template struct TrainingBatchT<float>;
template struct TrainingBatchT<double>;
template StatusOr<LossGradientsT<float>> ComputeLossAndGradients(const DecoderT<float>&, const PatternSetT<float>&,
                                                                const Penalty&, const TrainingBatchT<float>&,
                                                                const LossOptions&);
template StatusOr<LossGradientsT<double>> ComputeLossAndGradients(const DecoderT<double>&, const PatternSetT<double>&,
                                                                 const Penalty&, const TrainingBatchT<double>&,
                                                                 const LossOptions&);

}  // namespace sltune::core
