#include "sltune/core/codes.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <limits>
#include <numbers>
#include <opencv2/core.hpp>
#include <string>
#include <utility>
#include <vector>

#include "numbers.h"
#include "split_rng.h"
#include "sltune/core/parallel.h"

namespace sltune::core {
namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;
constexpr float kMaxFloat = std::numeric_limits<float>::max();
constexpr int kMinSteps = 3;
constexpr int kMaxSteps = kMaxPatterns;
constexpr int kMaxFrequencyLevels = 10;

std::string Range(int lo, int hi) {
  std::string out(1, '[');
  out += std::to_string(lo);
  out += ", ";
  out += std::to_string(hi);
  out += ']';
  return out;
}

Status CheckColumns(int num_columns) {
  if (num_columns < kMinColumns || num_columns > kMaxColumns) {
    return InvalidArgument("num_columns must be in " + Range(kMinColumns, kMaxColumns) + ", got " +
                           std::to_string(num_columns));
  }
  return Status::Ok();
}

Status CheckSteps(int steps) {
  if (steps < kMinSteps || steps > kMaxSteps) {
    return InvalidArgument("steps must be in " + Range(kMinSteps, kMaxSteps) + ", got " + std::to_string(steps));
  }
  return Status::Ok();
}

Status CheckTotal(int total, const std::string& what) {
  if (total > kMaxPatterns) {
    return InvalidArgument("the code needs " + std::to_string(total) + " patterns (" + what + "), more than " +
                           "kMaxPatterns = " + std::to_string(kMaxPatterns));
  }
  return Status::Ok();
}

// Smallest B with 2^B >= count (at least 1).
int BitsFor(int count) {
  int bits = 1;
  while ((1 << bits) < count) ++bits;
  return bits;
}

std::uint32_t ToGray(std::uint32_t n) { return n ^ (n >> 1); }
std::uint32_t FromGray(std::uint32_t g) {
  for (std::uint32_t shift = 1; shift < 32; shift <<= 1) g ^= g >> shift;
  return g;
}

double WrapPhase(double phi) {  // into [0, 2 pi)
  double w = std::fmod(phi, kTwoPi);
  if (w < 0) w += kTwoPi;
  if (w >= kTwoPi) w = 0.0;
  return w;
}

double Sinusoid(double t, double period, double shift) { return 0.5 + 0.5 * std::cos(kTwoPi * t / period + shift); }

Status CheckImages(const ImageStack& images, int expected, const char* code) {
  SLTUNE_RETURN_IF_ERROR(images.Check());
  if (images.num_patterns != expected) {
    return InvalidArgument(std::string("images num_patterns must be ") + std::to_string(expected) + " for this " +
                           code + " spec, got " + std::to_string(images.num_patterns));
  }
  return Status::Ok();
}

// Per-pixel outcome of a code's own computation.
struct PixelResult {
  double column = kNaN;
  double modulation = 0.0;
  std::uint8_t flags = 0;
};

// Runs `decode_pixel(const double* samples)` on every pixel whose samples are
// all finite and assembles the CodeDecode, applying the rules shared by every
// decoder (non-finite, saturated, off-projector, NaN never written as valid).
template <typename Fn>
CodeDecode DecodePixels(const ImageStack& images, const CodeDecodeOptions& options, int num_columns,
                        const Fn& decode_pixel) {
  CodeDecode out;
  out.height = images.height;
  out.width = images.width;
  const std::size_t plane = static_cast<std::size_t>(images.height) * images.width;
  out.column.assign(plane, std::numeric_limits<float>::quiet_NaN());
  out.valid.assign(plane, 0);
  out.modulation.assign(plane, 0.0f);
  out.flags.assign(plane, 0);
  const int k_count = images.num_patterns;
  const double saturation = options.saturation_level;
  const double lo = -0.5, hi = num_columns - 0.5;
  auto rows = [&](const cv::Range& range) {
    std::array<double, kMaxPatterns> samples{};
    for (int y = range.start; y < range.end; ++y) {
      for (int x = 0; x < images.width; ++x) {
        const std::size_t p = static_cast<std::size_t>(y) * images.width + x;
        std::uint8_t flags = 0;
        for (int k = 0; k < k_count; ++k) {
          const double v = images.data[static_cast<std::size_t>(k) * plane + p];
          samples[k] = v;
          if (!std::isfinite(v)) {
            flags |= kCodeNonFinite;
          } else if (v >= saturation) {
            flags |= kCodeSaturated;
          }
        }
        PixelResult r;
        if (!(flags & kCodeNonFinite)) r = decode_pixel(samples.data());
        flags |= r.flags;
        double modulation = std::isfinite(r.modulation) ? std::max(r.modulation, 0.0) : 0.0;
        if (!(flags & kCodeNonFinite)) {
          // Rounding leaves ~1e-16 of "modulation" on a constant pixel: below
          // 1e-9 of the samples' magnitude it is zero, and the pixel invalid.
          double scale = 0.0;
          for (int k = 0; k < k_count; ++k) scale = std::max(scale, std::abs(samples[k]));
          if (modulation <= 1e-9 * scale) {
            modulation = 0.0;
            flags |= kCodeLowModulation;
          }
        }
        out.modulation[p] = static_cast<float>(std::min(modulation, static_cast<double>(kMaxFloat)));
        if (flags == 0 && !(std::isfinite(r.column) && r.column > lo && r.column < hi)) flags |= kCodeInconsistent;
        out.flags[p] = flags;
        if (flags == 0) {
          // Keep the float inside the open interval too, so that rounding it
          // always names a projector column.
          out.column[p] = std::clamp(static_cast<float>(r.column), std::nextafter(static_cast<float>(lo), 0.0f),
                                     std::nextafter(static_cast<float>(hi), 0.0f));
          out.valid[p] = 1;
        }
      }
    }
  };
  ParallelFor(cv::Range(0, images.height), rows, std::min(images.height, 64));
  return out;
}

bool LowModulation(double modulation, double threshold) { return !(modulation > 0.0) || modulation < threshold; }

// Wrapped phase phi in [0, 2 pi) and peak-to-peak modulation (twice the
// amplitude) of `steps` samples I_j = O + A cos(phi - 2 pi j / steps): the
// least-squares fit, exact for any steps >= 3.
struct PhaseFit {
  double phase = 0.0;
  double modulation = 0.0;
  double offset = 0.0;
};

class StepTable {
 public:
  explicit StepTable(int steps) : cos_(steps), sin_(steps) {
    for (int j = 0; j < steps; ++j) {
      cos_[j] = std::cos(kTwoPi * j / steps);
      sin_[j] = std::sin(kTwoPi * j / steps);
    }
  }
  PhaseFit Fit(const double* s) const {
    const int steps = static_cast<int>(cos_.size());
    double c = 0.0, sn = 0.0, sum = 0.0;
    for (int j = 0; j < steps; ++j) {
      c += s[j] * cos_[j];
      sn += s[j] * sin_[j];
      sum += s[j];
    }
    PhaseFit fit;
    fit.phase = WrapPhase(std::atan2(sn, c));
    fit.modulation = 4.0 / steps * std::hypot(c, sn);  // 2 x amplitude (2/steps) |(c, sn)|
    fit.offset = sum / steps;
    return fit;
  }

