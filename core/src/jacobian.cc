#include "sltune/core/jacobian.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <string>

#include <Eigen/Dense>

#include "sltune/core/parallel.h"
#include "sltune/core/range_check.h"

namespace sltune::core {
namespace {

// Images per Capture call: whole K-pattern sets, at most this many images
// (one batch of 640 x 480 images is 20 MB).
constexpr int kImagesPerCall = 16;

// Smallest L = 2^p - 1 >= b: the order of the S-matrix used for B classes.
int HadamardOrder(int b) {
  int n = 1;
  while (n - 1 < b) n *= 2;
  return n - 1;
}

// Which classes each probe capture raises, and how the class responses are
// recovered from the probe differences.
struct ProbeDesign {
  int stride = 0;                      // B
  int probes = 0;                      // L
  std::vector<std::uint8_t> raise;     // L x B: 1 where capture j raises class b
  std::vector<float> demux;            // B x L: class b = sum_j demux[b][j] * difference j
};

ProbeDesign MakeDesign(const JacobianSpec& spec) {
  ProbeDesign d;
  d.stride = spec.stride;
  d.probes = spec.ProbesPerPattern();
  const int b_count = d.stride, l_count = d.probes;
  d.raise.assign(static_cast<std::size_t>(l_count) * b_count, 0);
  d.demux.assign(static_cast<std::size_t>(b_count) * l_count, 0.0f);
  if (!spec.hadamard) {
    for (int b = 0; b < b_count; ++b) {
      d.raise[static_cast<std::size_t>(b) * b_count + b] = 1;
      d.demux[static_cast<std::size_t>(b) * l_count + b] = 1.0f;
    }
    return d;
  }
  // S-matrix of order L from the Sylvester Hadamard matrix H of order L + 1,
  // H[i][j] = (-1)^popcount(i & j): S[j][b] = (1 - H[j+1][b+1]) / 2; its
  // first B columns are the design.
  Eigen::MatrixXd s(l_count, b_count);
  for (int j = 0; j < l_count; ++j)
    for (int b = 0; b < b_count; ++b) {
      const int bit = std::popcount(static_cast<unsigned>((j + 1) & (b + 1))) & 1;
      d.raise[static_cast<std::size_t>(j) * b_count + b] = static_cast<std::uint8_t>(bit);
      s(j, b) = bit;
    }
  // Least-squares inverse (S^T S)^-1 S^T; S^T S = (L+1)/4 (I + 1 1^T) is
  // well conditioned for every B <= L.
  const Eigen::MatrixXd gram = s.transpose() * s;
  const Eigen::MatrixXd inverse = gram.ldlt().solve(s.transpose());
  for (int b = 0; b < b_count; ++b)
    for (int j = 0; j < l_count; ++j)
      d.demux[static_cast<std::size_t>(b) * l_count + j] = static_cast<float>(inverse(b, j));
  return d;
}

Status CheckJacobianShape(const SparseJacobian& jac) {
  if (jac.num_patterns < kMinPatterns || jac.num_patterns > kMaxPatterns)
    return InvalidArgument("jacobian num_patterns must be in [" + std::to_string(kMinPatterns) + ", " +
                           std::to_string(kMaxPatterns) + "], got " + std::to_string(jac.num_patterns));
  if (jac.num_columns < kMinColumns || jac.num_columns > kMaxColumns)
    return InvalidArgument("jacobian num_columns must be in [" + std::to_string(kMinColumns) + ", " +
                           std::to_string(kMaxColumns) + "], got " + std::to_string(jac.num_columns));
  if (jac.stride < kMinJacobianStride || jac.stride > std::min(kMaxJacobianStride, jac.num_columns))
    return InvalidArgument("jacobian stride must be in [" + std::to_string(kMinJacobianStride) + ", min(" +
                           std::to_string(kMaxJacobianStride) + ", num_columns)], got " + std::to_string(jac.stride));
  if (jac.width < 1 || jac.height < 1)
    return InvalidArgument("jacobian width and height must be >= 1, got " + std::to_string(jac.width) + "x" +
                           std::to_string(jac.height));
  const std::size_t pixels = static_cast<std::size_t>(jac.width) * jac.height;
  if (jac.first.size() != pixels)
    return InvalidArgument("jacobian first must hold width x height = " + std::to_string(pixels) +
                           " entries, got " + std::to_string(jac.first.size()));
  const std::size_t expected = static_cast<std::size_t>(jac.num_patterns) * pixels * jac.stride;
  if (jac.values.size() != expected)
    return InvalidArgument("jacobian values must hold num_patterns x pixels x stride = " + std::to_string(expected) +
                           " entries, got " + std::to_string(jac.values.size()));
  for (std::size_t i = 0; i < pixels; ++i) {
    const std::int32_t f = jac.first[i];
    if (f != -1 && (f < 0 || f > jac.num_columns - jac.stride))
      return InvalidArgument("jacobian first[" + std::to_string(i) + "] must be -1 or in [0, num_columns - stride] = [0, " +
                             std::to_string(jac.num_columns - jac.stride) + "], got " + std::to_string(f));
  }
  return Status::Ok();
}

}  // namespace

namespace {

// Calls fn(km, k, f) for each pattern k and each pixel m that has a column
// window (first column f = jac.first[m] >= 0), with km = k * pixels + m; rows
// run in parallel, each element is visited once, in the same order per row.
template <typename Fn>
void ForEachWindowedPixel(const SparseJacobian& jac, int k_count, int height, int width, const Fn& fn) {
  const std::size_t pixels = static_cast<std::size_t>(height) * width;
  const std::int32_t* first = jac.first.data();
  ParallelFor(
      cv::Range(0, height),
      [&](const cv::Range& range) {
        for (int k = 0; k < k_count; ++k)
          for (int y = range.start; y < range.end; ++y)
            for (int x = 0; x < width; ++x) {
              const std::size_t m = static_cast<std::size_t>(y) * width + x;
              const std::int32_t f = first[m];
              if (f >= 0) fn(static_cast<std::size_t>(k) * pixels + m, k, f);
            }
      },
      std::min(height, 64));
}

}  // namespace

Status JacobianSpec::Check() const {
  SLTUNE_RETURN_IF_ERROR(CheckInRange("jacobian stride (B)", stride, kJacobianStrideRange));
  SLTUNE_RETURN_IF_ERROR(CheckInRange("jacobian step (h)", step, kJacobianStepRange));
  return CheckInRange("jacobian samples", samples, kJacobianSamplesRange);
}

int JacobianSpec::ProbesPerPattern() const { return hadamard ? HadamardOrder(stride) : stride; }

int JacobianSpec::CapturesFor(int num_patterns, bool reuse_base) const {
  const int base = reuse_base ? samples - 1 : samples;
  return num_patterns * (base + samples * ProbesPerPattern());
}

StatusOr<SparseJacobian> AcquireJacobian(ImagingSystem& system, const PatternSet& projected,
                                         std::span<const float> correspondence, const JacobianSpec& spec) {
  return AcquireJacobian(system, projected, correspondence, spec, {});
}

StatusOr<SparseJacobian> AcquireJacobian(ImagingSystem& system, const PatternSet& projected,
                                         std::span<const float> correspondence, const JacobianSpec& spec,
                                         std::span<const float> base_images) {
  SparseJacobian jac;
  SLTUNE_RETURN_IF_ERROR(AcquireJacobianInto(system, projected, correspondence, spec, base_images, &jac));
  return jac;
}

Status AcquireJacobianInto(ImagingSystem& system, const PatternSet& projected, std::span<const float> correspondence,
                           const JacobianSpec& spec, std::span<const float> base_images, SparseJacobian* out) {
  if (out == nullptr) return InvalidArgument("jacobian out must not be null");
  SLTUNE_RETURN_IF_ERROR(spec.Check());
  SLTUNE_RETURN_IF_ERROR(PatternSet::Check(projected.num_patterns(), projected.num_columns()));
  const int k_count = projected.num_patterns();
  const int n_count = projected.num_columns();
  const int width = system.width(), height = system.height();
  if (n_count != system.num_columns())
    return InvalidArgument("jacobian: projected patterns have " + std::to_string(n_count) +
                           " columns, the imaging system projects " + std::to_string(system.num_columns()));
  if (spec.stride > n_count)
    return InvalidArgument("jacobian stride (B) must be in [" + std::to_string(kMinJacobianStride) +
                           ", num_columns = " + std::to_string(n_count) + "], got " + std::to_string(spec.stride));
  if (width < 1 || height < 1)
    return InvalidArgument("jacobian: the imaging system's images are " + std::to_string(width) + "x" +
                           std::to_string(height));
  for (int k = 0; k < k_count; ++k)
    for (int n = 0; n < n_count; ++n) {
      const float c = projected.at(k, n);
      if (!(c >= 0.0f && c <= 1.0f))
        return InvalidArgument("jacobian: projected pattern " + std::to_string(k) + " column " + std::to_string(n) +
                               " must be in [0, 1], got " + FormatNumber(c));
    }
  const std::size_t pixels = static_cast<std::size_t>(width) * height;
  if (correspondence.size() != pixels)
    return InvalidArgument("jacobian correspondence must hold width x height = " + std::to_string(pixels) +
                           " values, got " + std::to_string(correspondence.size()));
  const std::size_t plane_set = static_cast<std::size_t>(k_count) * pixels;
  if (!base_images.empty() && base_images.size() != plane_set)
    return InvalidArgument("jacobian base_images must hold K x height x width = " + std::to_string(plane_set) +
                           " values, got " + std::to_string(base_images.size()));

  const int b_count = spec.stride;
  const ProbeDesign design = MakeDesign(spec);
  const int l_count = design.probes;

  SparseJacobian& jac = *out;
  jac.num_patterns = k_count;
  jac.num_columns = n_count;
  jac.width = width;
  jac.height = height;
  jac.stride = b_count;
  jac.first.assign(pixels, -1);
  const double half = 0.5 * (b_count - 1);
  for (std::size_t i = 0; i < pixels; ++i) {
    const double u = correspondence[i];
    if (!(u >= -0.5 && u <= n_count - 0.5)) continue;  // NaN or off the projector
    const long f = std::lround(u - half);
    jac.first[i] = static_cast<std::int32_t>(std::clamp<long>(f, 0, n_count - b_count));
  }

  // Per pattern and column: the probe value and the step actually delivered.
  std::vector<float> probe_value(static_cast<std::size_t>(k_count) * n_count), delta(probe_value.size());
  const float h = static_cast<float>(spec.step);
  for (int k = 0; k < k_count; ++k)
    for (int n = 0; n < n_count; ++n) {
      const std::size_t i = static_cast<std::size_t>(k) * n_count + n;
      const float c = projected.at(k, n);
      const float up = c + h;
      const float v = std::clamp(up <= 1.0f ? up : c - h, 0.0f, 1.0f);
      probe_value[i] = v;
      delta[i] = v - c;
    }

  // Blocks: the base samples first, then every probe's samples. Block
  // `probe` = -1 is the base.
  struct Block {
    int probe;
  };
  std::vector<Block> blocks;
  const int base_samples = base_images.empty() ? spec.samples : spec.samples - 1;
  for (int s = 0; s < base_samples; ++s) blocks.push_back({-1});
  for (int j = 0; j < l_count; ++j)
    for (int s = 0; s < spec.samples; ++s) blocks.push_back({j});

  // The averaged base: the given images themselves when they are the only
  // sample, else a sum of samples scaled once complete.
  std::vector<float> base_sum;
  const float* base = base_images.data();
  if (base_images.empty() || spec.samples > 1) {
    base_sum.assign(plane_set, 0.0f);
    if (!base_images.empty()) std::copy(base_images.begin(), base_images.end(), base_sum.begin());
    base = base_sum.data();
  }
  bool base_done = base_sum.empty();
  jac.values.assign(plane_set * b_count, 0.0f);  // reuses the capacity of *out
  const float inv_samples = 1.0f / static_cast<float>(spec.samples);

  const int blocks_per_call = std::max(1, kImagesPerCall / k_count);
  std::vector<float> images;
  for (std::size_t start = 0; start < blocks.size(); start += blocks_per_call) {
    const std::size_t count = std::min<std::size_t>(blocks_per_call, blocks.size() - start);
    PatternSet batch(static_cast<int>(count) * k_count, n_count);
    for (std::size_t q = 0; q < count; ++q) {
      const int j = blocks[start + q].probe;
      for (int k = 0; k < k_count; ++k) {
        std::span<float> row = batch.pattern(static_cast<int>(q) * k_count + k);
        for (int n = 0; n < n_count; ++n) {
          const bool raised = j >= 0 && design.raise[static_cast<std::size_t>(j) * b_count + n % b_count];
          row[n] = raised ? probe_value[static_cast<std::size_t>(k) * n_count + n] : projected.at(k, n);
        }
      }
    }
    SLTUNE_RETURN_IF_ERROR(system.Capture(batch, &images));
    if (images.size() != count * plane_set)
      return Internal("jacobian: the imaging system returned " + std::to_string(images.size()) + " values for " +
                      std::to_string(count * k_count) + " patterns of " + std::to_string(width) + "x" +
                      std::to_string(height) + ", expected " + std::to_string(count * plane_set));
    for (std::size_t q = 0; q < count; ++q) {
      const float* img = images.data() + q * plane_set;
      const int j = blocks[start + q].probe;
      if (j < 0) {
        for (std::size_t i = 0; i < plane_set; ++i) base_sum[i] += img[i];
        continue;
      }
      if (!base_done) {
        for (float& v : base_sum) v *= inv_samples;
        base_done = true;
      }
      // The classes this difference feeds (one for plain probes, all B for
      // Hadamard) and their weights, already divided by the sample count.
      std::vector<int> classes;
      std::vector<float> weights;
      for (int cls = 0; cls < b_count; ++cls) {
        const float wgt = design.demux[static_cast<std::size_t>(cls) * l_count + j];
        if (wgt == 0.0f) continue;
        classes.push_back(cls);
        weights.push_back(wgt * inv_samples);
      }
      const int fed = static_cast<int>(classes.size());
      float* values = jac.values.data();
      ForEachWindowedPixel(jac, k_count, height, width, [&](std::size_t km, int /*k*/, std::int32_t f) {
        const float d = img[km] - base[km];
        float* v = values + km * b_count;
        // Window entry of class c: the b with (f + b) mod B = c.
        const int f_class = f % b_count;
        for (int i = 0; i < fed; ++i) {
          int b = classes[i] - f_class;
          if (b < 0) b += b_count;
          v[b] += weights[i] * d;
        }
      });
    }
  }

  // Differences -> derivatives: divide by the step each column received.
  ForEachWindowedPixel(jac, k_count, height, width, [&](std::size_t km, int k, std::int32_t f) {
    float* v = jac.values.data() + km * b_count;
    const float* dk = delta.data() + static_cast<std::size_t>(k) * n_count + f;
    for (int b = 0; b < b_count; ++b) v[b] /= dk[b];
  });
  return Status::Ok();
}

Status ChainImageGradient(const SparseJacobian& jacobian, std::span<const int> rows, std::span<const float> d_images,
                          int shift, std::span<float> d_patterns) {
  SLTUNE_RETURN_IF_ERROR(CheckJacobianShape(jacobian));
  const int k_count = jacobian.num_patterns, n_count = jacobian.num_columns, width = jacobian.width;
  const int b_count = jacobian.stride;
  for (std::size_t r = 0; r < rows.size(); ++r)
    if (rows[r] < 0 || rows[r] >= jacobian.height)
      return InvalidArgument("rows[" + std::to_string(r) + "] must be in [0, height = " +
                             std::to_string(jacobian.height) + "), got " + std::to_string(rows[r]));
  const std::size_t expected = static_cast<std::size_t>(k_count) * rows.size() * width;
  if (d_images.size() != expected)
    return InvalidArgument("d_images must hold K x rows x width = " + std::to_string(k_count) + " x " +
                           std::to_string(rows.size()) + " x " + std::to_string(width) + " = " +
                           std::to_string(expected) + " values, got " + std::to_string(d_images.size()));
  const std::size_t kn = static_cast<std::size_t>(k_count) * n_count;
  if (d_patterns.size() != kn)
    return InvalidArgument("d_patterns must hold K x N = " + std::to_string(kn) + " values, got " +
                           std::to_string(d_patterns.size()));
  // Projected column n -> pattern column (n - shift) mod N.
  const int s = static_cast<int>(((static_cast<long long>(shift) % n_count) + n_count) % n_count);
  const std::size_t pixels = jacobian.first.size();
  std::vector<double> acc(static_cast<std::size_t>(n_count));
  for (int k = 0; k < k_count; ++k) {
    std::fill(acc.begin(), acc.end(), 0.0);
    for (std::size_t r = 0; r < rows.size(); ++r) {
      const float* g = d_images.data() + (static_cast<std::size_t>(k) * rows.size() + r) * width;
      for (int x = 0; x < width; ++x) {
        const std::size_t m = static_cast<std::size_t>(rows[r]) * width + x;
        const std::int32_t f = jacobian.first[m];
        if (f < 0 || g[x] == 0.0f) continue;
        const double gx = g[x];
        const float* v = jacobian.values.data() + (static_cast<std::size_t>(k) * pixels + m) * b_count;
        // f + b <= N - 1, so f + b - s is in (-N, N).
        for (int b = 0; b < b_count; ++b) {
          int p = f + b - s;
          if (p < 0) p += n_count;
          acc[static_cast<std::size_t>(p)] += gx * v[b];
        }
      }
    }
    float* out = d_patterns.data() + static_cast<std::size_t>(k) * n_count;
    // Narrowing a double beyond float's range is undefined behaviour: an
    // overflowing sum becomes +-Inf explicitly, which the tuning job's
    // non-finite guard then refuses (docs/numerics.md).
    constexpr double kFloatMax = std::numeric_limits<float>::max();
    for (int p = 0; p < n_count; ++p) {
      const double sum = out[p] + acc[static_cast<std::size_t>(p)];
      out[p] = std::abs(sum) <= kFloatMax || std::isnan(sum)
                   ? static_cast<float>(sum)
                   : std::copysign(std::numeric_limits<float>::infinity(), static_cast<float>(sum > 0 ? 1 : -1));
    }
  }
  return Status::Ok();
}

int MeasureColumnSupport(const SparseJacobian& jacobian, double fraction, int tile, double min_significance) {
  if (!CheckJacobianShape(jacobian).ok()) return 0;
  if (!(fraction > 1e-6)) fraction = 1e-6;  // NaN too
  fraction = std::min(fraction, 1.0 - 1e-6);
  tile = std::clamp(tile, 1, 256);
  if (!(min_significance > 0.0)) min_significance = 0.0;  // NaN too
  min_significance = std::min(min_significance, 100.0);
  const int width = jacobian.width, height = jacobian.height, b_count = jacobian.stride;
  const std::size_t pixels = jacobian.first.size();
  const int last_first = jacobian.num_columns - b_count;
  std::vector<int> supports;
  // Per entry b over the tile's pixels: the sum and the sum of squares of
  // each pixel's sum_k J_k(b), in double.
  std::vector<double> sum(static_cast<std::size_t>(b_count)), squares(static_cast<std::size_t>(b_count));
  for (int ty = 0; ty < height; ty += tile)
    for (int tx = 0; tx < width; tx += tile) {
      const int y1 = std::min(height, ty + tile), x1 = std::min(width, tx + tile);
      std::fill(sum.begin(), sum.end(), 0.0);
      std::fill(squares.begin(), squares.end(), 0.0);
      int with_data = 0;
      for (int y = ty; y < y1; ++y)
        for (int x = tx; x < x1; ++x) {
          const std::size_t m = static_cast<std::size_t>(y) * width + x;
          const std::int32_t f = jacobian.first[m];
          // Windows clamped at the projector's ends are not centred on the
          // correspondence: averaging them with centred ones would misalign.
          if (f < 0 || (tile > 1 && (f == 0 || f == last_first))) continue;
          ++with_data;
          for (int b = 0; b < b_count; ++b) {
            double entry = 0.0;
            for (int k = 0; k < jacobian.num_patterns; ++k)
              entry += jacobian.values[(static_cast<std::size_t>(k) * pixels + m) * b_count + b];
            sum[static_cast<std::size_t>(b)] += entry;
            squares[static_cast<std::size_t>(b)] += entry * entry;
          }
        }
      const int area = (y1 - ty) * (x1 - tx);
      if (with_data == 0 || 2 * with_data < area) continue;
      double largest = 0.0;
      for (double s : sum) largest = std::max(largest, std::abs(s));
      if (!(largest > 0.0) || !std::isfinite(largest)) continue;
      const bool test = min_significance > 0.0 && with_data > 1;
      const double n = static_cast<double>(with_data);
      int support = 0;
      for (std::size_t b = 0; b < sum.size(); ++b) {
        const double magnitude = std::abs(sum[b]);
        if (!(magnitude > fraction * largest)) continue;
        if (test) {
          // |mean| > z * sd / sqrt(n)  <=>  |sum|^2 > z^2 * n * var, var the unbiased spread.
          const double variance = std::max(0.0, (squares[b] - sum[b] * sum[b] / n) / (n - 1.0));
          if (!(magnitude * magnitude > min_significance * min_significance * n * variance)) continue;
        }
        ++support;
      }
      supports.push_back(support);
    }
  if (supports.empty()) return 0;
  std::sort(supports.begin(), supports.end());
  const std::size_t index =
      static_cast<std::size_t>(std::ceil(0.99 * static_cast<double>(supports.size()))) - 1;
  return supports[std::min(index, supports.size() - 1)];
}

StatusOr<AutoStrideResult> AcquireJacobianAutoStride(ImagingSystem& system, const PatternSet& projected,
                                                     std::span<const float> correspondence, const JacobianSpec& spec,
                                                     int max_stride, double fraction, int tile) {
  SLTUNE_RETURN_IF_ERROR(spec.Check());
  if (max_stride < spec.stride || max_stride > kMaxJacobianStride)
    return InvalidArgument("auto stride max_stride must be in [stride = " + std::to_string(spec.stride) + ", " +
                           std::to_string(kMaxJacobianStride) + "], got " + std::to_string(max_stride));
  JacobianSpec current = spec;
  AutoStrideResult result;
  for (;;) {
    auto jac = AcquireJacobian(system, projected, correspondence, current);
    if (!jac.ok()) return jac.status();
    result.captures += current.CapturesFor(projected.num_patterns());
    result.support = MeasureColumnSupport(*jac, fraction, tile);
    result.stride = current.stride;
    result.jacobian = std::move(jac).value();
    result.exact = result.support < current.stride;
    const int next = std::min({2 * current.stride + 1, max_stride, system.num_columns()});
    if (result.exact || next <= current.stride) return result;
    current.stride = next;
  }
}

}  // namespace sltune::core
