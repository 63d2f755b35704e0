#include "sltune/devices/scan_pipeline.h"

#include <chrono>
#include <limits>

namespace sltune::devices {
namespace {

using ScanClock = std::chrono::steady_clock;

double ElapsedSeconds(ScanClock::time_point from, ScanClock::time_point to) {
  return std::chrono::duration<double>(to - from).count();
}

core::Status PrefixedStatus(const core::Status& status, const std::string& prefix) {
  return core::Status(status.code(), prefix + status.message());
}

// The black and white frames of the lit mask: one capture of two patterns.
core::Status CaptureLevels(core::ImagingSystem& system, std::vector<float>* black, std::vector<float>* white) {
  core::PatternSet levels(2, system.num_columns(), 0.0f);
  for (int c = 0; c < system.num_columns(); ++c) levels.at(1, c) = 1.0f;
  std::vector<float> frames;
  SLTUNE_RETURN_IF_ERROR(system.Capture(levels, &frames));
  const std::size_t plane = static_cast<std::size_t>(system.width()) * system.height();
  black->assign(frames.begin(), frames.begin() + static_cast<std::ptrdiff_t>(plane));
  white->assign(frames.begin() + static_cast<std::ptrdiff_t>(plane), frames.end());
  return core::Status::Ok();
}

}  // namespace

void KeepLitPixels(const core::LitMeasurement& lit, core::CorrespondenceMap* map) {
  if (lit.lit.size() != map->column.size()) return;
  for (std::size_t p = 0; p < map->column.size(); ++p) {
    if (lit.lit[p]) continue;
    map->column[p] = -1;
    map->score[p] = std::numeric_limits<float>::quiet_NaN();
  }
}

std::vector<float> MeanIntensity(const std::vector<float>& images, int num_patterns,
                                 std::size_t plane) {
  std::vector<float> intensity(plane, 0.0f);
  for (int i = 0; i < num_patterns; ++i)
    for (std::size_t p = 0; p < plane; ++p)
      intensity[p] += images[static_cast<std::size_t>(i) * plane + p] / num_patterns;
  return intensity;
}

core::StatusOr<RigScan> ScanThroughRig(core::ImagingSystem& system,
                                       const core::PatternSet& patterns,
                                       const core::Decoder& decoder,
                                       const scan::Calibration& calibration,
                                       const ScanOptions& options) {
  RigScan out;
  out.width = system.width();
  out.height = system.height();
  out.num_patterns = patterns.num_patterns();
  if (options.lit.enabled) SLTUNE_RETURN_IF_ERROR(options.lit.Check());  // before any capture
  const auto capture_start = ScanClock::now();
  if (core::Status s = system.Capture(patterns, &out.images); !s.ok())
    return PrefixedStatus(s, options.capture_error_prefix);
  if (options.lit.enabled) {
    if (core::Status s = CaptureLevels(system, &out.black, &out.white); !s.ok())
      return PrefixedStatus(s, options.capture_error_prefix);
  }
  const auto decode_start = ScanClock::now();
  const core::ImageStack stack{out.num_patterns, out.height, out.width, out.images};
  auto map = core::Decode(decoder, patterns, stack, options.decode);
  if (!map.ok()) return PrefixedStatus(map.status(), "decode: ");
  if (options.lit.enabled) {
    auto lit = core::MeasureLit(out.black, out.white, out.width, out.height, options.camera_bits, options.lit);
    if (!lit.ok()) return PrefixedStatus(lit.status(), "lit: ");
    out.lit = std::move(*lit);
    KeepLitPixels(out.lit, &*map);
  }
  const auto refine_start = ScanClock::now();
  auto column = core::RefineColumns(decoder, patterns, stack, *map, options.subcolumn);
  if (!column.ok()) return PrefixedStatus(column.status(), "sub-column refinement: ");
  out.column = std::move(*column);
  const auto triangulate_start = ScanClock::now();
  auto depth =
      scan::Triangulate(calibration, out.column, out.width, out.height, options.triangulation);
  if (!depth.ok()) return PrefixedStatus(depth.status(), "triangulation: ");
  out.depth = std::move(*depth);
  // Triangulate saw the unlit pixels as undecided (NaN columns).
  out.depth.counts.unlit = out.lit.unlit;
  out.depth.counts.undecided -= out.lit.unlit;
  const auto end = ScanClock::now();
  out.intensity =
      MeanIntensity(out.images, out.num_patterns, static_cast<std::size_t>(out.width) * out.height);
  out.timings = {
      ElapsedSeconds(capture_start, decode_start), ElapsedSeconds(decode_start, refine_start),
      ElapsedSeconds(refine_start, triangulate_start), ElapsedSeconds(triangulate_start, end)};
  return out;
}

}  // namespace sltune::devices