 private:
  std::vector<double> cos_, sin_;
};

Status CheckPeriodList(const std::vector<double>& periods, const char* field, double lo, double hi) {
  for (std::size_t i = 0; i < periods.size(); ++i) {
    const double p = periods[i];
    if (!(p >= lo && p <= hi)) {
      return InvalidArgument(std::string(field) + "[" + std::to_string(i) + "] must be in [" + FormatNumber(lo) + ", " +
                             FormatNumber(hi) + "] columns, got " + FormatNumber(p));
    }
  }
  return Status::Ok();
}

// Hamiltonian coding curves: vertex cycles, bit k = pattern k (leftmost = 0).
const std::vector<const char*>& HamiltonianCycle(int k) {
  static const std::vector<const char*> k3 = {"001", "101", "100", "110", "010", "011"};
  static const std::vector<const char*> k4 = {"0011", "0010", "0110", "0100", "0101", "1101",
                                              "1100", "1110", "1010", "1011", "1001", "0001"};
  static const std::vector<const char*> k5 = {
      "00001", "00011", "00010", "00110", "00111", "00101", "00100", "01100", "01101", "01111",
      "01110", "01010", "01011", "01001", "01000", "11000", "11001", "11011", "11010", "11110",
      "11100", "11101", "10101", "10100", "10110", "10111", "10011", "10010", "10000", "10001"};
  return k == 3 ? k3 : (k == 4 ? k4 : k5);
}

// Vertices as doubles, [s][k].
std::vector<std::vector<double>> HamiltonianVertices(int k) {
  const auto& cycle = HamiltonianCycle(k);
  std::vector<std::vector<double>> v(cycle.size(), std::vector<double>(k));
  for (std::size_t s = 0; s < cycle.size(); ++s)
    for (int i = 0; i < k; ++i) v[s][i] = cycle[s][i] == '1' ? 1.0 : 0.0;
  return v;
}

// Solves the 3 x 3 system A x = b by Cramer's rule; false if singular.
bool Solve3(const double a[3][3], const double b[3], double x[3]) {
  auto det3 = [](const double m[3][3]) {
    return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
           m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
  };
  const double d = det3(a);
  if (!(std::abs(d) > 1e-12)) return false;
  for (int c = 0; c < 3; ++c) {
    double m[3][3];
    for (int r = 0; r < 3; ++r)
      for (int q = 0; q < 3; ++q) m[r][q] = q == c ? b[r] : a[r][q];
    x[c] = det3(m) / d;
  }
  return true;
}

}  // namespace

std::vector<std::int32_t> RoundedColumns(const CodeDecode& decode) {
  std::vector<std::int32_t> out(decode.column.size(), -1);
  for (std::size_t i = 0; i < out.size(); ++i) {
    const float c = decode.column[i];
    if (i < decode.valid.size() && decode.valid[i] && std::isfinite(c) && c > -0.5f)
      out[i] = static_cast<std::int32_t>(std::lround(c));
  }
  return out;
}

