#include "sltune/core/column_decoder.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace sltune::core {
namespace {

constexpr float kUndecided = std::numeric_limits<float>::quiet_NaN();

Status Prefixed(const Status& status, const std::string& prefix) {
  return Status(status.code(), prefix + status.message());
}

// The window DecodeOptions gives pixel x, as Decode searches it.
bool InWindow(const DecodeOptions& options, int num_columns, int x, std::int32_t column) {
  int lo = options.min_column < 0 ? 0 : options.min_column;
  int hi = options.max_column < 0 ? num_columns - 1 : options.max_column;
  if (options.band_half_width >= 0) {
    const double centre = std::round(x + options.expected_disparity);
    lo = static_cast<int>(std::max<double>(lo, centre - options.band_half_width));
    hi = static_cast<int>(std::min<double>(hi, centre + options.band_half_width));
  }
  return column >= lo && column <= hi;
}

void Undecide(std::size_t p, ColumnMap* out) {
  out->map.column[p] = -1;
  out->map.score[p] = kUndecided;
  out->column[p] = kUndecided;
}

StatusOr<ColumnMap> DecodeWithZncc(const Decoder& decoder, const PatternSet& patterns, const ImageStack& images,
                                   const ColumnDecodeOptions& options, std::span<const std::uint8_t> lit) {
  auto map = Decode(decoder, patterns, images, options.decode);
  if (!map.ok()) return Prefixed(map.status(), "decode: ");
  for (std::size_t p = 0; p < lit.size(); ++p) {
    if (lit[p]) continue;
    map->column[p] = -1;
    map->score[p] = kUndecided;
  }
  auto column = RefineColumns(decoder, patterns, images, *map, options.subcolumn);
  if (!column.ok()) return Prefixed(column.status(), "sub-column refinement: ");
  return ColumnMap{std::move(*map), std::move(*column)};
}

StatusOr<ColumnMap> DecodeWithOwnCode(const OwnCode& code, const ImageStack& images,
                                      const ColumnDecodeOptions& options, std::span<const std::uint8_t> lit) {
  auto decoded = DecodeOwnCode(code, images, options.own);
  if (!decoded.ok()) return Prefixed(decoded.status(), "decode: ");
  ColumnMap out;
  out.map.width = images.width;
  out.map.height = images.height;
  out.map.column = RoundedColumns(*decoded);
  out.map.score.assign(out.map.column.size(), kUndecided);
  out.column = std::move(decoded->column);
  for (std::size_t p = 0; p < out.column.size(); ++p) {
    const bool refused = (p < lit.size() && !lit[p]) ||
                         (out.map.column[p] >= 0 &&
                          !InWindow(options.decode, code.num_columns(), static_cast<int>(p % images.width),
                                    out.map.column[p]));
    if (refused || out.map.column[p] < 0) Undecide(p, &out);
  }
  return out;
}

}  // namespace

int ColumnDecoder::num_patterns() const {
  return zncc() != nullptr ? zncc()->num_patterns() : own()->num_patterns();
}

std::string ColumnDecoder::Name() const {
  return zncc() != nullptr ? zncc()->spec().ToString() : std::string(kOwnDecoderSpec);
}

Status ColumnDecodeOptions::Check(int num_columns) const {
  SLTUNE_RETURN_IF_ERROR(decode.Check(num_columns));
  SLTUNE_RETURN_IF_ERROR(subcolumn.Check());
  return own.Check();
}

CodeDecodeOptions OwnCodeThresholds(double noise, double noise_sigmas, CodeDecodeOptions base) {
  const double floor = std::isfinite(noise) && noise > 0 ? noise_sigmas * std::sqrt(2.0) * noise : 0.0;
  base.min_contrast = base.min_modulation = std::max(floor, kOwnCodeMinThreshold);
  return base;
}

StatusOr<ColumnMap> DecodeColumns(const ColumnDecoder& decoder, const PatternSet& patterns,
                                  const ImageStack& images, const ColumnDecodeOptions& options,
                                  std::span<const std::uint8_t> lit) {
  if (Status s = options.Check(patterns.num_columns()); !s.ok()) return Prefixed(s, "decode: ");
  if (decoder.num_patterns() != patterns.num_patterns())
    return InvalidArgument("decoder is for K = " + std::to_string(decoder.num_patterns()) +
                           " patterns; the pattern set has K = " + std::to_string(patterns.num_patterns()));
  const std::size_t plane = static_cast<std::size_t>(images.width) * images.height;
  if (!lit.empty() && lit.size() != plane)
    return InvalidArgument("lit must hold width x height = " + std::to_string(plane) + " flags, got " +
                           std::to_string(lit.size()));
  if (const Decoder* zncc = decoder.zncc()) return DecodeWithZncc(*zncc, patterns, images, options, lit);
  const OwnCode& code = *decoder.own();
  if (code.num_columns() != patterns.num_columns())
    return InvalidArgument("the own decoder is for N = " + std::to_string(code.num_columns()) +
                           " columns; the pattern set has N = " + std::to_string(patterns.num_columns()));
  return DecodeWithOwnCode(code, images, options, lit);
}

}  // namespace sltune::core
