// Frame statistics for setting a rig up (sltune/core/frame_stats.h).
#include "sltune/core/frame_stats.h"

#include <algorithm>
#include <cmath>

namespace sltune::core {

namespace {

bool Valid(float v) { return v >= 0.0f && v <= 1.0f; }  // false for NaN

// The value at fraction q of the sorted valid values (nearest rank).
double Percentile(const std::vector<float>& sorted, double q) {
  if (sorted.empty()) return 0.0;
  const double rank = q * static_cast<double>(sorted.size() - 1);
  return sorted[static_cast<std::size_t>(std::lround(rank))];
}

// Variance of the 4-neighbour Laplacian over `area` (interior pixels whose
// four neighbours are valid). Welford's update: no cancellation for large frames.
double LaplacianVariance(int w, int h, std::span<const float> px, const std::vector<std::uint8_t>& area) {
  long long n = 0;
  double mean = 0, m2 = 0;
  for (int y = 1; y + 1 < h; ++y)
    for (int x = 1; x + 1 < w; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * w + x;
      if (!area[i]) continue;
      const float c = px[i], l = px[i - 1], r = px[i + 1], u = px[i - w], d = px[i + w];
      if (!Valid(c) || !Valid(l) || !Valid(r) || !Valid(u) || !Valid(d)) continue;
      const double lap = static_cast<double>(l) + r + u + d - 4.0 * c;
      ++n;
      const double delta = lap - mean;
      mean += delta / static_cast<double>(n);
      m2 += delta * (lap - mean);
    }
  return n > 1 ? m2 / static_cast<double>(n - 1) : 0.0;
}

}  // namespace

bool IsSaturated(float value, int bit_depth) {
  const double levels = std::ldexp(1.0, std::clamp(bit_depth, 1, 32)) - 1.0;
  return value >= 1.0 - 0.5 / levels && value <= 1.0f;
}

StatusOr<FrameStats> ComputeFrameStats(int width, int height, int bit_depth, std::span<const float> pixels) {
  if (width < 1 || height < 1)
    return InvalidArgument("frame: width and height must be at least 1, got " + std::to_string(width) + " x " +
                           std::to_string(height));
  if (bit_depth < 1 || bit_depth > 32)
    return InvalidArgument("frame: bit_depth must be in [1, 32], got " + std::to_string(bit_depth));
  const std::size_t m = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  if (pixels.size() != m)
    return InvalidArgument("frame: " + std::to_string(pixels.size()) + " pixels for " + std::to_string(width) +
                           " x " + std::to_string(height));
  FrameStats s;
  s.width = width;
  s.height = height;
  s.bit_depth = bit_depth;
  s.histogram.assign(kFrameHistogramBins, 0);
  std::vector<float> sorted;
  sorted.reserve(m);
  double sum = 0;
  std::int64_t saturated = 0;
  for (float v : pixels) {
    if (!Valid(v)) {
      ++s.invalid_pixels;
      continue;
    }
    sorted.push_back(v);
    sum += v;
    if (IsSaturated(v, bit_depth)) ++saturated;
    const int bin = std::min(kFrameHistogramBins - 1, static_cast<int>(v * kFrameHistogramBins));
    ++s.histogram[static_cast<std::size_t>(bin)];
  }
  s.valid_pixels = static_cast<std::int64_t>(sorted.size());
  if (sorted.empty()) return s;
  std::sort(sorted.begin(), sorted.end());
  const double valid = static_cast<double>(sorted.size());
  s.mean = sum / valid;
  s.black_level = Percentile(sorted, kBlackPercentile);
  s.white_level = Percentile(sorted, kWhitePercentile);
  s.saturated_fraction = static_cast<double>(saturated) / valid;

  // Lit: above black + kLitThreshold (white - black); the focus area adds the
  // lit pixels' neighbours, so that an edge's dark side counts too.
  const double threshold = s.black_level + kLitThreshold * (s.white_level - s.black_level);
  std::vector<std::uint8_t> lit(m, 0), area(m, 0);
  std::int64_t lit_count = 0;
  if (s.white_level > s.black_level) {
    for (std::size_t i = 0; i < m; ++i)
      if (Valid(pixels[i]) && pixels[i] > threshold) {
        lit[i] = 1;
        ++lit_count;
      }
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x) {
        bool near = false;
        for (int dy = -1; dy <= 1 && !near; ++dy)
          for (int dx = -1; dx <= 1 && !near; ++dx) {
            const int yy = y + dy, xx = x + dx;
            near = yy >= 0 && yy < height && xx >= 0 && xx < width &&
                   lit[static_cast<std::size_t>(yy) * width + xx] != 0;
          }
        area[static_cast<std::size_t>(y) * width + x] = near ? 1 : 0;
      }
    s.focus = LaplacianVariance(width, height, pixels, area);
  }
  s.lit_fraction = static_cast<double>(lit_count) / valid;
  return s;
}

}  // namespace sltune::core