Status CodeDecodeOptions::Check() const {
  if (!(min_contrast >= 0.0 && min_contrast <= 1e6))
    return InvalidArgument("min_contrast must be in [0, 1e6], got " + FormatNumber(min_contrast));
  if (!(min_modulation >= 0.0 && min_modulation <= 1e6))
    return InvalidArgument("min_modulation must be in [0, 1e6], got " + FormatNumber(min_modulation));
  if (!(saturation_level > 0.0 && saturation_level <= 1e30))
    return InvalidArgument("saturation_level must be in (0, 1e30], got " + FormatNumber(saturation_level));
  if (!(max_unwrap_error > 0.0 && max_unwrap_error <= 0.5))
    return InvalidArgument("max_unwrap_error must be in (0, 0.5], got " + FormatNumber(max_unwrap_error));
  return Status::Ok();
}

// ---------------------------------------------------------------------------
// Gray code

Status GrayCodeSpec::Check() const {
  SLTUNE_RETURN_IF_ERROR(CheckColumns(num_columns));
  return CheckTotal(num_patterns(), "Gray code bit planes" + std::string(inverse ? " with inverses" : " + 2"));
}

int GrayCodeSpec::num_bits() const { return BitsFor(std::max(num_columns, 2)); }
int GrayCodeSpec::num_patterns() const { return inverse ? 2 * num_bits() : num_bits() + 2; }

StatusOr<PatternSet> MakeGrayCode(const GrayCodeSpec& spec) {
  SLTUNE_RETURN_IF_ERROR(spec.Check());
  const int bits = spec.num_bits();
  PatternSet pats(spec.num_patterns(), spec.num_columns);
  const int first = spec.inverse ? 0 : 2;
  if (!spec.inverse) {
    for (int n = 0; n < spec.num_columns; ++n) {
      pats.at(0, n) = 1.0f;
      pats.at(1, n) = 0.0f;
    }
  }
  for (int n = 0; n < spec.num_columns; ++n) {
    const std::uint32_t g = ToGray(static_cast<std::uint32_t>(n));
    for (int b = 0; b < bits; ++b) {
      const float bit = static_cast<float>((g >> (bits - 1 - b)) & 1u);
      if (spec.inverse) {
        pats.at(2 * b, n) = bit;
        pats.at(2 * b + 1, n) = 1.0f - bit;
      } else {
        pats.at(first + b, n) = bit;
      }
    }
  }
  return pats;
}

StatusOr<CodeDecode> DecodeGrayCode(const GrayCodeSpec& spec, const ImageStack& images,
                                    const CodeDecodeOptions& options) {
  SLTUNE_RETURN_IF_ERROR(spec.Check());
  SLTUNE_RETURN_IF_ERROR(options.Check());
  SLTUNE_RETURN_IF_ERROR(CheckImages(images, spec.num_patterns(), "Gray code"));
  const int bits = spec.num_bits();
  const bool inverse = spec.inverse;
  const int n_cols = spec.num_columns;
  const double min_contrast = options.min_contrast;
  return DecodePixels(images, options, n_cols, [&](const double* s) {
    PixelResult r;
    double contrast = std::numeric_limits<double>::infinity();
    double threshold = 0.0;
    int first = 0;
    if (!inverse) {
      threshold = 0.5 * (s[0] + s[1]);
      contrast = s[0] - s[1];
      first = 2;
    }
    std::uint32_t g = 0;
    for (int b = 0; b < bits; ++b) {
      const double diff = inverse ? s[2 * b] - s[2 * b + 1] : s[first + b] - threshold;
      contrast = std::min(contrast, inverse ? std::abs(diff) : 2.0 * std::abs(diff));
      g = (g << 1) | (diff > 0.0 ? 1u : 0u);
    }
    r.modulation = std::max(contrast, 0.0);
    if (LowModulation(contrast, min_contrast)) {
      r.flags |= kCodeLowModulation;
      return r;
    }
    const std::uint32_t n = FromGray(g);
    if (n >= static_cast<std::uint32_t>(n_cols)) {
      r.flags |= kCodeInconsistent;
      return r;
    }
    r.column = static_cast<double>(n);
    return r;
  });
}

// ---------------------------------------------------------------------------
// Gray code + phase shifting

namespace {
int StripeOf(int n, double period) { return static_cast<int>(std::floor(2.0 * n / period)); }
}  // namespace

Status GrayPhaseShiftSpec::Check() const {
  SLTUNE_RETURN_IF_ERROR(CheckColumns(num_columns));
  if (!(period >= kMinCodePeriod && period <= num_columns)) {
    return InvalidArgument("period must be in [" + FormatNumber(kMinCodePeriod) + ", num_columns = " +
                           std::to_string(num_columns) + "] columns, got " + FormatNumber(period));
  }
  SLTUNE_RETURN_IF_ERROR(CheckSteps(steps));
  return CheckTotal(num_patterns(), std::to_string(steps) + " steps + " +
                                        std::to_string(inverse ? 2 * num_gray_bits() : num_gray_bits()) +
                                        " Gray patterns");
}

int GrayPhaseShiftSpec::num_stripes() const {
  if (!(period > 0.0) || num_columns < 1) return 1;
  return StripeOf(num_columns - 1, period) + 1;
}
int GrayPhaseShiftSpec::num_gray_bits() const { return BitsFor(std::max(num_stripes(), 2)); }
int GrayPhaseShiftSpec::num_patterns() const { return steps + (inverse ? 2 : 1) * num_gray_bits(); }

StatusOr<PatternSet> MakeGrayPhaseShift(const GrayPhaseShiftSpec& spec) {
  SLTUNE_RETURN_IF_ERROR(spec.Check());
  const int bits = spec.num_gray_bits();
  PatternSet pats(spec.num_patterns(), spec.num_columns);
  for (int n = 0; n < spec.num_columns; ++n) {
    for (int j = 0; j < spec.steps; ++j)
      pats.at(j, n) = static_cast<float>(Sinusoid(n, spec.period, -kTwoPi * j / spec.steps));
    const std::uint32_t g = ToGray(static_cast<std::uint32_t>(StripeOf(n, spec.period)));
    for (int b = 0; b < bits; ++b) {
      const float bit = static_cast<float>((g >> (bits - 1 - b)) & 1u);
      if (spec.inverse) {
        pats.at(spec.steps + 2 * b, n) = bit;
        pats.at(spec.steps + 2 * b + 1, n) = 1.0f - bit;
      } else {
        pats.at(spec.steps + b, n) = bit;
      }
    }
  }
  return pats;
}

StatusOr<CodeDecode> DecodeGrayPhaseShift(const GrayPhaseShiftSpec& spec, const ImageStack& images,
                                          const CodeDecodeOptions& options) {
  SLTUNE_RETURN_IF_ERROR(spec.Check());
  SLTUNE_RETURN_IF_ERROR(options.Check());
  SLTUNE_RETURN_IF_ERROR(CheckImages(images, spec.num_patterns(), "Gray + phase shifting"));
  const int bits = spec.num_gray_bits();
  const int stripes = spec.num_stripes();
  const double period = spec.period;
  // Continuous extent [edge[h], edge[h+1]) of every stripe, from the
  // generator's own assignment of columns to stripes.
  std::vector<double> edge(stripes + 1, spec.num_columns - 0.5);
  for (int n = spec.num_columns - 1; n >= 0; --n) edge[StripeOf(n, period)] = n - 0.5;
  const StepTable table(spec.steps);
  const int steps = spec.steps;
  const bool inverse = spec.inverse;
  return DecodePixels(images, options, spec.num_columns, [&](const double* s) {
    PixelResult r;
    const PhaseFit fit = table.Fit(s);
    r.modulation = fit.modulation;
    if (LowModulation(fit.modulation, options.min_modulation)) {
      r.flags |= kCodeLowModulation;
      return r;
    }
    std::uint32_t g = 0;
    int low_bits = 0, low_bit = -1;
    for (int b = 0; b < bits; ++b) {
      const double diff =
          inverse ? s[steps + 2 * b] - s[steps + 2 * b + 1] : s[steps + b] - fit.offset;
      const double contrast = inverse ? std::abs(diff) : 2.0 * std::abs(diff);
      if (LowModulation(contrast, options.min_contrast)) {
        ++low_bits;
        low_bit = b;
      }
      g = (g << 1) | (diff > 0.0 ? 1u : 0u);
    }
    double centre = 0.0, half_width = 0.0;
    if (low_bits == 0) {
      const std::uint32_t h = FromGray(g);
      if (h >= static_cast<std::uint32_t>(stripes)) {
        r.flags |= kCodeInconsistent;
        return r;
      }
      centre = 0.5 * (edge[h] + edge[h + 1]);
      half_width = 0.5 * (edge[h + 1] - edge[h]);
    } else if (low_bits == 1) {
      const std::uint32_t mask = 1u << (bits - 1 - low_bit);
      const std::uint32_t h0 = FromGray(g & ~mask), h1 = FromGray(g | mask);
      const std::uint32_t h = std::min(h0, h1);
      if (std::max(h0, h1) != h + 1 || h + 1 >= static_cast<std::uint32_t>(stripes)) {
        r.flags |= kCodeLowModulation;
        return r;
      }
      centre = edge[h + 1];  // on the edge between the two stripes
      half_width = 0.25 * period;
    } else {
      r.flags |= kCodeLowModulation;
      return r;
    }
    const double x_phi = period * fit.phase / kTwoPi;
    const double column = x_phi + period * std::round((centre - x_phi) / period);
    const double tolerance = std::min(half_width + period / 8.0, 0.49 * period);
    if (!(std::abs(column - centre) <= tolerance)) {
      r.flags |= kCodeInconsistent;
      return r;
    }
    r.column = column;
    return r;
  });
}

// ---------------------------------------------------------------------------
// Multi-frequency phase shifting

MultiFrequencyPhaseShiftSpec MultiFrequencyPhaseShiftSpec::Hierarchical(int num_columns, double finest_period,
                                                                        int steps, double max_ratio) {
  MultiFrequencyPhaseShiftSpec spec;
  spec.num_columns = num_columns;
  spec.steps = steps;
  const double top = static_cast<double>(num_columns);
  if (!(finest_period > 0.0) || !(max_ratio > 1.0) || !std::isfinite(max_ratio) || !(top > 0.0)) {
    spec.periods = {finest_period};  // Check() refuses it with the field named
    return spec;
  }
  if (finest_period >= top) {
    spec.periods = {finest_period};
    return spec;
  }
  const double span = top / finest_period;
  int levels = static_cast<int>(std::ceil(std::log(span) / std::log(max_ratio) - 1e-9));
  levels = std::clamp(levels, 1, 63);
  const double ratio = std::pow(span, 1.0 / levels);
  spec.periods.clear();
  for (int i = 0; i <= levels; ++i) spec.periods.push_back(i == levels ? finest_period : top / std::pow(ratio, i));
  return spec;
}

Status MultiFrequencyPhaseShiftSpec::Check() const {
  SLTUNE_RETURN_IF_ERROR(CheckColumns(num_columns));
  SLTUNE_RETURN_IF_ERROR(CheckSteps(steps));
  const int count = static_cast<int>(periods.size());
  if (count < 1 || count > kMaxFrequencyLevels) {
    return InvalidArgument("periods must hold " + Range(1, kMaxFrequencyLevels) + " periods, got " +
                           std::to_string(count));
  }
  const double n = num_columns;
  if (!(periods[0] >= n && periods[0] <= 4.0 * n)) {
    return InvalidArgument("periods[0] (coarsest) must be in [num_columns, 4 num_columns] = [" + FormatNumber(n) + ", " +
                           FormatNumber(4.0 * n) + "] columns so that it is unambiguous, got " + FormatNumber(periods[0]));
  }
  for (int i = 1; i < count; ++i) {
    const double p = periods[i];
    if (!(p >= kMinCodePeriod && p < periods[i - 1])) {
      return InvalidArgument("periods[" + std::to_string(i) + "] must be in [" + FormatNumber(kMinCodePeriod) +
                             ", periods[" + std::to_string(i - 1) + "] = " + FormatNumber(periods[i - 1]) +
                             ") columns (strictly decreasing), got " + FormatNumber(p));
    }
  }
  return CheckTotal(num_patterns(), std::to_string(steps) + " steps x " + std::to_string(count) + " periods");
}

int MultiFrequencyPhaseShiftSpec::num_patterns() const { return steps * static_cast<int>(periods.size()); }

StatusOr<PatternSet> MakeMultiFrequencyPhaseShift(const MultiFrequencyPhaseShiftSpec& spec) {
  SLTUNE_RETURN_IF_ERROR(spec.Check());
  PatternSet pats(spec.num_patterns(), spec.num_columns);
  for (std::size_t i = 0; i < spec.periods.size(); ++i)
    for (int j = 0; j < spec.steps; ++j)
      for (int n = 0; n < spec.num_columns; ++n)
        pats.at(static_cast<int>(i) * spec.steps + j, n) =
            static_cast<float>(Sinusoid(n, spec.periods[i], -kTwoPi * j / spec.steps));
  return pats;
}

StatusOr<CodeDecode> DecodeMultiFrequencyPhaseShift(const MultiFrequencyPhaseShiftSpec& spec,
                                                    const ImageStack& images, const CodeDecodeOptions& options) {
  SLTUNE_RETURN_IF_ERROR(spec.Check());
  SLTUNE_RETURN_IF_ERROR(options.Check());
  SLTUNE_RETURN_IF_ERROR(CheckImages(images, spec.num_patterns(), "multi-frequency phase shifting"));
  const StepTable table(spec.steps);
  const int levels = static_cast<int>(spec.periods.size());
  const double n = spec.num_columns;
  // Coarse phases beyond this column belong to the left end (t <= -0.5).
  const double coarse_split = n - 0.5 + 0.5 * (spec.periods[0] - n);
  return DecodePixels(images, options, spec.num_columns, [&](const double* s) {
    PixelResult r;
    double modulation = std::numeric_limits<double>::infinity();
    double column = 0.0;
    bool consistent = true;
    for (int i = 0; i < levels; ++i) {
      const PhaseFit fit = table.Fit(s + static_cast<std::size_t>(i) * spec.steps);
      modulation = std::min(modulation, fit.modulation);
      const double period = spec.periods[i];
      const double x_phi = period * fit.phase / kTwoPi;
      if (i == 0) {
        column = x_phi >= coarse_split ? x_phi - period : x_phi;
      } else {
        const double fine = x_phi + period * std::round((column - x_phi) / period);
        if (!(std::abs(fine - column) <= options.max_unwrap_error * period)) consistent = false;
        column = fine;
      }
    }
    r.modulation = modulation;
    if (LowModulation(modulation, options.min_modulation)) {
      r.flags |= kCodeLowModulation;
      return r;
    }
    if (!consistent) {
      r.flags |= kCodeInconsistent;
      return r;
    }
    r.column = column;
    return r;
  });
}

// ---------------------------------------------------------------------------
// Micro phase shifting

MicroPhaseShiftSpec MicroPhaseShiftSpec::Preset(int num_columns, double base_period, int num_frequencies) {
  MicroPhaseShiftSpec spec;
  spec.num_columns = num_columns;
  const int f_count = std::clamp(num_frequencies, 1, 64);
  spec.periods.assign(1, base_period);
  if (f_count < 2) return spec;  // Check() refuses F < 2
  const double slowest = 2.0 * num_columns, fastest = 4.0 * base_period;
  for (int f = 2; f <= f_count; ++f) {
    const double x = f_count == 2 ? 0.0 : static_cast<double>(f - 2) / (f_count - 2);
    const double beat = slowest * std::pow(fastest / slowest, x);
    spec.periods.push_back(1.0 / (1.0 / base_period - 1.0 / beat));
  }
  return spec;
}

Status MicroPhaseShiftSpec::Check() const {
  SLTUNE_RETURN_IF_ERROR(CheckColumns(num_columns));
  const int f_count = num_frequencies();
  if (f_count < 2 || f_count > kMaxPatterns - 2) {
    return InvalidArgument("periods must hold F in " + Range(2, kMaxPatterns - 2) + " frequencies (K = F + 2), got " +
                           std::to_string(f_count));
  }
  SLTUNE_RETURN_IF_ERROR(CheckPeriodList(periods, "periods", kMinCodePeriod, 4.0 * num_columns));
  for (int a = 0; a < f_count; ++a)
    for (int b = a + 1; b < f_count; ++b)
      if (periods[a] == periods[b])
        return InvalidArgument("periods must be distinct; periods[" + std::to_string(a) + "] = periods[" +
                               std::to_string(b) + "] = " + FormatNumber(periods[a]));
  return Status::Ok();
}

StatusOr<PatternSet> MakeMicroPhaseShift(const MicroPhaseShiftSpec& spec) {
  SLTUNE_RETURN_IF_ERROR(spec.Check());
  PatternSet pats(spec.num_patterns(), spec.num_columns);
  for (int n = 0; n < spec.num_columns; ++n) {
    for (int j = 0; j < 3; ++j) pats.at(j, n) = static_cast<float>(Sinusoid(n, spec.periods[0], kTwoPi * j / 3.0));
    for (int f = 1; f < spec.num_frequencies(); ++f)
      pats.at(2 + f, n) = static_cast<float>(Sinusoid(n, spec.periods[f], 0.0));
  }
  return pats;
}

StatusOr<CodeDecode> DecodeMicroPhaseShift(const MicroPhaseShiftSpec& spec, const ImageStack& images,
                                           const CodeDecodeOptions& options) {
  SLTUNE_RETURN_IF_ERROR(spec.Check());
  SLTUNE_RETURN_IF_ERROR(options.Check());
  SLTUNE_RETURN_IF_ERROR(CheckImages(images, spec.num_patterns(), "micro phase shifting"));
  const int f_count = spec.num_frequencies();
  const int dim = f_count + 1;  // code: cos, sin of frequency 1, cos of the others
  const int n_cols = spec.num_columns;
  std::vector<double> codes(static_cast<std::size_t>(n_cols) * dim);
  for (int n = 0; n < n_cols; ++n) {
    double* c = &codes[static_cast<std::size_t>(n) * dim];
    const double theta1 = kTwoPi * n / spec.periods[0];
    c[0] = std::cos(theta1);
    c[1] = std::sin(theta1);
    for (int f = 1; f < f_count; ++f) c[1 + f] = std::cos(kTwoPi * n / spec.periods[f]);
  }
  const double c1 = std::cos(kTwoPi / 3.0), s1 = std::sin(kTwoPi / 3.0);
  const double lambda1 = spec.periods[0];
  return DecodePixels(images, options, n_cols, [&](const double* s) {
    PixelResult r;
    // Closed-form inverse of M: rows j = 0..2 are [1, cos(2 pi j/3), -sin(2 pi j/3), 0...],
    // row 2 + f is [1, 0, 0, ..., 1 (at u_{2+f}), ...].
    const double offset = (s[0] + s[1] + s[2]) / 3.0;
    const double a_cos = (2.0 / 3.0) * (s[0] + c1 * s[1] + c1 * s[2]);
    const double a_sin = -(2.0 / 3.0) * (s1 * s[1] - s1 * s[2]);
    const double amplitude = std::hypot(a_cos, a_sin);
    r.modulation = 2.0 * amplitude;
    if (LowModulation(r.modulation, options.min_modulation)) {
      r.flags |= kCodeLowModulation;
      return r;
    }
    std::array<double, kMaxPatterns> code{};
    code[0] = a_cos / amplitude;
    code[1] = a_sin / amplitude;
    for (int f = 1; f < f_count; ++f) code[1 + f] = (s[2 + f] - offset) / amplitude;
    if (options.subcolumn) {
      // Nearest code among the points of the coding curve that share the
      // measured phase of lambda_1: t_j = lambda_1 (j + phi_1 / 2 pi). Their
      // first two code entries equal the measurement, so only the cosines of
      // the other frequencies decide (this is the integer search below made
      // exact between column centres).
      const double x_phi = lambda1 * WrapPhase(std::atan2(a_sin, a_cos)) / kTwoPi;
      double best_t = kNaN, best_dist = std::numeric_limits<double>::infinity();
      for (int j = -1; j * lambda1 < n_cols; ++j) {
        const double t = x_phi + j * lambda1;
        if (t <= -0.5 || t >= n_cols - 0.5) continue;
        double dist = 0.0;
        for (int f = 1; f < f_count; ++f) {
          const double d = code[1 + f] - std::cos(kTwoPi * t / spec.periods[f]);
          dist += d * d;
        }
        if (dist < best_dist) {
          best_dist = dist;
          best_t = t;
        }
      }
      r.column = best_t;
      return r;
    }
    int best = 0;
    double best_dist = std::numeric_limits<double>::infinity();
    for (int n = 0; n < n_cols; ++n) {
      const double* c = &codes[static_cast<std::size_t>(n) * dim];
      double dist = 0.0;
      for (int i = 0; i < dim; ++i) {
        const double d = code[i] - c[i];
        dist += d * d;
      }
      if (dist < best_dist) {
        best_dist = dist;
        best = n;
      }
    }
    const double column = best;
    r.column = column;
    return r;
  });
}

// ---------------------------------------------------------------------------
// Hamiltonian codes

Status HamiltonianSpec::Check() const {
  SLTUNE_RETURN_IF_ERROR(CheckColumns(num_columns));
  if (num_patterns < 3 || num_patterns > 5)
    return InvalidArgument("Hamiltonian num_patterns (K) must be in [3, 5], got " + std::to_string(num_patterns));
  return Status::Ok();
}

StatusOr<PatternSet> MakeHamiltonian(const HamiltonianSpec& spec) {
  SLTUNE_RETURN_IF_ERROR(spec.Check());
  const auto v = HamiltonianVertices(spec.num_patterns);
  const int segments = static_cast<int>(v.size());
  PatternSet pats(spec.num_patterns, spec.num_columns);
  for (int n = 0; n < spec.num_columns; ++n) {
    const double u = static_cast<double>(segments) * n / spec.num_columns;
    const int s = std::min(static_cast<int>(std::floor(u)), segments - 1);
    const double f = u - s;
    const auto& a = v[s];
    const auto& b = v[(s + 1) % segments];
    for (int k = 0; k < spec.num_patterns; ++k) pats.at(k, n) = static_cast<float>(a[k] + f * (b[k] - a[k]));
  }
  return pats;
}

StatusOr<CodeDecode> DecodeHamiltonian(const HamiltonianSpec& spec, const ImageStack& images,
                                       const CodeDecodeOptions& options) {
  SLTUNE_RETURN_IF_ERROR(spec.Check());
  SLTUNE_RETURN_IF_ERROR(options.Check());
  SLTUNE_RETURN_IF_ERROR(CheckImages(images, spec.num_patterns, "Hamiltonian"));
  auto pats_or = MakeHamiltonian(spec);
  if (!pats_or.ok()) return pats_or.status();
  const PatternSet& pats = *pats_or;
  const int k_count = spec.num_patterns;
  const int n_cols = spec.num_columns;
  // Centred, unit-norm code of every column (never constant: see codes.h).
  std::vector<double> codes(static_cast<std::size_t>(n_cols) * k_count);
  for (int n = 0; n < n_cols; ++n) {
    double mean = 0.0;
    for (int k = 0; k < k_count; ++k) mean += pats.at(k, n);
    mean /= k_count;
    double norm = 0.0;
    for (int k = 0; k < k_count; ++k) norm += (pats.at(k, n) - mean) * (pats.at(k, n) - mean);
    norm = std::sqrt(norm);
    for (int k = 0; k < k_count; ++k)
      codes[static_cast<std::size_t>(n) * k_count + k] = norm > 0.0 ? (pats.at(k, n) - mean) / norm : 0.0;
  }
  const auto vertices = HamiltonianVertices(k_count);
  const int segments = static_cast<int>(vertices.size());
  return DecodePixels(images, options, n_cols, [&](const double* s) {
    PixelResult r;
    double lo = s[0], hi = s[0], mean = 0.0;
    for (int k = 0; k < k_count; ++k) {
      lo = std::min(lo, s[k]);
      hi = std::max(hi, s[k]);
      mean += s[k];
    }
    mean /= k_count;
    r.modulation = hi - lo;
    if (LowModulation(r.modulation, options.min_modulation)) {
      r.flags |= kCodeLowModulation;
      return r;
    }
    std::array<double, kMaxPatterns> centred{};
    for (int k = 0; k < k_count; ++k) centred[k] = s[k] - mean;
    int best = 0;
    double best_score = -std::numeric_limits<double>::infinity();
    for (int n = 0; n < n_cols; ++n) {
      const double* c = &codes[static_cast<std::size_t>(n) * k_count];
      double score = 0.0;
      for (int k = 0; k < k_count; ++k) score += centred[k] * c[k];
      if (score > best_score) {
        best_score = score;
        best = n;
      }
    }
    double column = best;
    if (options.subcolumn) {
      // Affine fit I = alpha v_s + beta d_s + gamma on the segment holding the
      // winner and its two neighbours; f = beta / alpha is the position on it.
      const int s0 = std::min(static_cast<int>(std::floor(static_cast<double>(segments) * best / n_cols)),
                              segments - 1);
      // Candidates are ranked by residual (ties within rounding: always for
      // K = 3, where the fit is exactly determined), then by how far f falls
      // outside [0, 1] (a point near a vertex also fits the next segment's
      // line just beyond its end), then by distance to the integer winner.
      double best_residual = std::numeric_limits<double>::infinity();
      double best_out = std::numeric_limits<double>::infinity();
      double best_gap = std::numeric_limits<double>::infinity();
      const double tie = 1e-12 * (1.0 + hi * hi * k_count);
      for (int ds = -1; ds <= 1; ++ds) {
        const int seg = (s0 + ds + segments) % segments;
        const auto& va = vertices[seg];
        const auto& vb = vertices[(seg + 1) % segments];
        double ata[3][3] = {}, atb[3] = {};
        for (int k = 0; k < k_count; ++k) {
          const double row[3] = {va[k], vb[k] - va[k], 1.0};
          for (int i = 0; i < 3; ++i) {
            atb[i] += row[i] * s[k];
            for (int j = 0; j < 3; ++j) ata[i][j] += row[i] * row[j];
          }
        }
        double x[3];
        if (!Solve3(ata, atb, x) || !(x[0] > 0.0)) continue;
        const double f = x[1] / x[0];
        if (!(f >= -0.05 && f <= 1.05)) continue;
        double residual = 0.0;
        for (int k = 0; k < k_count; ++k) {
          const double e = s[k] - (x[0] * va[k] + x[1] * (vb[k] - va[k]) + x[2]);
          residual += e * e;
        }
        const double out = std::max({0.0, -f, f - 1.0});
        double t = static_cast<double>(n_cols) * (seg + std::clamp(f, 0.0, 1.0)) / segments;
        t += n_cols * std::round((best - t) / n_cols);
        const double gap = std::abs(t - best);
        if (gap > 2.0) continue;
        bool take = residual < best_residual - tie;
        if (!take && residual <= best_residual + tie) {
          take = out < best_out - 1e-12 || (out <= best_out + 1e-12 && gap < best_gap);
        }
        if (take) {
          best_residual = residual;
          best_out = out;
          best_gap = gap;
          column = t;
        }
      }
    }
    r.column = column;
    return r;
  });
}

// ---------------------------------------------------------------------------
// Random band-limited codes

Status RandomCodeSpec::Check() const {
  SLTUNE_RETURN_IF_ERROR(PatternSet::Check(num_patterns, num_columns));
  if (!(band_limit > 0.0 && band_limit <= 1.0))
    return InvalidArgument("band_limit must be in (0, 1], got " + FormatNumber(band_limit));
  if (!(band_limit * num_columns / 2.0 >= 1.0 - 1e-9)) {
    return InvalidArgument("band_limit must keep at least one frequency: band_limit * num_columns / 2 >= 1, i.e. "
                           "band_limit >= " + FormatNumber(2.0 / num_columns) + " for num_columns = " +
                           std::to_string(num_columns) + ", got " + FormatNumber(band_limit));
  }
  return Status::Ok();
}

StatusOr<PatternSet> MakeRandomBandLimited(const RandomCodeSpec& spec) {
  SLTUNE_RETURN_IF_ERROR(spec.Check());
  PatternSetD work(spec.num_patterns, spec.num_columns);
  internal::SplitRng rng(spec.seed);  // the same stream as before: splitmix64 from the seed
  for (double& v : work.values()) v = rng.Uniform();
  SLTUNE_RETURN_IF_ERROR(BandLimit(work, spec.band_limit));
  PatternSet pats(spec.num_patterns, spec.num_columns);
  for (int k = 0; k < spec.num_patterns; ++k) {
    const auto row = work.pattern(k);
    const auto [lo_it, hi_it] = std::minmax_element(row.begin(), row.end());
    const double lo = *lo_it, span = *hi_it - *lo_it;
    for (int n = 0; n < spec.num_columns; ++n) {
      // A non-zero frequency of uniform noise has zero amplitude with
      // probability 0; the guard keeps even that case finite.
      const double v = span > 0.0 ? (row[n] - lo) / span : 0.5;
      pats.at(k, n) = static_cast<float>(std::clamp(v, 0.0, 1.0));
    }
  }
  return pats;
}

}  // namespace sltune::core
